"""A family's conditions as the duration NLP reads them: recorded by the family itself on a RecordingSpace.

A family's coefficients are linear in its knot data for fixed durations: ``Family.conditions(problem, space)``
records its conditions on the space it is given (``condition``, ``match``, ``through_knots``) and returns its
QPRequest. Here the space is a RecordingSpace, a planner.qp.CoefficientSpace that also keeps the calls, so the
NLP's rows are the family's own rows, never a second copy of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...families import FAMILIES
from ...families.family import QPRequest
from ...qp import CoefficientSpace
from ...qp.blocks import MATCH


class RecordingSpace(CoefficientSpace):
    """A CoefficientSpace that keeps the family's calls. calls: [(kind, arguments)] in order, kind 'condition',
    'match' or 'through_knots', arguments the call's keywords."""

    def __init__(self, breaks, degrees, dof: int):
        super().__init__(breaks, degrees, dof)
        self.calls: list[tuple[str, dict]] = []

    def condition(self, *, segment, at: str, derivative: int, value) -> None:
        super().condition(segment=segment, at=at, derivative=derivative, value=value)
        self.calls.append(("condition", {"segment": segment, "at": at, "derivative": derivative, "value": value}))

    def match(self, *, segment, at: str, to_segment, to_at: str, derivative: int) -> None:
        super().match(segment=segment, at=at, to_segment=to_segment, to_at=to_at, derivative=derivative)
        self.calls.append(("match", {"segment": segment, "at": at, "to_segment": to_segment, "to_at": to_at, "derivative": derivative}))

    def through_knots(self, positions: np.ndarray, continuity: int) -> None:
        super().through_knots(positions, continuity)
        self.calls.append(("through_knots", {"positions": positions, "continuity": continuity}))

    @property
    def values(self) -> list:
        """The given values in the order of the structure's VALUE blocks (Structure.write_values reads them): a
        condition's value ((k, dof), (dof,) or a number), and through_knots' start and end positions (m, dof) each."""
        values = []
        for kind, arguments in self.calls:
            if kind == "through_knots":
                values += [arguments["positions"][:-1], arguments["positions"][1:]]
            elif kind == "condition" and arguments["value"] is not None:
                values.append(arguments["value"])
        return values


@dataclass
class FamilyConditions:
    """A family's recorded conditions on some breaks: the space that recorded them and the QP the family asked for
    (a limit QP, enforce_limits, is not linear in the knot data, so not the NLP's)."""

    space: RecordingSpace
    qp: QPRequest

    @property
    def cost_order(self) -> int:
        return self.qp.cost_order

    @property
    def limited(self) -> bool:
        return self.qp.limited

    def call_key(self) -> tuple:
        """The calls' kinds, segments, ends, orders and free values (not the values): the structure's part."""
        key = []
        for kind, arguments in self.space.calls:
            if kind == "through_knots":
                key.append((kind, int(arguments["continuity"])))
            elif kind == "match":
                key.append(
                    (
                        kind,
                        _segments(arguments["segment"]),
                        arguments["at"],
                        _segments(arguments["to_segment"]),
                        arguments["to_at"],
                        int(arguments["derivative"]),
                    )
                )
            else:
                key.append((kind, _segments(arguments["segment"]), arguments["at"], int(arguments["derivative"]), arguments["value"] is None))
        return tuple(key)


def _segments(segment):
    return int(segment) if isinstance(segment, (int, np.integer)) else np.asarray(segment, dtype=int).tobytes()


def record_conditions(problem) -> FamilyConditions | None:
    """The conditions the problem's family records on its knot times, or None for a family without conditions (a
    closed-form one)."""
    family = FAMILIES[problem.method]
    if family.conditions is None:
        return None
    space = family.space(problem, RecordingSpace)
    return FamilyConditions(space, family.conditions(problem, space))


def hermite_order(layout) -> int:
    """p: the knot derivatives 1..p that stay continuous with free_knot_states (1 for degree 3 or 4, 2 for 5)."""
    return max(1, (int(layout.degrees.max()) - 1) // 2)


def continuity_order(structure, free_knot_states: bool) -> int | None:
    """The order of continuity at the interior knots of the family's rows (kept rows when free), or None for one segment."""
    layout = structure.layout
    if layout.m < 2:
        return None
    orders = {b.order for b in structure.blocks if b.kind == MATCH and b.knots}
    top = max(orders, default=0)
    return min(top, hermite_order(layout)) if free_knot_states else top


def hermite_start_applies(conditions: FamilyConditions | None) -> bool:
    """Whether a Hermite spline (exchange.hermite_motion) is a start of the free_knot_states NLP of these conditions:
    every segment of degree 2p + 1."""
    if conditions is None:
        return False
    layout = conditions.space.layout
    return bool(layout.uniform and layout.width == 2 * hermite_order(layout) + 2)
