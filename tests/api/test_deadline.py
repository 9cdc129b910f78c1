"""The hard per-request deadline: solver worker processes killed past it, 503 with the reason, then served again.

A request past its deadline is slow by construction (``tests.slow_app``: the pool's ``sleep`` task asked for far longer
than any deadline here), never a body that is merely heavy today; waits are polled with a bounded timeout, and a request
that needs a fresh worker (its warm-up and first solve take 1-7 s on a loaded 2-core machine) gets a deadline well above that.
"""

from __future__ import annotations

import math
import os
import threading
import time

import pytest
from fastapi.testclient import TestClient

import planner
import planner.caps
import problems
from api.app import create_app
from api.pool import SolverPool, budget_margin_s
from api.routes.plan import runs_in_worker
from api.settings import DEADLINE_BOUND_CAPS, DEADLINE_BOUND_NOTE, QUEUE_PER_WORKER, SERVICE_LIMITS, Settings
from planner.caps import Caps
from planner.errors import RequestDeadlineExceeded, WorkerUnavailable
from tests.api.conftest import wait_until_warm, without_solve_time
from tests.pool_faults import TEST_TASKS
from tests.seeds import SEED_003
from tests.slow_app import LATE_S, LOADED_MACHINE_S, SLEEP_PAST_ANY_DEADLINE_S, SLEEP_ROUTE, create_slow_app, wait_until

DEADLINE_S = 2.0
"""The short deadline: the sleeping request runs past it (by 300x), so the test waits only this long for the 503."""
ROOMY_DEADLINE_S = 30.0
"""A deadline a fresh worker's warm-up plus its first solve (kernels loaded from the cache) meets even on a loaded machine."""
SEED_003_UNIFORM_S = 2.4028


def process_gone(pid: int) -> bool:
    """True when the pid is neither running nor a zombie."""
    try:
        with open(f"/proc/{pid}/status") as status:
            return "\nState:\tZ" in status.read()  # a zombie would show Z; reaped ones have no /proc entry
    except FileNotFoundError:
        return True


def serves_seed_003(client: TestClient) -> None:
    """A real min-time request answers seed 003's uniform duration (2.4028 s)."""
    answer = client.post("/v1/min-time", json={**SEED_003, "methods": ["uniform_scaling"]})
    assert answer.status_code == 200, answer.text
    assert answer.json()["methods"]["uniform_scaling"]["duration"] == pytest.approx(SEED_003_UNIFORM_S, abs=1e-4)


@pytest.fixture(scope="module")
def short_deadline_client():
    settings = Settings(request_deadline_s=DEADLINE_S, solver_workers=1)
    with TestClient(create_slow_app(settings), raise_server_exceptions=False) as test_client:
        wait_until_warm(test_client)
        yield test_client


@pytest.fixture(scope="module")
def roomy_deadline_client():
    settings = Settings(request_deadline_s=ROOMY_DEADLINE_S, solver_workers=1)
    with TestClient(create_slow_app(settings), raise_server_exceptions=False) as test_client:
        wait_until_warm(test_client)
        yield test_client


def test_a_request_past_the_deadline_gets_503_and_the_next_one_is_served(short_deadline_client):
    """A task that sleeps 600 s under a 2 s deadline: 503 with the reason between 2 s and 2 s + LATE_S, its worker
    killed and reaped; the replacement then serves the next request (the same route, a 0 s sleep)."""
    client = short_deadline_client
    pool = client.app.state.solver_pool
    assert wait_until(lambda: pool.status()["alive"] == 1)
    (before,) = pool.pids()
    killed = pool.killed
    started = time.monotonic()
    response = client.post(SLEEP_ROUTE, params={"seconds": SLEEP_PAST_ANY_DEADLINE_S})
    elapsed = time.monotonic() - started
    assert response.status_code == 503, response.text
    assert response.headers["retry-after"] == "1"
    (error,) = response.json()["detail"]
    assert error["type"] == "request_deadline"
    assert error["msg"].startswith(f"the computation ran past the request deadline of {DEADLINE_S:g} s (PLANNER_REQUEST_DEADLINE_S)")
    assert DEADLINE_S <= elapsed < DEADLINE_S + LATE_S
    assert pool.killed == killed + 1
    assert wait_until(lambda: process_gone(before), timeout_s=10)

    assert wait_until(lambda: pool.status()["alive"] == 1 and before not in pool.pids())  # the replacement is warm
    answer = client.post(SLEEP_ROUTE, params={"seconds": 0})
    assert answer.status_code == 200, answer.text
    assert answer.json() == {"slept_s": 0.0}
    (after,) = pool.pids()
    assert after != before and pool.killed == killed + 1


