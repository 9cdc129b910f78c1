"""The exchange method around the duration NLP (planner.min_time.nlp.model): solve, verify exactly, move the
collocation points, repeat.

Each round solves the cached NLP of the structure and checks the exact peaks of its answer: the family re-planned
on its durations (planner.min_time.replanning; with free_knot_states, the NLP's own Hermite spline on the exact
knots). Within every limit (LIMIT_TOLERANCE) it is a candidate; over, the movable collocation points take the
answer's critical points and it is solved again, and the answer stretched until it meets the limits is a candidate
too. The shortest verified candidate shorter than the start is the Outcome.

The deadline holds by prediction: nothing starts that would end past it by its predicted cost: the build
(model.BUILD_SECONDS_PER_ROW per row), an IPOPT iteration (the longest one of the solve so far, by the iteration
callback), an answer's verification (the costliest one so far; each solve ends that long before the deadline).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ...analysis import position_check
from ...limits import QUANTITY_ORDER, ratio_within
from ...qp import hermite_matrix
from ...qp.tables import falling
from ...trajectory import PiecewisePolynomial
from ..normalization import certification_factor, limit_ratios
from ..replanning import replan
from ..uniform import segment_factors
from .model import (
    BOUND_MARGIN,
    BUILD_SECONDS_PER_ROW,
    MEMORY,
    STOPPED,
    DurationNLP,
    build_nlp,
    cached_nlp,
    critical_count,
    estimated_rows,
    fixed_taus,
    structure_key,
)
from .record import FamilyConditions, hermite_order, record_conditions

NLP_MAX_SEGMENTS = 200
"""Segments above which the NLP is not built (its graph grows with m * dof; the per-segment fixed point answers)."""
EXCHANGE_ROUNDS = 6
"""NLP solves at most: each one after the first moves the movable collocation points to the exact critical points
of the last answer (re-planned by the family itself)."""
EXCHANGE_GAP = 1e-5
"""The exchange stops when a verified answer is within this share of the NLP's last optimum (over its collocation
points, a relaxation of the exact limits up to BOUND_MARGIN): nothing much shorter is left to find near it."""
REPAIR_ROUNDS = 4
"""Re-planned stretches of an answer over a limit: durations times its worst segment factor, re-planned, checked."""
H_RANGE = 30.0
"""Bounds of each segment duration: the start's divided and multiplied by this (keeps h^-r finite and IPOPT's steps
in the region where the rows are well scaled)."""


@dataclass
class Outcome:
    """What the NLP found. durations: (m,) [s] of the best verified answer, or None when none beat the start;
    trajectory: that answer re-planned by the family; iterations: IPOPT iterations over every solve; solves: the
    solves run; status: IPOPT's status of the last solve; stopped: the wall time or max_iterations stopped it;
    timed_out: the wall time did (a solve, or a step left out because its predicted cost did not fit); reason: why
    nothing was solved (None when something was)."""

    durations: np.ndarray | None = None
    trajectory: object = None
    iterations: int = 0
    solves: int = 0
    status: str = "not_run"
    stopped: bool = False
    timed_out: bool = False
    reason: str | None = None
    build_time_s: float = 0.0


NOT_ENOUGH_TIME = "not enough time left to build the NLP of this structure"


def nlp_quantities(request, limits: dict) -> tuple:
    """The orders the NLP bounds, in its order: 0 with position bounds, then the limited quantities' (1 to 3)."""
    return ((0,) if position_bounds(request) is not None else ()) + tuple(QUANTITY_ORDER[q] for q in limits)


def start_reason(request, normalization, conditions, weight: float, free_knot_states: bool, deadline: float) -> str | None:
    """Why the NLP cannot start on this request by a deadline (time.perf_counter() instant): it does not apply, or its
    structure is not cached and its estimated build (BUILD_SECONDS_PER_ROW) would end past the deadline; None when it can."""
    reason = applicable(conditions, normalization.limits)
    if reason is not None:
        return reason
    dof = conditions.space.dof
    quantities = nlp_quantities(request, normalization.limits)
    if cached_nlp(structure_key(conditions, dof, quantities, free_knot_states, weight > 0)) is not None:
        return None
    estimate = BUILD_SECONDS_PER_ROW * estimated_rows(conditions.space.layout, dof, quantities)
    if time.perf_counter() + estimate > deadline:
        return f"{NOT_ENOUGH_TIME} (about {estimate:.2g} s; it is cached once built)"
    return None


