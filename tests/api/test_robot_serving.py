"""Robots in the service (issue 23): untrusted URDF text never reaches native code in the server process, a robot is
built once per process per content (in a solver worker), a worker death that follows the input is that input's 422,
and the in-process cost rule counts the robot's per-sample work."""

from __future__ import annotations

import asyncio
import concurrent.futures
import math

import httpx
import pinocchio
import pytest

import planner
from api.errors import planner_error_status
from api.routes.batch import isolating_crashes
from api.routes.plan import runs_in_worker
from api.settings import Settings
from planner.batch import run_chunk
from planner.errors import InputCrashedSolver
from planner.robots import robot_cache_info, urdf_builds_deferred
from tests.live_server import running_server
from tests.planner.robots.test_catalogue import TWO_LINK_URDF

URDF = {"urdf": TWO_LINK_URDF, "tip": "hand"}
QUINTIC = {"method": "quintic", "times": [0, 1], "start": {"position": [0, 0]}, "goal": {"position": [1, 1]}, "samples": 5}
DH_TWO_JOINTS = {"dh": {"joints": [{"type": "revolute", "a": 1.0}, {"type": "revolute", "a": 0.8}]}}


def chained_urdf(links: int) -> str:
    """A URDF of ``links`` links a0 ... a{links-1} chained by fixed joints, one revolute joint first (tip: the last link)."""
    parts = ['<robot name="chain">', *(f'<link name="a{i}"/>' for i in range(links))]
    parts.append(
        '<joint name="j0" type="revolute"><parent link="a0"/><child link="a1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    parts += [f'<joint name="f{i}" type="fixed"><parent link="a{i}"/><child link="a{i + 1}"/></joint>' for i in range(1, links - 1)]
    return "".join(parts) + "</robot>"


@pytest.fixture
def counted_urdf_parser(monkeypatch):
    """Counts calls of Pinocchio's URDF parser in this (the server's) process: the solver workers are other processes."""
    calls = []
    real = pinocchio.buildModelFromXML

    def counting(*args, **kwargs):
        calls.append(len(args[0]) if args else 0)
        return real(*args, **kwargs)

    monkeypatch.setattr(pinocchio, "buildModelFromXML", counting)
    return calls


def test_urdf_bodies_are_answered_without_the_server_process_parsing_them(client, counted_urdf_parser):
    """plan (JSON and CSV), min-time and plot with a URDF robot: right answers, and no URDF build in this process."""
    before = robot_cache_info()["urdf_builds"]
    answer = client.post("/v1/plan", json={**QUINTIC, "robot": URDF})
    assert answer.status_code == 200, answer.text
    plan = answer.json()
    assert plan["limits_check"]["sources"] == {"velocity": "robot", "position": "robot"}  # the URDF's <limit> tags
    hand = plan["task_space"]["position"][-1]  # q = (1, 1): 0.4 (cos 1, sin 1) + 0.3 (cos 2, sin 2)
    assert hand[:2] == pytest.approx([0.4 * math.cos(1) + 0.3 * math.cos(2), 0.4 * math.sin(1) + 0.3 * math.sin(2)], abs=1e-12)
    csv = client.post("/v1/plan?format=csv", json={**QUINTIC, "robot": URDF})
    assert csv.status_code == 200 and csv.text.splitlines()[0].startswith("time")
    assert len(csv.text.splitlines()) == 1 + QUINTIC["samples"]
    fastest = client.post("/v1/min-time", json={**QUINTIC, "robot": URDF, "methods": ["uniform_scaling"]})
    assert fastest.status_code == 200, fastest.text
    # peak |q'| of a unit rest-to-rest quintic in 1 s is 15/8: joint 0's 3 rad/s binds, duration 15/8 / 3
    assert fastest.json()["methods"]["uniform_scaling"]["duration"] == pytest.approx(15 / 8 / 3, rel=1e-9)
    figure = client.post("/v1/plot?format=svg", json={**QUINTIC, "robot": URDF})
    assert figure.status_code == 200 and figure.headers["content-type"].startswith("image/svg")
    assert counted_urdf_parser == [] and robot_cache_info()["urdf_builds"] == before


@pytest.mark.parametrize(
    "body",
    [
        {**QUINTIC, "robot": {**URDF, "tip": "gripper"}},  # not a frame
        {**QUINTIC, "start": {"position": [0] * 3}, "goal": {"position": [1] * 3}, "robot": URDF},  # 2 joints, 3 positions
        {"method": "trapezoidal", "positions": [[0, 0], [1, 1]], "robot": URDF},  # URDF has no acceleration limit
        {**QUINTIC, "robot": {**URDF, "urdf": "<robot name='x'/>"}},  # no link
    ],
    ids=["tip", "joint_count", "trapezoidal_limits", "no_link"],
)
def test_a_bad_urdf_body_gets_the_librarys_422_from_the_worker(client, counted_urdf_parser, body):
    """The rules that need the built robot are checked in the worker, with the same message and loc as planner.plan."""
    with pytest.raises(planner.InvalidProblem) as caught:
        planner.plan(body)  # the library, here (outside the server's requests): parses in this process
    counted_urdf_parser.clear()
    expected = caught.value.errors[0]
    for path in ("/v1/plan", "/v1/min-time", "/v1/plot"):
        response = client.post(path, json=body)
        assert response.status_code == 422, (path, response.text)
        detail = response.json()["detail"][0]
        if path == "/v1/min-time" and body["method"] == "trapezoidal":
            assert "acceleration" in detail["msg"]
            continue
        assert (detail["msg"], detail["type"], detail["loc"]) == (expected["msg"], expected["type"], ["body", *expected["loc"]]), path
    assert counted_urdf_parser == []


def test_the_robot_work_counts_in_the_in_process_rule():
    """quintic, 2-joint DH robot: 100,000 samples (a FK, Jacobian and SVD each, ~10 s) goes to a worker; 101 stays here."""
    settings = Settings()
    big = planner.parse_problem({**QUINTIC, "samples": 100_000, "robot": DH_TWO_JOINTS})
    assert big.samples * big.dof <= settings.inprocess_max_sample_values  # the old rule alone kept it in the server process
    assert runs_in_worker(big, settings)
    assert not runs_in_worker(planner.parse_problem({**QUINTIC, "samples": 101, "robot": DH_TWO_JOINTS}), settings)
    limit = settings.inprocess_max_robot_samples
    assert not runs_in_worker(planner.parse_problem({**QUINTIC, "samples": limit, "robot": DH_TWO_JOINTS}), settings)
    assert runs_in_worker(planner.parse_problem({**QUINTIC, "samples": limit + 1, "robot": DH_TWO_JOINTS}), settings)
    assert not runs_in_worker(planner.parse_problem({**QUINTIC, "samples": 100_000}), settings)  # no robot: as before
    period = planner.parse_problem({**QUINTIC, "samples": None, "sample_period": 1e-4, "robot": "rp-planar"})  # 10,001 instants
    assert runs_in_worker(period, settings)
    with urdf_builds_deferred():  # a URDF robot always goes, however small
        assert runs_in_worker(planner.parse_problem({**QUINTIC, "samples": 3, "robot": URDF}), settings)


def test_a_worker_death_twice_is_the_inputs_422_not_a_retry():
    error = InputCrashedSolver("the input made the solver process die")
    assert planner_error_status(error) == 422 and error.kind == "input_crashed_solver"
    assert isinstance(error, planner.InvalidProblem)


def test_a_batch_chunk_that_kills_its_worker_is_halved_until_the_crashing_item_is_alone():
    """Only the item that kills the solver gets the error; the other items of its chunk get their answers."""
    items = [(i, {**QUINTIC, "goal": {"position": [1, 1 + i]}}) for i in range(7)]
    crashing = 5
    sent = []

    async def run_in_worker(task, kind, fields, chunk):
        sent.append(len(chunk))
        if any(default == crashing for default, _ in chunk):
            raise InputCrashedSolver("the input made the solver process die (killed by signal 11) on two fresh solver workers")
        return run_chunk(kind, fields, chunk)

    output = asyncio.run(isolating_crashes("plan", ("duration",), items, run_in_worker))
    lines = [line for line in output.lines.decode().splitlines()]
    assert output.count == 7 and output.statuses == {"ok": 6, "error": 1} and output.error_types == {"input_crashed_solver": 1}
    assert [f'"id":{i},' in line for i, line in enumerate(lines)] == [True] * 7  # input order kept
    assert '"status":"error"' in lines[crashing] and "signal 11" in lines[crashing]
    assert sent == [7, 3, 4, 2, 2, 1, 1]  # 7 -> 3 + 4 -> (2 + 2) -> (1 + 1): log2 steps, not one run per item


def test_on_the_real_server_a_5000_link_urdf_is_a_4xx_and_the_server_lives():
    """The issue's body (566 KB, 5,000 chained links: Pinocchio's parser overflows its stack on it) on /v1/plan and in a
    batch: a 422-class answer (refused by the URDF caps in the worker, or, without them, the worker's death twice), and the
    server process still answers /healthz and a cheap plan, also while three such bodies are in flight."""
    body = {**QUINTIC, "start": {"position": [0]}, "goal": {"position": [1]}, "robot": {"urdf": chained_urdf(5_000), "tip": "a4999"}}
    cheap = {**QUINTIC, "samples": 3}
    refused = ("robot", "input_crashed_solver")  # a validation rule of the robot, or the worker killed twice by the input
    # a server of its own, not the session's live_server: its bodies kill solver workers, whose replacements would be
    # another test's to wait for
    with running_server() as live, httpx.Client(base_url=live.base_url, timeout=120) as http:
        answer = http.post("/v1/plan", json=body)
        assert answer.status_code == 422, answer.text
        assert answer.json()["detail"][0]["type"] in refused and "robot" in answer.json()["detail"][0]["msg"]
        assert http.get("/healthz").status_code == 200
        assert http.post("/v1/plan", json=cheap).json()["duration"] == 1.0
        batch = http.post("/v1/batch", json={"kind": "plan", "items": [cheap, body, cheap], "fields": ["duration"]})
        assert batch.status_code == 200, batch.text
        items = batch.json()["items"]
        assert [item["status"] for item in items] == ["ok", "error", "ok"] and items[0]["result"]["duration"] == 1.0
        assert items[1]["error"]["type"] in ("invalid_problem", "input_crashed_solver")
        with concurrent.futures.ThreadPoolExecutor(3) as pool:
            large = [pool.submit(http.post, "/v1/plan", json=body) for _ in range(3)]
            quick = http.post("/v1/plan", json=cheap)
            assert quick.status_code == 200 and quick.elapsed.total_seconds() < 5.0  # generous: the server never parses their URDF
            assert [f.result().status_code for f in large] == [422] * 3
        assert http.get("/healthz").status_code == 200
