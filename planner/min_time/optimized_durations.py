"""Optimized segment durations: the same family through the same knots, durations chosen for minimum time.

Algorithm (bounded by ``max_iterations`` and by ``max_wall_time_s`` or what is left of the request's time
budget, whichever is less: anytime, the best verified durations so far are returned at the cap, with a note):

1. the start: per-segment scaling with exact peaks, from the uniformly scaled breaks (feasible). Each round
   re-plans the family on the current durations h (m,) through the planner's own family solver, computes each
   segment's exact factor f_i = max over joints and limited orders r of (peak_{i,r} / limit_r)^(1/r), and sets
   h_i <- h_i * f_i (clipped to [1/4, 4] per round); each round's K h with K = max_i f_i, re-planned and
   checked exactly, is a candidate (re-planned, not scaled: given boundary velocities stay fixed). With a jerk
   limit the same rounds also run from Ruckig per segment's durations, and the shorter result is the start;
2. the NLP (planner.min_time.nlp): the durations and the family's coefficients under the family's own
   linear conditions, the limits at collocation points, IPOPT from the start, and an exchange method on the
   exact peaks of the family re-planned on its answer. Built once per structure and cached;
3. with ``free_knot_states``: the free NLP (C1 cubic / C2 quintic Hermite) from the family's answer, the family's
   NLP having FAMILY_SHARE of the wall time; when it does not finish, first from a peer's timing (Ruckig per
   segment's with a jerk limit, TOPP-RA's without: ``peer_starts``), every answer verified, the shortest kept.

The cap holds by prediction (``Budget``), since re-plans, checks, Ruckig's and TOPP-RA's runs and IPOPT's iterations
cannot be cut: the time of ANSWER_VERIFICATIONS verifications (one timed on the uniformly scaled start) is kept for
the answer, and a stage starts only when its predicted cost fits what is left: a per-segment scaling round (the
costliest one so far), Ruckig's start and the peers' (per segment and joint), the NLP's build, an IPOPT iteration and
an answer's verification (planner.min_time.nlp.exchange), the polish (its simplex and its first m + 1 evaluations).
The figures behind these choices are in docs/design-decisions.md ("Optimized durations").

The shortest verified candidate is kept, so the answer is never worse than the start (itself never worse than
uniform scaling) and always meets the limits by its exact peaks. Where the NLP does not apply (one segment, a
family without linear conditions, ``enforce_limits``, more than NLP_MAX_SEGMENTS segments) a bounded
Nelder-Mead on the log-durations polishes the start instead, as before the NLP.

A single segment (quintic) has no durations to trade: with zero boundary velocity/acceleration the result
is the uniform scaling duration; with non-zero ones it is the re-planned (not scaled) minimum.
"""

from __future__ import annotations

import time
from typing import Annotated

import numpy as np
from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict

from ..analysis import position_check
from ..caps import CAPS
from ..families import FAMILIES
from ..limits import ratio_within
from ..types import StrictInt
from . import nlp
from .method import MethodContext, MethodResult, MinTimeMethod
from .replanning import replan
from .uniform import segment_factors

