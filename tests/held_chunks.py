"""A Dask worker preload for the tests (issue 23, item 10): batch chunks held at a line the test chooses.

A test that interrupts a batch "halfway" must not race the batch to its end (12,000 tiny items finish in a few
seconds, sooner than a loaded machine schedules the test's poll). Workers started with this preload
(``DASK_DISTRIBUTED__WORKER__PRELOAD="['tests.held_chunks']"`` and ``HOLD_FILE_ENV`` naming a file) hold every
chunk whose first line number is at or past the number written in that file, for as long as the file exists (at
most ``MAX_HOLD_S``); without the file they run every chunk at once. So the output stops growing at that line by
construction, until the test removes the file.
"""

from __future__ import annotations

import functools
import os
import time

from planner.batch import items

HOLD_FILE_ENV = "PLANNER_TEST_HOLD_FILE"
"""The environment variable naming the hold file (its text: the first input line number to hold, e.g. ``6001``)."""
MAX_HOLD_S = 600.0
"""Longest hold [s]: a test that dies before removing the file leaves no worker stuck for good."""
POLL_S = 0.05


def hold_from_line(path: str) -> int | None:
    """The line number written in the hold file, or None when there is no hold file (or it says nothing yet)."""
    try:
        with open(path) as handle:
            return int(handle.read().strip())
    except (FileNotFoundError, ValueError):
        return None


def first_line_number(args: tuple, kwargs: dict) -> int | None:
    """The default id (IN's line number) of a chunk's first item: ``run_chunk(kind, fields, items, ...)``."""
    items = kwargs.get("items", args[2] if len(args) > 2 else None)
    if isinstance(items, list) and items and isinstance(items[0], tuple) and isinstance(items[0][0], int):
        return items[0][0]
    return None


def held(run_chunk, hold_file: str):
    """``run_chunk`` that first waits while ``hold_file`` exists and names a line at or before the chunk's first."""

    @functools.wraps(run_chunk)  # same name and module: the client's pickled reference resolves to this one here
    def run_chunk_held(*args, **kwargs):
        number = first_line_number(args, kwargs)
        until = time.monotonic() + MAX_HOLD_S
        while number is not None and time.monotonic() < until:
            line = hold_from_line(hold_file)
            if line is None or number < line:
                break
            time.sleep(POLL_S)
        return run_chunk(*args, **kwargs)

    return run_chunk_held


def dask_setup(worker) -> None:
    """Called by ``dask worker`` in each worker process: wrap ``planner.batch.items.run_chunk`` (the module the client's
    pickled reference names) when a hold file is named."""
    hold_file = os.environ.get(HOLD_FILE_ENV)
    if hold_file:
        items.run_chunk = held(items.run_chunk, hold_file)
