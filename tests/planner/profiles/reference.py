"""The pure-Python (numpy) forms the compiled kernels of planner.profiles.kernels are held against: the assembly of
per-joint phases into one PiecewisePolynomial as it was before the general path moved onto kernels.shift_to_pieces.
Test oracles only; nothing in planner/ imports this."""

from __future__ import annotations

import numpy as np

from planner.profiles.constants import MERGE
from planner.trajectory import PiecewisePolynomial


def _exponents(width: int) -> np.ndarray:
    """(width,) 0.0, 1.0, ..., width - 1."""
    return np.arange(float(width))


def assemble(joints, width: int) -> PiecewisePolynomial:
    """The union of the joints' breaks (planner.profiles.synchronization.JointPhases each), each joint's phase polynomial
    shifted to each piece and normalized by its length."""
    start, end = float(joints[0].breaks[0]), float(joints[0].breaks[-1])
    phases = max(p.coefficients.shape[0] for p in joints)
    dof = len(joints)
    starts = np.full((dof, phases + 1), np.inf)  # every joint's phase starts, padded with inf (never reached)
    table = np.zeros((dof, phases, width))
    for j, p in enumerate(joints):
        k = p.coefficients.shape[0]
        starts[j, :k] = p.breaks[:-1]
        table[j, :k] = p.coefficients
    return assemble_table(start, end, np.concatenate([p.breaks for p in joints]), starts, table)


def assemble_table(start: float, end: float, every, starts: np.ndarray, table: np.ndarray) -> PiecewisePolynomial:
    """assemble's core: every: all the joints' breaks (any order, repeats allowed) [s]; starts (dof, k+1) each joint's phase
    starts padded with inf; table (dof, k, width) each joint's local power-basis coefficients per phase.

    Few array operations (numpy's per-call cost dominates at these sizes): the union of the breaks on plain floats, each
    joint's phase per piece by one sorted search, then every piece's phase polynomial per joint Taylor-shifted to the
    piece's start (Horner steps over all pieces and joints at once) and normalized by the piece's length."""
    dof, phases, width = table.shape
    merge = MERGE * (end - start)
    values = every.ravel().tolist() if isinstance(every, np.ndarray) else every
    breaks, previous = [start], None
    for t in sorted(t for t in values if t - start > merge and end - t > merge):  # a break within `merge` of the one before goes
        if previous is None or t - previous > merge:
            breaks.append(t)
        previous = t
    breaks.append(end)
    knots = np.array(breaks)
    h = knots[1:] - knots[:-1]
    piece_starts = knots[:-1]
    middle = piece_starts + 0.5 * h
    phase = np.array([row.searchsorted(middle, side="right") for row in starts[:, 1:]])  # (dof, m): the phase holding each middle
    joints = np.arange(dof)[:, None]
    c = table[joints, phase].transpose(2, 0, 1).copy()  # (width, dof, m), power-first
    shift = piece_starts - starts[joints, phase]  # (dof, m)
    # Taylor shift to each piece's start: c_k <- sum_{i >= k} C(i, k) c_i d^(i - k) (Horner-like, one power at a time)
    for k in range(width - 1):
        for power in range(width - 1, k, -1):
            c[power - 1] += shift * c[power]
    c *= (h ** _exponents(width)[:, None])[:, None, :]  # normalized time: c_k h^k
    coefficients = np.ascontiguousarray(c.transpose(2, 1, 0))  # (m, dof, width)
    used = c.any(axis=1)  # (width, m): the powers each piece uses
    if used[width - 1].all():  # every piece of the full degree
        return PiecewisePolynomial(knots, coefficients)
    degrees = np.maximum(width - 1 - used[::-1].argmax(axis=0), 1)
    return PiecewisePolynomial(knots, coefficients, degrees=degrees)