STEP_CLIP = 4.0
POLISH_EVALUATIONS_PER_ROUND = 10
FEASIBILITY_ROUNDS = 8
CONVERGED = 1e-7
FREE_KNOT_FAMILY_NAMES = tuple(name for name, family in FAMILIES.items() if family.free_knot_states)
"""The families whose interior knot states free_knot_states frees (the registry's ``Family.free_knot_states``), for the texts."""
START_ROUNDS = 12
"""Per-segment scaling rounds at most before the NLP (its start); without the NLP, max_iterations."""
ANSWER_VERIFICATIONS = 3
"""Time kept before the cap for the answer, in verifications (its exact peak ratio, its binding limits and the
comparison's position check cost about one each), a verification timed on the uniformly scaled start."""
FIRST_ROUND_VERIFICATIONS = 3
"""A per-segment scaling round predicted before one is measured, in verifications (two re-plans, the factors and a
verification: measured 56 ms against a 22 ms verification on the 20,000-knot 7-joint spline)."""
POLISH_MAX_SEGMENTS = 5000
"""Segments above which Nelder-Mead does not polish whatever the time: it holds an (m + 1, m) simplex (200 MB at 5000,
3.2 GB at 20,000 segments, where building and sorting it took 23 s and overshot a 15 s cap by 20 s). Below, it runs
only when its least cost (``_polish_cost``: the simplex and its m + 1 first evaluations) fits the time left."""
POLISH_SECONDS_PER_SIMPLEX_ENTRY = 2e-7
"""Building and sorting Nelder-Mead's simplex per entry [s], twice the measured 1e-7 (m = 5000: 2.5 s on 2 shared cores)."""
RUCKIG_SECONDS_PER_SEGMENT_JOINT = 2e-4
"""Ruckig per segment's durations (the jerk-limited start), predicted per segment and joint [s], twice the measured
1e-4 (0.95 s for 5000 segments x 2 joints, 3-5e-5 at 200 x 7)."""
PEER_SECONDS = 0.05
PEER_SECONDS_PER_SEGMENT_JOINT = 2e-4
"""A peer's start for the free NLP predicted [s]: PEER_SECONDS plus this per segment and joint (measured warm, TOPP-RA's
at 200 grid points and Ruckig's: 20-50 ms at 20 to 200 segments x 7 joints)."""
TOPPRA_IMPORT_SECONDS = 2.0
"""Importing toppra, predicted where no earlier call did (measured 1.0-1.7 s; the service's workers import it at start)."""


def peer_cost(context: MethodContext) -> float:
    """The predicted cost [s] of ``peer_starts(context, conditions)``: TOPP-RA's without a jerk limit, Ruckig's with."""
    import sys

    cost = PEER_SECONDS + PEER_SECONDS_PER_SEGMENT_JOINT * context.trajectory.segment_count * context.trajectory.dof
    if "jerk" not in context.normalization.limits and "toppra" not in sys.modules:
        cost += TOPPRA_IMPORT_SECONDS
    return cost


BINDING_RATIO = 1 - 1e-6
"""A segment's peak at or above this share of its limit binds."""
MAX_BINDING_REPORTED = 20


class OptimizedDurationsOptions(BaseModel):
    """Options of the segment-duration optimization."""

    model_config = ConfigDict(extra="forbid")
    max_iterations: StrictInt = Field(200, ge=1, le=2000, description="Iterations at most: IPOPT's per solve, and the start's re-planning rounds.")
    max_wall_time_s: Annotated[float, Strict(), AllowInfNan(False), Field(gt=0, le=CAPS.max_optimized_durations_wall_time_s)] = Field(
        5.0, description="Wall-time budget in s (the best feasible breaks so far are returned)."
    )
    weight_smoothness: Annotated[float, Strict(), AllowInfNan(False), Field(ge=0, le=1e3)] = Field(
        0.0,
        description="Weight of the family's own cost (relative to the start's) beside the total time; 0: minimum time only.",
    )
    free_knot_states: Annotated[bool, Strict()] = Field(
        False,
        description=f"{', '.join(FREE_KNOT_FAMILY_NAMES)}: the interior knot velocities (and accelerations for degree 5) become NLP "
        "variables too: a C1 cubic or C2 quintic Hermite spline instead of the family's C2 or C4 one (returned as knot states).",
    )


class Budget:
    """The wall time of one run. deadline: time.perf_counter() instant of the cap; until: the deadline less the time
    kept for building the answer (``keep``), the instant every stage ends by; capped: a stage stopped, or was left
    out, because its predicted cost did not fit (the answer is the best verified one by then)."""

    def __init__(self, deadline: float):
        self.deadline = self.until = deadline
        self.capped = False

    def keep(self, seconds: float) -> None:
        """Keep this long [s] before the deadline for building the answer."""
        self.until = self.deadline - seconds

    def fits(self, seconds: float) -> bool:
        """Whether a step of this predicted cost [s] ends by ``until`` (when not, ``capped``)."""
        if time.perf_counter() + seconds <= self.until:
            return True
        self.capped = True
        return False


