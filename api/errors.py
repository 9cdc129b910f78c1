"""The one place that maps errors to HTTP.

| error | status |
|---|---|
| request validation (FastAPI/pydantic: types, NaN/Infinity, cross-field rules, broken JSON) | 422 |
| ``planner.InvalidProblem``, ``InfeasibleProblem``, ``ShapeNotSupported``, ``SolverFailure`` | 422 |
| ``InputCrashedSolver`` (the input made the solver process die on two fresh workers: deterministic, not retried) | 422 |
| ``planner.SolverTimeout`` | 503 (Retry-After) |
| body over ``max_body_size`` | 413, same JSON shape, with the size and the cap |
| a body that is not UTF-8, or nested too deeply to parse (FastAPI: 400) | 422, like broken JSON |
| anything else | 500, logged once, no traceback in the body; the connection stays usable |

Every error body is ``{"detail": [{"loc", "msg", "type", ...}]}``, FastAPI's shape, and every one is
valid UTF-8 JSON of at most ``MAX_ERROR_BODY_BYTES``: echoed inputs, keys and ``loc`` parts are made
JSON-safe (non-finite numbers as "NaN"/"Infinity"/"-Infinity", lone surrogates as their escape text),
strings are cut with a note of their length, inputs with many values are left out, and past
``MAX_ERRORS`` entries a last entry says how many more there were. Validation messages are the
library's (``planner.messages``), so ``planner.plan(body)`` and the service say the same.

``ErrorBoundary`` wraps the whole middleware stack (outside Starlette's ServerErrorMiddleware, which
sends the 500 and then re-raises, after which uvicorn drops the keep-alive connection without
``Connection: close``, losing the client's next request): it keeps the exception from reaching the
server once a complete error response has been sent, and gives the body-limit 413 the JSON shape.
"""

from __future__ import annotations

import json
import logging
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.datastructures import Headers
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api.schemas import SEED_SPLINE, ErrorResponse
from planner import InfeasibleProblem, InvalidProblem, PlannerError, SolverFailure, SolverTimeout
from planner.errors import (
    InputCrashedSolver,
    RequestCancelled,
    RequestDeadlineExceeded,
    ServiceStarting,
    ShapeNotSupported,
    SolverQueueFull,
    WorkerUnavailable,
)
from planner.families import PlanProblem
from planner.kinds import Kind
from planner.messages import MAX_SHOWN_CHARS, bounded_text, clear_errors
from planner.min_time.schema import MinTimeRequest

logger = logging.getLogger("api")

PLANNER_ERROR_STATUS: dict[type[PlannerError], int] = {
    InputCrashedSolver: 422,
    InvalidProblem: 422,
    InfeasibleProblem: 422,
    ShapeNotSupported: 422,
    SolverFailure: 422,
    SolverTimeout: 503,
    WorkerUnavailable: 503,
    SolverQueueFull: 503,
    RequestDeadlineExceeded: 503,
    ServiceStarting: 503,
    RequestCancelled: 503,
}
"""{planner error class: HTTP status}; the first class an error is an instance of decides (else 422)."""
MAX_ERROR_BODY_BYTES = 64 * 1024
"""Largest error body, in bytes (whatever the request held)."""
MAX_ERRORS = 20
"""Detail entries shown; a last entry counts the others."""
MAX_ECHOED_VALUES = 32
"""An input with more scalars than this is not echoed back in an error."""
MAX_ECHOED_CHARS = 200
"""An echoed string is cut at this many characters, with a note of its length."""
MAX_LOC_PARTS = 32
"""A ``loc`` deeper than this is cut (the first parts name the field)."""
BODY_CAP_ENV = "PLANNER_MAX_BODY_BYTES"
REQUEST_MODELS = {"/v1/min-time": MinTimeRequest}
"""The request model of a path, for the validation messages (default ``PlanProblem``)."""
ROOT_EXAMPLES = {
    "/v1/batch": f'{{"kind": "{Kind.PLAN}", "items": [{{"method": "{SEED_SPLINE["method"]}", ...}}, ...], "fields": [...]}} (kind and fields optional)'
}
"""The body a path's 422 shows when the body is no JSON object (default: a plan body)."""


