"""The ``planner`` command line: summaries, --json, --plot, min-time table, problem list, exit codes."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

import planner
import problems
from planner.cli import main

REPOSITORY = Path(__file__).resolve().parents[2]


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_by_name_prints_the_seed_001_summary(capsys):
    code, out, err = run(capsys, "solve", "seed-001-spline-bounds")
    assert code == 0 and err == ""
    assert "x = tau = (t - t_i)/(t_i+1 - t_i), basis normalized" in out
    assert "310.7143" in out and "-503.0357" in out  # coefficients a2 and c3
    assert "-175.7143" in out and "-215.3571" in out  # knot velocities
    assert "-308.11151 at t = 2.27218  limit 250  EXCEEDED" in out
    assert "factor 1.23245, new duration 3.69734 s" in out
    assert "Expected values: 19/19 reproduced" in out


def test_solve_json_is_the_exact_library_response(capsys):
    code, out, _ = run(capsys, "solve", "seed-000-four-three-four", "--json")
    answer = json.loads(out)
    library = planner.plan(problems.get("seed-000-four-three-four")["body"])
    assert code == 0
    answer["solver"].pop("solve_time_s"), library["solver"].pop("solve_time_s")
    assert answer == library
    assert answer["segments"][1]["coefficients"][0] == pytest.approx([90, -127.5, 56.25, -6.25], abs=1e-9)


def test_solve_a_bare_body_file(tmp_path, capsys):
    path = tmp_path / "quintic.json"
    path.write_text(json.dumps({"method": "quintic", "times": [0, 2], "start": {"position": 0, "velocity": 0.5}, "goal": {"position": 1}}))
    code, out, _ = run(capsys, "solve", str(path))
    assert code == 0
    assert "velocity" in out and "Expected values: none in this file" in out


def test_unmet_expected_values_exit_1(tmp_path, capsys):
    problem = dict(problems.get("seed-003-rp-quintic"))
    problem["expected"] = [{"path": "time_scaling.duration", "value": 2.5, "tolerance": 1e-3}]
    path = tmp_path / "wrong.json"
    path.write_text(json.dumps(problem))
    code, out, _ = run(capsys, "solve", str(path))
    assert code == 1
    assert "Expected values: 0/1 reproduced" in out and "got 2.402811414" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["solve", "no-such-problem"], "no such file, and no problem of that name"),
        (["solve", "seed-000-four-three-four", "--plot", "/tmp/figure.gif"], "must end in .png or .svg"),
        (["min-time", "seed-000-four-three-four"], "limits needs at least one of velocity, acceleration or jerk"),
    ],
)
def test_bad_input_exits_2_with_the_message_on_stderr(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert message in err


def test_broken_json_file_exits_2(tmp_path, capsys):
    path = tmp_path / "broken.json"
    path.write_text('{"method": "cubic_spline", "times": [0, 1], ')
    code, _, err = run(capsys, "solve", str(path))
    assert code == 2 and f"cannot read {path}" in err


def test_invalid_body_exits_2_naming_the_rule(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"method": "cubic_spline", "times": [0, 2, 1], "positions": [0, 1, 2]}))
    code, _, err = run(capsys, "solve", str(path))
    assert code == 2 and "times must be strictly increasing: times[2]=1.0 <= times[1]=2.0" in err


def test_min_time_prints_the_four_methods(capsys):
    code, out, _ = run(capsys, "min-time", "min-time-seed-003")
    assert code == 0
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("  ") and len(line.split()) > 3}
    assert {"uniform_scaling", "toppra", "ruckig", "optimized_durations"} <= set(rows)
    assert rows["uniform_scaling"][2] == "2.4028" and rows["ruckig"][2] == "2.0111"
    assert "fastest: ruckig" in out and "Expected values: 6/6 reproduced" in out


def test_solve_writes_png_and_svg_plots(tmp_path, capsys):
    png, svg = tmp_path / "f.png", tmp_path / "f.svg"
    assert run(capsys, "solve", "seed-003-rp-quintic", "--plot", str(png))[0] == 0
    assert run(capsys, "solve", "seed-003-rp-quintic", "--plot", str(svg), "--jerk")[0] == 0
    assert png.read_bytes().startswith(b"\x89PNG") and "<svg" in svg.read_text()
    assert "jerk [units/s³]" in svg.read_text()


def test_problems_lists_every_file(capsys):
    code, out, _ = run(capsys, "problems", "--json")
    assert code == 0
    assert [p["name"] for p in json.loads(out)] == list(problems.all_problems())
    code, out, _ = run(capsys, "problems")
    assert "panda-pick-and-place" in out and "/v1/min-time" in out


def test_console_script_runs_as_a_subprocess():
    result = subprocess.run(
        [sys.executable, "-m", "planner.cli", "solve", "seed-002-timing-law"], cwd=REPOSITORY, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert "Expected values: 8/8 reproduced" in result.stdout
    bad = subprocess.run([sys.executable, "-m", "planner.cli", "solve", "nothing-here"], cwd=REPOSITORY, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "planner: nothing-here" in bad.stderr


@pytest.mark.parametrize("over, verdict, check", [(5e-10, "ok", "Limit check: satisfied"), (2e-9, "EXCEEDED", "Limit check: violated")])
def test_peak_verdicts_are_the_responses_limit_check(tmp_path, capsys, over, verdict, check):
    """Seed 001's peak velocity with a limit it exceeds by 5e-10 relative (within LIMIT_TOLERANCE = 1e-9) printed
    'EXCEEDED' and then 'Limit check: satisfied' (the CLI used 1e-12). The verdicts now come from limits_check."""
    body = dict(problems.get("seed-001-spline-bounds")["body"])
    body.pop("limits", None)
    peak = abs(planner.plan(body)["peaks"]["velocity"][0]["value"])
    limit = peak / (1 + over)
    path = tmp_path / "tight.json"
    path.write_text(json.dumps({**body, "limits": {"velocity": limit}, "time_scaling": "none"}))
    code, out, _ = run(capsys, "solve", str(path))
    assert code == 0
    (line,) = [line for line in out.splitlines() if line.strip().startswith("velocity") and "limit" in line]
    assert line.endswith(f"limit {limit:.7g}  {verdict}")
    assert check in out


QUINTIC_BODY = {"method": "quintic", "times": [0, 2], "start": {"position": 0, "velocity": 0.5}, "goal": {"position": 1}}


def test_a_closed_pipe_ends_quietly_with_exit_141():
    """`planner solve BODY --json | head`: the reader leaves after a few bytes of some 3 MB (far more than a pipe holds, so
    the writer is still writing when the pipe closes): no traceback, exit 141 (128 + SIGPIPE)."""
    body = json.dumps({**QUINTIC_BODY, "samples": 20000})
    process = subprocess.Popen(
        [sys.executable, "-m", "planner.cli", "solve", "-", "--json"],
        cwd=REPOSITORY,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    process.stdin.write(body.encode())
    process.stdin.close()
    assert process.stdout.read(10) == b'{"method":'
    process.stdout.close()
    error = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141
    assert "Traceback" not in error and "BrokenPipeError" not in error, error


def test_solve_reads_a_body_or_a_problem_file_from_standard_input(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdin", io.StringIO(json.dumps(QUINTIC_BODY)))
    code, out, _ = run(capsys, "solve", "-", "--json")
    assert code == 0 and json.loads(out)["knots"]["velocity"] == [[0.5], [0.0]]
    monkeypatch.setattr(sys, "stdin", io.StringIO((REPOSITORY / "problems" / "seed-002-timing-law.json").read_text()))
    code, out, _ = run(capsys, "solve", "-")
    assert code == 0 and "Expected values: 8/8 reproduced" in out
    monkeypatch.setattr(sys, "stdin", io.StringIO("{"))
    code, _, err = run(capsys, "solve", "-")
    assert code == 2 and "cannot read standard input" in err


@pytest.mark.parametrize("command", ["solve", "min-time"])
def test_a_task_plan_body_points_to_the_task_plan_command(tmp_path, capsys, command):
    body = problems.get("seed-002-rpr-task-line")["body"]
    path = tmp_path / "task.json"
    path.write_text(json.dumps({k: v for k, v in body.items() if k != "method"}))
    code, out, err = run(capsys, command, str(path))
    assert code == 2 and out == ""
    assert f"`planner task-plan {path}`" in err and "method is required" not in err


def test_help_names_the_sources_and_the_exit_codes(capsys):
    for argv in ([], ["solve"], ["min-time"], ["task-plan"]):
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        out = " ".join(capsys.readouterr().out.split())  # help text wraps at the terminal's width
        assert "141" in out and "expected values were not reproduced" in out and "bad input" in out
        if argv:
            assert "FILE|NAME|-" in out and "standard input" in out and "worked problem" in out
        else:
            assert "Joint-space trajectory planner" not in out and "task-space" in out


def test_problems_table_columns_line_up_and_sources_end_at_a_word(capsys):
    code, out, _ = run(capsys, "problems")
    lines = out.splitlines()
    header = lines[0]
    starts = [header.index(column) for column in ("endpoint", "method", "source", "title")]
    rows = {p["name"]: p for p in problems.all_problems().values()}
    assert code == 0 and len(lines) == len(rows) + 1
    for line in lines[1:]:
        name = line.split()[0]
        summary = problems.summary(rows[name])
        for start, field in zip(starts, ("endpoint", "method", "source", "title")):
            assert line[start - 2 : start] == "  " and line[start] != " ", (name, field)  # every column starts under its header
        assert line[starts[0] :].startswith(summary["endpoint"]) and line[starts[1] :].startswith(summary["method"])
        shown = line[starts[2] : starts[3]].rstrip()
        source = summary["source"]
        assert shown == source or (shown.endswith("...") and source.startswith(shown[:-3]) and source[len(shown) - 3] in " ,;:("), shown
    assert any(p["endpoint"] == "/v1/task-plan" for p in rows.values())


def test_batch_kind_choices_are_the_batchable_kinds_of_the_registry(capsys):
    """``planner batch --kind`` offers exactly planner.kinds' batchable kinds, and refuses the others (exit 2)."""
    from planner.cli import build_parser
    from planner.kinds import KINDS, Kind, batchable_kinds

    parser = build_parser()
    (batch,) = [action for action in parser._subparsers._group_actions[0].choices["batch"]._actions if action.dest == "kind"]
    assert batch.choices == [kind.value for kind in KINDS if KINDS[kind].batchable] == ["plan", "min-time", "task-plan"]
    assert batch.default == Kind.PLAN
    for kind in batchable_kinds():
        assert parser.parse_args(["batch", "in.jsonl", "out.jsonl", "--kind", kind.value]).kind == kind
    with pytest.raises(SystemExit) as refused:
        parser.parse_args(["batch", "in.jsonl", "out.jsonl", "--kind", Kind.PLOT.value])
    assert refused.value.code == 2 and "invalid choice: 'plot'" in capsys.readouterr().err
