"""The real server's memory returns to its baseline after large and hostile requests; absurd ones are refused fast.

RSS is summed over the server process and its descendants (the forkserver and the solver workers), read
from /proc. The margin, 150 MB, is what a 100,000-knot answer costs in transient buffers that glibc's
allocator may keep mapped (its JSON alone is ~20 MB, the numpy columns and parsed request several times
that); a leak of one such answer per request would pass it within the batch below.
"""

from __future__ import annotations

import time
from pathlib import Path

import httpx
import pytest

from tests.live_server import running_server
from tests.seeds import SEED_001, SEED_003

MARGIN_BYTES = 150 * 1024 * 1024
SETTLE_S = 2.0
LARGE_PLAN = {"method": "cubic_spline", "times": list(range(100_000)), "positions": [k % 13 for k in range(100_000)], "samples": 10}
WIDE_SAMPLES = {
    "method": "cubic_spline",
    "times": [0, 1, 2, 3, 4],
    "positions": [[0.1 * j * k for j in range(7)] for k in (0, 3, -2, 5, 1)],
    "samples": 10_000,
}
HOSTILE = [
    b'{"method": "cubic_spline", "times": [0, NaN], "positions": [0, 1]}',
    b"[" * 10_000 + b"]" * 10_000,
    b'{"method": "cubic_spline", "times": [0, 1e-200], "positions": [0, 1e9]}',
    b'{"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0], "samples": 1000000000}',
]


def descendants(pid: int) -> list[int]:
    found, pending = [], [pid]
    while pending:
        current = pending.pop()
        found.append(current)
        for task in Path(f"/proc/{current}/task").glob("*"):
            children = (task / "children").read_text().split() if (task / "children").exists() else []
            pending.extend(int(c) for c in children)
    return found


def tree_rss_bytes(pid: int) -> int:
    total = 0
    for member in descendants(pid):
        try:
            status = Path(f"/proc/{member}/status").read_text()
        except FileNotFoundError:
            continue
        line = next((row for row in status.splitlines() if row.startswith("VmRSS:")), None)
        total += int(line.split()[1]) * 1024 if line else 0
    return total


def send_batch(client: httpx.Client) -> None:
    for _ in range(2):
        assert client.post("/v1/plan", json=LARGE_PLAN).status_code == 200
        assert client.post("/v1/plan", json=WIDE_SAMPLES).status_code == 200
        assert client.post("/v1/min-time", json=SEED_003).status_code == 200
        assert client.post("/v1/plot", json=SEED_001).status_code == 200
        for raw in HOSTILE:
            assert client.post("/v1/plan", content=raw, headers={"content-type": "application/json"}).status_code == 422


@pytest.mark.slow
def test_memory_returns_to_baseline_after_large_and_hostile_requests():
    # a server of its own, not the session's live_server: its processes' memory is measured from a known start
    with running_server() as live, httpx.Client(base_url=live.base_url, timeout=60) as client:
        pid = live.pid
        send_batch(client)  # warm every path once: imports, matplotlib in the worker, allocator pools
        time.sleep(SETTLE_S)
        baseline = tree_rss_bytes(pid)
        for _ in range(3):
            send_batch(client)
        time.sleep(SETTLE_S)
        after = tree_rss_bytes(pid)
        print(f"tree RSS after warm-up {baseline / 2**20:.0f} MB, after 3 batches {after / 2**20:.0f} MB")
        assert baseline > 50 * 1024 * 1024  # a real measurement of a server with its workers
        assert after <= baseline + MARGIN_BYTES, f"RSS grew from {baseline / 2**20:.0f} MB to {after / 2**20:.0f} MB"

        started = time.monotonic()
        billion = client.post("/v1/plan", json={**SEED_001, "samples": 10**9})
        assert billion.status_code == 422 and time.monotonic() - started < 10  # refused before any allocation: no hang
        assert "less than or equal to 100000" in billion.json()["detail"][0]["msg"]

        two_million = {"method": "cubic_spline", "times": list(range(2_000_000)), "positions": [0] * 2_000_000}
        started = time.monotonic()
        refused = client.post("/v1/plan", json=two_million)
        assert refused.status_code in (413, 422) and time.monotonic() - started < 10  # ~0.6 s of JSON parsing alone, more on a loaded host
        if refused.status_code == 422:
            assert "at most 100000 items" in refused.text
        time.sleep(SETTLE_S)
        assert tree_rss_bytes(pid) <= baseline + MARGIN_BYTES
        assert client.post("/v1/plan", json=SEED_001).json()["time_scaling"]["factor"] == pytest.approx(1.2324, abs=1e-4)