class _TooLarge(Exception):
    pass


def json_safe(value: Any, budget: list[int] | None = None, max_chars: int = MAX_ECHOED_CHARS) -> Any:
    """``value`` as JSON types that always encode: non-finite floats as strings, strings and keys cut at
    ``max_chars`` (with a note) and free of lone surrogates, unknown objects as str; ``budget`` ([n]) counts
    the scalars and raises _TooLarge past n."""
    if budget is not None:
        budget[0] -= 1
        if budget[0] < 0:
            raise _TooLarge
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, str):
        return bounded_text(value, max_chars)
    if value is None or isinstance(value, (int, bool)):
        return value
    if isinstance(value, dict):
        return {bounded_text(str(k), MAX_SHOWN_CHARS): json_safe(v, budget, max_chars) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v, budget, max_chars) for v in value]
    if isinstance(value, (bytes, bytearray)):  # a body FastAPI did not parse (not JSON by its Content-Type)
        text = bytes(value[:max_chars]).decode("utf-8", "replace")
        return text + (f"... ({len(value)} bytes, truncated)" if len(value) > max_chars else "")
    return bounded_text(str(value), max_chars)


def _echoable(value: Any) -> tuple[bool, Any]:
    try:
        return True, json_safe(value, [MAX_ECHOED_VALUES])
    except _TooLarge:
        return False, None


def error_item(error: dict) -> dict:
    """One detail entry, JSON-safe and bounded: loc, msg, type, and input/ctx when small."""
    loc = list(error.get("loc", ()))
    item = {
        "loc": [json_safe(part, max_chars=MAX_SHOWN_CHARS) for part in loc[:MAX_LOC_PARTS]],
        "msg": bounded_text(str(error.get("msg", ""))),
        "type": bounded_text(str(error.get("type", "")), MAX_SHOWN_CHARS),
    }
    if "input" in error:
        ok, echoed = _echoable(error["input"])
        if ok:
            item["input"] = echoed
    if error.get("ctx"):
        ok, context = _echoable(error["ctx"])
        if ok:
            item["ctx"] = context
    return item


def _size(item: dict) -> int:
    return len(json.dumps(item, ensure_ascii=False).encode("utf-8")) + 1


def bounded_detail(errors: list[dict], convert=error_item) -> list[dict]:
    """The first entries of ``errors`` (through ``convert``) that fit MAX_ERRORS and MAX_ERROR_BODY_BYTES,
    then, if any are left out, one entry saying how many."""
    room = MAX_ERROR_BODY_BYTES - 512  # the envelope and the closing note
    detail = []
    for error in errors[:MAX_ERRORS]:
        item = convert(error)
        size = _size(item)
        if size > room:
            item = {k: item[k] for k in ("loc", "msg", "type")}  # without the echoed input
            size = _size(item)
        if size > room:
            break
        detail.append(item)
        room -= size
    left = len(errors) - len(detail)
    if left:
        detail.append(
            {
                "loc": [],
                "msg": f"{left} more error{'s' if left > 1 else ''} not shown (the first {len(detail)} are above); fix those and send again",
                "type": "more_errors",
            }
        )
    return detail


def error_response(status: int, errors: list[dict], headers: dict | None = None, convert=error_item) -> JSONResponse:
    """``{"detail": [...]}`` of at most MAX_ERROR_BODY_BYTES (valid UTF-8 JSON whatever the input held)."""
    return JSONResponse(status_code=status, content={"detail": bounded_detail(errors, convert)}, headers=headers)


def _json_decode_message(error: dict, document: Any) -> str:
    """'the body is not valid JSON: <parser message> at line L, column C' from FastAPI's json_invalid entry."""
    reason = str((error.get("ctx") or {}).get("error", "invalid JSON"))
    loc = error.get("loc", ())
    position = loc[1] if len(loc) > 1 and isinstance(loc[1], int) else None
    if position is None or not isinstance(document, (str, bytes)):
        return f"the body is not valid JSON: {reason}"
    newline = "\n" if isinstance(document, str) else b"\n"
    line = document.count(newline, 0, position) + 1
    column = position - (document.rfind(newline, 0, position) + 1) + 1
    return f"the body is not valid JSON: {reason} at line {line}, column {column} (character {position})"