def _per_segment_scaling(request, start, scaled, factors, feasible, rounds_at_most, budget: Budget, round_s: float):
    """The per-segment scaling fixed point (module docstring, step 1): (best durations (m,) [s] or None, its
    re-planned trajectory or None, rounds run, a round's cost [s]). A round (its re-plans and checks cannot be cut)
    starts only when it fits the budget by round_s, its predicted cost, then by the costliest round measured."""
    h = np.diff(scaled.breaks)
    best_h, best = None, None
    rounds, measured = 0, 0.0
    for _ in range(rounds_at_most):
        if not budget.fits(measured or round_s):
            break
        began = time.perf_counter()
        rounds += 1
        current = replan(request, start, h)
        factor = factors(current)
        worst = float(factor.max())
        if not np.isfinite(worst) or worst <= 0:
            break
        candidate_h = h * worst
        if best is None or candidate_h.sum() < best_h.sum() * (1 - 1e-12):
            candidate = current if worst == 1.0 else replan(request, start, candidate_h)
            if feasible(candidate):
                best_h, best = candidate_h, candidate
        measured = max(measured, time.perf_counter() - began)
        if np.max(np.abs(factor - 1.0)) < CONVERGED:
            break
        step = np.clip(np.where(factor > 0, factor, 1.0 / STEP_CLIP), 1.0 / STEP_CLIP, STEP_CLIP)
        h = h * step
        h = np.maximum(h, 1e-6 * h.sum())
    return best_h, best, rounds, measured or round_s


FAMILY_SHARE = 0.3
"""With free_knot_states: the share of the wall time the family's own NLP may take; when it does not finish, the free
NLP starts from a peer's timing (Ruckig per segment's with a jerk limit, TOPP-RA's without) before the family's
answer (the measurements behind the share: docs/design-decisions.md, "Optimized durations")."""
PEER_START_GRIDPOINTS = 200
"""TOPP-RA's grid intervals for the free_knot_states start (a start need not be exact; 5x cheaper than 1000)."""


def ruckig_durations(context: MethodContext) -> np.ndarray | None:
    """(m,) [s] Ruckig per segment's segment durations through the planned knots (its targets: the knot states of
    the plan or of the uniformly scaled plan), or None where Ruckig does not apply or fails. A start for the
    per-segment scaling with a jerk limit (a shorter one than the uniformly scaled breaks: docs/design-decisions.md)."""
    from . import ruckig_method

    normalization = context.normalization
    if "velocity" not in normalization.limits or "acceleration" not in normalization.limits:
        return None
    try:
        targets = ruckig_method.knot_targets("per_segment", context.trajectory, context.baseline, normalization)
        if isinstance(targets, str):
            return None
        position, velocity, acceleration, knot_times, _ = targets
        _, durations = ruckig_method.segment_profiles(np.stack([position, velocity, acceleration]), normalization.limits, knot_times)
    except Exception:  # noqa: BLE001 (a start is optional: ruckig's failures leave it out)
        return None
    durations = np.ldexp(np.asarray(durations, dtype=float), normalization.time_exponent)
    return durations if durations.size == context.trajectory.segment_count and np.all(durations > 0) else None


def peer_starts(context: MethodContext, conditions, which: tuple | None = None) -> list[tuple[str, object]]:
    """Other starts of the free_knot_states NLP, [(label, Hermite spline in the request's units)]: TOPP-RA's time
    parametrization of the planned path (its knot arrival times and its velocities, and accelerations for degree 5,
    at the knots) and Ruckig per segment's (its segment durations and its target knot states), where they apply.
    Not verified (nlp.optimize with incumbent_s verifies every answer from them). which: the names of those two
    methods or one of them; None: Ruckig's with a jerk limit (TOPP-RA ignores it), TOPP-RA's without.

    ``run`` takes them only when the family's own NLP did not finish: from a finished one the free NLP finds the same
    optimum or a better one than from either, at the cost of a peer's run and a solve (docs/design-decisions.md)."""
    from . import ruckig_method, toppra_method
    from .normalization import Normalization

    if not nlp.hermite_start_applies(conditions):
        return []
    request, trajectory, normalization = context.request, context.trajectory, context.normalization
    p = nlp.hermite_order(conditions.space.layout)
    limits = normalization.limits
    toppra, ruckig = toppra_method.METHOD.name, ruckig_method.METHOD.name
    if which is None:
        which = (ruckig,) if "jerk" in limits else (toppra,)
    starts = []
    honoured = [q for q in toppra_method.HONOURED if q in limits]
    if honoured and toppra in which:
        try:
            units = normalization if "jerk" not in limits else Normalization.of(trajectory, {q: request.limit_arrays[q] for q in honoured})
            path = units.path(trajectory)
            retiming = toppra_method.retime(trajectory, units, PEER_START_GRIDPOINTS)
            times, states = toppra_method.knot_timing(retiming, path, p + 1)
            if np.all(np.diff(times) > 0) and np.all(np.isfinite(states)):
                starts.append(("TOPP-RA's timing", units.restore(nlp.hermite_motion(times, states))))
        except Exception:  # noqa: BLE001 (a start is optional: toppra's failures leave it out)
            pass
    if "velocity" in limits and "acceleration" in limits and ruckig in which:
        try:
            targets = ruckig_method.knot_targets("per_segment", trajectory, context.baseline, normalization)
            if not isinstance(targets, str):
                position, velocity, acceleration, knot_times, _ = targets
                states = np.stack([position, velocity, acceleration])[: p + 1]
                _, durations = ruckig_method.segment_profiles(np.stack([position, velocity, acceleration]), limits, knot_times)
                times = np.concatenate([[0.0], np.cumsum(durations)])
                if np.all(np.diff(times) > 0):
                    starts.append(("Ruckig per segment's timing", normalization.restore(nlp.hermite_motion(times, states))))
        except Exception:  # noqa: BLE001 (ruckig's failures leave this start out)
            pass
    return starts


