"""One-joint motion profiles in closed form, trapezoidal (LSPB) and double-S (jerk-limited), their synchronization across
joints and their assembly into one PiecewisePolynomial. What is where:

- ``trapezoidal``: one joint's trapezoidal profile, minimum time or an exact duration; the blends through vias.
- ``double_s``: one joint's double-S profile (``Phases``), minimum time or an exact duration, any boundary velocities.
- ``ruckig_profile``: Ruckig's one-joint profile of an exact duration the double-S shapes miss, polished (double_s checks it).
- ``synchronization``: ``ProfileKind``, the time / phase / no synchronization of the joints, the assembly of their phases,
  the binding phases; it hands the rest-to-rest time-synchronized minimum-time move to the kernels.
- ``kernels``: the compiled (numba) kernels: that whole rest-to-rest move in one call, the rest-to-rest closed forms double_s
  shares, the binding-phase rule; ``compiled`` (numba's njit with a disk cache where one is writable).
- ``constants``: the tolerances and caps both paths share (ZERO_PHASE, ROUNDING, MERGE, MAX_BINDING_PHASES, SHARE,
  PEAK_PHASES).

Imports go one way: constants <- kernels <- ruckig_profile/double_s/trapezoidal <- synchronization. The families
(planner.families.trapezoidal, planner.families.double_s) use them.
"""