def validation_errors_for(request: Request, error: RequestValidationError) -> list[dict]:
    """FastAPI's entries with the library's messages, plus the HTTP-only hints (Content-Type, JSON syntax)."""
    errors = list(error.errors())
    shown = clear_errors(errors[: MAX_ERRORS + 1], REQUEST_MODELS.get(request.url.path, PlanProblem), prefix=("body",))
    content_type = request.headers.get("content-type")
    for entry in shown:
        if entry.get("type") == "json_invalid":
            entry["msg"] = _json_decode_message(entry, error.body)
        elif (
            tuple(entry.get("loc", ())) == ("body",)
            and request.url.path in ROOT_EXAMPLES
            and str(entry.get("msg")).startswith("the body must be")
            and not isinstance(entry.get("input"), (bytes, bytearray))
        ):
            shown_as = str(entry["msg"]).rpartition(", not ")[2] if ", not " in str(entry["msg"]) else ""
            entry["msg"] = f"the body must be a JSON object such as {ROOT_EXAMPLES[request.url.path]}" + (f", not {shown_as}" if shown_as else "")
        elif tuple(entry.get("loc", ())) == ("body",) and isinstance(entry.get("input"), (bytes, bytearray)):
            entry["msg"] = (
                f"the body was not read as JSON (Content-Type: {bounded_text(content_type or 'none', MAX_SHOWN_CHARS)}): "
                "send JSON with Content-Type: application/json"
            )
    return shown + errors[MAX_ERRORS + 1 :]


async def request_validation_handler(request: Request, error: RequestValidationError) -> JSONResponse:
    return error_response(422, validation_errors_for(request, error))


def error_response_doc(status: int, description: str) -> dict:
    """A route's OpenAPI entry of an error ``status``: the ErrorResponse model and ``description``, followed by the ``type``
    of every planner error answered with that status (PLANNER_ERROR_STATUS), so the docs list what this module maps."""
    kinds = ", ".join(f"`{kind.kind}`" for kind, mapped in PLANNER_ERROR_STATUS.items() if mapped == status)
    return {"model": ErrorResponse, "description": f"{description} Planner error types: {kinds}." if kinds else description}


def planner_error_status(error: PlannerError) -> int:
    for kind, status in PLANNER_ERROR_STATUS.items():
        if isinstance(error, kind):
            return status
    return 422


def planner_error_detail(error: PlannerError) -> list[dict]:
    """The library's error entries (bounded); an InvalidProblem's locations are inside the request body."""
    prefix = ["body"] if isinstance(error, InvalidProblem) else []

    def convert(e: dict) -> dict:
        item = error_item({"loc": prefix + list(e.get("loc", ())), "msg": e.get("msg", error.message), "type": e.get("type", error.kind)})
        for key, value in e.items():  # any further field of the entry (e.g. a solver's raw reason), if small
            if key not in item and key not in ("loc", "msg", "type"):
                ok, shown = _echoable(value)
                if ok:
                    item[bounded_text(str(key), MAX_SHOWN_CHARS)] = shown
        return item

    return bounded_detail(list(error.errors), convert)


async def planner_error_handler(request: Request, error: PlannerError) -> JSONResponse:
    status = planner_error_status(error)
    headers = {"Retry-After": "1"} if status == 503 else None
    return JSONResponse(status_code=status, content={"detail": planner_error_detail(error)}, headers=headers)


def body_too_large_detail(content_length: int | None, cap: int | None) -> list[dict]:
    """The 413 entry: the body's size (when declared) and the cap with its environment variable."""
    size = f"{content_length} bytes" if content_length is not None else f"more than {cap} bytes"
    return [
        {
            "loc": ["body"],
            "msg": f"the body is {size}, above the cap {cap} ({BODY_CAP_ENV}); send a smaller body (fewer knots or joints) or raise the cap",
            "type": "body_too_large",
        }
    ]


