"""The profiles' compiled kernels (numba): the closed forms of the commonest profile request (one move, every joint from
rest to rest, time-synchronized, minimum time, no ``duration``) from the profiles to the assembled pieces in one call, the
rest-to-rest closed forms the pure-Python profiles share (the cruise velocity of a stretched double-S), and the binding-
phase rule every profile path uses.

The formulas are those of planner.profiles.double_s and planner.profiles.trapezoidal in that case (module docstrings
there), with the same phase-rounding rules (planner.profiles.constants); the assembly is the general path's (the union of
the joints' phase boundaries, each joint's phase Taylor-shifted to each piece and normalized by its length). Compiled with
numba (``cache=True``: compiled once per machine, then loaded): at a handful of joints a Python or numpy version spends
its time in per-operation overhead (some 40 numpy calls and a few thousand interpreted float operations), which here is
a single call. Any other request, or an input the general functions would reject (a zero displacement, a non-finite or
non-positive limit), returns None from ``rest_to_rest``: the general path answers it, with its messages.

``tests/planner/profiles/test_fast_path.py`` holds this path equal to the general one (each joint's profile built,
stretched and assembled one by one) to 1e-12; ``tests/planner/profiles/test_compiled_kernels.py`` holds the kernels
against plain references.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import compiled
from .constants import MAX_BINDING_PHASES, MERGE, PEAK_PHASES, ROUNDING, SHARE, ZERO_PHASE


@compiled
def _change(delta, A, J):
    """(jerk phase, constant-acceleration phase) [s] of the minimal-time velocity change delta > 0 (double_s._change)."""
    if delta * J >= A * A:
        return A / J, max(delta / A - A / J, 0.0)
    return math.sqrt(delta / J), 0.0


@compiled
def _double_s_phases(out, height, peak, cruise, A, J):
    """Write the 7 durations [s] of the rest-to-rest change 0 -> peak, cruise, peak -> 0 into out (double_s._build's
    rounding rules)."""
    if peak > ZERO_PHASE * peak:
        jerk_time, constant_time = _change(peak, A, J)
    else:
        jerk_time, constant_time = 0.0, 0.0
    if not constant_time > ZERO_PHASE * A / J:
        constant_time = 0.0
    if not cruise * peak > ZERO_PHASE * height:
        cruise = 0.0
    out[0] = out[2] = out[4] = out[6] = jerk_time
    out[1] = out[5] = constant_time
    out[3] = cruise


@compiled
def cruise_velocity_below_full_acceleration(height, A, J, duration):
    """Rest to rest, the cruise velocity vc (< A^2/J) whose profile takes `duration` [s]: 2 sqrt(vc/J) + height/vc =
    duration; with x = sqrt(vc), x^3 - (duration sqrt(J)/2) x^2 + height sqrt(J)/2 = 0, its smaller positive root (a
    contracting fixed-point iteration, then Newton steps to machine precision) [units/s]."""
    a2, a0 = -duration * math.sqrt(J) / 2.0, height * math.sqrt(J) / 2.0  # x^3 + a2 x^2 + a0 = 0, a2 < 0 < a0
    # the smaller positive root is the fixed point of x = sqrt(a0 / (-a2 - x)), a contraction there (factor x^3 / (2 a0) <= 1/2
    # since D(peak) <= height), free of the cancellation of the trigonometric form; then Newton steps
    start = math.sqrt(a0 / -a2)
    x = start
    for tolerance in (1e-4, 1e-16):  # to 1e-4 (the error at least halves each step), then Newton, quadratic from there
        x = start
        for _ in range(200):
            following = math.sqrt(a0 / (-a2 - x))
            if abs(following - x) <= tolerance * following:
                x = following
                break
            x = following
        newton = x
        for _ in range(6):
            slope = 3.0 * newton * newton + 2.0 * a2 * newton
            if slope == 0.0:
                break
            step = (newton**3 + a2 * newton * newton + a0) / slope
            newton -= step
            if abs(step) <= 1e-16 * newton:
                break
        if 0.0 < newton <= -2.0 * a2 / 3.0 and abs(newton - x) <= 2e-4 * x:  # still the smaller root (left of f's minimum)
            return newton * newton
    return x * x


@compiled
def rest_to_rest_peak_velocity(height, V, A, J):
    """Rest to rest without a cruise (the two changes cover height > 0 before reaching V), the peak velocity vp of D(vp) =
    height in closed form [units/s]: (height sqrt(J)/2)^(2/3) when vp < A^2/J, else 2 A height / (A^2/J + sqrt((A^2/J)^2 +
    4 A height)); at most V."""
    full = A * A / J  # velocity change that just reaches A
    peak = (height * math.sqrt(J) / 2.0) ** (2.0 / 3.0)
    if peak >= full:
        peak = 2.0 * A * height / (full + math.sqrt(full * full + 4.0 * A * height))
    return min(peak, V)


@compiled
def rest_to_rest_cruise_velocity(height, A, J, duration):
    """Rest to rest, the cruise velocity vc whose profile takes `duration` (> the minimum) [units/s], in closed form.

    duration(vc) = T(vc) + height/vc decreases on (0, peak]. When vc >= A^2/J: vc/A + A/J + height/vc = duration,
    the smaller root of vc^2 - (A duration - A^2/J) vc + A height = 0; otherwise
    cruise_velocity_below_full_acceleration."""
    full = A * A / J
    jerk_time, constant_time = _change(full, A, J)
    change = 2.0 * jerk_time + constant_time  # T(A^2/J)
    reach = 0.5 * full * change
    reach += reach  # D(A^2/J)
    if reach <= height and duration <= change + change + (height - reach) / full:
        b = A * duration - full  # both changes reach A
        return 2.0 * A * height / (b + math.sqrt(max(b * b - 4.0 * A * height, 0.0)))
    return cruise_velocity_below_full_acceleration(height, A, J, duration)


@compiled
def _moving(q0, q1, limits):
    """Every joint moves between finite positions under finite positive limits (limits: (k, dof))."""
    for j in range(q0.size):
        if not (-math.inf < q0[j] < math.inf and -math.inf < q1[j] < math.inf) or q1[j] == q0[j]:
            return False
        for k in range(limits.shape[0]):
            if not 0.0 < limits[k, j] < math.inf:
                return False
    return True


@compiled
def _phase_table(start_time, end, q0, durations, values, order):
    """Each joint's phase boundaries (dof, P+1) [s] (start_time + the running sum, the last exactly end), its local
    power-basis coefficients per phase (dof, P, order + 1) from rest at q0, and the state reached at its end (3, dof):
    values (dof, P) is each phase's constant highest derivative (the jerk, order 3, or the acceleration, order 2)."""
    dof, phases = durations.shape
    breaks = np.empty((dof, phases + 1))
    rows = np.zeros((dof, phases, order + 1))
    ends = np.empty((3, dof))
    for j in range(dof):
        q, v, a, t = q0[j], 0.0, 0.0, 0.0
        breaks[j, 0] = start_time
        for p in range(phases):
            tau, value = durations[j, p], values[j, p]
            rows[j, p, 0], rows[j, p, 1] = q, v
            if order == 3:
                rows[j, p, 2], rows[j, p, 3] = a / 2.0, value / 6.0
                q, v, a = q + tau * (v + tau * (a / 2.0 + tau * value / 6.0)), v + tau * (a + tau * value / 2.0), a + tau * value
            else:
                rows[j, p, 2] = 0.5 * value
                q, v, a = q + v * tau + 0.5 * value * tau * tau, v + value * tau, value
            t += tau
            breaks[j, p + 1] = start_time + t
        breaks[j, phases] = end  # the duration exactly, not a sum of phases
        ends[0, j], ends[1, j], ends[2, j] = q, v, a
    return breaks, rows, ends


