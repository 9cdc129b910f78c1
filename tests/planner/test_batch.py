"""planner.batch on a real cluster: a ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1.

Every item is compared with the library call on the same body in this process (``planner.plan`` and its
typed errors), order and ids are checked item by item, and one worker process is killed by its PID in
the middle of a batch.
"""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import orjson
import pytest

import planner
import problems
from planner.batch import ChunkOutput, IdCheck, check_request, run_chunk
from planner.batch.answers import plan_response
from planner.contract import RESPONSE_KEYS, SAMPLED_KEYS
from planner.errors import InvalidProblem, KindUnavailable, PlannerError
from planner.formats import orjson_default
from planner.kinds import KINDS, Kind, Status, batchable_kinds
from planner.min_time import min_time
from planner.task import task_plan_response

distributed = pytest.importorskip("distributed")

REPOSITORY = Path(__file__).resolve().parents[2]
WORKED_PLANS = {name: p["body"] for name, p in problems.all_problems().items() if p["endpoint"] == "/v1/plan"}
SUMMARY_FIELDS = ["duration", "time_scaling", "limits_check", "peaks"]


@pytest.fixture(scope="module")
def cluster(dask_cluster):
    """The session's two-worker cluster (tests/conftest.py), shared with tests/planner/test_batch_cli.py."""
    return dask_cluster


@pytest.fixture(scope="module")
def client(cluster):
    with distributed.Client(cluster.address, timeout=30) as connected:
        yield connected


def json_of(value):
    """A response as it reads back from JSON (tuples and numpy arrays as lists, the same floats), as a worker writes it."""
    return orjson.loads(orjson.dumps(value, default=orjson_default, option=orjson.OPT_SERIALIZE_NUMPY))


def comparable(result: dict) -> dict:
    """A plan response without its one measured number (the solver's wall time); every other value must match."""
    if isinstance(result.get("solver"), dict):
        result = {**result, "solver": {k: v for k, v in result["solver"].items() if k != "solve_time_s"}}
    return result


def reference(body) -> dict:
    """What an item of ``body`` must hold: {"status": "ok", "result": planner.plan(body)} or its typed error."""
    try:
        return {"status": "ok", "result": json_of(planner.plan(copy.deepcopy(body)))}
    except PlannerError as error:
        return {"status": "error", "type": error.kind, "message": error.message}


def random_body(rng: np.random.Generator) -> dict:
    """A random cubic spline (1-3 joints, 2-6 knots) or a rest-to-rest quintic, with limits half the time."""
    dof = int(rng.integers(1, 4))
    if rng.random() < 0.5:
        knots = int(rng.integers(2, 7))
        times = np.cumsum(rng.uniform(0.2, 2.0, knots)) - 0.2
        body = {"method": "cubic_spline", "times": times.tolist(), "positions": rng.uniform(-2, 2, (knots, dof)).tolist()}
    else:
        body = {
            "method": "quintic",
            "times": [0.0, float(rng.uniform(0.5, 3.0))],
            "start": {"position": rng.uniform(-2, 2, dof).tolist()},
            "goal": {"position": rng.uniform(-2, 2, dof).tolist()},
        }
    body["samples"] = int(rng.integers(2, 12))
    if rng.random() < 0.5:
        body["limits"] = {"velocity": float(rng.uniform(0.5, 5)), "acceleration": float(rng.uniform(1, 20))}
    return body


def invalid_body(rng: np.random.Generator, index: int):
    """One of several bad items: a broken body (typed InvalidProblem from the library), or no body at all."""
    good = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0]}
    choices = [
        {**good, "times": [0, 2, 1]},  # times not increasing
        {**good, "positions": [0, 1]},  # count mismatch
        {**good, "method": "spline_of_dreams"},
        {**good, "limits": {"velocity": -1}},
        {"times": [0, 1]},  # no method
        {**good, "positions": [0, "one", 0]},  # not a number
        [1, 2, 3],  # not an object
        {**good, "positions": [0, 1, 0, 2]},  # one position too many (a bad id refuses the whole batch: see below)
    ]
    return copy.deepcopy(choices[index % len(choices)])


