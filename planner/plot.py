"""Figures of a plan and of a min-time comparison, drawn like the seeds' figures; PNG or SVG bytes.

``plan_figure(body)``: position, velocity and acceleration (and jerk on request) against time, one line per
joint, knots marked, limits dashed, exact peaks annotated; with ``time_scaling`` (report or apply) the
original motion (thin, light) and the uniformly scaled one (solid) are overlaid, as in seed 001 Figs. 3-4.
``min_time_figure(body)``: the velocity (and acceleration) profiles of the min-time methods overlaid.

matplotlib is imported inside the functions (Agg canvas, no pyplot state), so planning never loads it.
"""

from __future__ import annotations

import io
import math

import numpy as np

from . import analysis
from .caps import CAPS
from .errors import InvalidProblem
from .limits import DERIVATIVE_NAMES
from .trajectory import PiecewisePolynomial

FORMATS = ("png", "svg")
MAX_PLOT_KNOTS = CAPS.max_plot_knots
"""Knots in one plotted problem (the figure, not the planner, is the limit); PLANNER_MAX_PLOT_KNOTS."""
MARKED_KNOTS = 200
"""Knots are marked (dots, faint vertical lines) up to this many."""
PER_JOINT_COLUMNS_SPREAD = 5.0
"""With 2-4 joints whose peak speeds differ by more than this factor (mixed units: deg and m), one column per joint."""
QUANTITIES = DERIVATIVE_NAMES[:4]


def _check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise InvalidProblem(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}", loc=("format",))
    return fmt


def _check_size(problem) -> None:
    count = len(problem.knot_times)
    if count > MAX_PLOT_KNOTS:
        raise InvalidProblem(f"a plot accepts at most {MAX_PLOT_KNOTS} knots, got {count}; plan it with /v1/plan, or plot a part", loc=("times",))


def _figure(rows: int, cols: int, width: float = 10.0, row_height: float = 2.45):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(width, 3.6 * cols), row_height * rows + 0.7), layout="constrained")
    axes = fig.subplots(rows, cols, sharex="col", squeeze=False)
    return fig, axes


def _render(fig, fmt: str) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    metadata = {"Date": None} if fmt == "svg" else {"Software": None}
    fig.savefig(buffer, format=fmt, dpi=110, metadata=metadata)
    return buffer.getvalue()


def _fmt(value: float) -> str:
    return f"{value:.5g}" if abs(value) < 1e5 else f"{value:.3e}"


def _joint_names(problem, dof: int) -> list[str]:
    return list(problem.joint_names) if problem.joint_names else [f"joint {j}" for j in range(dof)]


def _colors(dof: int) -> list:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if dof <= 10 else "tab20"]
    return [cmap(j % cmap.N) for j in range(dof)]


def _joint_columns(peak_speed: list[float]) -> bool:
    """True when the joints should get a column each (their scales differ too much for one axis)."""
    if not 2 <= len(peak_speed) <= 4:
        return False
    speed = np.abs(peak_speed)
    return speed.min() > 0 and speed.max() / speed.min() > PER_JOINT_COLUMNS_SPREAD or (speed.min() == 0 < speed.max())


def _dense(trajectory: PiecewisePolynomial, orders: int) -> tuple[np.ndarray, np.ndarray]:
    count = int(np.clip(12 * trajectory.segment_count, 800, 20_000))
    times = np.linspace(trajectory.start_time, trajectory.end_time, count)
    return times, trajectory.evaluate_orders(times, orders)


def plan_figure(body: dict, fmt: str = "png", jerk: bool = False, title: str | None = None) -> bytes:
    """PNG/SVG bytes of a plan body's figure. Raises InvalidProblem on a bad body or option."""
    from .plan import parse_problem, solve

    _check_format(fmt)
    problem = parse_problem(body)
    _check_size(problem)
    planned = solve(problem, time_scaling="report" if problem.scaling_mode == "apply" else None)  # the planned motion, scaled overlaid
    return _render(draw_plan(planned, jerk=jerk, title=title), fmt)


