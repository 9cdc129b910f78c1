"""The ``planner`` command line: worked problems, plans, minimum-time comparisons, plots (and, from ``api.cli``, the HTTP service).

    planner problems                                list the worked problems
    planner solve FILE|NAME|- [--json] [--plot out.png|out.svg] [--jerk]
    planner min-time FILE|NAME|- [--json] [--plot out.png|out.svg]
    planner task-plan FILE|NAME|- [--json] [--plot out.png|out.svg]
    planner robots [NAME] [--json]
    planner batch IN.jsonl OUT.jsonl [--scheduler tcp://HOST:8786] [--workers N] [--chunk-size K]
                  [--kind KIND] [--fields a,b] [--resume]               many bodies on Dask
    planner serve [--host --port --workers --log-level]   the HTTP service (the console script, ``api.cli``)

FILE is a problem file (``problems/*.json`` format: a ``body`` with ``expected`` values) or a bare request
body; NAME is a problem of the library; ``-`` reads either from standard input. ``solve`` runs the problem's
endpoint (a min-time problem prints the comparison, a task-plan problem the task plan). Exit codes: 0 success,
1 expected values not reproduced, 2 bad input (message on stderr), 141 the reader of the output went away (a
closed pipe, ``| head``: the output stops there, without a traceback).
``batch`` (``planner.batch.run_file``; KIND: a batchable kind of ``planner.kinds``, default plan): one body per line of IN (optional ``id``, default the line number;
ids unique, a repeated or bad one refuses the batch with exit 2 naming the lines), one item per line of OUT in input order, a progress bar and the summary on stderr; exit 0 when every item
ran (some may be errors: the summary counts them), 1 when some could not run (rerun with --resume), 130 on
Ctrl-C (OUT then ends with its last whole line).

``python -m planner.cli`` runs the library's commands; the ``planner`` console script is ``api.cli:main``,
which adds ``serve`` (``planner`` imports nothing web).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import textwrap
from collections.abc import Callable, Iterable
from typing import Any

from .errors import PlannerError
from .kinds import KINDS, Kind, Status, batchable_kinds
from .limits import DERIVATIVE_NAMES, QUANTITIES

EXIT_OK, EXIT_EXPECTED, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """A file, name or option the CLI cannot use; printed on stderr, exit 2."""


STDIN = "-"
"""The source that reads the problem file or body from standard input."""
TASK_BODY_KEYS = frozenset({"task_space", "path"})
"""Keys of a task-plan body (``planner task-plan``), which a joint plan body never has."""
ENDPOINT_PREFIX = "/v1/"
"""A problem's ``endpoint`` is this and its kind (``/v1/plan``, ``/v1/min-time``, ``/v1/task-plan``)."""


def _endpoint(kind: Kind) -> str:
    return ENDPOINT_PREFIX + kind


def _kind_of(problem: dict) -> Kind | None:
    """The kind of a problem's ``endpoint`` (None for an endpoint that names no kind: it is planned as a plan)."""
    endpoint = problem.get("endpoint")
    name = endpoint.removeprefix(ENDPOINT_PREFIX) if isinstance(endpoint, str) and endpoint.startswith(ENDPOINT_PREFIX) else None
    return Kind(name) if name in set(Kind) else None


def _load(source: str) -> dict:
    """A problem dict {name?, endpoint, body, expected?} from a file path, ``-`` (standard input) or a library name."""
    if source == STDIN or os.path.exists(source):
        try:
            if source == STDIN:
                data = json.load(sys.stdin)
            else:
                with open(source, encoding="utf-8") as handle:
                    data = json.load(handle)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise BadInput(f"cannot read {'standard input' if source == STDIN else source}: {error}") from None
        source = "<stdin>" if source == STDIN else source
        if not isinstance(data, dict):
            raise BadInput(f"{source}: expected a JSON object (a problem file or a request body)")
        if "body" in data:
            if not isinstance(data["body"], dict):
                raise BadInput(f"{source}: body must be a JSON object")
            return {"name": data.get("name", source), "endpoint": data.get("endpoint", _endpoint(Kind.PLAN)), **data}
        task = data.get("method") in (None, "task_plan") and bool(TASK_BODY_KEYS & data.keys())
        endpoint = _endpoint(Kind.TASK_PLAN if task else Kind.PLAN)
        return {"name": source, "endpoint": endpoint, "body": data, "expected": [], "bare": True}
    import problems

    problem = problems.get(source)
    if problem is None:
        known = ", ".join(problems.all_problems())
        raise BadInput(f"{source}: no such file, and no problem of that name (known: {known})")
    return problem