def mixed_bodies(count: int, seed: int = 17):
    """(bodies, expected ids): worked problems (~10%), random splines and quintics, 5% invalid; every third body
    carries an ``id`` of its own (strings and integers)."""
    rng = np.random.default_rng(seed)
    worked = list(WORKED_PLANS.values())
    bodies, ids = [], []
    for index in range(count):
        draw = rng.random()
        if draw < 0.05:
            body = invalid_body(rng, index)
        elif draw < 0.15:
            body = copy.deepcopy(worked[int(rng.integers(len(worked)))])
        else:
            body = random_body(rng)
        identifier = index
        if isinstance(body, dict) and "id" not in body and index % 3 == 0:
            identifier = f"item-{index}" if index % 2 else 10_000_000 + index
            body["id"] = identifier
        bodies.append(body)
        ids.append(identifier)
    return bodies, ids


def expected_item(body, identifier, cache: dict) -> dict:
    if not isinstance(body, dict):
        return {"status": "error", "type": "invalid_problem"}
    rest = {key: value for key, value in body.items() if key != "id"}
    key = orjson.dumps(rest, option=orjson.OPT_SORT_KEYS)
    if key not in cache:
        cache[key] = reference(rest)
    return cache[key]


def check_items(items: list[dict], bodies: list, ids: list, fields=None) -> dict:
    """Every item against its reference; the counts by status."""
    assert [item["id"] for item in items] == ids, "order, or an item lost or duplicated"
    cache: dict = {}
    counts = {"ok": 0, "error": 0}
    for item, body, identifier in zip(items, bodies, ids):
        expected = expected_item(body, identifier, cache)
        assert item["status"] == expected["status"], (identifier, item)
        counts[item["status"]] += 1
        if expected["status"] == "ok":
            result = expected["result"]
            if fields is not None:
                result = {name: result[name] for name in fields if name in result}
            assert comparable(item["result"]) == comparable(result), identifier
        else:
            error = item["error"]
            assert error["type"] == expected["type"], (identifier, error)
            assert error["message"] and error["errors"], error
            if "message" in expected:
                assert error["message"] == expected["message"], identifier
            if "loc" in expected:
                assert error["errors"][0]["loc"] == expected["loc"], error
    return counts


def test_five_thousand_mixed_bodies_equal_the_library_item_by_item(client):
    bodies, ids = mixed_bodies(5000)
    items = list(planner.batch(iter(bodies), client=client))
    counts = check_items(items, bodies, ids)
    assert counts["error"] >= 200 and counts["ok"] >= 4500, counts  # ~5% invalid, and nothing else failed


def test_fields_without_samples_keep_only_those_keys(client):
    """Fields without ``samples`` are built alone and never sample the trajectory: the same values, the same errors."""
    fields = [key for key in RESPONSE_KEYS if key not in SAMPLED_KEYS]
    bodies, ids = mixed_bodies(600, seed=3)
    bodies += [copy.deepcopy(body) for body in WORKED_PLANS.values()]  # robots, position bounds: every worked plan once
    bodies.append(
        {"method": "cubic_spline", "times": [0, 1.0003, 2.0047], "positions": [0, 1, 0], "sample_period": 0.01, "duration_rounding": "up_to_period"}
    )
    ids += list(range(600, len(bodies)))
    items = list(planner.batch(bodies, client=cluster_address(client), chunk_size=37, fields=fields))
    check_items(items, bodies, ids, fields=fields)
    ok = [item["result"] for item in items if item["status"] == "ok"]
    assert all(set(SUMMARY_FIELDS) <= set(result) <= set(fields) for result in ok)
    assert any("position_extremes" in result for result in ok) and any("duration_rounding" in result for result in ok)


