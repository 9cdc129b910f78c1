"""TEST ONLY: batch items that hold their solver worker by construction, for the tests of the batch deadline.

Added to the solver pool's task table of a test server (``tests.live_server.running_server(sleep_route=True)`` passes
``HELD_TASKS`` to ``tests.slow_app.with_sleep_route``): it wraps the pool's batch-chunk task so that a chunk holding an item whose
id starts with ``HOLD_PREFIX`` sleeps ``HOLD_S`` before it runs, far past any deadline a test sets. A body heavy
enough on one machine is light on another (and anytime methods answer by their budget), so the tests do not use one.
"""

from __future__ import annotations

import time

from api.tasks import BATCH_CHUNK, batch_chunk

HOLD_PREFIX = "hold-the-worker"
HOLD_S = 600.0
"""How long a held chunk sleeps [s]: 30x the longest deadline the tests set, longer than any test runs."""


def _held(body) -> bool:
    if isinstance(body, dict):
        return str(body.get("id", "")).startswith(HOLD_PREFIX)
    return isinstance(body, (bytes, bytearray)) and HOLD_PREFIX.encode() in body


def held_batch_chunk(kind: str, fields, items: list, time_budget_s: float | None = None):
    """``batch_chunk``, after sleeping HOLD_S if one of its (default id, body) items is held."""
    if any(_held(body) for _, body in items):
        time.sleep(HOLD_S)
    return batch_chunk(kind, fields, items, time_budget_s=time_budget_s)


HELD_TASKS = {BATCH_CHUNK: held_batch_chunk}
"""The task table's entry that replaces the shipped batch chunk."""
