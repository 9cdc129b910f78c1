"""Chunks streamed through a Dask cluster and handed back in input order: their sizes, the window in flight, the
time budget, and the splitting of a chunk whose workers all died down to the one item that kills them."""

from __future__ import annotations

import contextlib
import itertools
import os
import time
import uuid
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from ..errors import InputCrashedSolver, InvalidProblem
from ..messages import bounded_text
from .items import ChunkOutput, error_chunk, run_chunk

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
LATE_GRACE_S = 0.5
"""With a time budget: how long past it chunks may still arrive (their workers stop starting items at it)."""
SPLIT_PIECES = 4
"""Pieces a chunk that kills its workers is split into (each run again; the one that kills them is split again)."""


@dataclass
class ReturnedChunk:
    """One chunk handed back in input order: its items as sent, and the worker's ChunkOutput, or why it has none."""

    items: list[tuple[Any, Any]]
    output: ChunkOutput | None
    failure: str | None = None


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
    crashed = InputCrashedSolver(
        bounded_text(
            "the input made the solver process die: every Dask worker that ran this item alone died "
            f"({type(error).__name__}: {error}), so sending it again fails the same way: check the robot model "
            "(a URDF's size, depth and link and joint counts) and the problem's size (knots, joints, samples); "
            "the other items of its chunk were planned"
        )
    )
    return error_chunk(item, crashed)


class ChunkSizer:
    """The next chunk's size: fixed, or about TARGET_CHUNK_S of the per-item time the workers report.

    chunk_size: items per chunk, or None; InvalidProblem (loc ``chunk_size``) when it is no positive integer."""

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
) -> Iterator[ReturnedChunk]:
    """The chunks of ``items`` ((default id, body) pairs) run on ``client``'s cluster, handed back in input order.

    part_dir: a directory the workers share with this process: each chunk is written there as a part file
    (``ChunkOutput.part``) instead of being sent back. sizes: if given, each chunk's size is appended (for the
    benchmarks). A chunk whose workers all died (KilledWorker: ``allowed-failures`` + 1 deaths) is split into
    SPLIT_PIECES run again in its place, down to the one item that kills them, which comes back as its
    InputCrashedSolver error line; a chunk whose task fails otherwise comes back with ``failure``. With
    ``time_budget_s``, the chunks not back by then also do, and the items left are sent in chunks marked
    failed without running."""
    import distributed

    sizer = ChunkSizer(chunk_size)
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
                    yield ReturnedChunk(chunk, None, "the batch's time budget ran out before this item was sent")
                return
            chunk, future = in_flight.popleft()
            timeout = None if deadline is None else max(0.0, deadline + LATE_GRACE_S - time.monotonic())
            try:
                output = future.result(timeout=timeout)
            except (TimeoutError, distributed.TimeoutError):
                future.cancel()
                yield ReturnedChunk(chunk, None, "the batch's time budget ran out before this item's chunk came back")
                continue
            except distributed.KilledWorker as error:  # every worker that ran the chunk died: one of its items kills them
                if len(chunk) > 1:  # split until that item is alone; the others are planned
                    pieces = split_chunk(chunk)
                    in_flight.extendleft(reversed([(piece, submit(piece)) for piece in pieces]))
                    continue
                yield ReturnedChunk(chunk, died_output(chunk[0], error))
                continue
            except Exception as error:  # the chunk's task failed otherwise (the cluster's own failure)
                yield ReturnedChunk(chunk, None, bounded_text(f"its chunk failed on the cluster ({type(error).__name__}: {error})"))
                continue
            finally:
                future.release()
            sizer.learn(output)
            yield ReturnedChunk(chunk, output)
    finally:
        for _, future in in_flight:
            with contextlib.suppress(Exception):
                future.cancel()
