"""planner task-plan: the CLI command runs a worked problem and checks its expected values."""

from __future__ import annotations

import json

import numpy as np

import problems
from planner.cli import EXIT_BAD_INPUT, EXIT_EXPECTED, EXIT_OK, main


def test_task_plan_command_reproduces_the_worked_problem(capsys, tmp_path):
    figure = tmp_path / "seed-002.png"
    assert main(["task-plan", "seed-002-rpr-task-line", "--plot", str(figure)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "Expected values: 7/7 reproduced" in out and "branch switches: 0" in out
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["task-plan", "seed-002-rpr-task-line", "--json"]) == EXIT_OK
    result = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(result["samples"]["position"][1], [1.3641, 2.4943, -2.0239], atol=5e-5)


def test_a_wrong_expected_value_exits_1_and_a_bad_body_2(capsys, tmp_path):
    problem = problems.get("seed-004-pr-joint-spline")
    wrong = {**problem, "expected": [{"path": "joint_plan.knots.velocity.1", "value": [1.0, 0.0], "tolerance": 1e-6}]}
    path = tmp_path / "wrong.json"
    path.write_text(json.dumps(wrong))
    assert main(["task-plan", str(path)]) == EXIT_EXPECTED
    assert "NOT MET" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**problem["body"], "robot": "hal-9000"}))
    assert main(["task-plan", str(bad)]) == EXIT_BAD_INPUT
    assert "hal-9000" in capsys.readouterr().err