def _plot_format(path: str | None) -> str | None:
    if path is None:
        return None
    extension = os.path.splitext(path)[1].lower().lstrip(".")
    if extension not in ("png", "svg"):
        raise BadInput(f"--plot {path}: the file must end in .png or .svg")
    return extension


# ---------- number formatting ----------


def _num(value: float, digits: int = 7) -> str:
    """Up to `digits` significant digits, no trailing noise (1e-13 -> 0 relative to `scale` callers pass)."""
    if value == 0 or abs(value) < 1e-12:
        return "0"
    return f"{value:.{digits}g}"


def _clean(row: list[float]) -> list[float]:
    """Round-off (below 1e-10 of the row's largest entry) shown as 0."""
    scale = max((abs(v) for v in row), default=0.0)
    return [0.0 if abs(v) <= 1e-10 * scale else v for v in row]


BASIS_VARIABLE = {"normalized": "tau = (t - t_i)/(t_i+1 - t_i)", "local": "t - t_i", "absolute": "t"}


def _joint_names(body: dict, dof: int) -> list[str]:
    names = body.get("joint_names")
    return list(names) if isinstance(names, list) and len(names) == dof else [f"joint {j}" for j in range(dof)]


def _plan_summary(problem: dict, result: dict) -> list[str]:
    body = result
    dof = body["dof"]
    names = _joint_names(problem["body"], dof)
    lines = [
        f"{body['method']}: {dof} joint{'s' if dof > 1 else ''}, duration {_num(body['duration'])} s, "
        f"breaks [{', '.join(_num(t) for t in body['breaks'])}]",
        "",
        f"Coefficients per segment (ascending, x = {BASIS_VARIABLE[body['basis']]}, basis {body['basis']}):",
    ]
    for i, segment in enumerate(body["segments"]):
        lines.append(f"  segment {i}  [{_num(segment['start_time'])}, {_num(segment['end_time'])}]  degree {segment['degree']}")
        for j, row in enumerate(segment["coefficients"]):
            lines.append(f"    {names[j]:>14}: " + "  ".join(f"{_num(c):>12}" for c in _clean(row)))
    knots = body["knots"]
    lines += ["", "Knots:", f"  {'t [s]':>10}  {'joint':>14}  {'position':>12}  {'velocity':>12}  {'acceleration':>12}"]
    for k, t in enumerate(knots["time"]):
        for j in range(dof):
            cells = [_num(knots[q][k][j]) for q in DERIVATIVE_NAMES[:3]]
            lines.append(f"  {_num(t) if j == 0 else '':>10}  {names[j]:>14}  " + "  ".join(f"{c:>12}" for c in cells))
    limits = problem["body"].get("limits") or {}
    check = body["limits_check"]  # the verdict is the response's (one tolerance, planner.qp.LIMIT_TOLERANCE), never recomputed
    exceeded = {(v["joint"], v["quantity"]) for v in check["violations"]} if check is not None else set()
    lines += ["", "Peaks (exact, signed):"]
    for quantity in QUANTITIES:
        for entry in body["peaks"][quantity]:
            limit = limits.get(quantity)
            if isinstance(limit, list):
                limit = limit[entry["joint"]] if entry["joint"] < len(limit) else None
            verdict = ""
            if limit is not None and check is not None:
                verdict = f"  limit {_num(limit)}  {'EXCEEDED' if (entry['joint'], quantity) in exceeded else 'ok'}"
            lines.append(f"  {quantity:>12}  {names[entry['joint']]:>14}  {_num(entry['value'], 8):>14} at t = {_num(entry['time'], 6)}{verdict}")
    if check is None:
        lines.append("Limit check: no limits given")
    elif check["satisfied"]:
        lines.append("Limit check: satisfied")
    else:
        lines.append("Limit check: violated")
        for v in check["violations"]:
            if v["quantity"] == "position":  # an interval: the extreme below its min or above its max
                side = "below min" if v["peak"] < v["limit"] else "above max"
                lines.append(f"  {names[v['joint']]} position: {_num(v['peak'], 8)} {side} {_num(v['limit'])} at t = {_num(v['time'], 6)}")
                continue
            lines.append(f"  {names[v['joint']]} {v['quantity']}: |{_num(v['peak'], 8)}| > {_num(v['limit'])} at t = {_num(v['time'], 6)}")
    scaling = body["time_scaling"]
    if scaling is not None:
        binding = scaling["binding"]
        where = (
            ""
            if binding is None
            else (
                f" (binding: {names[binding['joint']]} {binding['quantity']} at t = {_num(binding['time'], 6)} -> {_num(binding['scaled_time'], 6)})"
            )
        )
        state = "applied" if scaling["applied"] else "reported, not applied"
        lines.append(f"Time scaling ({state}): factor {_num(scaling['factor'], 6)}, new duration {_num(scaling['duration'], 6)} s{where}")
        lines += [f"  note: {note}" for note in scaling["notes"]]
    return lines