def draw_plan(plan, jerk: bool = False, title: str | None = None):
    """The matplotlib Figure of a solved plan (planner.Plan, unscaled): the planned motion, and the uniformly
    scaled one overlaid when the plan reports a time scaling.

    Up to 3 joints every exact peak is labelled; with more, only the most loaded joint's (peak / limit, or
    |peak| without a limit) per quantity, with its limit, so the figure stays readable.
    """
    from matplotlib.lines import Line2D

    problem, trajectory = plan.problem, plan.trajectory
    dof = trajectory.dof
    limits = problem.limit_arrays
    peak = plan.peak_lists
    scaled = factor = binding = None
    scaling = plan.time_scaling
    if scaling is not None and scaling.binding is not None:
        factor, binding = scaling.factor, (scaling.binding.joint, scaling.binding.quantity, scaling.binding.time)
        scaled = plan.scaled().trajectory
    orders = 4 if jerk else 3
    names, colors = _joint_names(problem, dof), _colors(dof)
    per_joint = _joint_columns(peak["velocity"][0])
    columns = dof if per_joint else 1
    fig, axes = _figure(orders, columns, width=10.0 if dof <= 3 else 11.5)
    shown = [(trajectory, "planned" if scaled is not None else None)]
    if scaled is not None:
        shown.append((scaled, "scaled"))
    main = shown[-1][0]
    main_peak = analysis.peaks(main)
    highlighted = {q: _most_loaded(main_peak[q][0], limits.get(q)) for q in QUANTITIES[1:]}
    span = (trajectory.start_time, max(p.end_time for p, _ in shown))
    for layer, (path, role) in enumerate(shown):
        faint = role == "planned"
        times, values = _dense(path, orders)
        path_peak = main_peak if path is main else analysis.peaks(path)
        for j in range(dof):
            col = j if per_joint else 0
            for r in range(orders):
                ax = axes[r, col]
                ax.plot(times, values[r, :, j], color=colors[j], lw=1.0 if faint else 1.8, alpha=0.4 if faint else 1.0)
                if path.segment_count <= MARKED_KNOTS and r < 3:
                    ax.plot(
                        path.breaks,
                        path.knot_values(r)[:, j],
                        "o",
                        ms=3.5 if faint else 4.5,
                        color=colors[j],
                        alpha=0.4 if faint else 1.0,
                        mec="white",
                        mew=0.6,
                        zorder=3,
                    )
                if r >= 1 and (dof <= 3 or (path is main and highlighted[QUANTITIES[r]] == j)):
                    value, at = path_peak[QUANTITIES[r]]
                    prefix = "" if dof <= 3 else f"{names[j]}: "
                    _annotate_peak(ax, float(at[j]), float(value[j]), colors[j], faint, layer, span, prefix)
    for col in range(columns):
        joints = [col] if per_joint else list(range(dof))
        for r in range(orders):
            ax = axes[r, col]
            quantity = QUANTITIES[r]
            if r >= 1 and quantity in limits:
                drawn = joints if dof <= 3 or per_joint else [highlighted[quantity]]
                _limit_lines(ax, limits[quantity], drawn, colors, names, labelled=dof > 3 and not per_joint)
            if trajectory.segment_count <= MARKED_KNOTS // 4:
                for path, role in shown:
                    for t in path.breaks:
                        ax.axvline(t, color="0.92" if role == "planned" else "0.82", lw=0.7, zorder=0)
            ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
            ax.grid(True, alpha=0.25)
            ax.set_ylabel(_ylabel(r) if col == 0 else "")
            ax.margins(x=0.01, y=0.16)
        axes[-1, col].set_xlabel("time [s]")
        if per_joint:
            axes[0, col].set_title(names[col], fontsize=10)
    handles = [] if per_joint else [Line2D([], [], color=colors[j], lw=1.8, label=names[j]) for j in range(dof)]
    if scaled is not None:
        handles += [
            Line2D([], [], color="0.45", lw=1.0, alpha=0.5, label=f"planned, T = {_fmt(trajectory.duration)} s"),
            Line2D([], [], color="0.2", lw=1.8, label=f"scaled k = {factor:.4f}, T = {_fmt(scaled.duration)} s"),
        ]
    handles.append(Line2D([], [], color="0.35", ls="--", lw=1.0, label="limit"))
    handles.append(Line2D([], [], ls="none", marker="o", color="0.35", ms=4.5, label="knots"))
    if dof > 3 and not per_joint:
        fig.legend(handles=handles, loc="outside right center", fontsize=8, frameon=False)
    else:
        axes[0, 0].legend(handles=handles, loc="best", fontsize=8, framealpha=0.85)
    fig.suptitle(title or _plan_title(problem, trajectory, factor, binding, names), fontsize=11)
    return fig


def _most_loaded(values: list[float], limit: np.ndarray | None) -> int:
    load = np.abs(values) / limit if limit is not None else np.abs(values)
    return int(np.argmax(load))


def _plan_title(problem, trajectory, factor, binding, names) -> str:
    text = f"{problem.method}, {trajectory.dof} joint{'s' if trajectory.dof > 1 else ''}: T = {_fmt(trajectory.duration)} s"
    if binding is not None:
        joint, quantity, _ = binding
        text += f"; uniform scaling k = {factor:.4f} -> T = {_fmt(factor * trajectory.duration)} s (binds: {names[joint]} {quantity})"
    return text


def _ylabel(order: int) -> str:
    return QUANTITIES[order] + ["", " [units/s]", " [units/s²]", " [units/s³]"][order]


def _annotate_peak(ax, t: float, value: float, color, faint: bool, layer: int, span: tuple, prefix: str = "") -> None:
    """A ring on the exact peak and its value and instant beside it (below for negative peaks, left near the end)."""
    ax.plot([t], [value], marker="o", ms=7, mfc="none", mec=color, mew=1.2, alpha=0.5 if faint else 1.0, zorder=4)
    where = (t - span[0]) / (span[1] - span[0]) if span[1] > span[0] else 0.0  # a motion of zero length: at its start
    right = where > 0.72 or (faint and where > 0.15)  # the planned peak's label goes left, the scaled one's right
    dy = 5 + 11 * layer
    ax.annotate(
        f"{prefix}{_fmt(value)} @ {t:.4g} s",
        xy=(t, value),
        xytext=(-8 if right else 8, dy if value >= 0 else -dy - 7),
        textcoords="offset points",
        ha="right" if right else "left",
        fontsize=7.5,
        color=color,
        alpha=0.65 if faint else 1.0,
        bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none", "alpha": 0.75},
        zorder=5,
    )


