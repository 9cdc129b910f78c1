"""POST /v1/batch: many bodies of one kind in one request, each answered with its own status, in input order.

``{"kind": "plan" | "min-time" | "task-plan", "items": [body, ...], "fields": [...]}`` -> ``{"items": [...],
"counts": {...}}``. Each item is ``{"id", "status": "ok", "result"}`` or ``{"id", "status": "error", "error":
{"type", "message", "errors"}}``, the lines ``planner batch`` writes (``planner.batch``); ``result`` is the
answer of the kind's call (``planner.plan(body)``, ``planner.min_time.min_time(body)``, ``planner.task_plan``),
cut to the top-level keys named in ``fields``. An item's ``id`` is its own (a string or an integer, removed
before planning), else its index in ``items``.

Where it runs:

- **Solver workers** (the default). The items are cut into chunks, ``CHUNKS_PER_WORKER`` per solver worker (more
  when a chunk would pass ``MAX_CHUNK_ITEMS``); each chunk is one task of the pool, ``planner.batch.run_chunk``,
  which plans and encodes its items in the worker. The batch keeps one chunk per worker in flight, so every
  worker is busy and the requests of other clients still get a worker between two chunks.
- **A Dask cluster** when ``PLANNER_DASK_SCHEDULER`` names a scheduler: ``planner.batch`` on it.

The request deadline (``PLANNER_REQUEST_DEADLINE_S``, counted from the request's arrival) is the whole batch's.
Items not planned by then come back as errors of type ``not_run``, and the answer is 200 with every item that
did run: a cycle-time study keeps its results and sends the ``not_run`` ones again (or uses ``planner batch``).
A worker starts no item past the deadline less the pool's margin, and a min-time item gets the time left as its
budget; an item that runs past the deadline itself has its worker killed, and the items of its chunk go with it
(``not_run`` too). 503 (Retry-After) only when not one item was planned: the pool's queue is full, no worker is
up, the Dask scheduler cannot be reached or has no worker, or the first chunks all ran past the deadline.

Request-level 422 (the whole batch refused, naming the field and the rule): a bad ``kind`` or ``fields``,
``items`` not a list or longer than ``PLANNER_MAX_BATCH_ITEMS`` (bigger jobs: ``planner batch IN.jsonl
OUT.jsonl``), an ``id`` that is neither a string of at most ``planner.batch.MAX_ID_CHARS`` (256)
characters nor a 64-bit integer, two items of one id (two equal ``id`` values, or an integer ``id`` equal to
the index of an item without one: the rule of ``planner batch``, ``planner.batch.IdCheck``), an item that
is no JSON object, a non-finite number (NaN, Infinity) or a lone surrogate anywhere, nesting deeper than
``MAX_ITEM_DEPTH``. What is wrong inside one well-formed body (a missing field, lists of different lengths,
an unknown method) is that item's error, as in ``planner batch``.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import orjson
from fastapi import APIRouter, Body, Request, Response
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool

from api.deps import PoolDep, SettingsDep, WorkerRunDep
from api.errors import error_response_doc
from api.pool import ARRIVAL_KEY, budget_margin_s
from api.schemas import BATCH_EXAMPLES, ErrorResponse
from api.tasks import BATCH_CHUNK
from planner import InvalidProblem, PlannerError, SolverTimeout
from planner.batch import ChunkOutput, IdCheck, consecutive_pieces, error_json
from planner.errors import InputCrashedSolver, RequestCancelled, RequestDeadlineExceeded
from planner.kinds import KINDS, Status
from planner.messages import bounded_text

logger = logging.getLogger("api.batch")

router = APIRouter(prefix="/v1", tags=["batch"])

CHUNKS_PER_WORKER = 4
"""Chunks per solver worker: work left for a worker whose chunks are quick while the other's are slow, and a
quarter of a worker's share lost (at most) when an item past the deadline has its worker killed."""
MAX_CHUNK_ITEMS = 250
"""Largest chunk sent to a solver worker (about 40 ms of seed plans; the pickled bodies stay small)."""
MAX_ITEM_DEPTH = 32
"""Deepest nesting of arrays and objects in an item (a valid body nests a few levels)."""
MAX_PROBLEMS = 20
"""Request-level problems reported at most (the error body says how many more)."""
DASK_CONNECT_TIMEOUT_S = 5.0
"""Longest wait to connect to PLANNER_DASK_SCHEDULER (less when the deadline is nearer)."""
DASK_GRACE_S = 1.0
"""How long past the request deadline a Dask batch may take to hand its items back before the answer is 503."""
CLI_HINT = (
    "for bigger jobs use the command line: `planner batch IN.jsonl OUT.jsonl` (one body per line; "
    "`--scheduler tcp://HOST:8786` runs it on a Dask cluster)"
)
NOT_RUN = str(Status.NOT_RUN)
BatchKind = Literal[tuple(str(kind) for kind, record in KINDS.items() if record.batchable)]
"""The kinds a batch may run (``planner.kinds.KINDS``, batchable), in the registry's order."""