def cluster_address(client) -> str:
    return client.scheduler.address


def test_min_time_and_task_plan_kinds(client):
    body = {**problems.body("min-time-seed-001"), "methods": ["uniform_scaling", "toppra"]}
    (item,) = planner.batch([body], client=client, kind="min-time", fields=["planned_duration", "baseline", "methods", "fastest"])
    assert item["status"] == "ok", item
    local = json_of(min_time(copy.deepcopy(body)))
    assert item["result"]["planned_duration"] == local["planned_duration"]
    assert item["result"]["baseline"] == local["baseline"]
    assert item["result"]["fastest"] == local["fastest"]
    for name in body["methods"]:  # the same numbers; only the solve times differ between runs
        remote, here = item["result"]["methods"][name], local["methods"][name]
        assert {k: v for k, v in remote.items() if k != "solve_time_s"} == {k: v for k, v in here.items() if k != "solve_time_s"}

    task_body = problems.body("seed-002-rpr-task-line")
    bad_task = {**task_body, "robot": "no-such-robot"}
    first, second = planner.batch([task_body, bad_task], client=client, kind="task-plan", fields=["duration", "task_error", "limits_check"])
    local = json_of(task_plan_response(copy.deepcopy(task_body)))
    assert first["status"] == "ok" and first["result"] == {k: local[k] for k in ("duration", "task_error", "limits_check")}
    assert second["status"] == "error" and second["error"]["type"] == "invalid_problem", second


def test_a_worker_killed_by_pid_mid_batch_loses_no_item(client, cluster):
    rng = np.random.default_rng(5)
    bodies = [random_body(rng) for _ in range(3000)]
    ids = list(range(len(bodies)))
    before = cluster.worker_pids(client)
    assert len(before) == 2
    victim = next(iter(before.values()))
    items = []
    for item in planner.batch(bodies, client=client, chunk_size=40, fields=SUMMARY_FIELDS):
        items.append(item)
        if len(items) == 400:  # chunks are queued on both workers: the victim holds some of them
            os.kill(victim, signal.SIGKILL)
    check_items(items, bodies, ids, fields=SUMMARY_FIELDS)
    assert all(item["status"] == "ok" for item in items), "a rescheduled chunk must run, not come back not_run"
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)
    client.wait_for_workers(2, timeout=60)  # the nanny restarted the worker process: a new PID
    after = cluster.worker_pids(client)
    assert victim not in after.values() and len(after) == 2, (before, after)
    assert f"Worker process {victim} was killed by signal 9" in cluster.logs()  # the nanny saw its worker die


def test_bad_kind_fields_and_chunk_size_are_typed_errors_before_anything_runs():
    with pytest.raises(KindUnavailable) as raised:
        planner.batch([], kind="plot")
    assert raised.value.errors[0]["loc"] == ("kind",) and "'plan', 'min-time', 'task-plan'" in raised.value.message
    with pytest.raises(InvalidProblem) as raised:
        planner.batch([], fields=["duration", "sampels"])
    assert raised.value.errors[0]["loc"] == ("fields",) and "'sampels'" in raised.value.message
    with pytest.raises(InvalidProblem, match="non-empty"):
        check_request("plan", [])
    with pytest.raises(InvalidProblem, match="chunk_size"):
        planner.batch([], chunk_size=0)
    assert check_request("min-time", "fastest, baseline,fastest") == ("fastest", "baseline")
    assert check_request("task-plan", None) is None


def test_response_keys_cover_every_worked_problem():
    """fields may name every top-level key the worked problems' responses have (planner.kinds.KINDS' response_keys)."""
    for problem in problems.all_problems().values():
        if problem["endpoint"] == "/v1/plan":
            keys = set(planner.plan(problem["body"]))
        elif problem["endpoint"] == "/v1/min-time":
            keys = set(min_time(problem["body"]))
        else:
            continue  # task plans: the Panda ones take seconds; seed-002's keys are checked below
        allowed = KINDS[Kind(problem["endpoint"].removeprefix("/v1/"))].response_keys
        assert keys <= allowed, (problem["name"], keys - allowed)
    assert set(task_plan_response(problems.body("seed-002-rpr-task-line"))) <= KINDS[Kind.TASK_PLAN].response_keys