def test_a_worker_that_dies_is_replaced(roomy_deadline_client):
    """The idle slot notices the death by itself and warms a replacement; a request arriving meanwhile waits
    for it (within its deadline) instead of failing."""
    client = roomy_deadline_client
    pool = client.app.state.solver_pool
    assert wait_until(lambda: pool.status()["alive"] == 1)
    (victim,) = pool.pids()
    os.kill(victim, 9)
    serves_seed_003(client)  # sent at once: it waits for the replacement
    assert process_gone(victim) and victim not in pool.pids()

    (second,) = pool.pids()
    os.kill(second, 9)
    # no request is sent: the replacement must come from the pool itself
    assert wait_until(lambda: bool(pool.pids()) and second not in pool.pids() and pool.status()["alive"] == 1)
    assert process_gone(second)


def test_a_wall_time_cap_above_the_deadline_returns_the_best_answer_by_the_deadline():
    """Issue 12, defect 13: a 1,000-knot body asking for more optimization time than the request has gets the
    best durations found by the deadline (200), not a 503; the cap in force is listed below the deadline.

    The optimization needs far longer than the deadline by construction (2,000 Nelder-Mead iterations over 999
    durations: ~15 s for ~950 on this machine), so it is the budget that stops it (its note says so); the worker is
    warmed by a first request, so the budget is not spent loading the kernels."""
    deadline_s = 6.0
    knots = 1_000
    body = {
        "method": "cubic_spline",
        "times": list(range(knots)),
        "positions": [10.0 * math.sin(0.37 * k) for k in range(knots)],
        "limits": {"velocity": 8, "acceleration": 30},
        "methods": ["uniform_scaling", "optimized_durations"],
        "optimized_durations": {"max_wall_time_s": planner.caps.CAPS.max_optimized_durations_wall_time_s, "max_iterations": 2000},
    }
    settings = Settings(request_deadline_s=deadline_s, solver_workers=1)
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        wait_until_warm(client)
        serves_seed_003(client)  # the worker's first solve loads the compiled kernels: not on the timed request
        started = time.monotonic()
        response = client.post("/v1/min-time", json=body)
        elapsed = time.monotonic() - started
        limits = {row["name"]: row["value"] for row in client.get("/v1/limits").json()}
    assert response.status_code == 200, response.text  # answered by the deadline: past it the worker is killed (503)
    assert elapsed < deadline_s + LATE_S
    methods = response.json()["methods"]
    assert methods["optimized_durations"]["status"] == "ok", methods["optimized_durations"]
    assert any(note.startswith("stopped at the wall-time cap") for note in methods["optimized_durations"]["notes"]), methods["optimized_durations"]
    assert methods["optimized_durations"]["duration"] <= methods["uniform_scaling"]["duration"] * (1 + 1e-9)  # never worse than where it starts
    assert methods["optimized_durations"]["max_limit_ratio"] <= 1 + 1e-9
    assert limits["max_optimized_durations_wall_time_s"] == pytest.approx(deadline_s - budget_margin_s(deadline_s))


def test_wall_time_caps_are_clamped_below_the_deadline():
    settings = Settings(request_deadline_s=10.0)
    caps, notes = settings.effective_caps(Caps(max_optimized_durations_wall_time_s=30.0))
    assert caps.max_optimized_durations_wall_time_s == pytest.approx(10.0 - budget_margin_s(10.0)) == pytest.approx(8.0)
    assert notes == [
        "PLANNER_MAX_OPTIMIZED_DURATIONS_WALL_TIME_S=30 is not below the request deadline of 10 s (PLANNER_REQUEST_DEADLINE_S): 8 s is in force"
    ]
    kept, none = settings.effective_caps(Caps(max_optimized_durations_wall_time_s=5.0))
    assert kept.max_optimized_durations_wall_time_s == 5.0 and none == []


def test_large_plans_and_limit_qps_run_in_the_worker_with_the_same_numbers(client):
    large = {"method": "cubic_spline", "times": list(range(6_000)), "positions": [k % 7 for k in range(6_000)], "samples": 11}
    qp = {"method": "via_points", "times": [0, 1, 2, 3], "positions": [0, 5, 2, 8], "limits": {"velocity": 12}, "enforce_limits": True}
    for body in (large, qp):
        assert runs_in_worker(planner.parse_problem(body), client.app.state.settings)
        served = client.post("/v1/plan", json=body).json()
        local = planner.plan(body)
        assert served["segments"][-1]["coefficients"][0] == pytest.approx(local["segments"][-1]["coefficients"][0], abs=1e-9)
        assert served["peaks"] == local["peaks"]