def _limit_lines(ax, limit: np.ndarray, joints: list[int], colors, names, labelled: bool = False) -> None:
    """Dashed +-limit lines; one grey pair when the joints share a limit; an off-scale limit is only named."""
    lines = ax.get_lines()
    top = max((float(np.nanmax(np.abs(line.get_ydata()))) for line in lines if len(line.get_ydata())), default=1.0)
    values = limit[joints]
    shared = bool(np.allclose(values, values[0]))
    for j in [joints[0]] if shared else joints:
        text = f"{names[j]} limit ±{_fmt(float(limit[j]))}" if labelled else f"±{_fmt(float(limit[j]))}"
        if limit[j] > 3 * top:
            ax.text(0.995, 0.96, f"{text} (off scale)", transform=ax.transAxes, ha="right", va="top", fontsize=7, color="0.4")
            continue
        color = "0.35" if shared and not labelled else colors[j]
        for sign in (1, -1):
            ax.axhline(sign * limit[j], color=color, ls="--", lw=1.0, zorder=1)
        ax.annotate(
            text,
            xy=(1.0, limit[j]),
            xycoords=("axes fraction", "data"),
            xytext=(-3, 2),
            textcoords="offset points",
            ha="right",
            fontsize=7,
            color=color,
        )


def min_time_figure(body: dict, fmt: str = "png", title: str | None = None, samples: int = 400) -> bytes:
    """PNG/SVG bytes overlaying the velocity and acceleration profiles of the min-time methods."""
    from .min_time import parse_min_time, solve_min_time
    from .min_time.schema import PLAN_ONLY_FIELDS

    _check_format(fmt)
    if not isinstance(body, dict):
        raise InvalidProblem("the body must be a JSON object")
    request_body = {k: v for k, v in body.items() if k not in ("samples", "sample_period", "include_samples", *PLAN_ONLY_FIELDS)}
    request = parse_min_time({**request_body, "include_samples": True, "samples": samples})
    _check_size(request)
    result = solve_min_time(request)
    return _render(draw_min_time(request, result, title=title), fmt)


def draw_min_time(request, result: dict, title: str | None = None):
    """The Figure of a min-time comparison (``result`` as solve_min_time returns it, with samples); each method's
    curve in its registry colour and line style."""
    from .min_time.methods import METHODS

    dof = result["dof"]
    names = _joint_names(request, dof)
    limits = request.limit_arrays
    if dof <= 3:
        rows, cols, cells = 2, dof, [(r, j) for r in range(2) for j in range(dof)]
    else:
        cols = 4
        rows = math.ceil(dof / cols)
        cells = [(j // cols, j % cols) for j in range(dof)]
    fig, axes = _figure(rows, cols, row_height=2.6)
    failed = []
    for name, entry in result["methods"].items():
        if entry["status"] != "ok" or "samples" not in entry:
            failed.append(f"{name}: {entry['status']}")
            continue
        samples = entry["samples"]
        for r, j in cells:
            quantity = "acceleration" if dof <= 3 and r == 1 else "velocity"
            joint = j if dof <= 3 else r * cols + j
            label = f"{name}  {entry['duration']:.4f} s" if (r, j) == cells[0] else None
            axes[r, j].plot(
                samples["time"],
                np.asarray(samples[quantity])[:, joint],
                METHODS[name].line_style,
                color=METHODS[name].colour,
                lw=1.6,
                label=label,
            )
    for r, j in cells:
        ax = axes[r, j]
        quantity = "acceleration" if dof <= 3 and r == 1 else "velocity"
        joint = j if dof <= 3 else r * cols + j
        if quantity in limits:
            for sign in (1, -1):
                ax.axhline(sign * limits[quantity][joint], color="0.35", ls="--", lw=1.0)
        ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
        ax.grid(True, alpha=0.25)
        ax.set_title(f"{names[joint]}: {quantity}", fontsize=9)
        ax.set_xlabel("time [s]" if r == rows - 1 or dof > 3 else "")
    for r in range(rows):
        for j in range(cols):
            if (r, j) not in cells:
                axes[r, j].set_visible(False)
    first = axes[cells[0]]
    if failed:
        first.plot([], [], " ", label="; ".join(failed))
    first.legend(loc="best", fontsize=8, framealpha=0.85)
    baseline = result.get("baseline") or {}
    fig.suptitle(
        title
        or f"minimum time, {request.method}: planned T = {_fmt(result['planned_duration'])} s"
        + (f", uniform scaling {baseline['duration']:.4f} s" if baseline else "")
        + (f", fastest {result['fastest']}" if result.get("fastest") else ""),
        fontsize=11,
    )
    return fig