def binding_limits(trajectory, normalization) -> list[dict]:
    """Where the limits bind: per segment, joint and quantity whose exact peak is at BINDING_RATIO of its limit or
    above, {segment, joint, quantity, time [s], ratio}, the highest ratios first (at most MAX_BINDING_REPORTED)."""
    from ..qp import QUANTITY_ORDER

    motion = normalization.motion(trajectory)
    found = []
    for quantity, limit in normalization.limits.items():
        values, taus = motion.segment_extremes(QUANTITY_ORDER[quantity])  # (m, dof, k)
        ratios = np.abs(values) / limit[None, :, None]
        best = ratios.argmax(axis=2)
        peak = np.take_along_axis(ratios, best[:, :, None], axis=2)[:, :, 0]
        tau = np.take_along_axis(taus, best[:, :, None], axis=2)[:, :, 0]
        for segment, joint in zip(*np.nonzero(peak >= BINDING_RATIO)):
            at = trajectory.breaks[segment] + tau[segment, joint] * trajectory.intervals[segment]
            found.append(
                {"segment": int(segment), "joint": int(joint), "quantity": quantity, "time": float(at), "ratio": float(peak[segment, joint])}
            )
    found.sort(key=lambda b: -b["ratio"])
    return found[:MAX_BINDING_REPORTED]


def _continuity(request, trajectory) -> str | None:
    """'C<k>' of the answer at its interior knots (the family's own continuity), None for one segment."""
    conditions = nlp.record_conditions(request)
    if conditions is None or trajectory.segment_count < 2:
        return None
    order = nlp.continuity_order(conditions.space.structure(), free_knot_states=False)
    return None if order is None else f"C{order}"