@compiled
def double_s_durations(q0, q1, V, A, J):
    """The time-synchronized minimum-time double-S phases, rest to rest: (durations (dof, 7) [s], jerks (dof, 7), each
    joint's minimum (dof,) [s], the common duration [s])."""
    dof = q0.size
    durations = np.empty((dof, 7))
    minimum = np.empty(dof)
    for j in range(dof):
        height, v, a, jerk = abs(q1[j] - q0[j]), V[j], A[j], J[j]
        jerk_time, constant_time = _change(v, a, jerk)
        at_limit = 0.5 * v * (2.0 * jerk_time + constant_time)
        at_limit += at_limit  # D(V) = V T(V): the two changes cover the same
        if at_limit <= height:
            peak, cruise = v, (height - at_limit) / v
        else:
            peak, cruise = rest_to_rest_peak_velocity(height, v, a, jerk), 0.0
        _double_s_phases(durations[j], height, peak, cruise, a, jerk)
        total = 0.0
        for p in range(7):
            total += durations[j, p]
        minimum[j] = total
    target = minimum.max()
    jerks = np.empty((dof, 7))
    for j in range(dof):
        height, a, jerk = abs(q1[j] - q0[j]), A[j], J[j]
        if target > minimum[j] * (1.0 + ROUNDING):
            cruise_velocity = rest_to_rest_cruise_velocity(height, a, jerk, target)
            jerk_time, constant_time = _change(cruise_velocity, a, jerk)
            covered = 0.5 * cruise_velocity * (2.0 * jerk_time + constant_time)
            covered += covered
            _double_s_phases(durations[j], height, cruise_velocity, (height - covered) / cruise_velocity, a, jerk)
        signed = math.copysign(jerk, q1[j] - q0[j])
        jerks[j, 0] = jerks[j, 6] = signed
        jerks[j, 2] = jerks[j, 4] = -signed
        jerks[j, 1] = jerks[j, 3] = jerks[j, 5] = 0.0
    return durations, jerks, minimum, target


