"""One chunk of a batch, in the worker process that plans it: each item answered by its kind's call and written as
one JSON line, ``{"id", "status": "ok", "result"}`` or ``{"id", "status": "error", "error": {"type", "message",
"errors"}}``, and the chunk handed back as a ChunkOutput (the lines as bytes, and the counts the summaries need).

``run_chunk`` is the one chunk call: a Dask task of ``planner.batch`` and ``planner batch``, and the task the
service's solver workers run for POST /v1/batch.
"""

from __future__ import annotations

import contextlib
import heapq
import os
import time
import uuid
from collections import Counter
from dataclasses import dataclass
from typing import Any

import orjson

from ..errors import InvalidJSON, InvalidProblem, KindUnavailable, PlannerError
from ..formats import orjson_default
from ..kinds import Status
from ..messages import bounded_text
from .ids import any_item_id, item_id
from .request import batch_kind

SLOWEST_KEPT = 10
"""The slowest items each summary keeps (id, seconds, status)."""
MAX_ERROR_ENTRIES = 50
"""Error entries kept per item (the message summarizes them all)."""
BLAS_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Set in every worker (a local cluster's worker commands and their nannies start with them): one BLAS thread per
worker process, so two workers on two cores do not each start a pool of BLAS threads."""


@dataclass
class ChunkOutput:
    """What a worker returns for one chunk: its items as JSON lines (``lines``, or the ``part`` file holding
    them), and the figures the summary needs (bytes stay bytes: nothing is decoded on the way back)."""

    count: int
    statuses: dict[str, int]
    error_types: dict[str, int]
    slowest: list[tuple[float, Any, str]]
    """(seconds, id, status) of the chunk's slowest items, at most SLOWEST_KEPT."""
    seconds: float
    """Worker time spent on the chunk [s]."""
    lines: bytes | None = None
    part: str | None = None
    nbytes: int = 0


def parse_line(line: bytes | str) -> Any:
    """A JSON line as Python objects; raises InvalidJSON when it is not JSON."""
    try:
        return orjson.loads(line)
    except orjson.JSONDecodeError as error:
        raise InvalidJSON(f"the line is not JSON: {error}") from None


def error_json(error: BaseException) -> dict:
    """An item's ``error``: {"type", "message", "errors": [{"loc", "msg", "type", ...}]} (JSON types, bounded)."""
    if isinstance(error, PlannerError):
        entries = []
        for entry in error.errors[:MAX_ERROR_ENTRIES]:
            item = {
                "loc": [part if isinstance(part, (int, str)) else str(part) for part in entry.get("loc", ())],
                "msg": bounded_text(str(entry.get("msg", error.message))),
                "type": str(entry.get("type", error.kind)),
            }
            item.update({str(key): bounded_text(value) for key, value in entry.items() if key not in item and isinstance(value, str)})
            entries.append(item)
        return {"type": error.kind, "message": bounded_text(error.message), "errors": entries}
    message = bounded_text(f"{type(error).__name__}: {error}")
    return {"type": "internal_error", "message": message, "errors": [{"loc": [], "msg": message, "type": "internal_error"}]}


def not_run_item(default: Any, body: Any, reason: str) -> dict:
    """The item of a body that was never planned: status error, type not_run, the reason as message."""
    message = bounded_text(f"not run: {reason}")
    return {
        "id": any_item_id(default, body),
        "status": Status.ERROR.value,
        "error": {"type": Status.NOT_RUN.value, "message": message, "errors": [{"loc": [], "msg": message, "type": Status.NOT_RUN.value}]},
    }


def encode(item: dict) -> bytes:
    """One item as a JSON line (orjson, numpy arrays written directly), newline included."""
    return orjson.dumps(item, default=orjson_default, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE)


def encode_safely(identifier: Any, default: Any, item: dict) -> tuple[bytes, str, str | None]:
    """(line, status, error type): the item's line, or an error line when the item cannot be written as JSON
    (a string that is not valid Unicode, a number out of range)."""
    try:
        return encode(item), item["status"], item.get("error", {}).get("type")
    except (TypeError, orjson.JSONEncodeError) as error:
        safe_id = identifier if _encodable(identifier) else default
        message = bounded_text(f"the {'result' if item['status'] == Status.OK else 'error'} of this item cannot be written as JSON ({error})")
        fallback = {
            "id": safe_id,
            "status": Status.ERROR.value,
            "error": {"type": "unencodable", "message": message, "errors": [{"loc": [], "msg": message, "type": "unencodable"}]},
        }
        return encode(fallback), Status.ERROR.value, "unencodable"


def _encodable(value: Any) -> bool:
    try:
        orjson.dumps(value)
    except (TypeError, orjson.JSONEncodeError):
        return False
    return True


def error_chunk(item: tuple[Any, Any], error: PlannerError) -> ChunkOutput:
    """The output of a one-item chunk answered by ``error`` alone (the item whose workers all died running it):
    that item's error line."""
    default, body = item
    identifier = any_item_id(default, body)
    line, status, error_type = encode_safely(identifier, default, {"id": identifier, "status": Status.ERROR.value, "error": error_json(error)})
    return ChunkOutput(count=1, statuses={status: 1}, error_types={error_type: 1}, slowest=[], seconds=0.0, lines=line, nbytes=len(line))


_PREPARED = False


def prepare_process() -> dict:
    """Once per worker process: BLAS pinned to one thread, the planner imported and warmed. Returns what the
    BLAS libraries report ({library file: threads}), for the tests and the docs."""
    global _PREPARED
    for name, value in BLAS_ENVIRONMENT.items():
        os.environ[name] = value  # for anything this process starts
    threads = {}
    try:
        import threadpoolctl
    except ImportError:  # the environment variables above are then all there is
        threadpoolctl = None
    if threadpoolctl is not None:
        if not _PREPARED:
            threadpoolctl.threadpool_limits(limits=1)
        threads = {os.path.basename(entry["filepath"]): entry["num_threads"] for entry in threadpoolctl.threadpool_info()}
    if not _PREPARED:
        from ..plan import warm_up

        warm_up()
        _PREPARED = True
    return threads


def run_chunk(
    kind: str, fields: tuple[str, ...] | None, items: list[tuple[Any, Any]], deadline: float | None = None, part: str | None = None
) -> ChunkOutput:
    """Plan one chunk in this process: ``items`` are (default id, body: a dict, or a JSON line as bytes).

    kind: a batchable kind (planner.kinds); its record's answer call answers each body, given ``fields`` when it
    takes them (``takes_fields``) and the time left when it takes a budget. deadline: wall-clock time
    (``time.time()``) after which no item is started (the rest are not_run); part: a file to write the lines to
    (atomically; on failure they are returned instead). Never raises for an item: each gets its line, in order."""
    prepare_process()
    started = time.perf_counter()
    try:
        record = batch_kind(kind)
        answer, unavailable = record.answerer(), None
    except KindUnavailable as error:
        record, answer, unavailable = None, None, error
    lines: list[bytes] = []
    statuses: Counter = Counter()
    error_types: Counter = Counter()
    slowest: list[tuple[float, int, Any, str]] = []
    for position, (default, body) in enumerate(items):
        begin = time.perf_counter()
        identifier = default
        if deadline is not None and time.time() >= deadline:
            item = not_run_item(default, body, "the batch's time budget ran out before this item started")
            identifier = item["id"]
        else:
            try:
                if unavailable is not None:
                    raise unavailable
                if isinstance(body, (bytes, str)):
                    body = parse_line(body)
                identifier, body, id_problem = item_id(default, body)
                if id_problem is not None:
                    raise InvalidProblem(id_problem, loc=("id",))
                if not isinstance(body, dict):
                    raise InvalidProblem(f"an item must be a JSON object (a {kind} request body), got {type(body).__name__}", loc=())
                options: dict[str, Any] = {}
                if record.takes_fields:
                    options["fields"] = fields
                if record.takes_budget and deadline is not None:
                    options["time_budget_s"] = max(0.0, deadline - time.time())
                result = answer(body, **options)
                if fields is not None:
                    result = {name: result[name] for name in fields if name in result}
                item = {"id": identifier, "status": Status.OK.value, "result": result}
            except Exception as error:  # one bad body is one error item
                item = {"id": identifier, "status": Status.ERROR.value, "error": error_json(error)}
        line, status, error_type = encode_safely(identifier, default, item)
        lines.append(line)
        statuses[status] += 1
        if error_type is not None:
            error_types[error_type] += 1
        entry = (time.perf_counter() - begin, -position, identifier, status)
        if len(slowest) < SLOWEST_KEPT:
            heapq.heappush(slowest, entry)
        else:
            heapq.heappushpop(slowest, entry)
    data = b"".join(lines)
    output = ChunkOutput(
        count=len(items),
        statuses=dict(statuses),
        error_types=dict(error_types),
        slowest=[(seconds, identifier, status) for seconds, _, identifier, status in sorted(slowest, reverse=True)],
        seconds=time.perf_counter() - started,
        nbytes=len(data),
    )
    if part is not None:
        temporary = f"{part}.{os.getpid()}.{uuid.uuid4().hex}.tmp"
        try:
            with open(temporary, "wb") as handle:
                handle.write(data)
            os.replace(temporary, part)  # a rerun of the chunk (its first worker died) replaces it whole
            output.part = part
            return output
        except OSError:  # the directory is not shared with this worker: send the bytes instead
            with contextlib.suppress(OSError):
                os.unlink(temporary)
    output.lines = data
    return output