def _content_length(headers: Headers) -> int | None:
    try:
        return int(headers["content-length"])
    except (KeyError, ValueError):
        return None


async def http_error_handler(request: Request, error: StarletteHTTPException) -> Response:
    """FastAPI answers 400 for a body it cannot decode (not UTF-8): a broken body is a 422 here, like broken JSON.
    A 413 from the body limit gets the JSON error shape."""
    if error.status_code == 400 and error.detail == "There was an error parsing the body":
        if isinstance(error.__cause__, RecursionError):
            message = "the body nests arrays or objects too deeply to parse (a valid body nests a few levels only)"
        else:
            message = "the body is not valid JSON (UTF-8 text expected)"
        return error_response(422, [{"loc": ["body"], "msg": message, "type": "json_invalid"}])
    if error.status_code == 413:
        detail = body_too_large_detail(_content_length(request.headers), request.app.max_body_size)
        return JSONResponse(status_code=413, content={"detail": detail})
    return await http_exception_handler(request, error)


INTERNAL_ERROR = {"detail": [{"loc": [], "msg": "internal server error (logged on the server)", "type": "internal_error"}]}


async def unexpected_error_handler(request: Request, error: Exception) -> JSONResponse:
    logger.exception("unexpected error on %s %s", request.method, request.url.path)
    return JSONResponse(status_code=500, content=INTERNAL_ERROR)


class ErrorBoundary:
    """Pure-ASGI wrapper around the whole middleware stack of one app.

    * An exception after a complete response (Starlette's ServerErrorMiddleware re-raises after sending
      the 500, already logged by ``unexpected_error_handler``) ends here: the server never sees it, so the
      keep-alive connection serves the client's next request.
    * An exception before any response (one that escaped every handler) is logged once and answered
      with the JSON 500. One after a partial response is re-raised: only closing the connection can
      tell the client that the body it got is incomplete.
    * A 413 of the body limit (Starlette's plain text "Content Too Large") is answered with the JSON
      error shape instead, naming the size and the cap.
    """

    def __init__(self, app: ASGIApp, max_body_size: int | None) -> None:
        self.app = app
        self.max_body_size = max_body_size

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        state = {"started": False, "complete": False, "replacing": False}

        async def guarded_send(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = Headers(raw=message.get("headers", []))
                if message["status"] == 413 and not headers.get("content-type", "").startswith("application/json"):
                    state["replacing"] = True  # the inner body is dropped; ours is sent whole
                    detail = body_too_large_detail(_content_length(Headers(scope=scope)), self.max_body_size)
                    await JSONResponse(status_code=413, content={"detail": detail})(scope, receive, send)
                    state["started"] = state["complete"] = True
                    return
                state["started"] = True
            elif message["type"] == "http.response.body":
                if state["replacing"]:
                    return
                if not message.get("more_body", False):
                    state["complete"] = True
            await send(message)

        try:
            await self.app(scope, receive, guarded_send)
        except Exception:
            if state["complete"]:
                return  # the error response went out whole (and was logged by its handler)
            if state["started"]:
                raise
            logger.exception("unexpected error on %s %s", scope.get("method"), scope.get("path"))
            await JSONResponse(status_code=500, content=INTERNAL_ERROR)(scope, receive, send)


def install_error_handlers(app: FastAPI) -> None:
    """Register every handler above on ``app``, and wrap its middleware stack in ErrorBoundary."""
    app.add_exception_handler(RequestValidationError, request_validation_handler)
    app.add_exception_handler(PlannerError, planner_error_handler)
    app.add_exception_handler(StarletteHTTPException, http_error_handler)
    app.add_exception_handler(Exception, unexpected_error_handler)
    build_stack = app.build_middleware_stack  # Starlette builds it on the first request, ServerErrorMiddleware outermost

    def build_middleware_stack() -> ASGIApp:
        return ErrorBoundary(build_stack(), app.max_body_size)

    app.build_middleware_stack = build_middleware_stack