# ---------- the request and the answer ----------


class BatchRequest(BaseModel):
    """A batch: request bodies of one kind."""

    model_config = ConfigDict(extra="forbid")

    kind: BatchKind = Field("plan", description="Which call answers each body: plan (POST /v1/plan), min-time (POST /v1/min-time), task-plan.")
    items: list[dict[str, Any]] = Field(
        description="The request bodies (JSON objects of `kind`), each with an optional `id`: a string or an integer, "
        "default its index. At most PLANNER_MAX_BATCH_ITEMS (GET /v1/limits); bigger jobs: `planner batch IN.jsonl OUT.jsonl`."
    )
    fields: list[str] | None = Field(
        None,
        description="The top-level response keys to keep in each result, e.g. duration, time_scaling, limits_check, peaks "
        "(a cycle-time study needs these, not the samples); absent: whole responses.",
    )


BatchBody = Annotated[BatchRequest, Body(openapi_examples=BATCH_EXAMPLES)]


class ItemErrorEntry(BaseModel):
    loc: list[str | int]
    msg: str
    type: str


class ItemError(BaseModel):
    type: str = Field(description="The error's type, e.g. invalid_problem, infeasible, not_run (never planned: the deadline passed).")
    message: str
    errors: list[ItemErrorEntry] = Field(description="Entries naming the field (loc, inside the item's body) and the rule.")


class BatchItem(BaseModel):
    id: str | int = Field(description="The item's own id, else its index in `items`.")
    status: Literal["ok", "error"]
    result: dict[str, Any] | None = Field(None, description="status ok: the kind's answer, cut to `fields`.")
    error: ItemError | None = Field(None, description="status error: what was wrong with this item.")


class BatchCounts(BaseModel):
    ok: int
    error: int = Field(description="Items with status error, not_run included.")
    not_run: int = Field(description="Of the errors, the items never planned (the request deadline passed first).")
    error_types: dict[str, int] = Field(description="Errors by type.")


class BatchResponse(BaseModel):
    """Every item in input order, and the counts by status."""

    items: list[BatchItem]
    counts: BatchCounts


# ---------- request-level checks ----------


def _valid_unicode(text: str) -> bool:
    if text.isascii():
        return True
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _not_finite(value: float) -> str:
    return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")


def item_problems(items: list) -> list[dict]:
    """The request-level problems of ``items`` [{"loc", "msg", "type"}] (locations inside the body), at most
    MAX_PROBLEMS + 1: bad or repeated ids (``planner.batch.IdCheck``, the rule of ``planner batch``), non-finite
    numbers, lone surrogates (in strings and keys), too deep nesting."""
    problems: list[dict] = []
    ids = IdCheck(0, lambda index: f"items[{index}]")

    def add(loc: tuple, msg: str, kind: str) -> bool:
        problems.append({"loc": loc, "msg": msg, "type": kind})
        return len(problems) > MAX_PROBLEMS

    def scalar(value: Any, loc: tuple) -> bool:
        if type(value) is float and not math.isfinite(value):
            return add(loc, f"{_not_finite(value)} is not a finite number (JSON has no NaN or Infinity)", "finite_number")
        if type(value) is str and not _valid_unicode(value):
            return add(loc, "the string holds a lone surrogate (a \\ud800-\\udfff escape without its pair): it is not Unicode text", "string_unicode")
        return False

    for index, item in enumerate(items):
        reason = ids.problem(index, item)
        if reason is not None and add(("items", index, "id"), reason, "duplicate_id" if "also the id of" in reason else "invalid_id"):
            return problems
        stack = [(item, ("items", index), 0)]
        while stack:
            value, loc, depth = stack.pop()
            if not isinstance(value, (dict, list)):
                if scalar(value, loc):
                    return problems
                continue
            if depth >= MAX_ITEM_DEPTH:
                field = loc[:3]  # ("items", index, the item's top-level key): the field that nests too deep
                if add(field, f"nests arrays or objects more than {MAX_ITEM_DEPTH} levels deep (a body nests a few levels only)", "too_deep"):
                    return problems
                continue
            entries = value.items() if isinstance(value, dict) else enumerate(value)
            for key, child in entries:
                if isinstance(key, str) and not _valid_unicode(key):
                    if add(
                        (*loc, bounded_text(key, 40)), "the key holds a lone surrogate (a \\ud800-\\udfff escape without its pair)", "string_unicode"
                    ):
                        return problems
                if isinstance(child, (dict, list)):
                    stack.append((child, (*loc, key), depth + 1))
                elif (type(child) is float or type(child) is str) and scalar(child, (*loc, key)):
                    return problems
    return problems