def run(context: MethodContext) -> MethodResult:
    """Entry {status, duration, breaks, iterations, solver, solver_status, start_duration, max_limit_ratio,
    binding_limits, continuity, notes} and the re-planned trajectory, or None.

    Anytime: it stops at min(max_wall_time_s, what is left of the request's time budget) and returns the
    best verified durations found by then, with a note saying so. Every check is exact, in the normalized
    units (planner.min_time.normalization)."""
    request, trajectory, scaled, normalization = context.request, context.trajectory, context.baseline, context.normalization
    budget_s = context.remaining_s()
    if "times" not in type(request).model_fields:  # trapezoidal, double_s: built from their limits, no knot times to choose
        return MethodResult(
            {
                "status": "not_applicable",
                "message": f"{request.method} takes no knot times to re-plan: it is built minimum-time under its limits already",
            }
        )
    if scaled is None:
        return MethodResult({"status": "not_applicable", "message": "no feasible starting point: uniform scaling is not applicable to this motion"})
    options = request.optimized_durations
    started = time.perf_counter()
    wall_time = options.max_wall_time_s if budget_s is None else min(options.max_wall_time_s, budget_s)
    deadline = started + wall_time
    budget = Budget(deadline)

    def factors(candidate):
        return segment_factors(normalization.motion(candidate), normalization.limits)

    bounds = nlp.position_bounds(request)

    def feasible(candidate) -> bool:
        return ratio_within(normalization.limit_ratio(normalization.motion(candidate))) and not position_check(candidate, bounds)

    scaled_feasible = feasible(scaled)  # the fallback, verified here: its cost is a verification's
    verification_s = time.perf_counter() - started
    budget.keep(ANSWER_VERIFICATIONS * verification_s)
    start = trajectory.start_time
    conditions = nlp.record_conditions(request)
    why_not = nlp.applicable(conditions, normalization.limits)
    rounds_at_most = options.max_iterations if why_not is not None else min(START_ROUNDS, options.max_iterations)
    best_h, best, rounds, round_s = _per_segment_scaling(
        request, start, scaled, factors, feasible, rounds_at_most, budget, FIRST_ROUND_VERIFICATIONS * verification_s
    )
    notes = []
    m, dof = trajectory.segment_count, trajectory.dof
    if "jerk" in normalization.limits and m > 1 and budget.fits(RUCKIG_SECONDS_PER_SEGMENT_JOINT * m * dof + round_s):
        peer_durations = ruckig_durations(context)
        if peer_durations is not None and budget.fits(round_s):
            ruckig_h, ruckig_best, more, round_s = _per_segment_scaling(
                request, start, replan(request, start, peer_durations), factors, feasible, rounds_at_most, budget, round_s
            )
            rounds += more
            if ruckig_best is not None and (best_h is None or ruckig_h.sum() < best_h.sum() * (1 - 1e-12)):
                best_h, best = ruckig_h, ruckig_best
                notes.append("the start: per-segment scaling from Ruckig per segment's durations (shorter than from the uniformly scaled breaks)")
    free_answer = False
    start_duration = None if best is None else best.duration
    family_best = best  # the family's own shortest verified answer (the free NLP's verified start)
    solver, solver_status, iterations = "per_segment_scaling", None, rounds
    free_requested = options.free_knot_states and FAMILIES[request.method].free_knot_states
    free = {"tried": [], "reason": None, "found": False, "iterations": 0, "status": None}

    def free_from(label: str, start_motion, until: float, verified: bool) -> None:
        """The free_knot_states NLP from one start until a perf_counter() instant; its answer kept when shorter."""
        nonlocal best_h, best, free_answer, solver
        if free["reason"] is not None or not budget.fits(round_s):
            free["tried"].append(f"{label}: not run (wall-time cap)")
            return
        incumbent = None if verified else (best.duration if best is not None else scaled.duration)
        answer = nlp.optimize(
            request, normalization, start_motion, until, options.max_iterations, options.weight_smoothness, True, conditions, incumbent, round_s
        )
        budget.capped = budget.capped or answer.timed_out
        if answer.reason is not None:
            free["reason"] = answer.reason
            return
        solver = "ipopt"
        free["iterations"] += answer.iterations
        free["status"] = answer.status
        if answer.stopped:
            notes.append(f"free_knot_states from {label}: IPOPT stopped at the wall-time cap or max_iterations ({answer.solves} solves)")
        found = answer.durations is not None and (best_h is None or answer.durations.sum() < best_h.sum() * (1 - 1e-12))
        if found:
            best_h, best, free_answer, free["found"] = answer.durations, answer.trajectory, True, True
        free["tried"].append(f"{label} ({start_motion.duration:.6g} s): " + (f"{answer.durations.sum():.9g} s" if found else "nothing shorter"))

    if why_not is None and budget.fits(round_s):
        family_deadline = min(budget.until, started + FAMILY_SHARE * wall_time) if free_requested else budget.until
        outcome = nlp.optimize(
            request, normalization, scaled, family_deadline, options.max_iterations, options.weight_smoothness, False, conditions, None, round_s
        )
        budget.capped = budget.capped or (outcome.timed_out and family_deadline >= budget.until)
        if outcome.reason is not None:
            notes.append(f"the NLP was not run: {outcome.reason}; this is the per-segment scaling start")
        else:
            solver, solver_status, iterations = "ipopt", outcome.status, outcome.iterations
        if outcome.durations is not None and (best_h is None or outcome.durations.sum() < best_h.sum() * (1 - 1e-12)):
            best_h, best, free_answer = outcome.durations, outcome.trajectory, False
        if outcome.durations is not None and (family_best is None or outcome.durations.sum() < family_best.duration * (1 - 1e-12)):
            family_best = outcome.trajectory
        if outcome.stopped:
            share = f" (its share {FAMILY_SHARE:g} of it with free_knot_states)" if family_deadline < budget.until else ""
            notes.append(f"IPOPT stopped at the wall-time cap{share} or max_iterations ({outcome.solves} solves, {outcome.iterations} iterations)")
        if free_requested and budget.fits(round_s):
            free_can_start = nlp.start_reason(request, normalization, conditions, options.weight_smoothness, True, budget.until)
            if (outcome.stopped or outcome.reason is not None) and free_can_start is None:  # the family's NLP did not finish: a peer's timing first
                if budget.fits(peer_cost(context)):
                    for label, start_motion in peer_starts(context, conditions):
                        free_from(label, start_motion, budget.until, verified=False)
            free_from("the family's answer", family_best if family_best is not None else scaled, budget.until, verified=True)
    elif why_not is None:
        notes.append("no time was left for the NLP after the per-segment scaling start")
    if free_requested and why_not is None:
        iterations += free["iterations"]
        solver_status = free["status"] or solver_status
        if free["reason"] is not None:
            notes.append(f"free_knot_states: the NLP was not run: {free['reason']}")
        else:
            if len(free["tried"]) > 1:
                notes.append("free_knot_states: NLP starts (every answer verified, the shortest kept): " + "; ".join(free["tried"]))
            if not free["found"]:
                notes.append("free_knot_states: the free knot states found nothing shorter than the family's own; this is the family's answer")
    if why_not is not None and best is not None and best_h.size > 1:
        if best_h.size > POLISH_MAX_SEGMENTS:
            notes.append(f"no Nelder-Mead polish above {POLISH_MAX_SEGMENTS} segments (its simplex grows with their square)")
        elif budget.fits(_polish_cost(best_h.size, round_s)):
            polished = _polish(request, start, factors, feasible, best_h, budget, options.max_iterations * POLISH_EVALUATIONS_PER_ROUND, round_s)
            solver = "nelder_mead"
            if polished is not None and polished[0].sum() < best_h.sum() * (1 - 1e-12):
                best_h, best = polished
    if options.free_knot_states and not FAMILIES[request.method].free_knot_states:
        notes.append(f"free_knot_states applies to {' and '.join(FREE_KNOT_FAMILY_NAMES)}, not {request.method}: the family's own continuity")
    if why_not is not None and trajectory.segment_count > 1:
        notes.append(f"the NLP does not apply ({why_not}): per-segment scaling and Nelder-Mead on the log-durations instead")
    out_of_time = budget.capped or time.perf_counter() > budget.until
    if best is None and out_of_time and scaled_feasible:
        best = scaled
        notes.append("no re-planned candidate was verified before the wall-time cap: this is the uniformly scaled plan it started from")
    if best is None:
        return MethodResult({"status": "failed", "message": "no re-planned candidate met the limits"})
    if out_of_time:
        cap = "the request's remaining time budget" if budget_s is not None and budget_s < options.max_wall_time_s else "max_wall_time_s"
        notes.append(f"stopped at the wall-time cap ({wall_time:.3g} s, {cap}): the best verified durations so far (anytime)")
    entry = {
        "status": "ok",
        "duration": best.duration,
        "breaks": best.breaks,
        "iterations": iterations,
        "solver": solver,
        "start_duration": start_duration if start_duration is not None else scaled.duration,
        "max_limit_ratio": normalization.limit_ratio(normalization.motion(best)),
        "binding_limits": binding_limits(best, normalization),
    }
    if solver_status is not None:
        entry["solver_status"] = solver_status
    if free_answer:
        p = nlp.hermite_order(conditions.space.layout)
        entry["continuity"] = f"C{p}"
        states = best.knot_states(p + 1)  # (p + 1, N, dof)
        entry["knot_velocities"] = states[1]
        if p >= 2:
            entry["knot_accelerations"] = states[2]
        notes.append(
            f"free_knot_states: a C{p} Hermite spline through the knots with the NLP's knot velocities"
            + (" and accelerations" if p >= 2 else "")
            + " (its Hermite form on the exact knots, verified by its exact peaks); re-planning the family on these breaks gives its own C"
            + f"{nlp.continuity_order(conditions.space.structure(), False)} spline instead"
        )
    else:
        continuity = _continuity(request, best)
        if continuity is not None:
            entry["continuity"] = continuity
    if trajectory.segment_count == 1:
        notes.append(
            "one segment: no durations to trade; this is the re-planned minimum (uniform scaling when the boundary velocities and accelerations are zero)"
        )
    if notes:
        entry["notes"] = notes
    return MethodResult(entry, best)