@compiled
def trapezoidal_durations(q0, q1, V, A):
    """The time-synchronized minimum-time trapezoidal phases, rest to rest: (durations (dof, 3) [s], accelerations (dof,
    3), each joint's minimum (dof,) [s], the common duration [s]), or a negative common duration when a joint cannot take
    it within its velocity limit (the general path then answers).

    Minimum: vp = min(sqrt(A |dq|), V), ramps vp/A, a coast (|dq| - vp^2/A)/vp. Exactly T (> the minimum): the smaller
    root of vp^2/A - T vp + |dq| = 0 in its stable form vp = |dq| / ((T + sqrt(T^2 - 4 |dq|/A)) / 2), the coast the rest."""
    dof = q0.size
    durations = np.empty((dof, 3))
    minimum = np.empty(dof)
    for j in range(dof):
        height, v, a = abs(q1[j] - q0[j]), V[j], A[j]
        peak = min(math.sqrt(a * height), v)
        ramp = peak / a
        coast = max(height - peak * peak / (2 * a) - peak * peak / (2 * a), 0.0) / peak
        durations[j, 0], durations[j, 1], durations[j, 2] = ramp, coast, ramp
        minimum[j] = ramp + coast + ramp
    target = minimum.max()
    accelerations = np.empty((dof, 3))
    for j in range(dof):
        height, v, a = abs(q1[j] - q0[j]), V[j], A[j]
        if target > minimum[j] * (1.0 + ROUNDING):
            peak = height / (0.5 * (target + math.sqrt(max(target * target - 4.0 * height / a, 0.0))))
            if peak > v * (1 + 1e-12):
                return durations, accelerations, minimum, -1.0
            ramp = peak / a
            durations[j, 0], durations[j, 1], durations[j, 2] = ramp, target - ramp - ramp, ramp
        signed = math.copysign(a, q1[j] - q0[j])
        accelerations[j, 0], accelerations[j, 1], accelerations[j, 2] = signed, 0.0, -signed
    return durations, accelerations, minimum, target


@compiled
def shift_to_pieces(start, end, breaks, rows):
    """Per-joint phases on [start, end] on the pieces of their union: breaks (dof, P+1) [s] (a joint with fewer phases padded
    with zero-length ones at end), rows (dof, P, n) local power-basis coefficients. Returns (knots (m+1,) [s], coefficients
    (m, dof, n) in the local power basis of each piece, t - knots[i]).

    The union of the phase starts, a break within MERGE of the duration after the one before merged; each joint's phase per
    piece the one holding the piece's middle; its polynomial Taylor-shifted to the piece's start (Horner steps)."""
    dof, phases, n = rows.shape
    merge = MERGE * (end - start)
    every = np.sort(breaks[:, :-1].copy().reshape(-1))
    knots = np.empty(every.size + 2)
    knots[0] = start
    count, previous, seen = 1, 0.0, False
    for t in every:
        if t - start > merge and end - t > merge:
            if not seen or t - previous > merge:
                knots[count] = t
                count += 1
            previous, seen = t, True
    knots[count] = end
    knots = knots[: count + 1].copy()
    m = count
    shifted = np.empty((m, dof, n))
    for j in range(dof):
        p = 0
        for i in range(m):
            middle = knots[i] + 0.5 * (knots[i + 1] - knots[i])
            while p + 1 < phases and breaks[j, p + 1] <= middle:
                p += 1
            s = knots[i] - breaks[j, p]
            for k in range(n):
                shifted[i, j, k] = rows[j, p, k]
            for k in range(n - 1):  # c_k <- sum_{i >= k} C(i, k) c_i s^(i - k), one power at a time
                for power in range(n - 1, k, -1):
                    shifted[i, j, power - 1] += s * shifted[i, j, power]
    return knots, shifted


