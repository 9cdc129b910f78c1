"""File batches: ``planner batch IN.jsonl OUT.jsonl``, one body per line of IN planned into one item per line of
OUT, in input order (``run_file``), with its summary (``BatchSummary``), resume, Ctrl-C and part files.

OUT grows by whole chunks. With part files (every worker sees OUT's directory) each worker writes its chunk beside
OUT and the client appends the file to OUT (``sendfile``), so the output bytes never enter its interpreter.
"""

from __future__ import annotations

import contextlib
import heapq
import os
import signal
import sys
import threading
import time
import uuid
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import orjson

from ..errors import InvalidProblem
from ..kinds import Status
from .cluster import connected
from .ids import IdCheck, line_id
from .items import SLOWEST_KEPT, ChunkOutput
from .request import check_request
from .stream import ChunkSizer, stream_chunks

NOT_RUN_IDS_KEPT = 20
"""Ids of items that could not be run that a summary names."""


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
    """Up to NOT_RUN_IDS_KEPT ids of items that could not be run (not written to OUT; --resume runs them)."""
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
        lines.append(f"  ok {self.statuses.get(Status.OK, 0)}, error {self.statuses.get(Status.ERROR, 0)}")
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
    ChunkSizer(chunk_size)  # a bad chunk_size fails here, not at the first item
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
            for returned in stream_chunks(_input_items(in_path, skip), active, kind=kind, fields=fields, chunk_size=chunk_size, part_dir=parts):
                output = returned.output
                if output is None:
                    summary.not_run += len(returned.items)
                    summary.not_run_reasons[returned.failure] += len(returned.items)
                    room = NOT_RUN_IDS_KEPT - len(summary.not_run_ids)
                    summary.not_run_ids += [line_id(number, line) for number, line in returned.items[: max(0, room)]]
                else:
                    os.lseek(descriptor, committed, os.SEEK_SET)
                    if output.part is not None:
                        _append_part(descriptor, output.part)
                    else:
                        _write_all(descriptor, output.lines)
                    committed += output.nbytes
                    summary.add(output)
                if bar is not None:
                    bar.update(len(returned.items))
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
