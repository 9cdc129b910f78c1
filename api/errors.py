"""The one place that maps errors to HTTP.

| error | status |
|---|---|
| request validation (FastAPI/pydantic: types, NaN/Infinity, cross-field rules, broken JSON) | 422 |
| ``planner.InvalidProblem``, ``InfeasibleProblem``, ``SolverFailure`` | 422 |
| ``planner.SolverTimeout`` | 503 (Retry-After) |
| body over ``max_body_bytes`` | 413 (FastAPI's own ``max_body_size``) |
| a body that is not UTF-8, or nested too deeply to parse (FastAPI: 400) | 422, like broken JSON |
| anything else | 500, logged, no traceback in the body |

Every error body is ``{"detail": [{"loc", "msg", "type", ...}]}``, FastAPI's shape. FastAPI's default
validation handler answers 500 when it echoes a NaN input (``allow_nan=False``); this one makes every
echoed ``input``/``ctx`` JSON-safe (non-finite numbers become the strings "NaN", "Infinity", "-Infinity")
and leaves out inputs too large to echo (a whole body, for a model-level rule).
"""
from __future__ import annotations

import logging
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.exception_handlers import http_exception_handler
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException

from planner import InfeasibleProblem, InvalidProblem, PlannerError, SolverFailure, SolverTimeout

logger = logging.getLogger("api")

PLANNER_ERROR_STATUS: dict[type[PlannerError], int] = {
    InvalidProblem: 422,
    InfeasibleProblem: 422,
    SolverFailure: 422,
    SolverTimeout: 503,
}
MAX_ECHOED_VALUES = 32
"""An input with more scalars than this is not echoed back in an error."""


class _TooLarge(Exception):
    pass


def json_safe(value: Any, budget: list[int] | None = None) -> Any:
    """``value`` as JSON types: non-finite floats as strings, unknown objects as str; bounded in size."""
    if budget is not None:
        budget[0] -= 1
        if budget[0] < 0:
            raise _TooLarge
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if value is None or isinstance(value, (str, int, bool)):
        return value
    if isinstance(value, dict):
        return {str(k): json_safe(v, budget) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v, budget) for v in value]
    return str(value)


def _echoable(value: Any) -> tuple[bool, Any]:
    try:
        return True, json_safe(value, [MAX_ECHOED_VALUES])
    except _TooLarge:
        return False, None


def validation_detail(errors: list[dict]) -> list[dict]:
    """FastAPI's ``detail`` entries, JSON-safe: loc, msg, type, and input/ctx when small."""
    detail = []
    for error in errors:
        item = {"loc": [json_safe(part) for part in error.get("loc", ())], "msg": str(error.get("msg", "")), "type": str(error.get("type", ""))}
        if "input" in error:
            ok, echoed = _echoable(error["input"])
            if ok:
                item["input"] = echoed
        if error.get("ctx"):
            ok, context = _echoable(error["ctx"])
            if ok:
                item["ctx"] = context
        detail.append(item)
    return detail


def planner_error_status(error: PlannerError) -> int:
    for kind, status in PLANNER_ERROR_STATUS.items():
        if isinstance(error, kind):
            return status
    return 422


def planner_error_detail(error: PlannerError) -> list[dict]:
    """The library's error entries; an InvalidProblem's locations are inside the request body."""
    prefix = ["body"] if isinstance(error, InvalidProblem) else []
    return [
        {"loc": prefix + [json_safe(part) for part in e.get("loc", ())], "msg": str(e.get("msg", error.message)), "type": str(e.get("type", error.kind))}
        for e in error.errors
    ]


async def request_validation_handler(request: Request, error: RequestValidationError) -> JSONResponse:
    return JSONResponse(status_code=422, content={"detail": validation_detail(list(error.errors()))})


async def planner_error_handler(request: Request, error: PlannerError) -> JSONResponse:
    status = planner_error_status(error)
    headers = {"Retry-After": "1"} if status == 503 else None
    return JSONResponse(status_code=status, content={"detail": planner_error_detail(error)}, headers=headers)


async def http_error_handler(request: Request, error: StarletteHTTPException) -> Response:
    """FastAPI answers 400 for a body it cannot decode (not UTF-8): a broken body is a 422 here, like broken JSON."""
    if error.status_code == 400 and error.detail == "There was an error parsing the body":
        if isinstance(error.__cause__, RecursionError):
            message = "the body nests arrays or objects too deeply to parse (a valid body nests a few levels only)"
        else:
            message = "the body is not valid JSON (UTF-8 text expected)"
        detail = [{"loc": ["body"], "msg": message, "type": "json_invalid"}]
        return JSONResponse(status_code=422, content={"detail": detail})
    return await http_exception_handler(request, error)


async def unexpected_error_handler(request: Request, error: Exception) -> JSONResponse:
    logger.exception("unexpected error on %s %s", request.method, request.url.path)
    return JSONResponse(
        status_code=500,
        content={"detail": [{"loc": [], "msg": "internal server error (logged on the server)", "type": "internal_error"}]},
    )


def install_error_handlers(app: FastAPI) -> None:
    """Register every handler above on ``app``."""
    app.add_exception_handler(RequestValidationError, request_validation_handler)
    app.add_exception_handler(PlannerError, planner_error_handler)
    app.add_exception_handler(StarletteHTTPException, http_error_handler)
    app.add_exception_handler(Exception, unexpected_error_handler)
