"""planner.task.plot: the task-plan figure; matplotlib stays out of task planning."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import problems
from planner.errors import InvalidProblem
from planner.robots import catalogue_robot
from planner.task import task_plan
from planner.task.plot import robot_points, task_plan_figure, task_plan_figure_of

REPOSITORY = Path(__file__).resolve().parents[3]


def test_task_planning_never_imports_matplotlib():
    script = (
        "import sys, problems, planner\n"
        "planner.task_plan(problems.body('seed-002-rpr-task-line')).response()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], cwd=REPOSITORY, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"


def test_robot_points_end_at_the_tip_and_start_at_the_base():
    robot = catalogue_robot("rpr-planar")
    q = np.array([1.3641, 2.4943, -2.0239])
    points = robot_points(robot, q)
    np.testing.assert_allclose(points[0], 0.0)
    np.testing.assert_allclose(points[-1], robot.forward(q)[:3, 3], atol=1e-12)
    # the prismatic joint's length is the distance from the base to the third joint's origin (seed 002 eq. 13)
    assert np.linalg.norm(points[3] - points[0]) == pytest.approx(q[1], abs=1e-12)


@pytest.mark.parametrize("name", ["seed-002-rpr-task-line", "seed-004-pr-joint-spline", "panda-task-line"])
def test_figures_draw_every_panel(name):
    body = problems.body(name)
    figure = task_plan_figure_of(task_plan({**body, "samples": 41}))
    axes = figure.get_axes()
    assert len(axes) == 5  # path, position, velocity, acceleration, sigma_min
    planner_plan = task_plan({**body, "samples": 41})
    sigma_line = axes[-1].get_lines()[0]
    np.testing.assert_allclose(sigma_line.get_ydata(), planner_plan.sigma)
    png = task_plan_figure({**body, "samples": 41}, "png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_format_is_refused():
    with pytest.raises(InvalidProblem, match="format"):
        task_plan_figure(problems.body("seed-002-rpr-task-line"), "gif")