def _min_time_table(result: dict) -> list[str]:
    from .min_time.methods import METHODS

    header = f"  {'method':<20} {'status':<15} {'duration [s]':>12} {'/ uniform':>9} {'max limit ratio':>15} {'solve [ms]':>10}  detail"
    lines = [
        f"{result['method']}: {result['dof']} joint{'s' if result['dof'] > 1 else ''}, planned duration {_num(result['planned_duration'])} s",
        "",
        header,
    ]
    for name, entry in result["methods"].items():
        ok = entry["status"] == Status.OK
        detail = list(METHODS[name].details(entry)) if name in METHODS else []
        if not ok and "message" in entry:
            detail.append(entry["message"])
        lines.append(
            f"  {name:<20} {entry['status']:<15} {entry['duration'] if ok else float('nan'):>12.4f} "
            f"{entry.get('ratio_to_uniform', float('nan')):>9.3f} {entry.get('max_limit_ratio', float('nan')):>15.4f} "
            f"{1e3 * entry['solve_time_s']:>10.1f}  {'; '.join(detail)}".replace(" nan", "   -")
        )
    lines.append(f"fastest: {result['fastest'] or 'none'}; along the planned path: {result['fastest_same_path'] or 'none'}")
    return lines


def _expected_report(problem: dict, result: dict) -> tuple[list[str], bool]:
    expected = problem.get("expected") or []
    if not expected:
        return ["Expected values: none in this file"], True
    import problems

    checks = problems.check_all(problem, result)
    passed = sum(c.ok for c in checks)
    lines = [f"Expected values: {passed}/{len(checks)} reproduced" + ("" if passed == len(checks) else "  <-- NOT MET")]
    lines += [f"  {c}" for c in checks]
    return lines, passed == len(checks)