def test_run_chunk_in_process_lines_and_statuses():
    """The chunk call the service runs on its own solver pool: JSON lines in order, counts, a deadline."""
    body = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0], "limits": {"velocity": 1}}
    items = [(0, body), (1, b'{"id": "b", "method": "cubic_spline", "times": [0, 1], "positions": [0, 2]}'), (2, b"{not json"), (3, {"method": "x"})]
    output = run_chunk("plan", ("duration", "time_scaling"), items)
    assert isinstance(output, ChunkOutput) and output.count == 4 and output.statuses == {"ok": 2, "error": 2}
    lines = [orjson.loads(line) for line in output.lines.splitlines()]
    assert [line["id"] for line in lines] == [0, "b", 2, 3]
    assert lines[0]["result"] == {k: json_of(planner.plan(body))[k] for k in ("duration", "time_scaling")}
    assert lines[1]["result"] == {"duration": 1.0, "time_scaling": None}
    assert lines[2]["error"]["type"] == "invalid_json" and lines[3]["error"]["type"] == "invalid_problem"
    assert output.nbytes == len(output.lines) and output.error_types == {"invalid_json": 1, "invalid_problem": 1}
    late = run_chunk("plan", None, items[:2], deadline=time.time() - 1)
    assert [orjson.loads(line)["error"]["type"] for line in late.lines.splitlines()] == ["not_run", "not_run"]


def test_workers_run_one_blas_thread(client):
    from planner.batch import prepare_process

    reported = client.run(prepare_process)
    assert len(reported) == 2
    for threads in reported.values():
        assert threads and all(count == 1 for count in threads.values()), threads


def test_bad_or_repeated_ids_refuse_a_list_before_anything_runs():
    """The one id rule (IdCheck, as ``planner batch`` and POST /v1/batch): no cluster is started for a refused list."""
    spline = {"method": "cubic_spline", "times": [0, 1], "positions": [0, 1]}
    with pytest.raises(InvalidProblem) as raised:
        planner.batch([{**spline, "id": "a"}, spline, {**spline, "id": "a"}], client="tcp://127.0.0.1:9")
    assert raised.value.errors[0]["loc"] == ("bodies", 2, "id") and raised.value.errors[0]["type"] == "duplicate_id"
    assert "bodies[2] has id 'a', which is also the id of bodies[0]" in raised.value.message
    with pytest.raises(InvalidProblem, match=r"bodies\[1\] has id 0, which is also the id of bodies\[0\]"):
        planner.batch([spline, {**spline, "id": 0}], client="tcp://127.0.0.1:9")  # bodies[0] has no id: its id is 0
    with pytest.raises(InvalidProblem, match="id must be a string or an integer, got dict"):
        planner.batch([{**spline, "id": {"nested": True}}], client="tcp://127.0.0.1:9")
    with pytest.raises(InvalidProblem, match="at most 256 characters, got 300"):
        planner.batch([orjson.dumps({**spline, "id": "x" * 300})], client="tcp://127.0.0.1:9")  # JSON text: the same rule


def test_id_check_rule_by_rule():
    ids = IdCheck(1, lambda number: f"line {number}")
    assert ids.problem(1, b'{"id": "a"}') is None and ids.problem(2, b"{}") is None and ids.problem(3, b"{not json") is None
    ids.skip(4)  # a blank line: position 4 is nobody's id
    assert ids.problem(5, {"id": 4}) is None and ids.problem(6, {"id": "2"}) is None  # "2" is not 2
    assert "also the id of line 2" in ids.problem(7, {"id": 2})
    assert "also the id of line 1" in ids.problem(8, '{"id": "a"}')
    assert ids.problem(9, {"id": 12}) is None
    assert "its position 12, which is also the id of line 9" in ids.problem(12, {})  # lines 10, 11 skipped by the caller
    assert ids.problem(13, {"id": 10}) is None  # line 10 was never given: not a default id
    assert "64-bit integer" in ids.problem(14, {"id": 2**63}) and "got bool" in ids.problem(15, {"id": True})