@compiled
def assemble(start, end, breaks, rows, ends):
    """The one PiecewisePolynomial's arrays from per-joint phases on [start, end]: breaks (dof, P+1) [s], rows (dof, P, n)
    local power-basis coefficients, ends (3, dof) the state each joint's last phase reaches. Returns (knots (m+1,) [s],
    coefficients (m, dof, n) in normalized time, degrees (m,), the knot states (3, m+1, dof) (each piece's start, the last
    break from the left), a bound on every derivative coefficient D_(k+r) h^k / k! (planner.analysis.check_derivatives)).

    shift_to_pieces, then each piece's coefficients scaled by h^k (normalized time)."""
    dof, phases, n = rows.shape
    knots, shifted = shift_to_pieces(start, end, breaks, rows)
    m = knots.size - 1
    coefficients = np.empty((m, dof, n))
    states = np.empty((3, m + 1, dof))
    degrees = np.full(m, -1)  # the highest power each piece uses
    reach = 0.0
    for j in range(dof):
        for i in range(m):
            h = knots[i + 1] - knots[i]
            states[0, i, j], states[1, i, j], states[2, i, j] = shifted[i, j, 0], shifted[i, j, 1], 2.0 * shifted[i, j, 2]
            scale = 1.0
            for k in range(n):
                if not abs(shifted[i, j, k]) <= reach:  # (a NaN fails this and makes reach NaN)
                    reach = abs(shifted[i, j, k])
                value = shifted[i, j, k] * scale
                coefficients[i, j, k] = value
                if value != 0.0 and k > degrees[i]:
                    degrees[i] = k
                scale *= h
    for i in range(m):  # a piece where no power is used keeps the full degree; none goes below 1
        degrees[i] = n - 1 if degrees[i] < 0 else max(degrees[i], 1)
    for r in range(3):
        for j in range(dof):
            states[r, m, j] = ends[r, j]
    for r in range(3):  # (every state at a piece's start is a shifted coefficient, so within reach; not the ends)
        for j in range(dof):
            if not abs(ends[r, j]) <= reach:
                reach = abs(ends[r, j])
    bound = reach * math.gamma(n) * max(1.0, end - start) ** (n - 1)  # (n-1)! |c|max T^(n-1): h <= the duration
    return knots, coefficients, degrees, states, bound


@compiled
def binding_phases(breaks, rows, limits):
    """The phases over which a limit binds, whole (planner.profiles.synchronization.binding_phases' rule): breaks (dof,
    P+1) [s], rows (dof, P, n), limits (k, dof) velocity, acceleration[, jerk] (inf where not limited; a missing row is
    not limited). Returns (joints (K,), quantities (K,) 0/1/2 for velocity/acceleration/jerk, starts (K,) [s], ends (K,)
    [s]), in joint then time order, at most MAX_BINDING_PHASES."""
    dof, phases, n = rows.shape
    joints = np.empty(MAX_BINDING_PHASES, dtype=np.int64)
    quantities = np.empty(MAX_BINDING_PHASES, dtype=np.int64)
    starts = np.empty(MAX_BINDING_PHASES)
    ends = np.empty(MAX_BINDING_PHASES)
    count = 0
    last = np.empty(3, dtype=np.int64)
    for j in range(dof):
        last[:] = -1
        for i in range(phases):
            a, b = breaks[j, i], breaks[j, i + 1]
            if not b > a:
                continue
            c2 = rows[j, i, 2] if n > 2 else 0.0
            c3 = rows[j, i, 3] if n > 3 else 0.0
            if c3 != 0.0:
                index, value = 2, 6.0 * c3
            elif c2 != 0.0:
                index, value = 1, 2.0 * c2
            else:
                index, value = 0, rows[j, i, 1]
            bound = limits[index, j] if index < limits.shape[0] else math.inf
            if math.isinf(bound) or not abs(value) >= bound * SHARE:
                continue
            previous = last[index]
            if previous >= 0 and ends[previous] == a:
                ends[previous] = b
            elif count < MAX_BINDING_PHASES:  # (past the cap the entries kept still grow, as the list's slice)
                joints[count], quantities[count], starts[count], ends[count] = j, index, a, b
                last[index] = count
                count += 1
    return joints[:count], quantities[:count], starts[:count], ends[:count]


