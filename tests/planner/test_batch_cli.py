"""``planner batch IN.jsonl OUT.jsonl`` as a user runs it: a subprocess against a real ``dask scheduler`` and two
``dask worker`` processes on 127.0.0.1; Ctrl-C (SIGINT) halfway then ``--resume``, and 100,000 items streamed
with the client's peak RSS measured. Then the default path, a local cluster: the README's command and Python example
exactly as written (and without the example's ``__main__`` guard), an item that kills its workers, repeated ids. The
refusals (exit 2: bad options, repeated ids) run ``planner.cli.main`` in this process: they need no process of their own."""

from __future__ import annotations

import math
import os
import shlex
import signal
import subprocess
import sys
import textwrap
import time

import orjson
import pytest

import planner
from planner.cli import main
from tests.dask_cluster import REPOSITORY, running_cluster
from tests.held_chunks import HOLD_FILE_ENV

pytest.importorskip("distributed")

pytestmark = pytest.mark.cluster  # every test starts a Dask cluster or uses the session's

ENVIRONMENT = {**os.environ, "PYTHONPATH": str(REPOSITORY)}
PEAK_RSS = """
import resource, subprocess, sys
code = subprocess.run(sys.argv[1:]).returncode
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)  # KiB: the peak RSS of the CLI process
sys.exit(code)
"""
"""Runs the command given as its arguments and prints that child's peak resident set size [KiB]."""


@pytest.fixture(scope="module")
def cluster(dask_cluster):
    """The session's two-worker cluster (tests/conftest.py), shared with tests/planner/test_batch.py."""
    return dask_cluster


@pytest.fixture(scope="module")
def held_cluster(tmp_path_factory):
    """Two workers whose chunks from the line named in ``hold_file`` on wait while that file exists (tests.held_chunks):
    yields (cluster, hold_file). A cluster of its own: its workers preload the hold, which the shared one must not."""
    hold_file = tmp_path_factory.mktemp("held-chunks") / "hold-from-line"
    env = {"DASK_DISTRIBUTED__WORKER__PRELOAD": "['tests.held_chunks']", HOLD_FILE_ENV: str(hold_file)}
    with running_cluster(workers=2, env=env) as running:
        yield running, hold_file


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


def run_in_process(capsys, arguments: list[str]) -> tuple[int, str]:
    """``planner.cli.main`` on ``command(...)``'s arguments in this process: (exit code, stderr). For the refusals that need
    no process of their own (the console script's exit code is tests/planner/test_cli.py's); argparse's exit by SystemExit."""
    try:
        code = main(arguments[arguments.index("batch") :])
    except SystemExit as exit_:
        code = exit_.code
    return code, capsys.readouterr().err