METHOD = MinTimeMethod(
    "optimized_durations",
    run,
    summary="the same family through the same knots, its segment durations minimized under the limits (an IPOPT NLP over "
    "the durations and the family's coefficients, every answer re-planned and verified exactly); its breaks go straight "
    "back to /v1/plan as times",
    Options=OptimizedDurationsOptions,
    same_path=False,
    anytime=True,
    details=lambda entry: ["breaks [" + ", ".join(f"{t:.4f}" for t in entry["breaks"]) + "]"] if "breaks" in entry else [],
    colour="#2ca02c",
    line_style="-.",
)


class _OutOfTime(Exception):
    pass


def _polish_cost(segments: int, round_s: float) -> float:
    """The least cost [s] of a polish that can find anything: building and sorting its (m + 1, m) simplex, its m + 1
    first evaluations (a re-plan and the factors: half a round each) and a feasibility round (round_s: a round's)."""
    return POLISH_SECONDS_PER_SIMPLEX_ENTRY * (segments + 1) * segments + (segments + 1) * round_s / 2 + round_s


def _polish(problem, start, factors, feasible, h, budget: Budget, max_evaluations, round_s: float = 0.0):
    """Nelder-Mead on log h of T(h) = max_i f_i(h) * sum(h) (scale-free for rest-to-rest ends), then made feasible.

    factors(trajectory) -> (m,) segment factors, feasible(trajectory) -> bool: the exact checks. Ties the
    fixed point cannot break (a peak at a knot shared by two segments, 4-3-4) are left here. budget: everything
    ends by its ``until``: the search stops where its next evaluation (the costliest so far) would end past it less a
    feasibility round (round_s: predicted, then measured) and the simplex's sort, and says so (``budget.capped``).
    Returns (durations (m,), re-planned trajectory) verified against the limits, or None (also when the
    time runs out first).
    """
    from scipy.optimize import minimize

    scale = h.sum()
    search_until = budget.until - round_s - POLISH_SECONDS_PER_SIMPLEX_ENTRY * (h.size + 1) * h.size
    evaluation_s = [0.0]

    def total(log_h):
        if time.perf_counter() + evaluation_s[0] > search_until:
            budget.capped = True
            raise _OutOfTime
        began = time.perf_counter()
        durations = scale * np.exp(log_h)
        factor = factors(replan(problem, start, durations))
        evaluation_s[0] = max(evaluation_s[0], time.perf_counter() - began)
        return float(factor.max() * durations.sum())

    x0 = np.log(h / scale)
    try:
        best = [x0, total(x0)]
    except _OutOfTime:
        return None

    def remember(x):
        value = total(x)
        if value < best[1]:
            best[0], best[1] = np.array(x), value
        return value

    try:
        minimize(remember, x0, method="Nelder-Mead", options={"maxfev": max_evaluations, "xatol": 1e-7, "fatol": 1e-10, "adaptive": h.size > 3})
    except _OutOfTime:
        pass
    durations = scale * np.exp(best[0])
    for _ in range(FEASIBILITY_ROUNDS):  # re-planned, not scaled: repeat until the exact check passes
        if not budget.fits(round_s):
            return None
        began = time.perf_counter()
        current = replan(problem, start, durations)
        worst = float(factors(current).max())
        durations = durations * worst
        candidate = replan(problem, start, durations)
        if feasible(candidate):
            return durations, candidate
        durations = durations * (1 + 1e-9)
        round_s = max(round_s, time.perf_counter() - began)
    return None