def test_pool_answers_busy_when_no_worker_frees_up_in_time():
    """A request that finds the only worker held (by a task sleeping 600 s under a 6 s deadline) waits its own 0.5 s
    deadline for it, then gets WorkerUnavailable; the holder is killed at its deadline; a replacement serves next."""
    pool = SolverPool(1, deadline_s=0.5, tasks=TEST_TASKS)
    try:
        pool.start()
        assert wait_until(lambda: pool.status()["alive"] == 1)
        outcome = []

        def occupy() -> None:  # holds the only worker far past the second request's own 0.5 s deadline
            try:
                pool.run("sleep", SLEEP_PAST_ANY_DEADLINE_S, deadline_s=6.0)
            except RequestDeadlineExceeded as error:
                outcome.append(error.kind)

        occupied = threading.Thread(target=occupy)
        occupied.start()
        assert wait_until(lambda: pool.status()["busy"] == 1, timeout_s=5)  # polled, not a fixed sleep: the worker is taken
        started = time.monotonic()
        with pytest.raises(WorkerUnavailable, match="all 1 solver workers stayed busy for the whole request deadline of 0.5 s"):
            pool.run("sleep", 0.0)
        assert 0.5 <= time.monotonic() - started
        occupied.join(timeout=6.0 + LATE_S + LOADED_MACHINE_S)
        assert outcome == ["request_deadline"]
        assert pool.run("sleep", 0.01, deadline_s=ROOMY_DEADLINE_S) == 0.01
    finally:
        pool.close()
    assert pool.pids() == []


def test_pool_retires_a_worker_after_max_tasks():
    pool = SolverPool(1, deadline_s=ROOMY_DEADLINE_S, max_tasks=2, tasks=TEST_TASKS)  # the third task waits for a fresh worker's warm-up
    try:
        pool.start()
        (first,) = pool.pids()
        assert [pool.run("sleep", 0.0) for _ in range(3)] == [0.0, 0.0, 0.0]
        assert pool.pids() != [first]
    finally:
        pool.close()


def test_limits_are_listed_with_their_variables(client):
    limits = {row["name"]: row for row in client.get("/v1/limits").json()}
    assert limits["request_deadline_s"] == {
        "name": "request_deadline_s",
        "env": "PLANNER_REQUEST_DEADLINE_S",
        "value": 20.0,
        "description": limits["request_deadline_s"]["description"],
    }
    assert limits["max_knots"]["value"] == 100_000 and limits["max_toppra_gridpoints"]["value"] == 20_000
    assert limits["max_body_bytes"]["value"] == 32 * 1024 * 1024
    description = client.get("/openapi.json").json()["info"]["description"]
    from api.app import _env_name, _shown

    assert f"| {_env_name('PLANNER_MAX_SAMPLE_VALUES')} | {_shown(2000000)} |" in description
    assert f"| {_env_name('PLANNER_REQUEST_DEADLINE_S')} | {_shown(20.0)} |" in description


def test_every_limit_is_described_by_its_field():
    """The table's descriptions are the fields' ``Field(description=...)``: none is missing, none is written twice."""
    rows = Settings().limits()
    assert [row["name"] for row in rows] == [*SERVICE_LIMITS, *Caps.model_fields]
    for row in rows:
        field = (Settings.model_fields | Caps.model_fields)[row["name"]]
        assert row["env"] == "PLANNER_" + row["name"].upper() and field.description
        note = DEADLINE_BOUND_NOTE if row["name"] in DEADLINE_BOUND_CAPS else ""
        assert row["description"] == field.description + note, row


def test_deadline_settings_from_the_environment(monkeypatch):
    monkeypatch.setenv("PLANNER_REQUEST_DEADLINE_S", "2.5")
    monkeypatch.setenv("PLANNER_SOLVER_WORKERS", "3")
    monkeypatch.setenv("PLANNER_CORS_ORIGINS", "http://a.example")
    settings = Settings()
    assert (settings.request_deadline_s, settings.solver_workers, settings.cors_origin_list) == (2.5, 3, ["http://a.example"])
    assert settings.solver_queue_size == 3 * QUEUE_PER_WORKER  # -1 (the default): 8 per solver worker
    assert Settings(solver_workers=1).solver_workers == 1  # an argument overrides the environment
    monkeypatch.setenv("PLANNER_QP_MAX_WALL_TIME_S", "1.5")
    monkeypatch.setenv("PLANNER_MAX_KNOTS", " 2000 ")
    assert (Caps().qp_max_wall_time_s, Caps().max_knots) == (1.5, 2000)


