"""Batch planning on Dask: many request bodies planned on a cluster, streamed back in input order.

    >>> import planner
    >>> for item in planner.batch(bodies, fields=["duration", "time_scaling"]):  # a local cluster sized to the machine
    ...     item["id"], item["status"], item.get("result") or item["error"]
    >>> planner.batch(bodies, client="tcp://scheduler:8786", kind="min-time")     # an existing cluster
    >>> from planner.batch import run_file
    >>> run_file("in.jsonl", "out.jsonl", client="tcp://scheduler:8786", resume=True)  # ``planner batch``

Each item is ``{"id", "status": "ok", "result": {...}}`` or ``{"id", "status": "error", "error": {"type",
"message", "errors": [{"loc", "msg", "type"}]}}``; ``result`` is exactly the response of the kind's answer call
(``planner.kinds.KINDS``: ``kind="plan"``: ``planner.plan(body)``; ``"min-time"``: ``planner.min_time.min_time(body)``;
``"task-plan"``: ``planner.task_plan(body).response()``), cut to the top-level keys named in ``fields``; a plan
builds only those keys (without ``samples`` it never samples the trajectory). A body may carry an ``id`` (a string
of at most 256 characters or a 64-bit integer, removed before planning); without one its id is its index in the
input (``run_file``: its line number). Ids are unique (``IdCheck``, the same rule in POST /v1/batch): a bad or
repeated id refuses the batch, naming both items. Otherwise one bad body is one error item, never a failed batch.

``planner.batch`` is this package and its call at once: ``planner.batch(bodies, ...)`` runs ``batch`` below.

The modules, one concern each:

- ``request``: the kind and ``fields`` checks (``check_request``), made before anything runs;
- ``ids``: the id rule (``IdCheck``);
- ``items``: one chunk in a worker (``run_chunk``: each item answered and written as a JSON line; ``ChunkOutput``);
- ``answers``: the plan kind's answer (``plan_response``: ``planner.contract.response`` for the fields asked);
- ``cluster``: the local cluster, a scheduler's address, the client (``connected``);
- ``stream``: chunk sizes, the window in flight, the time budget, splitting a chunk that kills its workers;
- ``files``: ``run_file`` (``planner batch``) and its ``BatchSummary``.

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
- **Workers.** The default local cluster is a scheduler in the caller's process and one ``python -m dask spec``
  worker command per core (so no worker re-imports the caller's script). BLAS is pinned to one thread in every
  worker process (``threadpoolctl``, and ``OMP_NUM_THREADS=1`` and the like in the local workers' environment),
  and each worker warms the planner once.

To add a kind a batch can run: its ``Kind`` member and ``KindRecord`` in ``planner/kinds.py`` (the answer call as
``"module:function"``, ``takes_budget``, ``takes_fields``, ``response_keys``, ``batchable=True``) and the answer
call in the kind's own module. Nothing here changes: ``check_request`` reads the record's ``response_keys``,
``run_chunk`` calls its answer (with ``fields`` and the time left as the record says), and ``planner batch --kind``
offers every batchable kind. A kind's answer that needs adapting to (body, fields) lives in ``answers``.
"""

from __future__ import annotations

import sys
import types
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any

import orjson

from ..errors import ClusterUnavailable, InvalidJSON, KindUnavailable
from .cluster import LOCAL_ALLOWED_FAILURES, connected, local_cluster, machine_workers
from .files import BatchSummary, run_file
from .ids import MAX_ID_CHARS, IdCheck, item_id, line_id
from .items import BLAS_ENVIRONMENT, ChunkOutput, error_chunk, error_json, not_run_item, prepare_process, run_chunk
from .request import batch_kind, check_request
from .stream import (
    FIRST_CHUNK_ITEMS,
    MAX_CHUNK_ITEMS,
    SPLIT_PIECES,
    TARGET_CHUNK_S,
    WINDOW_PER_THREAD,
    ChunkSizer,
    ReturnedChunk,
    consecutive_pieces,
    stream_chunks,
)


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
    (a local cluster of ``workers`` worker commands, default one per core, closed when the iterator ends), a
    scheduler address, or a ``distributed.Client``. chunk_size: items per task (None: sized to about
    TARGET_CHUNK_S of work). kind: a batchable kind of planner.kinds ("plan" | "min-time" | "task-plan").
    fields: the top-level response keys to keep (None: whole responses). time_budget_s: items not done by then
    come back as ``not_run`` errors.

    Raises KindUnavailable / InvalidProblem at once for a bad kind or fields, ClusterUnavailable when no
    cluster can be had; everything about one body is that body's error item."""
    fields = check_request(kind, fields)
    ChunkSizer(chunk_size)  # a bad chunk_size fails here, not at the first item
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
        for returned in stream_chunks(items, active, kind=kind, fields=fields, chunk_size=chunk_size, time_budget_s=time_budget_s):
            if returned.output is None:
                for default, body in returned.items:
                    yield not_run_item(default, body, returned.failure)
                continue
            data = returned.output.lines
            start = 0
            while start < len(data):
                end = data.index(b"\n", start)
                yield orjson.loads(data[start:end])
                start = end + 1


class _CallablePackage(types.ModuleType):
    """This package, callable as ``batch``: ``planner.batch(bodies, ...)`` is the call whichever way the name was
    reached (``planner``'s attribute is this package once any of its modules is imported)."""

    def __call__(self, bodies: Iterable[Any], **options: Any) -> Iterator[dict]:
        return batch(bodies, **options)


sys.modules[__name__].__class__ = _CallablePackage

__all__ = [
    "batch",
    "run_file",
    "BatchSummary",
    "check_request",
    "batch_kind",
    "run_chunk",
    "ChunkOutput",
    "ReturnedChunk",
    "ChunkSizer",
    "stream_chunks",
    "connected",
    "local_cluster",
    "machine_workers",
    "prepare_process",
    "IdCheck",
    "item_id",
    "line_id",
    "MAX_ID_CHARS",
    "error_json",
    "error_chunk",
    "not_run_item",
    "consecutive_pieces",
    "BLAS_ENVIRONMENT",
    "TARGET_CHUNK_S",
    "FIRST_CHUNK_ITEMS",
    "MAX_CHUNK_ITEMS",
    "WINDOW_PER_THREAD",
    "SPLIT_PIECES",
    "LOCAL_ALLOWED_FAILURES",
    "KindUnavailable",
    "InvalidJSON",
    "ClusterUnavailable",
]
