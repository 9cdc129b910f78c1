"""Batch planning on Dask: many request bodies planned on a cluster, streamed back in input order.

    >>> from planner.batching import batch
    >>> for item in batch(bodies, fields=["duration", "time_scaling"]):  # a LocalCluster sized to the machine
    ...     item["id"], item["status"], item.get("result") or item["error"]
    >>> batch(bodies, client="tcp://scheduler:8786", kind="min-time")      # an existing cluster
    >>> run_file("in.jsonl", "out.jsonl", client="tcp://scheduler:8786", resume=True)  # ``planner batch``

Each item is ``{"id", "status": "ok", "result": {...}}`` or ``{"id", "status": "error", "error": {"type",
"message", "errors": [{"loc", "msg", "type"}]}}``; ``result`` is exactly the response of the kind's call
(``kind="plan"``: ``planner.plan(body)``; ``"min-time"``: ``planner.min_time.min_time(body)``; ``"task-plan"``:
``planner.task_plan(body).response()``), cut to the top-level keys named in ``fields``; plan fields that need
no samples (SUMMARY_KEYS) are built without sampling the trajectory at all. A body may
carry an ``id`` (a string of at most 256 characters or a 64-bit integer, removed before planning); without one
its id is its index in the input (``run_file``: its line number). Ids are unique (IdCheck, the same rule in
POST /v1/batch): a bad or repeated id refuses the batch, naming both items. Otherwise one bad body is one error
item, never a failed batch.

How it runs (docs/batch.md has the measurements behind each choice):

- **Chunks.** Items go to the workers in chunks (one Dask task each), since one ~0.5-1 ms plan is close to
  what a scheduler spends per task (~1 ms of its time). ``chunk_size=None`` sizes each chunk to about
  ``TARGET_CHUNK_S`` of work from the per-item time the workers report (the first chunks are
  ``FIRST_CHUNK_ITEMS``), between 1 and ``MAX_CHUNK_ITEMS``: a few hundred seed plans, a few min-time
  comparisons.
- **Encoded on the workers.** A worker returns its chunk as JSON lines (orjson bytes), never as Python
  objects; with ``run_file`` on a directory the workers share, it writes them to a part file instead and
  the client copies the file into OUT (the bytes never enter the client's interpreter).
- **Streaming.** At most ``WINDOW_PER_THREAD`` chunks per worker thread are in flight, counted from the
  oldest one not yet handed back, so memory is bounded whatever the batch's length.
- **Faults.** A worker that dies loses its chunks; the scheduler runs them again elsewhere (up to its
  ``allowed-failures``, LOCAL_ALLOWED_FAILURES on a local cluster). A chunk whose workers all died is split
  (SPLIT_PIECES) and its pieces run again, down to the one item that kills them, which gets an
  ``input_crashed_solver`` error (as on the service's solver pool); every other item its result.
- **Workers.** BLAS is pinned to one thread in every worker process (``threadpoolctl``; Dask's nannies
  also set ``OMP_NUM_THREADS=1`` and the like before starting them), and each worker warms the planner once.
"""

from __future__ import annotations

import contextlib
import heapq
import importlib
import itertools
import os
import signal
import sys
import threading
import time
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import orjson

from .contract import orjson_default
from .errors import InputCrashedSolver, InvalidProblem, PlannerError, SolverTimeout
from .messages import bounded_text