@pytest.mark.parametrize(
    ("variable", "raw", "message"),
    [
        ("PLANNER_WARM_UP", "Off", None),
        ("PLANNER_WARM_UP", "maybe", "PLANNER_WARM_UP: expected a boolean (1/0, true/false, yes/no, on/off), got 'maybe'"),
        ("PLANNER_REQUEST_DEADLINE_S", "0", "PLANNER_REQUEST_DEADLINE_S must be > 0, got '0'"),
        ("PLANNER_REQUEST_DEADLINE_S", "nan", "PLANNER_REQUEST_DEADLINE_S must be > 0, got 'nan'"),
        ("PLANNER_SOLVER_QUEUE_SIZE", "-2", "PLANNER_SOLVER_QUEUE_SIZE must be >= -1, got '-2'"),
        ("PLANNER_SOLVER_WORKER_NICE", "20", "PLANNER_SOLVER_WORKER_NICE must be <= 19, got '20'"),
        ("PLANNER_MAX_HEADER_BYTES", "512", "PLANNER_MAX_HEADER_BYTES must be >= 1024, got '512'"),
        (
            "PLANNER_MAX_BODY_BYTES",
            "lots",
            "PLANNER_MAX_BODY_BYTES: input should be a valid integer, unable to parse string as an integer, got 'lots'",
        ),
    ],
)
def test_a_bad_setting_names_its_variable_and_its_rule(monkeypatch, variable, raw, message):
    monkeypatch.setenv(variable, raw)
    if message is None:
        assert Settings().warm_up is False
        return
    with pytest.raises(ValueError) as error:
        Settings()
    assert str(error.value) == message


def test_a_bad_cap_names_its_variable(monkeypatch):
    monkeypatch.setenv("PLANNER_MAX_JOINTS", "sixty-four")
    with pytest.raises(ValueError, match="^PLANNER_MAX_JOINTS: input should be a valid integer"):
        Caps()


def test_the_routes_take_settings_and_pool_from_their_dependencies():
    """``app.dependency_overrides`` replaces what the routes use: with every plan sent to the workers (settings)
    and a pool that is shut (pool), seed 000 gets the pool's 503; without the overrides it is solved in process."""
    from api.deps import get_pool, get_settings

    seed_000 = problems.get("seed-000-four-three-four")["body"]
    shut = SolverPool(1, deadline_s=DEADLINE_S)
    shut.close()
    app = create_app(Settings(solver_workers=2, warm_up=False))  # its own pool: 2 workers, never started here
    with TestClient(app, raise_server_exceptions=False) as client:
        app.dependency_overrides[get_settings] = lambda: Settings(inprocess_max_knots_x_joints=0, max_body_bytes=1234)
        app.dependency_overrides[get_pool] = lambda: shut
        limits = {row["name"]: row["value"] for row in client.get("/v1/limits").json()}
        refused = client.post("/v1/plan", json=seed_000)
        health = client.get("/healthz").json()
        app.dependency_overrides.clear()
        served = client.post("/v1/plan", json=seed_000)
    assert (limits["inprocess_max_knots_x_joints"], limits["max_body_bytes"]) == (0, 1234)
    assert refused.status_code == 503 and refused.json()["detail"][0]["msg"].startswith("the service is shutting down")
    assert health["solver_workers"]["size"] == 1 and health["solver_workers"]["alive"] == 0  # the override's, not the app's 2
    assert served.status_code == 200
    assert without_solve_time(served.json()) == without_solve_time(planner.plan(seed_000))


def test_workers_start_from_a_script_without_a_file():
    """Workers never re-run the parent's __main__: the app works from `python -` (stdin), a REPL or a notebook."""
    import subprocess
    import sys

    script = (
        "from fastapi.testclient import TestClient\n"
        "from api.app import create_app\n"
        "from api.settings import Settings\n"
        "import time\n"
        f"with TestClient(create_app(Settings(solver_workers=1, request_deadline_s={ROOMY_DEADLINE_S}))) as client:\n"
        f"    until = time.monotonic() + {LOADED_MACHINE_S}\n"
        "    while client.get('/healthz').status_code != 200 and time.monotonic() < until:  # the warm-up runs in the background\n"
        "        time.sleep(0.1)\n"
        "    r = client.post('/v1/plot?format=svg', json={'method': 'quintic', 'times': [0, 1], 'start': {'position': 0}, 'goal': {'position': 1}})\n"
        "    print(r.status_code, r.content[:5])\n"
    )
    done = subprocess.run(
        [sys.executable, "-"],
        input=script,
        capture_output=True,
        text=True,
        timeout=4 * LOADED_MACHINE_S,
        cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))),
    )
    assert done.stdout.strip() == "200 b'<?xml'", done.stderr[-2000:]
