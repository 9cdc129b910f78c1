"""TEST ONLY: batch items that hold their solver worker by construction, for the tests of the batch deadline.

Imported by the solver workers' forkserver of a test server (``tests.live_server.running_server(held_batch=True)``
puts it in ``api.workers.PRELOAD``): it wraps the pool's ``batch_chunk`` task so that a chunk holding an item whose
id starts with ``HOLD_PREFIX`` sleeps ``HOLD_S`` before it runs, far past any deadline a test sets. A body heavy
enough on one machine is light on another (and anytime methods answer by their budget), so the tests do not use one.
"""

from __future__ import annotations

import time

from api import workers

HOLD_PREFIX = "hold-the-worker"
HOLD_S = 600.0
"""How long a held chunk sleeps [s]: 30x the longest deadline the tests set, longer than any test runs."""

_run_chunk = workers.TASKS["batch_chunk"]


def _held(body) -> bool:
    if isinstance(body, dict):
        return str(body.get("id", "")).startswith(HOLD_PREFIX)
    return isinstance(body, (bytes, bytearray)) and HOLD_PREFIX.encode() in body


def held_batch_chunk(kind: str, fields, items: list, time_budget_s: float | None = None):
    """``batch_chunk``, after sleeping HOLD_S if one of its (default id, body) items is held."""
    if any(_held(body) for _, body in items):
        time.sleep(HOLD_S)
    return _run_chunk(kind, fields, items, time_budget_s=time_budget_s)


workers.TASKS["batch_chunk"] = held_batch_chunk