def applicable(conditions: FamilyConditions | None, quantities: dict) -> str | None:
    """Why the NLP does not apply to these recorded conditions (None when it does)."""
    if conditions is None:
        return "the family does not record linear conditions"
    if conditions.limited:
        return "the family's own limit QP (enforce_limits) is not linear in the knot data"
    m = conditions.space.layout.m
    if m < 2:
        return "one segment: no durations to trade"
    if m > NLP_MAX_SEGMENTS:
        return f"{m} segments is above the NLP's {NLP_MAX_SEGMENTS}"
    if not quantities:
        return "no limited quantity"
    other = sorted(set(quantities) - {"velocity", "acceleration", "jerk"})
    if other:
        return f"the NLP bounds velocity, acceleration and jerk, not {', '.join(other)}"
    return None


def position_bounds(request) -> np.ndarray | None:
    """(2, dof) [min; max] position bounds of a request (limits.position or its robot's; a side may be infinite), or None."""
    bounds = getattr(request, "position_bounds", None)
    return None if bounds is None or callable(bounds) else np.asarray(bounds, dtype=float)


def hermite_coefficients(padded: np.ndarray, h: np.ndarray, knots: np.ndarray, given: dict) -> np.ndarray:
    """(m, dof, 2p+2) coefficients of the odd-degree Hermite spline through the exact knots (m+1, dof) whose knot
    derivatives 1..p are those of an answer's coefficients padded (m, dof, 2p+2) (the mean of both sides at an
    interior knot), or the given ones {(knot, r): (dof,)}; h (m,): the durations. All in normalized units."""
    m, dof, width = padded.shape
    p = width // 2 - 1
    k = np.arange(width)
    states = [np.asarray(knots, dtype=float)]
    for r in range(1, p + 1):
        start = falling(np.array([r]), r)[0] * padded[:, :, r] / h[:, None] ** r
        end = (padded * falling(k, r)[None, None, :]).sum(axis=2) / h[:, None] ** r
        state = np.empty((m + 1, dof))
        state[0], state[m] = start[0], end[m - 1]
        state[1:m] = (end[:-1] + start[1:]) / 2
        for (knot, order), value in given.items():
            if order == r:
                state[knot] = value
        states.append(state)
    y = np.empty((m, dof, width))
    for r, state in enumerate(states):
        y[:, :, r] = state[:-1] * (h[:, None] ** r)
        y[:, :, p + 1 + r] = state[1:] * (h[:, None] ** r)
    return np.einsum("kl,mdl->mdk", hermite_matrix(p), y)


def critical_taus(nlp: DurationNLP, motion, previous: np.ndarray | None = None) -> np.ndarray:
    """(n_taus,) the movable collocation points: per quantity, segment and joint, the exact critical points of a
    normalized motion (the interior roots of the next derivative, an end where there are fewer) first, then the
    previous points but the oldest answer's (a memory of MEMORY answers); without previous, the remaining slots
    take the midpoints between the fixed points."""
    parts, at = [], 0
    for order in nlp.quantities:
        count = critical_count(nlp.layout.degrees, order)
        if not count:
            continue
        m, dof = nlp.m, nlp.dof
        _, tau = motion.segment_extremes(order)  # (m, dof, k): ends first, then the roots (missing ones at an end)
        roots = tau[:, :, 2 : 2 + count]
        if roots.shape[2] < count:
            roots = np.concatenate([roots, np.full(roots.shape[:2] + (count - roots.shape[2],), 0.5)], axis=2)
        size = m * dof * count * MEMORY
        if previous is None:
            fixed = fixed_taus(int(nlp.layout.degrees.max()), order)
            middles = (fixed[1:] + fixed[:-1]) / 2
            older = np.resize(middles, count * (MEMORY - 1))
            older = np.broadcast_to(older, (m, dof, older.size))
        else:
            older = previous[at : at + size].reshape(m, dof, count * MEMORY)[:, :, : count * (MEMORY - 1)]
        parts.append(np.concatenate([roots, older], axis=2).ravel())
        at += size
    return np.concatenate(parts) if parts else np.zeros(0)