def _run(source: str, kind: Kind | None, as_json: bool, plot: str | None, jerk: bool = False) -> int:
    """Run a problem as ``kind`` (None: its own endpoint's kind); its expected values are checked when it is its own."""
    problem = _load(source)
    fmt = _plot_format(plot)
    own_kind = _kind_of(problem)
    if problem.get("bare") and own_kind == Kind.TASK_PLAN:  # a task body: say which command plans it
        if kind is None:
            raise BadInput(
                f"{problem['name']} is a task-plan body (robot, task_space, path), not a joint plan: plan it with `planner task-plan {source}`"
            )
        if "method" not in problem["body"]:
            raise BadInput(
                f"{problem['name']} is a task-plan body (robot, task_space, path) without a method: for its minimum time along the "
                f'path give it "method": "task_plan"; to plan it, `planner task-plan {source}`'
            )
    kind = own_kind if kind is None else kind
    own = kind == own_kind
    if kind == Kind.TASK_PLAN:  # a task problem: planned and summarized by its own command
        return _task_plan(argparse.Namespace(source=problem, json=as_json, plot=plot))
    body = problem["body"]
    if kind == Kind.MIN_TIME:
        from .min_time import min_time
        from .min_time.schema import PLAN_ONLY_FIELDS

        if not own:  # a plan problem run as min-time: without the fields that shape only a plan's response
            body = {name: value for name, value in body.items() if name not in PLAN_ONLY_FIELDS}
        result = min_time(body)
    else:  # the plan kind's answer (numpy arrays for the large fields) as plain JSON types
        from .contract import to_json_types

        result = to_json_types(KINDS[Kind.PLAN].answerer()(body))
    if fmt is not None:
        from . import plot as plotting

        title = problem.get("title")
        data = plotting.min_time_figure(body, fmt, title=title) if kind == Kind.MIN_TIME else plotting.plan_figure(body, fmt, jerk=jerk, title=title)
        try:
            with open(plot, "wb") as handle:
                handle.write(data)
        except OSError as error:
            raise BadInput(f"cannot write {plot}: {error}") from None
    checks_ok = True
    if as_json:
        print(json.dumps(result, allow_nan=False))
        if problem.get("expected") and own:
            _, checks_ok = _expected_report(problem, result)
    else:
        lines = []
        if "title" in problem:
            lines += [f"{problem['name']}: {problem['title']}", f"source: {problem.get('source', '-')}", ""]
        lines += _min_time_table(result) if kind == Kind.MIN_TIME else _plan_summary(problem, result)
        if own:
            report, checks_ok = _expected_report(problem, result)
            lines += [""] + report
        if fmt is not None:
            lines.append(f"Figure written to {plot}")
        print("\n".join(lines))
    return EXIT_OK if checks_ok else EXIT_EXPECTED


def _solve(args) -> int:
    return _run(args.source, None, args.json, args.plot, args.jerk)


def _min_time(args) -> int:
    return _run(args.source, Kind.MIN_TIME, args.json, args.plot)


