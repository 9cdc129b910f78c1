"""The JSON response class of the solver endpoints: orjson straight from numpy arrays.

Through a pydantic response model, 7 joints x 10,000 samples took ~110 ms on this machine; orjson over the
numpy columns ~17 ms. The routes declare their response model for the docs (``responses=``) and return
this class, so nothing is validated or converted twice.
"""

from __future__ import annotations

from typing import Any

import orjson
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from planner.contract import orjson_default

_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def dumps(content: Any) -> bytes:
    """JSON bytes of a response dict holding numpy arrays (float values identical to ``json.dumps``)."""
    return orjson.dumps(content, default=orjson_default, option=_OPTIONS)


class NumpyJSONResponse(JSONResponse):
    """``application/json`` rendered with orjson, numpy arrays included."""

    media_type = "application/json"

    def render(self, content: Any) -> bytes:
        return dumps(content)


CSV_MEDIA_TYPE = "text/csv; charset=utf-8"


def wants_csv(accept: str | None) -> bool:
    """True when an Accept header asks for text/csv before JSON: text/csv listed with q > 0 and at least
    application/json's q (JSON first at equal q when it is listed first; wildcards count for JSON)."""
    if not accept:
        return False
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
    csv = best.get("text/csv")
    if csv is None or not csv[0] > 0:
        return False
    json = max((best[m] for m in ("application/json", "application/*", "*/*") if m in best), default=(0.0, 0))
    return csv > json


def asks_for_csv(format: str | None, accept: str | None) -> bool:
    """True when a request asks for CSV: ``?format=csv``, or no ``format`` and an Accept header that prefers
    text/csv (wants_csv); ``?format=json`` answers JSON whatever Accept says."""
    return format == "csv" or (format is None and wants_csv(accept))


def refuse_csv(format: str | None, endpoint: str, reason: str) -> None:
    """Raise the 422 of an endpoint that has no CSV form, at ``format`` (query) or, when only the Accept header
    asked, at ``accept`` (header): reason says why, and the message how to get the data."""
    loc = ("query", "format") if format == "csv" else ("header", "accept")
    raise RequestValidationError(
        [
            {
                "loc": loc,
                "msg": f"{endpoint} has no CSV form ({reason}): ask for JSON (leave format out, or format=json), "
                "or for one motion's samples as CSV use POST /v1/plan?format=csv",
                "type": "csv_not_available",
                "input": format if format == "csv" else "text/csv",
            }
        ]
    )