def test_a_lazily_read_input_is_refused_at_its_first_repeated_id(client):
    spline = {"method": "cubic_spline", "times": [0, 1], "positions": [0, 1]}
    items = planner.batch(iter([{**spline, "id": "a"}, {**spline, "id": "a"}]), client=client)
    with pytest.raises(InvalidProblem, match=r"bodies\[1\] has id 'a', which is also the id of bodies\[0\]"):
        list(items)


def test_planner_batch_is_the_package_and_the_call():
    """``import planner`` loads no batch module; ``planner.batch`` then is the package (its modules importable by any
    spelling) and, called, runs ``batch`` (here: the kind check, before any cluster)."""
    code = (
        "import sys\nimport planner\n"
        "print(sorted(name for name in sys.modules if name.startswith('planner.batch')))\n"
        "import planner.batch.files as files\n"
        "from planner.errors import KindUnavailable\n"
        "try:\n    planner.batch([], kind='plot')\nexcept KindUnavailable as error:\n    print(error.message)\n"
        "print(planner.batch.run_file is files.run_file, planner.batch.batch.__module__)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPOSITORY)
    assert done.returncode == 0, done.stderr[-3000:]
    loaded, message, names = done.stdout.splitlines()
    assert loaded == "[]"
    assert message == "kind must be one of 'plan', 'min-time', 'task-plan', got 'plot'"
    assert names == "True planner.batch"


def test_the_kind_and_fields_checks_read_the_registry():
    """Every key of a batchable kind's record is a valid field of that kind and no other key is; a kind without a
    batchable record (plot) is refused, and run_chunk answers each of its items with that error."""
    for kind in batchable_kinds():
        keys = sorted(KINDS[kind].response_keys)
        assert check_request(kind, keys) == tuple(keys)
        others = sorted(set().union(*(record.response_keys for record in KINDS.values())) - KINDS[kind].response_keys)
        for name in others:
            with pytest.raises(InvalidProblem, match=f"'{name}' is not a key of a {kind} response"):
                check_request(kind, [name])
    with pytest.raises(KindUnavailable):
        check_request(Kind.PLOT, None)
    output = run_chunk(Kind.PLOT, None, [(0, {"method": "cubic_spline"}), (1, b'{"id": "x"}')])
    assert output.statuses == {Status.ERROR: 2} and output.error_types == {"kind_unavailable": 2}
    assert [orjson.loads(line)["id"] for line in output.lines.splitlines()] == [0, 1]  # refused before a body is read


def test_the_plan_answer_builds_the_fields_asked_with_the_numbers_of_planner_plan():
    """The plan kind's answer (planner.contract.response for the fields asked; with a robot, task_space from
    planner.task.forward) against planner.plan's whole response, key by key."""
    body = {"method": "four_three_four", "times": [0, 2, 4, 6], "positions": [[0, 0, 0], [0, 0, 0], [1, 0.9, 1], [1, 0.9, 1]]}
    for robot in (None, "rpr-planar"):
        case = body if robot is None else {**body, "robot": robot}
        whole = comparable(json_of(planner.plan(copy.deepcopy(case))))
        assert ("task_space" in whole) == (robot is not None)
        for fields in (("limits_check", "duration"), ("samples", "peaks"), ("task_space", "breaks"), None):
            answer = comparable(json_of(plan_response(copy.deepcopy(case), fields)))
            expected = whole if fields is None else {key: whole[key] for key in fields if key in whole}
            assert answer == expected, (robot, fields)  # (run_chunk puts the keys in the order asked)