@compiled
def _peaks(breaks, rows, phases):
    """(values (3, dof), instants (3, dof) [s]): velocity, acceleration and jerk at the start of phases[r] (rest_to_rest)."""
    dof, _, n = rows.shape
    values = np.zeros((3, dof))
    instants = np.empty((3, dof))
    factors = (1.0, 2.0, 6.0)
    for r in range(3):
        for j in range(dof):
            if r + 1 < n:
                values[r, j] = factors[r] * rows[j, phases[r], r + 1]
            instants[r, j] = breaks[j, phases[r]]
    return values, instants


@compiled
def _rest_to_rest(double_s, start_time, q0, q1, limits, peak_phases):
    """rest_to_rest's compiled body: (moved, minimum, target, assemble's five results, binding_phases' four, _peaks' two)."""
    dof = q0.size
    if _moving(q0, q1, limits):
        if double_s:
            durations, values, minimum, target = double_s_durations(q0, q1, limits[0], limits[1], limits[2])
        else:
            durations, values, minimum, target = trapezoidal_durations(q0, q1, limits[0], limits[1])
        if target > 0.0:
            breaks, rows, ends = _phase_table(start_time, start_time + target, q0, durations, values, 3 if double_s else 2)
            knots, coefficients, degrees, states, bound = assemble(start_time, breaks[0, -1], breaks, rows, ends)
            # every number finite (bound takes every coefficient and state: NaN or inf otherwise), else the general path
            finite = math.isfinite(bound)
            for t in breaks.flat:
                finite = finite and math.isfinite(t)
            if finite:
                joints, quantities, starts, finishes = binding_phases(breaks, rows, limits)
                peaks, instants = _peaks(breaks, rows, peak_phases)
                return True, minimum, target, knots, coefficients, degrees, states, bound, joints, quantities, starts, finishes, peaks, instants
    none, index = np.empty(0), np.empty(0, dtype=np.int64)
    empty = np.empty((0, 0, 0))
    return False, none, 0.0, none, empty, index, empty, 0.0, index, index, none, none, np.empty((3, dof)), np.empty((3, dof))


def rest_to_rest(start_time: float, q0: np.ndarray, q1: np.ndarray, limits: np.ndarray):
    """The time-synchronized minimum-time profile of a rest-to-rest move, jerk-limited (double-S) when ``limits`` has a
    jerk row, from start_time [s], q0 -> q1 (dof,) each, limits (k, dof) the profile's own (velocity, acceleration[, jerk]), assembled,
    with its binding phases and exact peaks, in one compiled call: (minimum (dof,) [s], the common duration [s], then
    assemble's (knots, coefficients, degrees, knot states, derivative bound), binding_phases' (joints, quantities,
    starts, ends), and the peaks in planner.analysis.peaks' form {quantity: (signed values, instants)}), or None (the
    general path answers).

    The peaks: velocity, acceleration and jerk each at the start of its phase in PEAK_PHASES (where the profile first
    reaches it; the velocity's extremes lie where the acceleration is 0, at breaks, the acceleration is piecewise linear,
    the jerk piecewise constant), the value from the phase's own coefficients."""
    jerk_limited = limits.shape[0] == 3
    found = _rest_to_rest(jerk_limited, start_time, q0, q1, limits, PEAK_PHASES[jerk_limited])
    if not found[0]:
        return None
    values, instants = found[12].tolist(), found[13].tolist()
    peaks = {quantity: (values[r], instants[r]) for r, quantity in enumerate(("velocity", "acceleration", "jerk"))}
    return (*found[1:12], peaks)


def warm_up() -> None:
    """Compile (or load from the cache) every kernel, so that no request pays for it: a one-joint move of each kind."""
    for limits in ([[1.0], [2.0], [10.0]], [[1.0], [2.0]]):  # jerk-limited and not
        rest_to_rest(0.0, np.zeros(1), np.ones(1), np.array(limits))
    cruise_velocity_below_full_acceleration(1.0, 2.0, 10.0, 5.0)
    rest_to_rest_cruise_velocity(1.0, 2.0, 10.0, 5.0)
    rest_to_rest_peak_velocity(1.0, 1.0, 2.0, 10.0)
    binding_phases(np.zeros((1, 2)), np.zeros((1, 1, 4)), np.ones((3, 1)))
    shift_to_pieces(0.0, 1.0, np.array([[0.0, 1.0]]), np.zeros((1, 1, 4)))  # the general path's assembly
