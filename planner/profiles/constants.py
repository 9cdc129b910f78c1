"""Tolerances and caps shared by the profiles' pure-Python forms (double_s, trapezoidal, synchronization) and their
compiled kernels (planner.profiles.kernels): one definition each, so that both paths round alike."""

from ..limits import LIMIT_TOLERANCE

ZERO_PHASE = 1e-12
"""A phase that is rounding noise becomes 0: a velocity change below ZERO_PHASE of the velocities it joins, a
constant-acceleration phase below ZERO_PHASE * A/J, a cruise covering below ZERO_PHASE of the displacement. (Not
relative to the duration: a long cruise would then erase the short jerk phases that carry the acceleration.)"""

ROUNDING = 1e-12
"""Relative allowance of the feasibility checks (boundary velocity against its limit, distance of the velocity change,
a joint's minimum duration against the common one)."""

MERGE = 1e-12
"""Phase boundaries closer than this share of the duration are one break (the assembly of the joints' phases)."""

MAX_BINDING_PHASES = 64
"""Binding phases reported at most."""

SHARE = 1.0 - LIMIT_TOLERANCE
"""A value binds its limit from this share of it on (planner.limits.LIMIT_TOLERANCE)."""

PEAK_PHASES = {True: (3, 1, 0), False: (1, 0, 0)}
"""{jerk limited: the phases at whose start a rest-to-rest profile first reaches its peak velocity, acceleration and jerk}:
jerk-limited (double-S) the cruise (or the single peak), the end of the first jerk phase, the first phase; acceleration-
limited (trapezoidal) the coast (or the peak), the first ramp, and its start for the jerk (0 everywhere). Later equal
values (the cruise's end, the braking) are ties."""