def sigint_as_in_a_terminal() -> None:
    """In the child before exec: SIGINT at its default, as a shell starts a command. An ignored SIGINT survives exec, and
    the pytest process may be ignoring it when it starts the CLI (SigIgn showed SIGINT and SIGQUIT ignored after the api
    tests ran in the same session): the CLI's Python then never raises KeyboardInterrupt and Ctrl-C does nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


EXIT_AFTER_SIGINT_S = 120
"""How long ``planner batch`` may take to exit after Ctrl-C [s] (1-3 s measured; a loaded machine's interpreter teardown is slower)."""


@pytest.mark.slow
def test_sigint_halfway_then_resume_gives_every_id_exactly_once(held_cluster, tmp_path):
    """Ctrl-C while the second half is held on the workers (by construction: it cannot finish first, however loaded the
    machine), then ``--resume`` with the hold lifted: every id exactly once, in input order."""
    cluster, hold_file = held_cluster
    count = 12_000
    source, target = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    write_input(source, count, ids=True)
    hold_file.write_text(str(count // 2 + 1))  # line numbers from 1: chunks of 100, so the first half runs, the rest waits
    arguments = command(str(source), str(target), "--scheduler", cluster.address, "--chunk-size", "100", "--fields", "duration,limits_check")
    environment = {**ENVIRONMENT, "PYTHONFAULTHANDLER": "1"}  # SIGABRT prints every thread's stack: a hung exit says where
    process = subprocess.Popen(
        arguments,
        env=environment,
        cwd=REPOSITORY,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_as_in_a_terminal,
    )
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and process.poll() is None:
            if target.exists() and target.stat().st_size > 0 and open(target, "rb").read().count(b"\n") >= count // 2:
                break
            time.sleep(0.05)
        assert process.poll() is None, f"the batch ended before it could be interrupted: {process.communicate()}"
        process.send_signal(signal.SIGINT)
        try:
            _, stderr = process.communicate(timeout=EXIT_AFTER_SIGINT_S)
        except subprocess.TimeoutExpired:
            with open(f"/proc/{process.pid}/status") as status:  # SigIgn / SigBlk: was SIGINT (bit 2) ignored or blocked?
                masks = [line for line in status if line.startswith(("SigIgn", "SigBlk", "SigCgt"))]
            process.send_signal(signal.SIGABRT)
            _, stderr = process.communicate(timeout=30)
            pytest.fail(f"planner batch did not exit within {EXIT_AFTER_SIGINT_S:g} s of SIGINT ({masks}); its stacks:\n{stderr[-12000:]}")
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        hold_file.unlink(missing_ok=True)  # the held chunks go on (their answers unread); the resume is not held
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr and "--resume" in stderr, stderr
    first = read_output(target)
    assert len(first) == count // 2, len(first)  # every chunk before the hold, none after it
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


@pytest.mark.slow
def test_hundred_thousand_items_stream_with_bounded_client_memory(cluster, tmp_path):
    small, small_s = peak_rss_kib(cluster, tmp_path, 10_000)
    large, large_s = peak_rss_kib(cluster, tmp_path, 100_000)
    print(f"client peak RSS: 10,000 items {small / 1024:.1f} MiB ({small_s:.1f} s), 100,000 items {large / 1024:.1f} MiB ({large_s:.1f} s)")
    # Ten times the items may not cost ten times the memory: the 10,000-item peak (almost all of it imports)
    # plus ~23 MiB, where holding every item's result (a dict, ~1 KB) would add ~100 MiB
    assert large <= 1.1 * small + 12 * 1024, (small, large)


def test_bad_options_exit_2_naming_the_rule(cluster, tmp_path, capsys):
    source, target = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    write_input(source, 3)
    code, stderr = run_in_process(capsys, command(str(source), str(target), "--scheduler", cluster.address, "--fields", "duration,sampels"))
    assert code == 2 and "fields: 'sampels' is not a key of a plan response" in stderr, stderr
    code, stderr = run_in_process(capsys, command(str(source), str(target), "--kind", "plot"))
    assert code == 2 and "invalid choice: 'plot'" in stderr, stderr
    target.write_bytes(b'{"id": 1, "status": "ok", "result": {}}\n')
    code, stderr = run_in_process(capsys, command(str(source), str(target), "--scheduler", cluster.address))
    assert code == 2 and "--resume" in stderr, stderr
    code, stderr = run_in_process(capsys, command(str(source), str(tmp_path / "other.jsonl"), "--scheduler", "tcp://127.0.0.1:9"))
    assert code == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in stderr, stderr


# ---------- the default path (a local cluster), as the README shows it ----------

DIE_ON_REQUEST = '''
"""Test-only Dask worker preload (tests/planner/test_batch_cli.py): a plan body whose URDF robot is named
"kills-its-worker" kills its worker process, as a crash in the model builder's native code would; every other body
is planned as usual."""
import os
import signal


def dask_setup(worker):
    from planner.batch import answers

    plan_response = answers.plan_response

    def plan_or_die(body, fields=None):
        if "kills-its-worker" in str(body.get("robot", "")):
            os.kill(os.getpid(), signal.SIGKILL)
        return plan_response(body, fields)

    answers.plan_response = plan_or_die  # looked up by name when the worker resolves kind "plan" (planner.kinds.KINDS)
'''
"""Written beside the test's input and named in DASK_DISTRIBUTED__WORKER__PRELOAD: the crash switch exists only in
the test's worker processes, never in the package."""


def readme_batch_section() -> str:
    from tests.test_readme import text

    section = text().split("## Batches", 1)[1]
    return section.split("\n## ", 1)[0]


def readme_python_example() -> str:
    from tests.test_readme import blocks

    (example,) = [body for _, body in blocks(readme_batch_section(), "python") if "planner.batch(" in body]
    return example


def readme_bodies() -> list[dict]:
    """The ``bodies`` of the README's Python example (run with another ``__name__``: its guarded part does not run)."""
    namespace = {"__name__": "readme_bodies"}
    exec(compile(readme_python_example(), "README.md, the batch example", "exec"), namespace)  # noqa: S102 (the README's own example)
    return namespace["bodies"]


def readme_local_command() -> list[str]:
    """The README's ``planner batch in.jsonl out.jsonl ...`` line for one machine (no --scheduler), split as a shell
    would, the program resolved against the repository (the README's paths are relative to it)."""
    from tests.test_readme import blocks

    lines = [line for _, body in blocks(readme_batch_section(), "sh") for line in body.splitlines()]
    (line,) = [line for line in lines if " batch in.jsonl out.jsonl" in line and "--scheduler" not in line]
    words = shlex.split(line.split("#", 1)[0])
    return [str(REPOSITORY / words[0]), *words[1:]]


def quintic_factor(body: dict) -> float:
    """A rest-to-rest quintic's uniform time-scaling factor under its velocity and acceleration limits: peak velocity
    15/8 dq / T, peak acceleration 10 / sqrt(3) dq / T^2 (T = 1 s here)."""
    dq = abs(body["goal"]["position"][0] - body["start"]["position"][0])
    limits = body["limits"]
    return max(15 / 8 * dq / limits["velocity"], math.sqrt(10 / math.sqrt(3) * dq / limits["acceleration"]), 1.0)


@pytest.mark.slow
def test_the_readme_batch_command_runs_as_written_on_a_local_cluster(tmp_path):
    """``planner batch in.jsonl out.jsonl --fields ...`` exactly as the README writes it: a local cluster, one worker
    per core (the default path that raised ImportError on CPU_COUNT)."""
    bodies = readme_bodies()
    write_lines(tmp_path / "in.jsonl", bodies)
    finished = subprocess.run(readme_local_command(), env=ENVIRONMENT, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    assert "done: 20 of 20 items ran" in finished.stderr and "ok 19, error 1" in finished.stderr, finished.stderr
    items = read_output(tmp_path / "out.jsonl")
    assert [item["id"] for item in items] == [f"pick-{k}" for k in range(20)]
    assert items[3]["status"] == "error" and items[3]["error"]["type"] == "invalid_problem", items[3]
    for body, item in zip(bodies, items):
        if item is items[3]:
            continue
        result = item["result"]
        assert set(result) == {"duration", "time_scaling", "limits_check", "peaks"} and result["duration"] == 1.0, item
        dq = body["goal"]["position"][0]
        assert math.isclose(result["peaks"]["velocity"][0]["value"], 15 / 8 * dq, rel_tol=1e-9), item
        factor = quintic_factor(body)
        if factor > 1:
            assert math.isclose(result["time_scaling"]["factor"], factor, rel_tol=1e-9), (factor, item)
    assert math.isclose(items[19]["result"]["time_scaling"]["factor"], 15 / 8 * 2.4 / 2, rel_tol=1e-9)  # the README's 2.25


def example_script(guarded: bool) -> str:
    """The README's Python example as a script of its own, each ``# -> VALUE`` line checked (tests/test_readme.py's
    rule); ``guarded=False``: without its ``if __name__ == "__main__":`` line, the guarded lines dedented."""
    from tests.test_readme import with_checks

    source = readme_python_example()
    if not guarded:
        head, guard, tail = source.partition('if __name__ == "__main__":')
        assert guard, "the README's batch example lost its __main__ guard"
        source = head + textwrap.dedent(tail.split("\n", 1)[1])
    checked = with_checks(source, "the README's batch example")
    assert checked.count("__check_shown(") == 2
    return "from tests.test_readme import check_shown as __check_shown\n" + checked + "print('checked', __check_shown.__name__)\n"


@pytest.mark.slow
@pytest.mark.parametrize("guarded", [True, False], ids=["as_written", "without_the_guard"])
def test_the_readme_python_example_runs_as_a_script_on_the_default_cluster(tmp_path, guarded):
    """``planner.batch(bodies)`` without ``workers=`` (one worker per core) in a script run as ``python script.py``: the
    shown values hold, and the workers never re-import the script, so it runs without the guard too (it used to
    fail with "Nanny failed to start")."""
    script = tmp_path / "example.py"
    script.write_text(example_script(guarded), encoding="utf-8")
    finished = subprocess.run([sys.executable, str(script)], env=ENVIRONMENT, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr[-4000:]
    assert finished.stdout.strip().splitlines()[-1] == "checked check_shown", finished.stdout
    assert "Nanny failed to start" not in finished.stderr and "Traceback" not in finished.stderr, finished.stderr[-4000:]


def write_lines(path, bodies) -> None:
    with open(path, "wb") as handle:
        for body in bodies:
            handle.write(orjson.dumps(body) + b"\n")


@pytest.mark.slow
def test_an_item_that_kills_its_worker_is_isolated_and_every_other_item_planned(tmp_path):
    """``--workers 2 --chunk-size 8``: one URDF body kills every worker that runs it. Its chunk is split until it runs
    alone; it gets an input_crashed_solver error line, the 15 others their results, OUT all 16 lines, exit 0 (it used
    to be KilledWorker: the 8 items of its chunk not_run, exit 1, and --resume sending the same chunk forever)."""
    (tmp_path / "die_on_request.py").write_text(DIE_ON_REQUEST, encoding="utf-8")
    bodies = [tiny_body(index) for index in range(16)]
    urdf = '<robot name="kills-its-worker"><link name="base"/></robot>'
    bodies[5] = {"id": "crasher", "method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "robot": {"urdf": urdf}}
    write_lines(tmp_path / "in.jsonl", bodies)
    environment = {
        **ENVIRONMENT,
        "PYTHONPATH": os.pathsep.join([str(REPOSITORY), str(tmp_path)]),
        "DASK_DISTRIBUTED__WORKER__PRELOAD": '["die_on_request"]',
    }
    arguments = command("in.jsonl", "out.jsonl", "--workers", "2", "--chunk-size", "8", "--fields", "duration", "--no-progress")
    finished = subprocess.run(arguments, env=environment, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert finished.returncode == 0, finished.stderr[-4000:]
    assert "done: 16 of 16 items ran" in finished.stderr and "ok 15, error 1" in finished.stderr, finished.stderr[-4000:]
    assert "input_crashed_solver: 1" in finished.stderr and "not run" not in finished.stderr, finished.stderr[-4000:]
    items = read_output(tmp_path / "out.jsonl")
    assert [item["id"] for item in items] == [*range(1, 6), "crasher", *range(7, 17)]
    crashed = items[5]
    assert crashed["status"] == "error" and crashed["error"]["type"] == "input_crashed_solver", crashed
    assert "the input made the solver process die" in crashed["error"]["message"], crashed
    for index, item in enumerate(items):
        if index != 5:
            assert item["status"] == "ok" and item["result"] == {"duration": planner.plan(tiny_body(index))["duration"]}, item


def test_duplicate_ids_refuse_the_batch_naming_both_lines_before_anything_runs(tmp_path, capsys):
    """The one id rule (planner.batch.IdCheck, as POST /v1/batch): exit 2 naming the lines, nothing planned, OUT
    untouched, also with --resume after a truncated OUT (which used to skip the second "a": 6 lines for 7)."""
    source, target = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    cases = {
        "repeated": ([{"id": "a"}, {}, {}, {"id": "a"}], "line 4 has id 'a', which is also the id of"),
        "an integer id equal to a line number": ([{}, {}, {"id": 1}], "line 3 has id 1, which is also the id of"),
        "a later line's number taken": ([{"id": 3}, {}, {}], "line 3 has no id, so its id is its position 3, which is also the id of"),
        "too long": ([{"id": "x" * 300}], "line 1: id must be at most 256 characters, got 300"),
    }
    for name, (ids, message) in cases.items():
        write_lines(source, [{**tiny_body(index), **extra} for index, extra in enumerate(ids)])
        code, stderr = run_in_process(capsys, command(str(source), str(target), "--workers", "1", "--no-progress"))
        assert code == 2 and f"{source}: {message}" in stderr, (name, stderr)
        assert "256" in message or "must be unique" in stderr, (name, stderr)
        assert not target.exists() or target.stat().st_size == 0, name
    write_lines(source, [{**tiny_body(index), "id": identifier} for index, identifier in enumerate("abcadef")])
    target.write_bytes(b'{"id": "a", "status": "ok", "result": {}}\n{"id": "b", "status": "ok", "result": {}}\n{"id": "c", "st')
    code, stderr = run_in_process(capsys, command(str(source), str(target), "--workers", "1", "--no-progress", "--resume"))
    assert code == 2 and "line 4 has id 'a', which is also the id of" in stderr, stderr