def _problems(args) -> int:
    import problems

    rows = [problems.summary(p) for p in problems.all_problems().values()]
    if args.json:
        print(json.dumps(rows))
        return EXIT_OK
    columns = ("name", "endpoint", "method", "source")
    cells = [[r[c] for c in columns[:3]] + [_shortened(r["source"], SOURCE_WIDTH)] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    print("  ".join(f"{c:<{w}}" for c, w in zip(columns, widths)) + "  title")
    for row, r in zip(cells, rows):
        print("  ".join(f"{c:<{w}}" for c, w in zip(row, widths)) + f"  {r['title']}")
    return EXIT_OK


SOURCE_WIDTH = 40
"""Characters of a problem's source shown in the ``problems`` table (cut at a word, with "...")."""


def _shortened(text: str, width: int) -> str:
    """text, or its words that fit width - 3 characters followed by "..." (a single long word is cut)."""
    if len(text) <= width:
        return text
    cut = text[: width - 3]
    space = cut.rfind(" ")
    return (cut[:space] if space > 0 else cut).rstrip(" ,;:(") + "..."


def _robots(args) -> int:
    from .robots import text

    if args.json:
        from .robots.catalogue import catalogue_description, catalogue_summaries

        print(json.dumps(catalogue_description(args.name) if args.name else catalogue_summaries(), allow_nan=False))
        return EXIT_OK
    print("\n".join(text.robot_lines(args.name) if args.name else text.catalogue_lines()))
    return EXIT_OK


def _task_plan(args) -> int:
    """planner task-plan FILE|NAME: a task-plan body (or a /v1/task-plan problem) planned, summarized, checked."""
    from .task import task_plan

    problem = args.source if isinstance(args.source, dict) else _load(args.source)  # solve hands over the problem it loaded
    fmt = _plot_format(args.plot)
    plan = task_plan(problem["body"])
    result = plan.response()
    if fmt is not None:
        from .plot import _render
        from .task.plot import task_plan_figure_of

        try:
            with open(args.plot, "wb") as handle:
                handle.write(_render(task_plan_figure_of(plan), fmt))
        except OSError as error:
            raise BadInput(f"cannot write {args.plot}: {error}") from None
    checks_ok = True
    if args.json:
        print(json.dumps(result, allow_nan=False))
        if problem.get("expected") and _kind_of(problem) == Kind.TASK_PLAN:
            _, checks_ok = _expected_report(problem, result)
        return EXIT_OK if checks_ok else EXIT_EXPECTED
    error, singular = result["task_error"], result["singularity"]
    lines = [f"{problem['name']}: {problem['title']}", ""] if "title" in problem else []
    lines += [
        f"robot {result['robot']['name']} ({result['robot']['dof']} joints), task {result['task_space']}, mapping {result['mapping']}",
        f"duration {_num(result['duration'])} s from t = {_num(result['start_time'])} s, {len(result['samples']['time'])} samples",
        f"worst task error {error['position']:.3g} m, {error['orientation']:.3g} rad",
        f"sigma_min(J) {singular['sigma_min']:.6g} at t = {_num(singular['time'])} s; singular events: {len(singular['events'])}",
        f"branch switches: {len(result['ik']['branch_switches'])}",
    ]
    check, scaling = result["limits_check"], result["time_scaling"]
    if check is not None:
        state = "satisfied" if check["satisfied"] else f"{len(check['violations'])} violated"
        lines.append(f"limits: {state} ({check['checked_by']})")
    if scaling is not None:
        lines.append(f"uniform time scaling: factor {_num(scaling['factor'])}, duration {_num(scaling['duration'])} s")
    if _kind_of(problem) == Kind.TASK_PLAN:
        report, checks_ok = _expected_report(problem, result)
        lines += [""] + report
    if fmt is not None:
        lines.append(f"Figure written to {args.plot}")
    print("\n".join(lines))
    return EXIT_OK if checks_ok else EXIT_EXPECTED


def _batch(args) -> int:
    """planner batch IN OUT: every body of IN planned on Dask into OUT (planner.batch.run_file)."""
    from .batch import run_file

    if not os.path.isfile(args.input):
        raise BadInput(f"{args.input}: no such file")
    if args.scheduler is not None and args.workers is not None:
        raise BadInput("--workers sizes the local cluster; with --scheduler the cluster's own workers run the batch")
    try:
        summary = run_file(
            args.input,
            args.output,
            client=args.scheduler,
            workers=args.workers,
            chunk_size=args.chunk_size,
            kind=args.kind,
            fields=args.fields,
            resume=args.resume,
            progress=not args.no_progress,
        )
    except (FileExistsError, OSError) as error:
        raise BadInput(str(error)) from None
    print("\n".join(summary.lines()), file=sys.stderr)
    if summary.interrupted:
        return 130
    return EXIT_OK if summary.not_run == 0 else EXIT_EXPECTED


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


SOURCE_HELP = (
    "a problem file (problems/*.json: name, endpoint, body, expected), a bare request body (a plan body), "
    "the name of a worked problem (planner problems lists them), or - to read the file or body from standard input"
)
EXIT_BROKEN_PIPE = 141
EXIT_CODES = f"""exit codes:
  {EXIT_OK}    success
  {EXIT_EXPECTED}    a problem's expected values were not reproduced (batch: some items could not run)
  {EXIT_BAD_INPUT}    bad input: a file, name, option or body the command cannot use (the message is on stderr)
  130  interrupted (batch, Ctrl-C)
  {EXIT_BROKEN_PIPE}  the reader of the output went away (a closed pipe, e.g. | head)"""


def build_parser(extra_commands: Iterable[Callable[[Any], None]] = ()) -> argparse.ArgumentParser:
    """The parser of the library's commands (solve, min-time, problems), then each of ``extra_commands``:
    a function that adds its subparser to the given ``add_subparsers()`` object (``api.cli`` adds ``serve``),
    with ``set_defaults(run=handler)``; ``handler(args)`` returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="planner",
        description=textwrap.fill(
            "Trajectory planning for robot cells: joint motions with exact peaks and limit checks, minimum-time comparisons, "
            "task-space paths by inverse kinematics, batches on Dask, and the HTTP service.",
            width=100,
        ),
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    solve = sub.add_parser(
        "solve",
        help="solve a problem file, a request body, or a library problem by name",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    solve.add_argument("source", metavar="FILE|NAME|-", help=SOURCE_HELP)
    solve.add_argument("--json", action="store_true", help="print the exact API response on one line")
    solve.add_argument("--plot", metavar="OUT.png|OUT.svg", help="also write the figure (PNG or SVG by extension)")
    solve.add_argument("--jerk", action="store_true", help="add a jerk panel to the figure")
    solve.set_defaults(run=_solve)
    min_time = sub.add_parser(
        Kind.MIN_TIME,
        help="compare the minimum-time methods on a problem (needs limits)",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    min_time.add_argument("source", metavar="FILE|NAME|-", help=SOURCE_HELP)
    min_time.add_argument("--json", action="store_true", help="print the exact API response on one line")
    min_time.add_argument("--plot", metavar="OUT.png|OUT.svg", help="also write the velocity overlay of the methods")
    min_time.set_defaults(run=_min_time)
    listing = sub.add_parser("problems", help="list the worked problems")
    listing.add_argument("--json", action="store_true", help="print the list as JSON (as GET /v1/problems)")
    listing.set_defaults(run=_problems)
    robots = sub.add_parser("robots", help="list the robot catalogue, or show one robot's DH table and limits")
    robots.add_argument("name", nargs="?", metavar="NAME", help="a catalogue robot (e.g. panda)")
    robots.add_argument("--json", action="store_true", help="print it as JSON (as GET /v1/robots[/NAME])")
    robots.set_defaults(run=_robots)
    task = sub.add_parser(
        Kind.TASK_PLAN,
        help=f"plan a task-space path for a robot (a {_endpoint(Kind.TASK_PLAN)} body or problem)",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    task.add_argument("source", metavar="FILE|NAME|-", help=SOURCE_HELP.replace("a plan body", "a task-plan body"))
    task.add_argument("--json", action="store_true", help="print the exact API response on one line")
    task.add_argument("--plot", metavar="OUT.png|OUT.svg", help="also write the figure: the path with the robot, the joints, sigma_min(J)")
    task.set_defaults(run=_task_plan)
    batch = sub.add_parser("batch", help="plan every body of a JSON-lines file on a Dask cluster (local by default)")
    batch.add_argument("input", metavar="IN.jsonl", help="one request body per line, each with an optional id")
    batch.add_argument("output", metavar="OUT.jsonl", help="one item per line: {id, status, result | error}, in input order")
    batch.add_argument("--scheduler", metavar="tcp://HOST:8786", help="a Dask scheduler's address (default: a local cluster)")
    batch.add_argument("--workers", type=_positive, metavar="N", help="worker processes of the local cluster (default: one per core)")
    batch.add_argument("--chunk-size", type=_positive, metavar="K", help="items per task (default: sized to ~0.3 s of work)")
    kinds = "; ".join(f"{kind}: {KINDS[kind].summary}" for kind in batchable_kinds())
    batch.add_argument(
        "--kind",
        default=Kind.PLAN.value,
        choices=[kind.value for kind in batchable_kinds()],
        help=f"what to run on each body ({kinds}; default plan)",
    )
    batch.add_argument("--fields", metavar="a,b", help="keep only these top-level response keys, e.g. duration,time_scaling,limits_check,peaks")
    batch.add_argument("--resume", action="store_true", help="keep OUT and skip the ids it already holds")
    batch.add_argument("--no-progress", action="store_true", help="no progress bar")
    batch.set_defaults(run=_batch)
    for add_command in extra_commands:
        add_command(sub)
    return parser


def main(argv: list[str] | None = None, extra_commands: Iterable[Callable[[Any], None]] = ()) -> int:
    """Run one command (see ``build_parser``); a BadInput or a planner error is printed on stderr, exit 2."""
    args = build_parser(extra_commands).parse_args(argv)
    try:
        code = args.run(args)
        sys.stdout.flush()  # here, not at exit: a closed pipe is then caught below
        return code
    except BrokenPipeError:  # `planner solve x | head`: the reader has what it wanted
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except BadInput as error:
        print(f"planner: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except PlannerError as error:
        print(f"planner: {error.message}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _silence_stdout() -> None:
    """Point standard output at the null device, so the interpreter's last flush does not fail again on the closed pipe."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    except (OSError, ValueError):  # no file descriptor (a captured stdout): nothing is left to flush into a pipe
        pass


if __name__ == "__main__":
    sys.exit(main())
