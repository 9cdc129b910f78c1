"""planner.plot: figures of plans and min-time comparisons; matplotlib stays out of planning."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import problems
from planner.errors import InvalidProblem
from planner.plot import draw_plan, min_time_figure, plan_figure

REPOSITORY = Path(__file__).resolve().parents[2]


def test_planning_and_the_app_never_import_matplotlib():
    script = (
        "import sys\n"
        "import api.app, planner\n"
        "from fastapi.testclient import TestClient\n"
        "from planner.min_time import min_time\n"
        "body = {'method': 'cubic_spline', 'times': [1, 2, 2.5, 4], 'positions': [45, 90, -45, 45], 'limits': {'velocity': 250}}\n"
        "planner.plan(body); min_time({**body, 'methods': ['uniform_scaling', 'ruckig']})\n"
        "with TestClient(api.app.app) as client:\n"
        "    assert client.post('/v1/plan', json=body).status_code == 200\n"
        "    assert client.get('/').status_code == 200\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], cwd=REPOSITORY, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"


def figure_of(name: str, jerk: bool = False):
    from planner.plan import solve

    body = problems.get(name)["body"]
    return draw_plan(solve(body, time_scaling="report" if body.get("time_scaling") == "apply" else None), jerk=jerk)


def test_seed_001_figure_overlays_planned_and_scaled_motion():
    figure = figure_of("seed-001-spline-bounds")
    position, velocity, acceleration = (ax for ax in figure.axes if ax.get_visible())
    labels = [text.get_text() for text in position.get_legend().get_texts()]
    assert labels == ["joint 0", "planned, T = 3 s", "scaled k = 1.2324, T = 3.6973 s", "limit", "knots"]
    texts = [t.get_text() for t in velocity.texts]
    assert "-308.11 @ 2.272 s" in texts and "-250 @ 2.568 s" in texts and "±250" in texts
    dashed = [line.get_ydata()[0] for line in velocity.get_lines() if line.get_linestyle() == "--"]
    assert sorted(dashed) == [-250, 250]
    assert velocity.get_xlim()[1] >= 4.6973  # the scaled motion ends at t1 + k T


def test_mixed_units_get_one_column_per_joint():
    figure = figure_of("seed-003-rp-quintic", jerk=True)
    assert len(figure.axes) == 8  # 4 quantities x 2 joints (deg and m)
    assert [figure.axes[0].get_title(), figure.axes[1].get_title()] == ["q1 (R, deg)", "q2 (P, m)"]


def test_seven_joints_share_axes_and_label_only_the_most_loaded_peak():
    figure = figure_of("panda-pick-and-place")
    assert len(figure.axes) == 3
    acceleration = figure.axes[2]
    texts = [t.get_text() for t in acceleration.texts]
    assert "panda_joint2: -7.5 @ 2.827 s" in texts and "panda_joint2 limit ±7.5" in texts


def test_png_and_svg_bytes():
    body = problems.get("seed-004-pr-via-point")["body"]
    assert plan_figure(body, "png").startswith(b"\x89PNG\r\n\x1a\n")
    assert b"<svg" in plan_figure(body, "svg")[:400]


def test_min_time_figure_marks_failed_methods():
    body = {**problems.get("min-time-seed-001")["body"], "limits": {"velocity": 250, "acceleration": 1000, "jerk": 1e-9}}
    svg = min_time_figure(body, "svg").decode()
    assert "ruckig: failed" in svg and "toppra: not_applicable" in svg and "uniform_scaling" in svg


def test_bad_format_is_an_invalid_problem():
    with pytest.raises(InvalidProblem, match="format must be one of png, svg"):
        plan_figure(problems.get("seed-000-four-three-four")["body"], "jpeg")


def test_min_time_figure_draws_each_method_in_its_registry_colour_and_style():
    from matplotlib.colors import to_hex

    from planner.min_time import METHODS, parse_min_time, solve_min_time
    from planner.plot import draw_min_time

    colours = [method.colour for method in METHODS.values()]
    assert len(set(colours)) == len(colours)  # every method is told apart
    request = parse_min_time({**problems.get("min-time-seed-001")["body"], "include_samples": True, "samples": 50})
    result = solve_min_time(request)
    figure = draw_min_time(request, result)
    drawn = {line.get_label().split()[0]: line for line in figure.axes[0].get_lines() if not line.get_label().startswith("_")}
    ok = [name for name, entry in result["methods"].items() if entry["status"] == "ok"]
    assert sorted(drawn) == sorted(ok) and "toppra" in ok
    for name in ok:
        assert to_hex(drawn[name].get_color()) == to_hex(METHODS[name].colour)
        assert drawn[name].get_linestyle() == METHODS[name].line_style
