"""``planner batch IN.jsonl OUT.jsonl`` as a user runs it: a subprocess against a real ``dask scheduler`` and two
``dask worker`` processes on 127.0.0.1; Ctrl-C (SIGINT) halfway then ``--resume``, and 100,000 items streamed
with the client's peak RSS measured."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import orjson
import pytest

import planner
from tests.dask_cluster import REPOSITORY, running_cluster

pytest.importorskip("distributed")

ENVIRONMENT = {**os.environ, "PYTHONPATH": str(REPOSITORY)}
PEAK_RSS = """
import resource, subprocess, sys
code = subprocess.run(sys.argv[1:]).returncode
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)  # KiB: the peak RSS of the CLI process
sys.exit(code)
"""
"""Runs the command given as its arguments and prints that child's peak resident set size [KiB]."""


@pytest.fixture(scope="module")
def cluster():
    with running_cluster(workers=2) as running:
        yield running


def command(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "planner.cli", "batch", *arguments]


def tiny_body(index: int) -> dict:
    """A cheap one-joint cubic (two knots, two samples): many of them exercise the streaming, not the solver."""
    return {"method": "cubic_spline", "times": [0, 1 + (index % 7) / 10], "positions": [0, index % 11], "samples": 2}


def write_input(path, count: int, *, ids: bool = False) -> None:
    with open(path, "wb") as handle:
        for index in range(count):
            body = tiny_body(index)
            if ids:
                body["id"] = f"pick-{index}"
            handle.write(orjson.dumps(body) + b"\n")


def read_output(path) -> list[dict]:
    data = open(path, "rb").read()
    assert data == b"" or data.endswith(b"\n"), "OUT must end with a whole line"
    return [orjson.loads(line) for line in data.splitlines()]  # every line whole JSON, or this raises


def run(arguments: list[str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(arguments, env=ENVIRONMENT, cwd=REPOSITORY, capture_output=True, text=True, timeout=timeout)


def test_sigint_halfway_then_resume_gives_every_id_exactly_once(cluster, tmp_path):
    count = 12_000
    source, target = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    write_input(source, count, ids=True)
    arguments = command(str(source), str(target), "--scheduler", cluster.address, "--chunk-size", "100", "--fields", "duration,limits_check")
    process = subprocess.Popen(arguments, env=ENVIRONMENT, cwd=REPOSITORY, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and process.poll() is None:
            if target.exists() and target.stat().st_size > 0 and open(target, "rb").read().count(b"\n") >= count // 2:
                break
            time.sleep(0.05)
        assert process.poll() is None, f"the batch ended before it could be interrupted: {process.communicate()}"
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume" in stderr, stderr
    first = read_output(target)
    assert count // 2 <= len(first) < count, len(first)
    assert [item["id"] for item in first] == [f"pick-{index}" for index in range(len(first))]  # a prefix, in order

    resumed = run(arguments + ["--resume"])
    assert resumed.returncode == 0, resumed.stderr
    assert f"skipped {len(first)} items already in OUT" in resumed.stderr
    items = read_output(target)
    assert sorted(item["id"] for item in items) == sorted(f"pick-{index}" for index in range(count))  # each id exactly once
    assert [item["id"] for item in items] == [f"pick-{index}" for index in range(count)]  # and in input order
    for index in (0, len(first) - 1, len(first), count - 1):  # around the cut, against the library
        expected = planner.plan(tiny_body(index))
        assert items[index]["result"] == {"duration": expected["duration"], "limits_check": expected["limits_check"]}


def peak_rss_kib(cluster, tmp_path, count: int) -> tuple[int, float]:
    source, target = tmp_path / f"in-{count}.jsonl", tmp_path / f"out-{count}.jsonl"
    write_input(source, count)
    started = time.monotonic()
    arguments = [
        sys.executable,
        "-c",
        PEAK_RSS,
        *command(str(source), str(target), "--scheduler", cluster.address, "--fields", "duration", "--no-progress"),
    ]
    finished = run(arguments, timeout=600)
    elapsed = time.monotonic() - started
    assert finished.returncode == 0, finished.stderr
    assert f"done: {count} of {count} items ran" in finished.stderr and f"ok {count}, error 0" in finished.stderr, finished.stderr
    with open(target, "rb") as handle:  # every line, in order, without holding them all
        for number, line in enumerate(handle, 1):
            item = orjson.loads(line)
            assert item["id"] == number and item["status"] == "ok", item
    assert number == count
    return int(finished.stdout.strip().splitlines()[-1]), elapsed


def test_hundred_thousand_items_stream_with_bounded_client_memory(cluster, tmp_path):
    small, small_s = peak_rss_kib(cluster, tmp_path, 10_000)
    large, large_s = peak_rss_kib(cluster, tmp_path, 100_000)
    print(f"client peak RSS: 10,000 items {small / 1024:.1f} MiB ({small_s:.1f} s), 100,000 items {large / 1024:.1f} MiB ({large_s:.1f} s)")
    # Ten times the items may not cost ten times the memory: the 10,000-item peak (almost all of it imports)
    # plus ~23 MiB, where holding every item's result (a dict, ~1 KB) would add ~100 MiB
    assert large <= 1.1 * small + 12 * 1024, (small, large)


def test_bad_options_exit_2_naming_the_rule(cluster, tmp_path):
    source, target = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    write_input(source, 3)
    bad_fields = run(command(str(source), str(target), "--scheduler", cluster.address, "--fields", "duration,sampels"))
    assert bad_fields.returncode == 2 and "fields: 'sampels' is not a key of a plan response" in bad_fields.stderr, bad_fields.stderr
    bad_kind = run(command(str(source), str(target), "--kind", "plot"))
    assert bad_kind.returncode == 2 and "invalid choice: 'plot'" in bad_kind.stderr, bad_kind.stderr
    target.write_bytes(b'{"id": 1, "status": "ok", "result": {}}\n')
    exists = run(command(str(source), str(target), "--scheduler", cluster.address))
    assert exists.returncode == 2 and "--resume" in exists.stderr, exists.stderr
    unreachable = run(command(str(source), str(tmp_path / "other.jsonl"), "--scheduler", "tcp://127.0.0.1:9"))
    assert unreachable.returncode == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in unreachable.stderr, unreachable.stderr