def hermite_motion(breaks: np.ndarray, states: np.ndarray):
    """The odd-degree Hermite spline with knot derivatives states (p + 1, m + 1, dof) (positions, velocities, ...) at
    breaks (m + 1,): a PiecewisePolynomial of degree 2p + 1, in the units of its arguments."""
    breaks, states = np.asarray(breaks, dtype=float), np.asarray(states, dtype=float)
    p = states.shape[0] - 1
    h = np.diff(breaks)
    m, dof = h.size, states.shape[2]
    y = np.empty((m, dof, 2 * p + 2))
    for r in range(p + 1):
        y[:, :, r] = states[r, :-1] * (h[:, None] ** r)
        y[:, :, p + 1 + r] = states[r, 1:] * (h[:, None] ** r)
    return PiecewisePolynomial(breaks, np.einsum("kl,mdl->mdk", hermite_matrix(p), y))


class Exchange:
    """One run of the exchange method on one request (see the module docstring): what its rounds share.

    nlp: the structure's DurationNLP; deadline: time.perf_counter() instant; best_total: the normalized total
    duration an answer must beat; verification_s: the costliest verification so far [s] (a prediction before one);
    scalable: every given boundary derivative is zero (time scaling keeps them); exact_knots (m+1, dof) and
    given_ends {(knot, r): (dof,)}: the Hermite form on the exact knots (free_knot_states), or None and {}.
    outcome: the Outcome being found."""

    def __init__(self, request, normalization, nlp: DurationNLP, deadline: float, free_knot_states: bool, best_total: float,
                 verification_s: float, scalable: bool, exact_knots: np.ndarray | None, given_ends: dict):  # fmt: skip
        self.request, self.normalization, self.nlp, self.deadline = request, normalization, nlp, deadline
        self.free_knot_states, self.best_total, self.verification_s = free_knot_states, best_total, verification_s
        self.scalable, self.exact_knots, self.given_ends = scalable, exact_knots, given_ends
        self.bounds = position_bounds(request)
        self.degrees = None if nlp.layout.uniform else nlp.layout.degrees
        self.outcome = Outcome()

    def fits(self, seconds: float) -> bool:
        """Whether a step of this predicted cost ends by the deadline (when not, the wall time stopped the NLP)."""
        if time.perf_counter() + seconds <= self.deadline:
            return True
        self.outcome.timed_out = True
        return False

    def verified(self, durations: np.ndarray, coefficients: np.ndarray, start_time: float):
        """(trajectory, normalized motion, within) of an answer: normalized durations (m,) and stacked coefficients;
        its cost counts in verification_s."""
        began = time.perf_counter()
        try:
            normalization = self.normalization
            if self.free_knot_states:
                padded = self.nlp.layout.padded(coefficients)
                if self.exact_knots is not None:
                    padded = hermite_coefficients(padded, durations, self.exact_knots, self.given_ends)
                normalized = PiecewisePolynomial(np.concatenate([[0.0], np.cumsum(durations)]), padded.copy(), self.degrees)
                trajectory = normalization.restore(normalized)
            else:
                trajectory = replan(self.request, start_time, np.ldexp(durations, normalization.time_exponent))
                normalized = normalization.motion(trajectory)
            within = ratio_within(normalization.limit_ratio(normalized)) and not position_check(trajectory, self.bounds)
            return trajectory, normalized, within
        finally:
            self.verification_s = max(self.verification_s, time.perf_counter() - began)

    def consider(self, durations: np.ndarray, trajectory) -> None:
        """A verified answer: the outcome when shorter than the best so far."""
        total = float(durations.sum())
        if total < self.best_total * (1 - 1e-12):
            self.best_total = total
            self.outcome.durations, self.outcome.trajectory = np.ldexp(durations, self.normalization.time_exponent), trajectory

    def repair(self, durations: np.ndarray, coefficients: np.ndarray, normalized, start_time: float) -> None:
        """The answer stretched until it meets the limits, a candidate when verified."""
        limits = self.normalization.limits
        for _ in range(REPAIR_ROUNDS):
            if self.free_knot_states:
                if not self.scalable:
                    return
                worst = certification_factor(limit_ratios(normalized, limits)) * (1 + 1e-12)
            else:
                worst = max(float(segment_factors(normalized, limits).max()), 1.0) * (1 + 1e-12)
            if not np.isfinite(worst) or durations.sum() * worst >= self.best_total or not self.fits(self.verification_s):
                return
            durations = durations * worst
            trajectory, normalized, within = self.verified(durations, coefficients, start_time)
            if within:
                self.consider(durations, trajectory)
                return

    def run(self, motion, start_time: float, values, lower, upper, relative_weight: float, max_iterations: int) -> Outcome:
        """The rounds from a start, normalized (motion) and its start time [s] on the request's clock: values (value
        rows, dof), lower and upper (quantities, dof) bounds of the limit rows, all normalized; relative_weight: the
        cost's weight over the start's cost."""
        nlp, outcome, t0 = self.nlp, self.outcome, start_time
        h = np.diff(motion.breaks)
        x = nlp.layout.stacked(motion.coefficients)
        h_bounds = (h / H_RANGE, h * H_RANGE)
        taus, warm = critical_taus(nlp, motion), None
        for _ in range(EXCHANGE_ROUNDS):
            if not self.fits(self.verification_s):
                outcome.stopped = True
                break
            h_new, x_new, warm, stats = nlp.solve(
                h,
                x,
                values,
                taus,
                lower,
                upper,
                h_bounds,
                relative_weight,
                1.0,
                self.deadline - self.verification_s,
                max_iterations,
                multipliers=warm,
            )
            outcome.solves += 1
            outcome.iterations += stats["iterations"]
            outcome.status = stats["status"]
            outcome.stopped = outcome.status == STOPPED
            outcome.timed_out = outcome.timed_out or stats["timed_out"]
            if not (np.all(np.isfinite(h_new)) and np.all(h_new > 0) and np.all(np.isfinite(x_new))):
                break
            trajectory, normalized, within = self.verified(h_new, x_new, t0)
            if within:
                self.consider(h_new, trajectory)
                break
            taus = critical_taus(nlp, normalized, taus)
            h, x = h_new, x_new
            self.repair(h_new, x_new, normalized, t0)
            if outcome.stopped or self.best_total <= h_new.sum() * (1 + EXCHANGE_GAP):
                break
        return outcome