KINDS: dict[str, tuple[str, str, bool]] = {
    "plan": ("planner.batching", "plan_response", False),  # called with the fields (see plan_response)
    "min-time": ("planner.min_time", "min_time", True),
    "task-plan": ("planner.task", "task_plan_response", False),
}
"""Kind -> (module, function, whether it takes ``time_budget_s``) of the call that answers one body, imported
on first use (the task planner loads Pinocchio)."""
RESPONSE_KEYS: dict[str, frozenset[str]] = {
    "plan": frozenset(
        ("method", "dof", "duration", "breaks", "basis", "segments", "knots", "peaks", "samples", "position_extremes", "limits_check")
        + ("time_scaling", "duration_rounding", "solver", "task_space")
    ),
    "min-time": frozenset(("method", "dof", "robot", "start_time", "planned_duration", "baseline", "methods", "fastest", "fastest_same_path")),
    "task-plan": frozenset(
        ("kind", "robot", "duration", "start_time", "path", "timing", "mapping", "orientation_format", "samples", "task_samples", "joint_plan")
        + ("ik", "limits", "limits_check", "peaks", "peaks_from", "task_peaks", "task_error", "task_space", "singularity", "time_scaling")
    ),
}
"""Every top-level key a response of each kind can have (what ``fields`` may name); a key a response lacks
(``position_extremes`` without position limits) is simply absent from that item's result."""
TARGET_CHUNK_S = 0.3
"""Work per chunk aimed at when ``chunk_size`` is None [s of worker time]: on 2 workers, fixed chunks of 50 to
2,000 seed plans all came within the machine's noise of each other, and 0.3 s keeps a batch's tail and a
lost chunk's rerun short (docs/batch.md, "Chunk size"; raise it for clusters of many workers)."""
FIRST_CHUNK_ITEMS = 50
"""Items in each chunk until a worker has reported its per-item time."""
MAX_CHUNK_ITEMS = 5_000
"""Largest chunk sized automatically (bounds a chunk's memory and the work lost with a worker)."""
WINDOW_PER_THREAD = 2
"""Chunks in flight per worker thread (at least 2 in all): enough to keep every worker busy while the
oldest chunk travels back, few enough that memory stays bounded."""
SLOWEST_KEPT = 10
"""The slowest items each summary keeps (id, seconds, status)."""
WAIT_FOR_WORKERS_S = 60.0
"""Longest wait for a cluster to have at least one worker."""
CONNECT_TIMEOUT_S = 10.0
"""Longest wait to connect to a scheduler address."""
LATE_GRACE_S = 0.5
"""With a time budget: how long past it chunks may still arrive (their workers stop starting items at it)."""
BLAS_ENVIRONMENT = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Set in every worker (a LocalCluster's nannies set them before the worker starts): one BLAS thread per
worker process, so two workers on two cores do not each start a pool of BLAS threads."""
MAX_ERROR_ENTRIES = 50
"""Error entries kept per item (the message summarizes them all)."""
NOT_RUN = "not_run"
"""Error type of an item that was never planned (its chunk was lost, or the time budget ran out)."""


class KindUnavailable(InvalidProblem):
    """The batch's ``kind`` is not one of KINDS."""

    kind = "kind_unavailable"


class InvalidJSON(InvalidProblem):
    """An input line of a file batch that is not JSON."""

    kind = "invalid_json"


class ClusterUnavailable(SolverTimeout):
    """No Dask cluster to run on: the scheduler cannot be reached, or it has no worker. 503 in the service."""

    kind = "cluster_unavailable"


# ---------- kinds ----------


SUMMARY_KEYS = frozenset(
    ("method", "dof", "duration", "breaks", "basis", "peaks", "position_extremes", "limits_check", "time_scaling", "duration_rounding", "solver")
)
"""Plan response keys built without sampling the trajectory: when ``fields`` names only these (a cycle-time
study: duration, time_scaling, limits_check, peaks), the samples, segments and knots are never built."""


def plan_response(body: dict, fields: tuple[str, ...] | None = None) -> dict:
    """``planner.plan(body)`` with numpy arrays for the large fields (the same numbers, bit for bit; orjson
    writes them without building Python lists). With ``fields`` within SUMMARY_KEYS and no ``robot``: only
    those keys, from the same Plan and the same serializers (``planner.contract``), after the same checks
    the full response makes (finite coefficients, the sample count), so an item fails exactly when
    ``planner.plan`` does."""
    import numpy as np

    from . import contract
    from .analysis import check_coefficients
    from .plan import overflow_is_typed, parse_problem, solve, solve_problem
    from .sampling import sample_times

    problem = parse_problem(body)
    if fields is None or not SUMMARY_KEYS.issuperset(fields) or getattr(problem, "robot", None) is not None:
        return solve_problem(problem)
    plan = solve(problem)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"), overflow_is_typed():
        trajectory = plan.trajectory
        coefficients = trajectory.coefficients_in(problem.basis)
        check_coefficients(coefficients, problem.basis)
        sample_times(problem, trajectory.start_time, trajectory.end_time)
        breaks = trajectory.breaks.tolist()
        makers = {
            "method": lambda: problem.method,
            "dof": lambda: coefficients.shape[1],
            "duration": lambda: breaks[-1] - breaks[0],
            "breaks": lambda: breaks,
            "basis": lambda: problem.basis,
            "peaks": lambda: {
                quantity: [{"joint": j, "value": v, "time": t} for j, (v, t) in enumerate(zip(value, at))]
                for quantity, (value, at) in plan.peak_table.items()
            },
            "position_extremes": lambda: None if problem.position_bounds is None else contract.position_extremes_json(plan.position_range),
            "limits_check": lambda: contract.limits_check_json(plan.limits_check, problem.limit_sources),
            "time_scaling": lambda: contract.time_scaling_json(plan.time_scaling),
            "duration_rounding": lambda: None if plan.duration_rounding is None else contract.duration_rounding_json(plan.duration_rounding),
            "solver": lambda: plan.solver,
        }
        result = {name: makers[name]() for name in fields}
    for name in ("position_extremes", "duration_rounding"):  # keys the full response leaves out when they do not apply
        if name in result and result[name] is None:
            del result[name]
    return result


@cache
def resolve(kind: str) -> tuple[Callable[..., Any], bool]:
    """(the function answering one body of ``kind``, whether it takes ``time_budget_s``); KindUnavailable when
    the kind is unknown."""
    if not isinstance(kind, str) or kind not in KINDS:
        raise KindUnavailable(f"kind must be one of {', '.join(map(repr, KINDS))}, got {bounded_text(repr(kind), 80)}", loc=("kind",))
    module, name, takes_budget = KINDS[kind]
    return getattr(importlib.import_module(module), name), takes_budget


def check_request(kind: str, fields: Iterable[str] | None) -> tuple[str, ...] | None:
    """Validate a batch's kind and fields before anything runs: the fields as a tuple (None: whole responses).

    fields: a list of top-level response keys, or one comma-separated string. Raises KindUnavailable for an
    unknown kind, InvalidProblem (loc ``fields``) for an empty list or a name that is no key of the kind's
    responses (RESPONSE_KEYS)."""
    resolve(kind)
    if fields is None:
        return None
    if isinstance(fields, str):
        fields = [part.strip() for part in fields.split(",") if part.strip()]
    if not isinstance(fields, Iterable):
        raise InvalidProblem(f"fields must be a list of top-level response keys, got {type(fields).__name__}", loc=("fields",))
    fields = tuple(dict.fromkeys(fields))
    if not fields or not all(isinstance(name, str) and name for name in fields):
        raise InvalidProblem("fields must be a non-empty list of top-level response keys (or left out for whole responses)", loc=("fields",))
    keys = RESPONSE_KEYS[kind]
    unknown = [name for name in fields if name not in keys]
    if unknown:
        shown = ", ".join(repr(bounded_text(name, 80)) for name in unknown[:5])
        raise InvalidProblem(
            f"fields: {shown} {'is not a key' if len(unknown) == 1 else 'are not keys'} of a {kind} response; its keys are {', '.join(sorted(keys))}",
            loc=("fields",),
        )
    return fields


# ---------- one item, on a worker ----------


def item_id(default: Any, body: Any) -> tuple[Any, Any, str | None]:
    """(id, the body without its ``id``, a problem with the id or None). ``default`` is the item's index
    (``run_file``: its line number); a body's own ``id`` must be a string or an integer."""
    if not isinstance(body, dict) or "id" not in body:
        return default, body, None
    given = body["id"]
    rest = {key: value for key, value in body.items() if key != "id"}
    if isinstance(given, str) or (isinstance(given, int) and not isinstance(given, bool)):
        return given, rest, None
    return default, rest, f"id must be a string or an integer, got {type(given).__name__}; this item's id is its position, {default!r}"


MAX_ID_CHARS = 256
"""Longest string ``id``."""
ID_RANGE = 2**63
"""An integer ``id`` is in [-2**63, 2**63)."""


def id_problem(value: Any) -> str | None:
    """Why ``value`` cannot be an item's own ``id`` (a string of at most MAX_ID_CHARS characters or a 64-bit
    integer), or None."""
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        return f"id must be a string or an integer, got {type(value).__name__}"
    if isinstance(value, int) and not -ID_RANGE <= value < ID_RANGE:
        return f"id must be a 64-bit integer (in [-2**63, 2**63)), got one of {len(str(abs(value)))} digits"
    if isinstance(value, str) and len(value) > MAX_ID_CHARS:
        return f"id must be at most {MAX_ID_CHARS} characters, got {len(value)}"
    return None


class IdCheck:
    """The one id rule of every batch (``planner.batch``, ``planner batch``, POST /v1/batch), applied as the input
    is read: an item's id is its own ``id`` (``id_problem``), else its position (``first`` for the first item: its
    line number in a file, its index in a list); ids are unique, so two items of one id refuse the batch: two equal
    ``id`` values, or an integer ``id`` equal to the position of an item that has none.

    ``problem(position, body)`` -> the reason the item's id is refused (naming both positions), or None; ``name``
    turns a position into its name in messages ("line 3", "items[3]"). Memory: the explicit ids only."""

    def __init__(self, first: int, name: Callable[[int], str]) -> None:
        self.first, self.name = first, name
        self.explicit: dict[Any, int] = {}
        """Each explicit id -> the position of its item."""
        self.not_defaults: set[int] = set()
        """Positions read that do not have their position as id: items with an explicit id, blank lines."""
        self.next = first

    def skip(self, position: int) -> None:
        """A position without an item (a blank line)."""
        self.not_defaults.add(position)
        self.next = position + 1

    def problem(self, position: int, body: Any) -> str | None:
        if isinstance(body, (bytes, str)):
            if (b'"id"' if isinstance(body, bytes) else '"id"') not in body:
                body = None  # no "id" key written plainly: the common case, not parsed
            else:
                try:
                    body = orjson.loads(body)
                except orjson.JSONDecodeError:
                    body = None  # the item's own error (invalid_json), with its position as id
        for skipped in range(self.next, position):  # positions never given (lines the caller skipped)
            self.not_defaults.add(skipped)
        self.next = position + 1
        here = self.name(position)
        if not isinstance(body, dict) or "id" not in body:
            owner = self.explicit.get(position)
            if owner is not None:
                return f"{here} has no id, so its id is its position {position}, which is also the id of {self.name(owner)}; {self._fix()}"
            return None
        given = body["id"]
        reason = id_problem(given)
        if reason is not None:
            return f"{here}: {reason}"
        self.not_defaults.add(position)
        owner = self.explicit.get(given)
        if owner is not None:
            return f"{here} has id {bounded_text(repr(given), 80)}, which is also the id of {self.name(owner)}; {self._fix()}"
        if isinstance(given, int) and self.first <= given < position and given not in self.not_defaults:
            return f"{here} has id {given}, which is also the id of {self.name(given)} (an item without an id has its position as id); {self._fix()}"
        self.explicit[given] = position
        return None

    @staticmethod
    def _fix() -> str:
        return "every item's id must be unique (it is how results are matched to inputs and how --resume skips them): give one of them another id"

    def check(self, position: int, body: Any, loc: tuple, where: str = "") -> None:
        """``problem``, raised as InvalidProblem (type duplicate_id or invalid_id, at ``loc``; ``where``: the input's
        name, put before the message)."""
        reason = self.problem(position, body)
        if reason is not None:
            kind = "duplicate_id" if "also the id of" in reason else "invalid_id"
            reason = f"{where}: {reason}" if where else reason
            raise InvalidProblem(reason, errors=[{"loc": loc, "msg": reason, "type": kind}])


def parse_line(line: bytes | str) -> Any:
    """A JSON line as Python objects; raises InvalidJSON when it is not JSON."""
    try:
        return orjson.loads(line)
    except orjson.JSONDecodeError as error:
        raise InvalidJSON(f"the line is not JSON: {error}") from None


def line_id(default: Any, line: bytes | str) -> Any:
    """The id an input line's item gets (its ``id``, else ``default``), as ``run_chunk`` will give it."""
    try:
        body = orjson.loads(line)
    except orjson.JSONDecodeError:
        return default
    return item_id(default, body)[0]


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
    if isinstance(body, (bytes, str)):
        identifier = line_id(default, body)
    else:
        identifier = item_id(default, body)[0]
    message = bounded_text(f"not run: {reason}")
    return {
        "id": identifier,
        "status": "error",
        "error": {"type": NOT_RUN, "message": message, "errors": [{"loc": [], "msg": message, "type": NOT_RUN}]},
    }


def encode(item: dict) -> bytes:
    """One item as a JSON line (orjson, numpy arrays written directly), newline included."""
    return orjson.dumps(item, default=orjson_default, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE)


def _encode_safely(identifier: Any, default: Any, item: dict) -> tuple[bytes, str, str | None]:
    """(line, status, error type): the item's line, or an error line when the item cannot be written as JSON
    (a string that is not valid Unicode, a number out of range)."""
    try:
        return encode(item), item["status"], item.get("error", {}).get("type")
    except (TypeError, orjson.JSONEncodeError) as error:
        safe_id = identifier if _encodable(identifier) else default
        message = bounded_text(f"the {'result' if item['status'] == 'ok' else 'error'} of this item cannot be written as JSON ({error})")
        fallback = {
            "id": safe_id,
            "status": "error",
            "error": {"type": "unencodable", "message": message, "errors": [{"loc": [], "msg": message, "type": "unencodable"}]},
        }
        return encode(fallback), "error", "unencodable"


def _encodable(value: Any) -> bool:
    try:
        orjson.dumps(value)
    except (TypeError, orjson.JSONEncodeError):
        return False
    return True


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
        import planner

        planner.warm_up()
        _PREPARED = True
    return threads


def run_chunk(
    kind: str, fields: tuple[str, ...] | None, items: list[tuple[Any, Any]], deadline: float | None = None, part: str | None = None
) -> ChunkOutput:
    """Plan one chunk in this process: ``items`` are (default id, body: a dict, or a JSON line as bytes).

    deadline: wall-clock time (``time.time()``) after which no item is started (the rest are not_run);
    part: a file to write the lines to (atomically; on failure they are returned instead). Never raises
    for an item: each gets its line, in order."""
    prepare_process()
    started = time.perf_counter()
    try:
        function, takes_budget = resolve(kind)
        unavailable = None
    except KindUnavailable as error:
        function, takes_budget, unavailable = None, False, error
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
                if kind == "plan":
                    result = function(body, fields)
                elif takes_budget and deadline is not None:
                    result = function(body, time_budget_s=max(0.0, deadline - time.time()))
                else:
                    result = function(body)
                if fields is not None:
                    result = {name: result[name] for name in fields if name in result}
                item = {"id": identifier, "status": "ok", "result": result}
            except Exception as error:  # one bad body is one error item
                item = {"id": identifier, "status": "error", "error": error_json(error)}
        line, status, error_type = _encode_safely(identifier, default, item)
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


# ---------- the cluster ----------


def machine_workers() -> int:
    """Worker processes for a local cluster on this machine: one per usable core (CPU affinity and cgroup quotas
    included: ``dask.system.cpu_count``, else the cores this process may run on)."""
    try:
        from dask.system import cpu_count
    except ImportError:  # dask moved it: the cores this process may run on
        counter = getattr(os, "process_cpu_count", None)  # Python >= 3.13: affinity included
        if counter is not None:
            return max(1, counter() or 1)
        if hasattr(os, "sched_getaffinity"):
            return max(1, len(os.sched_getaffinity(0)))
        return max(1, os.cpu_count() or 1)
    return max(1, int(cpu_count()))


LOCAL_ALLOWED_FAILURES = 1
"""A local cluster's ``distributed.scheduler.allowed-failures``: a chunk whose worker died twice is split (see
stream_chunks), so one item that kills its worker costs two worker restarts per split, not four."""


def _local_worker_class():
    """The worker of a local cluster: ``python -m dask spec`` running a nanny and its worker process, started as a
    command (not forked or spawned from this process), so it never re-imports the caller's ``__main__`` script
    and a script needs no ``if __name__ == "__main__":`` guard; the nanny restarts a worker process that dies."""
    import asyncio
    import json

    from distributed.deploy.subprocess import SubprocessWorker

    class LocalWorkerCommand(SubprocessWorker):
        async def _start(self) -> None:
            spec = json.dumps({"cls": "distributed.Nanny", "opts": self.worker_kwargs})
            environment = {**os.environ, **BLAS_ENVIRONMENT, "PYTHONPATH": os.pathsep.join(path for path in sys.path if path)}
            command = [sys.executable, "-m", "dask", "spec", self.scheduler, "--spec", spec]
            self.process = await asyncio.create_subprocess_exec(*command, env=environment, stdin=asyncio.subprocess.DEVNULL)

    return LocalWorkerCommand


def local_cluster(workers: int | None = None) -> Any:
    """A cluster on this machine: a scheduler in this process on 127.0.0.1 and ``workers`` worker commands (default
    ``machine_workers()``), one thread each, no dashboard; the caller closes it."""
    import logging

    import dask
    import distributed
    from distributed.deploy.spec import SpecCluster

    count = workers or machine_workers()
    options = {"nthreads": 1, "host": "127.0.0.1", "dashboard": False, "env": dict(BLAS_ENVIRONMENT), "silence_logs": logging.WARNING}
    options["death_timeout"] = WAIT_FOR_WORKERS_S
    worker = {"cls": _local_worker_class(), "options": {"worker_kwargs": options}}
    scheduler = {"cls": distributed.Scheduler, "options": {"host": "127.0.0.1", "port": 0, "dashboard": False, "dashboard_address": None}}
    settings = {"distributed.scheduler.allowed-failures": LOCAL_ALLOWED_FAILURES, "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(settings):  # read when the scheduler starts, below
        return SpecCluster(
            scheduler=scheduler, workers=dict.fromkeys(range(count), worker), worker=worker, silence_logs=logging.WARNING, name="planner-batch"
        )


@contextlib.contextmanager
def connected(client: Any = None, *, workers: int | None = None, wait_s: float = WAIT_FOR_WORKERS_S) -> Iterator[Any]:
    """A ``distributed.Client`` for the duration: ``client=None`` starts a LocalCluster of ``workers`` processes
    (default: one per core, one thread each, no dashboard) and closes it after; a scheduler address
    ("tcp://host:8786") connects to that cluster; a Client (or a cluster object) is used as it is. The workers
    are prepared (``prepare_process``) before use. Raises ClusterUnavailable when there is no worker."""
    import distributed

    owned: list[Any] = []
    expected_workers = 1
    try:
        if client is None:
            cluster = local_cluster(workers)
            expected_workers = len(cluster.worker_spec)  # its worker commands join while they start
            owned.append(cluster)
            client = distributed.Client(cluster)
            owned.append(client)
        elif isinstance(client, str):
            try:
                client = distributed.Client(client, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as error:
                raise ClusterUnavailable(
                    f"cannot reach the Dask scheduler at {client} ({error}); start one with `dask scheduler` and workers with `dask worker {client}`",
                    loc=("scheduler",),
                ) from None
            owned.append(client)
        elif not isinstance(client, distributed.Client):
            if not hasattr(client, "scheduler_address"):
                raise TypeError(f"client must be None, a scheduler address, a distributed.Client or a cluster, got {type(client).__name__}")
            client = distributed.Client(client)
            owned.append(client)
        if len(client.nthreads()) < expected_workers:
            try:
                client.wait_for_workers(expected_workers, timeout=wait_s)
            except TimeoutError:
                if not client.nthreads():  # (a local cluster with some of its workers up: they run the batch)
                    raise ClusterUnavailable(
                        f"the Dask scheduler at {client.scheduler.address} has no worker after {wait_s:g} s; start some with `dask worker {client.scheduler.address}`",
                        loc=("scheduler",),
                    ) from None
        client.run(prepare_process)
        yield client
    finally:
        for resource in reversed(owned):
            with contextlib.suppress(Exception):
                resource.close()


# ---------- streaming chunks through the cluster ----------


@dataclass
class ChunkOutcome:
    """One chunk handed back in input order: its items as sent, and the worker's output, or why it failed."""

    items: list[tuple[Any, Any]]
    output: ChunkOutput | None
    failure: str | None = None


SPLIT_PIECES = 4
"""Pieces a chunk that kills its workers is split into (each run again; the one that kills them is split again)."""


def consecutive_pieces(items: list, count: int) -> list[list]:
    """``items`` cut into ``count`` (0 < count <= len) consecutive pieces of nearly equal size, the longer ones first."""
    size, extra = divmod(len(items), count)
    pieces, start = [], 0
    for number in range(count):
        end = start + size + (number < extra)
        pieces.append(items[start:end])
        start = end
    return pieces


def split_chunk(chunk: list) -> list[list]:
    """``chunk`` cut into min(len, SPLIT_PIECES) consecutive pieces of nearly equal size."""
    return consecutive_pieces(chunk, min(len(chunk), SPLIT_PIECES))


def died_output(item: tuple[Any, Any], error: BaseException) -> ChunkOutput:
    """The output of a one-item chunk whose workers all died running it: that item's error line (InputCrashedSolver)."""
    default, body = item
    identifier = line_id(default, body) if isinstance(body, (bytes, str)) else item_id(default, body)[0]
    crashed = InputCrashedSolver(
        bounded_text(
            "the input made the solver process die: every Dask worker that ran this item alone died "
            f"({type(error).__name__}: {error}), so sending it again fails the same way: check the robot model "
            "(a URDF's size, depth and link and joint counts) and the problem's size (knots, joints, samples); "
            "the other items of its chunk were planned"
        )
    )
    line, status, error_type = _encode_safely(identifier, default, {"id": identifier, "status": "error", "error": error_json(crashed)})
    return ChunkOutput(count=1, statuses={status: 1}, error_types={error_type: 1}, slowest=[], seconds=0.0, lines=line, nbytes=len(line))


class _Sizer:
    """The next chunk's size: fixed, or about TARGET_CHUNK_S of the per-item time the workers report."""

    def __init__(self, chunk_size: int | None) -> None:
        if chunk_size is not None and (not isinstance(chunk_size, int) or chunk_size < 1):
            raise InvalidProblem(f"chunk_size must be a positive integer, got {chunk_size!r}", loc=("chunk_size",))
        self.fixed, self.per_item_s = chunk_size, None

    def next(self) -> int:
        if self.fixed is not None:
            return self.fixed
        if self.per_item_s is None:
            return FIRST_CHUNK_ITEMS
        return max(1, min(MAX_CHUNK_ITEMS, round(TARGET_CHUNK_S / max(self.per_item_s, 1e-7))))

    def learn(self, output: ChunkOutput) -> None:
        if output.count and output.seconds > 0:
            sample = output.seconds / output.count
            self.per_item_s = sample if self.per_item_s is None else 0.7 * self.per_item_s + 0.3 * sample


def stream_chunks(
    items: Iterable[tuple[Any, Any]],
    client: Any,
    *,
    kind: str = "plan",
    fields: tuple[str, ...] | None = None,
    chunk_size: int | None = None,
    time_budget_s: float | None = None,
    part_dir: str | None = None,
    sizes: list[int] | None = None,
) -> Iterator[ChunkOutcome]:
    """The chunks of ``items`` ((default id, body) pairs) run on ``client``'s cluster, handed back in input order.

    part_dir: a directory the workers share with this process: each chunk is written there as a part file
    (``ChunkOutput.part``) instead of being sent back. sizes: if given, each chunk's size is appended (for the
    benchmarks). A chunk whose workers all died (KilledWorker: ``allowed-failures`` + 1 deaths) is split into
    SPLIT_PIECES run again in its place, down to the one item that kills them, which comes back as its
    InputCrashedSolver error line; a chunk whose task fails otherwise comes back with ``failure``. With
    ``time_budget_s``, the chunks not back by then also do, and the items left are sent in chunks marked
    failed without running."""
    import distributed

    sizer = _Sizer(chunk_size)
    source = iter(items)
    started = time.monotonic()
    deadline = None if time_budget_s is None else started + time_budget_s
    wall_deadline = None if time_budget_s is None else time.time() + time_budget_s
    batch_key = uuid.uuid4().hex[:12]
    in_flight: deque[tuple[list, Any]] = deque()
    numbers = itertools.count()
    threads, threads_checked = max(1, sum(client.nthreads().values())), time.monotonic()
    exhausted = False

    def window() -> int:
        nonlocal threads, threads_checked
        if time.monotonic() - threads_checked > 5.0:  # workers may join or leave
            threads, threads_checked = max(1, sum(client.nthreads().values())), time.monotonic()
        return max(2, WINDOW_PER_THREAD * threads)

    def submit(chunk: list) -> Any:
        number = next(numbers)
        part = None if part_dir is None else os.path.join(part_dir, f"{number:010d}.jsonl")
        return client.submit(run_chunk, kind, fields, chunk, wall_deadline, part, key=f"planner-batch-{batch_key}-{number}", pure=False)

    def take(count: int) -> list:
        nonlocal exhausted
        chunk = list(itertools.islice(source, count))
        exhausted = len(chunk) < count
        return chunk

    try:
        while True:
            while not exhausted and len(in_flight) < window() and (deadline is None or time.monotonic() < deadline):
                chunk = take(sizer.next())
                if not chunk:
                    break
                if sizes is not None:
                    sizes.append(len(chunk))
                in_flight.append((chunk, submit(chunk)))
            if not in_flight:
                if exhausted or deadline is None:
                    return
                while chunk := take(sizer.next()):  # past the time budget: what is left is not run
                    yield ChunkOutcome(chunk, None, "the batch's time budget ran out before this item was sent")
                return
            chunk, future = in_flight.popleft()
            timeout = None if deadline is None else max(0.0, deadline + LATE_GRACE_S - time.monotonic())
            try:
                output = future.result(timeout=timeout)
            except (TimeoutError, distributed.TimeoutError):
                future.cancel()
                yield ChunkOutcome(chunk, None, "the batch's time budget ran out before this item's chunk came back")
                continue
            except distributed.KilledWorker as error:  # every worker that ran the chunk died: one of its items kills them
                if len(chunk) > 1:  # split until that item is alone; the others are planned
                    pieces = split_chunk(chunk)
                    in_flight.extendleft(reversed([(piece, submit(piece)) for piece in pieces]))
                    continue
                yield ChunkOutcome(chunk, died_output(chunk[0], error))
                continue
            except Exception as error:  # the chunk's task failed otherwise (the cluster's own failure)
                yield ChunkOutcome(chunk, None, bounded_text(f"its chunk failed on the cluster ({type(error).__name__}: {error})"))
                continue
            finally:
                future.release()
            sizer.learn(output)
            yield ChunkOutcome(chunk, output)
    finally:
        for _, future in in_flight:
            with contextlib.suppress(Exception):
                future.cancel()


# ---------- the library call ----------


def batch(
    bodies: Iterable[Any],
    *,
    client: Any = None,
    chunk_size: int | None = None,
    kind: str = "plan",
    fields: Iterable[str] | None = None,
    workers: int | None = None,
    time_budget_s: float | None = None,
) -> Iterator[dict]:
    """Plan every body on a Dask cluster: an iterator of items, in input order, one per body.

    bodies: request bodies (dicts, or JSON text/bytes), each with an optional ``id``; read lazily. client: None
    (a LocalCluster of ``workers`` processes, default one per core, closed when the iterator ends), a
    scheduler address, or a ``distributed.Client``. chunk_size: items per task (None: sized to about
    TARGET_CHUNK_S of work). kind: "plan" | "min-time" | "task-plan". fields: the top-level response keys to
    keep (None: whole responses). time_budget_s: items not done by then come back as ``not_run`` errors.

    Raises KindUnavailable / InvalidProblem at once for a bad kind or fields, ClusterUnavailable when no
    cluster can be had; everything about one body is that body's error item."""
    fields = check_request(kind, fields)
    _Sizer(chunk_size)  # a bad chunk_size fails here, not at the first item
    if isinstance(bodies, (list, tuple)):  # ids checked before anything runs
        deque(checked_ids(enumerate(bodies)), maxlen=0)
        items: Iterable[tuple[int, Any]] = enumerate(bodies)
    else:  # read lazily: each id checked as its body is read
        items = checked_ids(enumerate(bodies))
    return _batch(items, client, chunk_size, kind, fields, workers, time_budget_s)


def checked_ids(items: Iterable[tuple[int, Any]]) -> Iterator[tuple[int, Any]]:
    """(index, body) pairs as they come, each id checked (IdCheck; InvalidProblem at loc ("bodies", index, "id"))."""
    ids = IdCheck(0, lambda index: f"bodies[{index}]")
    for index, body in items:
        ids.check(index, body, ("bodies", index, "id"))
        yield index, body


def _batch(items, client, chunk_size, kind, fields, workers, time_budget_s) -> Iterator[dict]:
    with connected(client, workers=workers) as active:
        for outcome in stream_chunks(items, active, kind=kind, fields=fields, chunk_size=chunk_size, time_budget_s=time_budget_s):
            if outcome.output is None:
                for default, body in outcome.items:
                    yield not_run_item(default, body, outcome.failure)
                continue
            data = outcome.output.lines
            start = 0
            while start < len(data):
                end = data.index(b"\n", start)
                yield orjson.loads(data[start:end])
                start = end + 1


# ---------- files: ``planner batch IN.jsonl OUT.jsonl`` ----------


@dataclass
class BatchSummary:
    """What a file batch did: counts by status and error type, the slowest items, the time it took."""

    to_run: int = 0
    """Items this run set out to plan (the input's, less those already in OUT with --resume)."""
    skipped: int = 0
    """Items already in OUT (--resume)."""
    statuses: Counter = field(default_factory=Counter)
    error_types: Counter = field(default_factory=Counter)
    not_run: int = 0
    not_run_ids: list = field(default_factory=list)
    """Up to 20 ids of items that could not be run (not written to OUT; --resume runs them)."""
    not_run_reasons: Counter = field(default_factory=Counter)
    slowest: list[tuple[float, Any, str]] = field(default_factory=list)
    elapsed_s: float = 0.0
    chunks: int = 0
    part_files: bool = False
    interrupted: bool = False

    @property
    def ran(self) -> int:
        return sum(self.statuses.values())

    def add(self, output: ChunkOutput) -> None:
        self.chunks += 1
        self.statuses.update(output.statuses)
        self.error_types.update(output.error_types)
        self.slowest = heapq.nlargest(SLOWEST_KEPT, [*self.slowest, *output.slowest], key=lambda entry: entry[0])

    def lines(self) -> list[str]:
        """The summary as the CLI prints it."""
        rate = self.ran / self.elapsed_s if self.elapsed_s > 0 else 0.0
        head = "interrupted" if self.interrupted else "done"
        lines = [f"{head}: {self.ran} of {self.to_run} items ran in {self.elapsed_s:.1f} s ({rate:.0f} items/s, {self.chunks} chunks)"]
        if self.skipped:
            lines.append(f"  skipped {self.skipped} items already in OUT (--resume)")
        lines.append(f"  ok {self.statuses.get('ok', 0)}, error {self.statuses.get('error', 0)}")
        for kind, count in self.error_types.most_common():
            lines.append(f"    {kind}: {count}")
        if self.not_run:
            shown = ", ".join(map(str, self.not_run_ids))
            lines.append(
                f"  not run {self.not_run} (not written to OUT; rerun with --resume): ids {shown}{' ...' if self.not_run > len(self.not_run_ids) else ''}"
            )
            lines += [f"    {reason} ({count})" for reason, count in self.not_run_reasons.most_common(3)]
        if self.interrupted:
            lines.append(f"  OUT holds every whole line written; rerun with --resume to plan the remaining {self.to_run - self.ran} items")
        if self.slowest:
            lines.append("  slowest items:")
            lines += [f"    id {identifier}: {1e3 * seconds:.1f} ms ({status})" for seconds, identifier, status in self.slowest[:5]]
        return lines


def _write_all(descriptor: int, data: bytes | memoryview) -> None:
    view = memoryview(data)
    while view:
        written = os.write(descriptor, view)
        view = view[written:]


def _append_part(descriptor: int, path: str) -> None:
    """Copy a part file to the end of OUT (in the kernel where it can), then remove it."""
    with open(path, "rb") as part:
        size = os.fstat(part.fileno()).st_size
        offset = 0
        try:
            while offset < size:
                sent = os.sendfile(descriptor, part.fileno(), offset, size - offset)
                if sent == 0:
                    break
                offset += sent
        except OSError:
            pass
        if offset < size:
            part.seek(offset)
            _write_all(descriptor, part.read())
    os.unlink(path)


def _whole_lines_end(descriptor: int) -> int:
    """The offset just past OUT's last newline (0 if none): where a line cut by a crash begins."""
    size = os.fstat(descriptor).st_size
    position = size
    while position > 0:
        step = min(1 << 16, position)
        block = os.pread(descriptor, step, position - step)
        newline = block.rfind(b"\n")
        if newline >= 0:
            return position - step + newline + 1
        position -= step
    return 0


def done_ids(path: str) -> set:
    """The ids of the items already in OUT (one JSON item per line); a last line cut short is ignored."""
    ids: set = set()
    with open(path, "rb") as handle:
        for number, line in enumerate(handle, 1):
            if not line.endswith(b"\n"):
                break
            try:
                ids.add(orjson.loads(line)["id"])
            except (orjson.JSONDecodeError, KeyError, TypeError):
                raise InvalidProblem(f"{path} line {number} is not a batch item; it cannot be resumed", loc=("out",)) from None
    return ids


def _input_items(path: str, skip: set) -> Iterator[tuple[int, bytes]]:
    """(line number, line) of IN's non-blank lines whose id is not in ``skip``."""
    with open(path, "rb") as handle:
        for number, line in enumerate(handle, 1):
            line = line.strip()
            if line and not (skip and line_id(number, line) in skip):
                yield number, line


def _count_input(path: str, skip: set) -> tuple[int, int]:
    """(items to run, items skipped) in IN, its ids checked first (IdCheck: InvalidProblem naming the lines)."""
    total = skipped = 0
    ids = IdCheck(1, lambda number: f"line {number}")
    with open(path, "rb") as handle:
        for number, line in enumerate(handle, 1):
            line = line.strip()
            if not line:
                ids.skip(number)
            else:
                ids.check(number, line, ("input", number, "id"), where=path)
                if skip and line_id(number, line) in skip:
                    skipped += 1
                else:
                    total += 1
    return total, skipped


def _shares_directory(client: Any, directory: str) -> bool:
    """True when every worker sees ``directory`` (a probe file written here is read there)."""
    token = uuid.uuid4().hex
    probe = os.path.join(directory, f"probe-{token}")
    with open(probe, "w", encoding="ascii") as handle:
        handle.write(token)
    try:
        seen = client.run(_reads_token, probe, token)
    except Exception:
        return False
    finally:
        with contextlib.suppress(OSError):
            os.unlink(probe)
    return bool(seen) and all(seen.values())


def _reads_token(path: str, token: str) -> bool:
    try:
        with open(path, encoding="ascii") as handle:
            return handle.read() == token and os.access(os.path.dirname(path), os.W_OK)
    except OSError:
        return False


class _Interrupt(Exception):
    """SIGTERM, turned into a clean stop like Ctrl-C's."""


def run_file(
    in_path: str,
    out_path: str,
    *,
    client: Any = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    kind: str = "plan",
    fields: Iterable[str] | None = None,
    resume: bool = False,
    progress: bool = True,
    part_files: bool | None = None,
) -> BatchSummary:
    """Plan every line of ``in_path`` (one JSON body per line, optional ``id``; default id: the line number) into
    ``out_path`` (one item per line, in input order), on ``client`` as in ``batch``.

    OUT grows by whole chunks: on Ctrl-C (or SIGTERM) it is cut back to its last whole line and the summary
    says ``interrupted``. resume: keep OUT and skip the ids it holds (a line cut short is dropped first);
    without it an OUT that exists and is not empty is refused (FileExistsError). Items that could not be run
    (a chunk lost with its workers) are not written: they are counted in ``not_run`` and a resume runs them.
    progress: a bar on stderr (items/s, ETA). part_files: workers write their chunks beside OUT and the client
    copies the files (None: when every worker sees OUT's directory)."""
    fields = check_request(kind, fields)
    _Sizer(chunk_size)
    summary = BatchSummary()
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0)  # read too: the last whole line is found by reading back
    descriptor = os.open(out_path, flags, 0o644)
    parts = None
    bar = None
    previous_handler = None
    started = time.monotonic()
    committed = 0
    try:
        size = os.fstat(descriptor).st_size
        if size and not resume:
            raise FileExistsError(f"{out_path} exists and is not empty: rerun with --resume to continue it, or remove it")
        committed = _whole_lines_end(descriptor)
        os.ftruncate(descriptor, committed)  # a line cut short by a crash is planned again
        skip = done_ids(out_path) if resume and committed else set()
        summary.to_run, summary.skipped = _count_input(in_path, skip)
        if threading_is_main():
            previous_handler = signal.signal(signal.SIGTERM, _raise_interrupt)
        with connected(client, workers=workers) as active:
            if progress:  # started once the cluster is up, so its rate and ETA are the planning's
                from tqdm import tqdm

                bar = tqdm(total=summary.to_run, unit="item", smoothing=0.05, mininterval=0.5, file=sys.stderr, dynamic_ncols=True)
            directory = os.path.dirname(os.path.abspath(out_path))
            if part_files is not False:
                parts = os.path.join(directory, f".{os.path.basename(out_path)}.parts-{uuid.uuid4().hex[:8]}")
                os.makedirs(parts)
                if part_files is None and not _shares_directory(active, parts):
                    os.rmdir(parts)
                    parts = None
            summary.part_files = parts is not None
            for outcome in stream_chunks(_input_items(in_path, skip), active, kind=kind, fields=fields, chunk_size=chunk_size, part_dir=parts):
                output = outcome.output
                if output is None:
                    summary.not_run += len(outcome.items)
                    summary.not_run_reasons[outcome.failure] += len(outcome.items)
                    room = 20 - len(summary.not_run_ids)
                    summary.not_run_ids += [line_id(number, line) for number, line in outcome.items[: max(0, room)]]
                else:
                    os.lseek(descriptor, committed, os.SEEK_SET)
                    if output.part is not None:
                        _append_part(descriptor, output.part)
                    else:
                        _write_all(descriptor, output.lines)
                    committed += output.nbytes
                    summary.add(output)
                if bar is not None:
                    bar.update(len(outcome.items))
    except (KeyboardInterrupt, _Interrupt):
        summary.interrupted = True
        with contextlib.suppress(OSError):
            os.ftruncate(descriptor, committed)  # OUT ends with the last whole chunk written
    finally:
        summary.elapsed_s = time.monotonic() - started
        if bar is not None:
            bar.close()
        if previous_handler is not None:
            signal.signal(signal.SIGTERM, previous_handler)
        os.close(descriptor)
        if parts is not None:
            for name in os.listdir(parts) if os.path.isdir(parts) else ():
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(parts, name))
            with contextlib.suppress(OSError):
                os.rmdir(parts)
    return summary


def threading_is_main() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_interrupt(signum, frame) -> None:
    raise _Interrupt(f"signal {signum}")
