"""Minimum time along a task path (planner.task.min_time): the seed 003 RP robot on a line through its base."""

from __future__ import annotations

import math

import pytest

from planner.errors import InvalidProblem
from planner.task.min_time import task_min_time

A = math.sqrt(0.5)
LINE = {
    "method": "task_plan",
    "robot": "rp-planar",
    "task_space": "position",
    "path": {"type": "line", "start": [-A, -A, 0], "goal": [A, A, 0]},
    "timing": {"duration": 3},
    "initial_configuration": [math.pi / 4, -1],
}


def test_uniform_scaling_reproduces_seed_003_and_toppra_the_bang_bang_optimum():
    result = task_min_time(LINE)
    methods = result["methods"]
    # q1 = pi/4 fixed, q2 = -1 + 2 s(t): seed 003's joint 2, V2 = 1.8 m/s, A2 = 2 m/s^2, so T* = 3 / 1.2485 = 2.4028 s
    # (the acceleration binds: 5.7735 * 2 / T*^2 = 2); the quintic's sampled peak sits within 1e-5 of the exact one
    exact = 3 * math.sqrt(10 / math.sqrt(3) * 2 / 9 / 2)
    assert methods["uniform_scaling"]["status"] == "ok"
    assert methods["uniform_scaling"]["duration"] == pytest.approx(exact, rel=1e-5)
    assert methods["uniform_scaling"]["duration"] == pytest.approx(2.4028, abs=5e-4)
    assert methods["uniform_scaling"]["binding"]["quantity"] == "acceleration" and methods["uniform_scaling"]["binding"]["joint"] == 1
    # along the straight joint line, the optimum is a trapezoid on q2: 2 / V2 + V2 / A2 = 2.0111 s
    optimum = 2 / 1.8 + 1.8 / 2
    toppra = methods["toppra"]
    assert toppra["status"] == "ok" and optimum <= toppra["duration"] <= optimum * 1.01
    assert toppra["max_limit_ratio"] <= 1 + 1e-9 and toppra["path_error"]["position"] < 1e-9
    assert methods["ruckig"]["status"] == "not_applicable" and "leaves the task path" in methods["ruckig"]["message"]
    assert result["fastest_same_path"] == "toppra" and result["baseline"]["duration"] == methods["uniform_scaling"]["duration"]


def test_task_limits_leave_toppra_not_applicable_and_bind_the_uniform_scaling():
    result = task_min_time({**LINE, "task_limits": {"linear_velocity": 0.5}, "methods": ["uniform_scaling", "toppra"]})
    uniform = result["methods"]["uniform_scaling"]
    # |v| = 2 ds/dt, peak 2 x 15/8 / 3 = 1.25 m/s: the factor 1.25 / 0.5
    assert uniform["binding"]["quantity"] == "linear_velocity" and uniform["factor"] == pytest.approx(2.5, rel=1e-6)
    assert result["methods"]["toppra"]["status"] == "not_applicable"


def test_a_robot_without_limits_needs_limits():
    body = {**LINE, "robot": "rpr-planar", "task_space": "planar", "path": {"type": "line", "start": [5.2, 1.5, -1.69], "goal": [2.2, -2.5, -0.12]}}
    body.pop("initial_configuration")
    with pytest.raises(InvalidProblem, match="limits"):
        task_min_time(body)


def test_a_method_registered_with_along_path_is_run_along_the_task_path(monkeypatch):
    """The task min-time reads the method registry: a method that times a path given as geometry is run on the
    joint path spline (here TOPP-RA again under another name, at a coarser grid), one without it is not_applicable."""
    import dataclasses

    from planner.min_time import methods as registry

    toppra = registry.METHODS["toppra"]
    calls = []

    def along_path(path, limits, options):
        calls.append((path.start_time, path.end_time, sorted(limits), options.gridpoints))
        return toppra.along_path(path, limits, options)

    twin = dataclasses.replace(toppra, name="toppra_twin", along_path=along_path)
    leaves = dataclasses.replace(registry.METHODS["ruckig"], name="leaves_the_path")
    monkeypatch.setitem(registry.METHODS, "toppra_twin", twin)
    monkeypatch.setitem(registry.METHODS, "leaves_the_path", leaves)
    result = task_min_time({**LINE, "gridpoints": 200})
    methods = result["methods"]
    assert list(methods) == list(registry.METHODS)  # every registered method answers, in the registry's order
    assert calls == [(0.0, 1.0, ["acceleration", "velocity"], 200)]  # q(s) over s in [0, 1], the robot's joint limits
    optimum = 2 / 1.8 + 1.8 / 2  # the bang-bang optimum on q2 (test above)
    assert methods["toppra_twin"]["status"] == "ok" and optimum <= methods["toppra_twin"]["duration"] <= optimum * 1.02
    assert methods["toppra_twin"]["duration"] == methods["toppra"]["duration"]  # same grid, same path: the same answer
    assert methods["toppra_twin"]["same_path"] is True and methods["toppra_twin"]["path_samples"] == 201
    assert methods["leaves_the_path"]["status"] == "not_applicable" and "leaves the task path" in methods["leaves_the_path"]["message"]
    assert "toppra_twin" in methods["leaves_the_path"]["message"]  # the methods that keep the path, from the registry
