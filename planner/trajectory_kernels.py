"""The trajectory's compiled passes (planner.compiled): a cubic's peaks, the samples and the knot states of a
``planner.trajectory.PiecewisePolynomial``, each over its power-first derivative table ``stack`` (n, n, m, dof),
[k, r] the tau^k coefficient of d^r q / dt^r.

Each does the floating-point operations of the numpy code it stands for in planner.trajectory, in the same order
(Horner's steps, the choice of the first largest candidate, the sums from 0), so it gives the same numbers, bit for bit:
every plan evaluates these at a few segments and joints, where numpy's per-call cost, not the arithmetic, takes the
time. ``tests/planner/test_trajectory.py`` holds them equal to the numpy paths.
"""

from __future__ import annotations

from .compiled import compiled


@compiled
def horner_at(stack, width, r, s, j, x):
    """planner.trajectory.horner's steps on stack[:width, r, s, j] (power first) at x: the value of d^r q / dt^r there."""
    if width == 1:
        return stack[0, r, s, j] + 0.0  # horner's c[0] + zeros_like(x)
    v = stack[width - 1, r, s, j] * x
    for p in range(width - 2, 0, -1):
        v += stack[p, r, s, j]
        v *= x
    return v + stack[0, r, s, j]


@compiled
def largest_linear_candidates(stack, orders, width, breaks, intervals, value, time):
    """PiecewisePolynomial.peaks where the next derivative of every order is linear or zero (n - 3 <= r < n: a cubic's
    velocity, acceleration and jerk), into value and time (R, dof): PiecewisePolynomial._candidates' tau (0, 1 and, where it is linear, the next derivative's root
    -c0/c1 moved into [0, 1], NaN to 1), their values by its Horner steps on stack[:width, r] (padding included), then
    planner.trajectory._largest_candidates' choice (the first largest |value| in segment-major order, the first NaN if any) and instant
    (tau h_s, then + breaks[s]). The padding candidates (tau = 0 again) never win the choice, so they are not evaluated;
    the sign of a zero root (numpy's fmax gives either) moves neither a value nor an instant. stack (n, n, m, dof) power
    first; orders (R,) ints."""
    n, _, m, dof = stack.shape
    for i in range(orders.size):
        r = orders[i]
        candidates = 3 if n - r == 3 else 2
        for j in range(dof):
            largest, chosen, at = -1.0, 0.0, 0.0
            for s in range(m):
                for c in range(candidates):
                    x = float(c)
                    if c == 2:
                        root = -(stack[0, r + 1, s, j] / stack[1, r + 1, s, j])
                        x = 1.0 if root != root else min(root, 1.0)
                        x = max(x, 0.0)
                    v = horner_at(stack, width, r, s, j, x)
                    magnitude = abs(v)
                    if magnitude > largest or magnitude != magnitude:
                        largest, chosen, at = magnitude, v, x * intervals[s] + breaks[s]
                        if magnitude != magnitude:  # argmax takes the first NaN
                            break
                if largest != largest:
                    break
            value[i, j], time[i, j] = chosen, at
    return None


@compiled
def sampled_values(stack, breaks, spans, times, out):
    """PiecewisePolynomial._evaluate(*_locate(times), orders) into out (orders, T, dof): each time's segment (the interior breaks at or before
    it), tau = (t - breaks[i]) / spans[i], and Horner's steps on stack[:, r, i] (power first) as horner takes them, for
    the orders r below min(orders, n) (the rest of out is left as it is: zero)."""
    n, _, m, dof = stack.shape
    used = min(out.shape[0], n)
    for t in range(times.size):
        time = times[t]
        low, high = 0, m - 1  # the interior breaks' searchsorted(side="right"): how many of breaks[1:-1] are <= time
        if time != time:  # NaN sorts last
            low = high
        while low < high:
            middle = (low + high) // 2
            if breaks[middle + 1] <= time:
                low = middle + 1
            else:
                high = middle
        i = low
        x = (time - breaks[i]) / spans[i]
        for r in range(used):
            for j in range(dof):
                out[r, t, j] = horner_at(stack, n, r, i, j, x)
    return None


@compiled
def knot_state_values(stack, states):
    """PiecewisePolynomial.knot_states into states (orders, m+1, dof), in one compiled pass: at each break but the last the right segment's
    value at tau = 0 (its first power), at the last the sum of the last segment's powers from the left, summed as numpy's
    stack.sum(axis=0, out=...) does (from 0, power by power); orders above the degree are left as they are (zero)."""
    n, _, m, dof = stack.shape
    for r in range(min(states.shape[0], n)):
        for j in range(dof):
            for i in range(m):
                states[r, i, j] = stack[0, r, i, j]
            if m:
                total = 0.0
                for k in range(n):
                    total += stack[k, r, m - 1, j]
                states[r, m, j] = total
    return None