def check_batch(body: BatchRequest, settings) -> None:
    """Raise InvalidProblem (422) naming the field when the batch as a whole is refused."""
    count = len(body.items)
    if count > settings.max_batch_items:
        raise InvalidProblem(
            f"items holds {count} bodies, above the cap of {settings.max_batch_items} per request (PLANNER_MAX_BATCH_ITEMS); "
            f"send at most {settings.max_batch_items} per request, or {CLI_HINT}",
            errors=[
                {
                    "loc": ("items",),
                    "msg": f"items holds {count} bodies, above the cap of {settings.max_batch_items} per request (PLANNER_MAX_BATCH_ITEMS); "
                    f"send at most {settings.max_batch_items} per request, or {CLI_HINT}",
                    "type": "too_many_items",
                }
            ],
        )
    problems = item_problems(body.items)
    if problems:
        errors = problems[:MAX_PROBLEMS]
        if len(problems) > MAX_PROBLEMS:
            errors.append({"loc": ("items",), "msg": f"more problems not shown (the first {MAX_PROBLEMS} are above)", "type": "more_errors"})
        raise InvalidProblem(f"{problems[0]['loc']}: {problems[0]['msg']}", errors=errors)


# ---------- running the chunks ----------


def chunks_of(items: list, workers_count: int) -> list[list]:
    """``items`` cut into min(n, max(CHUNKS_PER_WORKER x workers, ceil(n / MAX_CHUNK_ITEMS))) chunks of nearly equal size."""
    count = min(len(items), max(CHUNKS_PER_WORKER * workers_count, -(-len(items) // MAX_CHUNK_ITEMS)))
    return consecutive_pieces(items, count) if count else []


def not_run_lines(chunk: list[tuple[int, Any]], reason: str) -> bytes:
    """The error lines of items never planned (type not_run), one per item, ids as the workers would give them."""
    message = bounded_text(f"not run: {reason}")
    error = {"type": NOT_RUN, "message": message, "errors": [{"loc": [], "msg": message, "type": NOT_RUN}]}
    lines = []
    for default, body in chunk:
        identifier = body["id"] if isinstance(body, dict) and "id" in body else default  # ids checked by check_batch
        lines.append(orjson.dumps({"id": identifier, "status": "error", "error": error}, option=orjson.OPT_APPEND_NEWLINE))
    return b"".join(lines)


@dataclass
class BatchAnswer:
    """The answer of POST /v1/batch being built: each chunk's JSON lines in input order, and the counts (a file
    batch's report is ``planner.batch.BatchSummary``)."""

    parts: list[bytes | None]
    statuses: Counter
    error_types: Counter
    planned: int = 0
    """Chunks that came back from a worker."""
    first_failure: BaseException | None = None

    def add_output(self, index: int, output) -> None:
        self.parts[index] = output.lines
        self.statuses.update(output.statuses)
        self.error_types.update(output.error_types)
        self.planned += 1

    def add_not_run(self, index: int, chunk: list, reason: str, error: BaseException | None = None) -> None:
        self.parts[index] = not_run_lines(chunk, reason)
        self.statuses["error"] += len(chunk)
        self.error_types[NOT_RUN] += len(chunk)
        if self.first_failure is None:
            self.first_failure = error or RequestDeadlineExceeded(reason)

    def answer(self) -> bytes:
        counts = {
            "ok": self.statuses.get("ok", 0),
            "error": self.statuses.get("error", 0),
            "not_run": self.error_types.get(NOT_RUN, 0),
            "error_types": dict(self.error_types.most_common()),
        }
        items = b",".join(part[:-1].replace(b"\n", b",") for part in self.parts if part)
        return b'{"items":[' + items + b'],"counts":' + orjson.dumps(counts) + b"}"


async def isolating_crashes(kind: str, fields, chunk: list, run_in_worker):
    """The ChunkOutput of ``chunk`` run on the pool. When an item makes the solver process die (InputCrashedSolver: two
    workers died under the chunk), the chunk is halved until that item is alone: it gets the error (422-class, its own),
    and every other item its answer."""
    try:
        return await run_in_worker(BATCH_CHUNK, kind, fields, chunk)
    except InputCrashedSolver as error:
        if len(chunk) == 1:
            (default, body), item_error = chunk[0], error_json(error)
            identifier = body["id"] if isinstance(body, dict) and "id" in body else default  # ids checked by check_batch
            line = orjson.dumps({"id": identifier, "status": "error", "error": item_error}, option=orjson.OPT_APPEND_NEWLINE)
            return ChunkOutput(1, {"error": 1}, {item_error["type"]: 1}, [], 0.0, lines=line, nbytes=len(line))
        half = len(chunk) // 2
        first = await isolating_crashes(kind, fields, chunk[:half], run_in_worker)
        second = await isolating_crashes(kind, fields, chunk[half:], run_in_worker)
        return ChunkOutput(
            first.count + second.count,
            dict(Counter(first.statuses) + Counter(second.statuses)),
            dict(Counter(first.error_types) + Counter(second.error_types)),
            first.slowest + second.slowest,
            first.seconds + second.seconds,
            lines=first.lines + second.lines,
            nbytes=first.nbytes + second.nbytes,
        )


async def on_pool(items: list, kind: str, fields, pool, run_in_worker, deadline: float) -> BatchAnswer:
    """Every chunk of ``items`` run on the solver pool, one chunk per worker in flight, none sent past ``deadline``
    (monotonic s)."""
    chunks = chunks_of(items, pool.size)
    tally = BatchAnswer([None] * len(chunks), Counter(), Counter())
    following = iter(range(len(chunks)))

    async def lane() -> None:
        for index in following:
            chunk = chunks[index]
            if time.monotonic() >= deadline:
                tally.add_not_run(
                    index, chunk, f"the request deadline of {pool.deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S) passed before it was sent"
                )
                continue
            try:
                output = await isolating_crashes(kind, fields, chunk, run_in_worker)
            except RequestCancelled:
                raise
            except RequestDeadlineExceeded as error:
                reason = (
                    f"an item of its chunk ran past the request deadline of {pool.deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S); "
                    "the worker was stopped, and the chunk's items with it"
                )
                tally.add_not_run(index, chunk, reason, error)
            except SolverTimeout as error:  # the queue is full, no worker is up, or none was free before the deadline
                tally.add_not_run(index, chunk, error.message, error)
            except PlannerError as error:  # run_chunk answers every item; this is the pool's own failure
                tally.add_not_run(index, chunk, error.message, error)
            except Exception as error:  # never a 500 for the batch: its items say what happened
                logger.error("batch chunk %d failed in the solver pool: %s: %s", index, type(error).__name__, error)
                tally.add_not_run(index, chunk, bounded_text(f"its chunk failed in the solver pool ({type(error).__name__}: {error})"))
            else:
                tally.add_output(index, output)

    lanes = [asyncio.ensure_future(lane()) for _ in range(min(pool.size, len(chunks)))]
    try:
        await asyncio.gather(*lanes)
    finally:
        for task in lanes:
            task.cancel()
    return tally


def dask_batch(address: str, bodies: list, kind: str, fields, budget_s: float) -> BatchAnswer:
    """``planner.batch`` of ``bodies`` on the Dask scheduler at ``address``, within ``budget_s`` [s]."""
    import distributed

    from planner.batch import batch
    from planner.errors import ClusterUnavailable

    started = time.monotonic()
    try:
        client = distributed.Client(address, timeout=max(0.5, min(DASK_CONNECT_TIMEOUT_S, budget_s)), set_as_default=False)
    except Exception as error:  # OSError, TimeoutError, a malformed address
        raise ClusterUnavailable(
            bounded_text(f"cannot reach the Dask scheduler at {address} (PLANNER_DASK_SCHEDULER): {type(error).__name__}: {error}"),
            loc=("scheduler",),
        ) from None
    try:
        if not client.nthreads():
            raise ClusterUnavailable(
                f"the Dask scheduler at {address} (PLANNER_DASK_SCHEDULER) has no worker; start some with `dask worker {address}`", loc=("scheduler",)
            )
        remaining = max(0.0, budget_s - (time.monotonic() - started))
        tally = BatchAnswer([b""], Counter(), Counter())
        lines = []
        for item in batch(bodies, client=client, kind=kind, fields=fields, time_budget_s=remaining):
            lines.append(orjson.dumps(item, option=orjson.OPT_APPEND_NEWLINE))
            tally.statuses[item["status"]] += 1
            if item["status"] == "error":
                tally.error_types[item["error"]["type"]] += 1
        tally.parts[0] = b"".join(lines)
        not_run = tally.error_types.get(NOT_RUN, 0)
        tally.planned = int(not_run < len(bodies))
        if not tally.planned and bodies:
            tally.first_failure = RequestDeadlineExceeded(
                f"no item of the batch was planned on the Dask cluster at {address} within the request deadline (PLANNER_REQUEST_DEADLINE_S)"
            )
        return tally
    finally:
        client.close()


async def on_dask(address: str, bodies: list, kind: str, fields, deadline_s: float, deadline: float) -> BatchAnswer:
    """``dask_batch`` in a thread, given up (503) if it is not back DASK_GRACE_S after ``deadline`` (monotonic s)."""
    budget = deadline - time.monotonic() - budget_margin_s(deadline_s)
    if budget <= 0:
        raise RequestDeadlineExceeded(f"the request deadline of {deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S) passed before the batch started")
    loop = asyncio.get_running_loop()
    running = loop.run_in_executor(None, dask_batch, address, bodies, kind, fields, budget)
    try:
        return await asyncio.wait_for(asyncio.shield(running), timeout=max(0.0, deadline + DASK_GRACE_S - time.monotonic()))
    except TimeoutError:
        running.add_done_callback(lambda done: done.cancelled() or done.exception())  # collected whenever it ends
        raise RequestDeadlineExceeded(
            f"the Dask cluster at {address} did not hand the batch back within the request deadline of {deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S)"
        ) from None


@router.post(
    "/batch",
    summary="Plan many bodies of one kind, each with its own status",
    response_model=None,
    responses={
        200: {"model": BatchResponse, "description": "Every item in input order; one bad body is one error item, never a failed batch."},
        413: {"model": ErrorResponse, "description": "Request body over the size cap (PLANNER_MAX_BODY_BYTES); bigger jobs: `planner batch`."},
        422: error_response_doc(
            422,
            "The batch as a whole breaks a rule: kind, fields, more items than PLANNER_MAX_BATCH_ITEMS, a bad id, "
            "NaN/Infinity, a lone surrogate, too deep nesting.",
        ),
        503: error_response_doc(
            503,
            "Not one item could be planned: the solver queue is full, no worker is up, the deadline passed, or the Dask "
            "scheduler (PLANNER_DASK_SCHEDULER) cannot be reached.",
        ),
    },
)
async def batch(body: BatchBody, request: Request, settings: SettingsDep, pool: PoolDep, run_in_worker: WorkerRunDep) -> Response:
    """Up to PLANNER_MAX_BATCH_ITEMS request bodies of one `kind` (plan, min-time, task-plan), planned on the solver
    workers (or the Dask cluster of PLANNER_DASK_SCHEDULER) within one request deadline.

    Each item comes back in input order as `{"id", "status": "ok", "result"}` or `{"id", "status": "error", "error":
    {"type", "message", "errors"}}`; `fields` keeps only the named top-level response keys. Items not planned by the
    request deadline are errors of type `not_run` (the answer is still 200; it is 503 only when no item was planned).
    For bigger jobs, `planner batch IN.jsonl OUT.jsonl` streams any number of bodies through a Dask cluster.
    """
    from planner.batch import check_request

    check_batch(body, settings)
    fields = await run_in_threadpool(check_request, body.kind, body.fields)  # the first call per kind plans an example
    items = list(enumerate(body.items))
    deadline = request.scope.get(ARRIVAL_KEY, time.monotonic()) + settings.request_deadline_s
    if settings.dask_scheduler:
        tally = await on_dask(settings.dask_scheduler, body.items, body.kind, fields, settings.request_deadline_s, deadline)
    else:
        tally = await on_pool(items, body.kind, fields, pool, run_in_worker, deadline - budget_margin_s(settings.request_deadline_s))
    if items and not tally.planned and tally.first_failure is not None:
        raise tally.first_failure
    return Response(tally.answer(), media_type="application/json")
