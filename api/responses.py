"""The answers of the solver endpoints: JSON with orjson straight from numpy arrays, and the format a request asks for
(``requested_format``: ``?format=`` or Accept, over the registry ``planner.formats.FORMATS``).

Through a pydantic response model, 7 joints x 10,000 samples took ~110 ms on this machine; orjson over the
numpy columns ~17 ms. The routes declare their response model for the docs (``responses=``) and return
this class, so nothing is validated or converted twice.
"""

from __future__ import annotations

from typing import Any, Literal

from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from planner.formats import DEFAULT_FORMAT, FORMATS, json_bytes


def dumps(content: Any) -> bytes:
    """JSON bytes of a response dict holding numpy arrays (float values identical to ``json.dumps``)."""
    return json_bytes(content)


class NumpyJSONResponse(JSONResponse):
    """``application/json`` rendered with orjson, numpy arrays included."""

    media_type = FORMATS["json"].media_type

    def render(self, content: Any) -> bytes:
        return dumps(content)


CSV_MEDIA_TYPE = FORMATS["csv"].media_type


def _bare(media_type: str) -> str:
    return media_type.partition(";")[0].strip().lower()


def accepted_format(accept: str | None) -> str:
    """The format (planner.formats.FORMATS) an Accept header prefers: another than the default when its media type is
    listed with q > 0 and at least the default's q (the default first at equal q when it is listed first; wildcards
    count for the default); else the default (json)."""
    if not accept:
        return DEFAULT_FORMAT
    best: dict[str, tuple[float, int]] = {}
    for order, part in enumerate(accept.split(",")):
        media, *parameters = (item.strip() for item in part.split(";"))
        quality = 1.0
        for parameter in parameters:
            key, _, value = parameter.partition("=")
            if key.strip().lower() == "q":
                try:
                    quality = float(value)
                except ValueError:
                    quality = 0.0
        media = media.lower()
        if media not in best or quality > best[media][0]:
            best[media] = (quality, -order)
    default = _bare(FORMATS[DEFAULT_FORMAT].media_type)
    ranked = max((best[m] for m in (default, default.partition("/")[0] + "/*", "*/*") if m in best), default=(0.0, 0))
    chosen = DEFAULT_FORMAT
    for name, output in FORMATS.items():
        rank = best.get(_bare(output.media_type))
        if name != DEFAULT_FORMAT and rank is not None and rank[0] > 0 and rank > ranked:
            chosen, ranked = name, rank
    return chosen


def requested_format(format: str | None, accept: str | None) -> str:
    """The format a request asks for: ``?format=`` when given (``json`` answers JSON whatever Accept says), else the one
    its Accept header prefers (accepted_format)."""
    return format if format is not None else accepted_format(accept)


FormatName = Literal[tuple(FORMATS)]
"""The ``?format=`` values: the names of planner.formats.FORMATS."""


def refuse_format(name: str, from_query: bool, endpoint: str, reason: str) -> None:
    """Raise the 422 of an endpoint that has no form in format ``name`` (a samples-only format such as csv, for a kind
    whose answer is not one table of samples), at ``format`` (query) when ``?format=`` asked, else at ``accept``
    (header): reason says why, and the message how to get the data."""
    shown = name.upper()
    raise RequestValidationError(
        [
            {
                "loc": ("query", "format") if from_query else ("header", "accept"),
                "msg": f"{endpoint} has no {shown} form ({reason}): ask for JSON (leave format out, or format=json), "
                f"or for one motion's samples as {shown} use POST /v1/plan?format={name}",
                "type": f"{name}_not_available",
                "input": name if from_query else _bare(FORMATS[name].media_type),
            }
        ]
    )