def normalized_values(conditions: FamilyConditions, normalization, dof: int) -> np.ndarray:
    """(value rows, dof) the family's given values in the NLP's normalized units: positions (q - q0) / 2^e_j, a
    derivative of order r times 2^(r e) / 2^e_j."""
    structure = conditions.space.structure()
    values = structure.write_values(conditions.space.values, np.empty((structure.value_rows.size, dof)))
    order = structure.value_order
    values = values - np.where(order[:, None] == 0, normalization.offset[None, :], 0.0)
    return np.ldexp(values, order[:, None] * normalization.time_exponent - normalization.position_exponents[None, :])


def limit_rows(request, normalization) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper), (quantities, dof) each: the normalized bounds of the limit rows in nlp_quantities' order, a
    margin inside (BOUND_MARGIN)."""
    limits, bounds = normalization.limits, position_bounds(request)
    upper = np.array([limits[q] for q in limits]) * (1 - BOUND_MARGIN)
    lower = -upper
    if bounds is not None:  # min <= q <= max, normalized: (bound - q0) / 2^e_j, a margin inside
        normalized = np.ldexp(bounds - normalization.offset[None, :], -normalization.position_exponents[None, :])
        upper = np.vstack([normalized[1:] - BOUND_MARGIN, upper])
        lower = np.vstack([normalized[:1] + BOUND_MARGIN, lower])
    return lower, upper


def hermite_targets(conditions: FamilyConditions, nlp: DurationNLP, normalization, values: np.ndarray) -> tuple[np.ndarray | None, dict]:
    """The Hermite form's exact knots (m+1, dof) and given boundary derivatives {(knot, r): (dof,)}, normalized (the
    NLP meets them to its tolerance only), or (None, {}) where its segments are not all of degree 2p + 1."""
    knots, layout = conditions.space.knot_positions, nlp.layout
    p = hermite_order(layout)
    if knots is None or not layout.uniform or layout.width != 2 * p + 2:
        return None, {}
    exact_knots = np.ldexp(np.asarray(knots, dtype=float) - normalization.offset, -normalization.position_exponents)
    given_ends, at = {}, 0
    for block in conditions.space.structure().value_blocks:
        rows = block.left.size
        if not block.knots and 1 <= block.order <= p and rows == 1:
            given_ends[(int(block.left[0]) + block.tau_left, block.order)] = values[at]  # (dof,) d^r q / dt^r, normalized
        at += rows
    return exact_knots, given_ends


def optimize(
    request,
    normalization,
    start,
    deadline: float,
    max_iterations: int,
    weight: float = 0.0,
    free_knot_states: bool = False,
    conditions: FamilyConditions | None = None,
    incumbent_s: float | None = None,
    verification_s: float = 0.0,
) -> Outcome:
    """Minimize the total duration of the request's family through its knots from a start (a PiecewisePolynomial on
    the request's clock, through the knots), in the normalized units of ``normalization``, by the exchange method
    (module docstring). With free_knot_states an answer over a limit is stretched by scaling it in time, where every
    given boundary derivative is zero; without, re-planned. deadline: time.perf_counter() instant; max_iterations:
    IPOPT iterations per solve; conditions: the request's recorded conditions (record_conditions), recorded here if
    None; incumbent_s: the verified duration [s] an answer must beat, None for the start's (then the start must be
    verified: a start that is not, e.g. another method's timing, comes with the best verified duration so far);
    verification_s: the predicted cost [s] of verifying an answer before one is measured (then the costliest
    measured): every solve ends that long before the deadline so that its answer's verification does too, and no step
    starts whose predicted cost would end past the deadline (``timed_out``)."""
    conditions = record_conditions(request) if conditions is None else conditions
    reason = start_reason(request, normalization, conditions, weight, free_knot_states, deadline)
    if reason is not None:
        return Outcome(reason=reason, timed_out=reason.startswith(NOT_ENOUGH_TIME))
    dof = start.dof
    quantities = nlp_quantities(request, normalization.limits)
    smoothness = weight > 0
    key = structure_key(conditions, dof, quantities, free_knot_states, smoothness)
    nlp, build_time_s = cached_nlp(key), 0.0
    if nlp is None:
        nlp = build_nlp(key, conditions, dof, quantities, free_knot_states, smoothness)
        build_time_s = nlp.build_time_s
    values = normalized_values(conditions, normalization, dof)
    scalable = not np.any(values[conditions.space.structure().value_order > 0])
    lower, upper = limit_rows(request, normalization)
    motion = normalization.motion(start)
    h0 = np.diff(motion.breaks)
    cost_start = float(nlp.cost(h0, nlp.layout.stacked(motion.coefficients))) if smoothness else 1.0
    relative_weight = weight / cost_start if smoothness and cost_start > 0 else 0.0
    best_total = float(h0.sum()) if incumbent_s is None else float(np.ldexp(incumbent_s, -normalization.time_exponent))
    exact_knots, given_ends = hermite_targets(conditions, nlp, normalization, values) if free_knot_states else (None, {})
    exchange = Exchange(request, normalization, nlp, deadline, free_knot_states, best_total, verification_s, scalable, exact_knots, given_ends)
    exchange.outcome.build_time_s = build_time_s
    return exchange.run(motion, start.start_time, values, lower, upper, relative_weight, max_iterations)
