"""Double-S (jerk-limited, 7-phase S-curve) point-to-point motion: per joint, degrees 3-2-3-1-3-2-3, minimum
time within the velocity, acceleration and jerk limits (closed form, planner.profiles.double_s), or exactly
``duration``; synchronized across joints as the trapezoidal family (planner.profiles.synchronization).
"""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np

from ..profiles import double_s as profile
from ..profiles.synchronization import ProfileKind
from .family import Family
from .trapezoidal import PointToPointProblem, solve


class DoubleSProblem(PointToPointProblem):
    """Double-S (jerk-limited) profile per joint, start to goal, zero acceleration at both ends: minimum time
    within limits.velocity, limits.acceleration and limits.jerk, or exactly ``duration``."""

    method: Literal["double_s"]
    KIND: ClassVar[ProfileKind] = ProfileKind(
        "double_s", ("velocity", "acceleration", "jerk"), profile.minimum_time_profile, profile.profile_with_duration, profile.stretched_profile
    )
    REQUIRED: ClassVar[tuple[str, ...]] = ("velocity", "acceleration", "jerk")
    REQUIRED_WITH_DURATION: ClassVar[tuple[str, ...]] = ("velocity", "acceleration", "jerk")
    WIDTH: ClassVar[int] = 4

    def _boundary_derivatives(self) -> dict[tuple[str, int], np.ndarray]:
        """The boundary velocities, and the zero accelerations every double-S profile starts and ends with."""
        given = super()._boundary_derivatives()
        given[("start", 2)] = given[("end", 2)] = np.zeros(self.dof)
        return given


FAMILY = Family(
    "double_s",
    DoubleSProblem,
    own_solve=solve,
    summary="double-S (jerk-limited S-curve) profile per joint, minimum time or a given duration; time, phase or no synchronization",
    example="industrial point-to-point moves (Biagiotti & Melchiorri, ch. 3); a 7-joint pick-and-place",
    positional=("positions",),
    one_move=lambda problem: len(problem.positions) == 2,
)
