"""Inverse kinematics on the Pinocchio Jacobian: damped least squares (Levenberg-Marquardt) with adaptive damping.

    result = inverse_kinematics(robot, target, "pose", q0)                # IKResult(q, residual, iterations, converged)
    path = inverse_kinematics_along(robot, targets, "pose", q0, 0.5)      # IKPath: q (N, dof), branch switches; raises Unreachable

The error e(q) is the target minus the achieved task value, in the world frame: position p_t - p(q) [m]; planar
angle wrap(phi_t - phi(q)); orientation log3(R_t R(q)^T) [rad] (Pinocchio's log map). A step solves
(J J^T + lambda I) y = e, dq = J^T y (or (J^T J + lambda I) dq = J^T e when the task has more rows than joints),
with J the task rows of Pinocchio's world-aligned frame Jacobian and lambda = mu |e|^2 + LAMBDA_FLOOR: near the
solution the damping vanishes and the iteration is Newton's (quadratic convergence, so 1e-10 costs one or two steps
more than 1e-6); far from it, or near a singularity, it damps. mu adapts: a step that does not reduce |e| is
rejected and mu grows 10x; an accepted one shrinks it. Position limits: every iterate is projected onto [min, max],
and joints at a bound whose step pushes outward are frozen for that step (an active set), so the step moves the
free joints only.

Why not ``pin-pink``: Pink solves a differential-IK QP per control tick (a velocity for a time step, with limits as
QP constraints). Planning needs each sample solved to 1e-10, warm-started from its neighbour, which a
Newton-type iteration does in one or two steps of a 6x6 solve, without a QP solver per iteration.

Closed forms (``planner.robots.closed_form``, the catalogue's planar robots) give every branch; the one nearest
the initial (or previous) configuration seeds the numeric iteration, which then only polishes.

Along a path (``inverse_kinematics_along``) a redundant robot's self-motion is chosen, not inherited from the
predictor: the row-space part of the extrapolated step, plus Siciliano's gradient projection of his joint-range
criterion (``_LimitAvoidance``), which keeps the joints away from their position limits where the null space allows.
Every step is checked against the step the task motion explains (``branch_switches``): a jump is always reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ..errors import InvalidProblem, Unreachable
from .jacobians import TASKS, frame_jacobian
from .model import Robot
from .targets import error_of, finite_array, gap_message, normalized_target, path_targets, shown_target

DEFAULT_TOLERANCE = 1e-10
"""Target |e| (2-norm of the task error, m and rad) of a converged solution."""
DEFAULT_MAX_ITERATIONS = 100
LAMBDA_FLOOR = 1e-12
"""Smallest damping (m^2): keeps the step's system solvable at a singularity."""
MU_INITIAL, MU_MIN, MU_MAX = 1.0, 1e-6, 1e12
_DPOSV = lapack.get_lapack_funcs("posv", dtype=np.float64)
JOINT_LIMIT_GAIN = 100.0
"""k0 of the null-space joint-limit avoidance (``_LimitAvoidance``), in rad (m for a prismatic joint): the self-motion
per unit of task-induced joint motion is k0 N grad w. For a 7-joint arm with one joint at a limit and a 3.5 rad range
|grad w| = 0.02 / rad, so the push is ~2 rad per rad (capped at SELF_MOTION_SHARE); halfway there, half of it."""
SELF_MOTION_SHARE = 1.0
"""Largest self-motion step per sample, as a share of the task-induced joint step (2-norms)."""
JUMP_FACTOR = 2.0
"""A step between samples longer than this times the step the task motion explains is a jump (``branch_switches``)."""
JUMP_TOLERANCE = 1e-6
"""Absolute allowance (rad or m, 2-norm) of the jump test: the solver's noise on a held pose."""
BOUND_SLACK = 1e-3
"""A joint this close to a position bound (rad or m) slides on it, for the jump test's first-order step."""


@dataclass
class IKResult:
    """q: (dof,) configuration; residual: |e| at q (m and rad, 2-norm); iterations: damped steps taken (over all
    starts); converged: residual <= tolerance (q within the position limits when they were respected)."""

    q: np.ndarray
    residual: float
    iterations: int
    converged: bool


@dataclass
class BranchSwitch:
    """A jump between consecutive samples index - 1 and index (``branch_switches``): jump, the largest joint step
    (joint ``joint``, rad or m); step, the 2-norm of q_index - q_(index - 1); explained, the longest step the task
    motion explains there (2-norm; None when not measured); reason, which test it failed."""

    index: int
    time: float | None
    jump: float
    joint: int
    before: np.ndarray
    after: np.ndarray
    step: float | None = None
    explained: float | None = None
    reason: str = "above the branch jump threshold"

    def as_dict(self) -> dict:
        return {
            "index": self.index,
            "time": self.time,
            "jump": self.jump,
            "joint": self.joint,
            "step": self.step,
            "explained": self.explained,
            "reason": self.reason,
            "before": self.before.tolist(),
            "after": self.after.tolist(),
        }


@dataclass
class IKPath:
    """q: (N, dof); residuals, iterations: (N,); task_errors: (N, 2) position [m] and orientation [rad] errors by
    forward kinematics; branch_switches: jumps above ``threshold`` (inf-norm of q_i - q_(i-1), rad or m)."""

    q: np.ndarray
    residuals: np.ndarray
    iterations: np.ndarray
    task_errors: np.ndarray
    threshold: float
    branch_switches: list[BranchSwitch] = field(default_factory=list)


# ---------- the damped least-squares iteration ----------


class _Solver:
    """One robot, one task: the Levenberg-Marquardt iteration with projection onto the position limits."""

    def __init__(self, robot: Robot, task: str, tolerance: float, max_iterations: int, respect_limits: bool):
        self.robot = robot
        self.task = task
        self.rows = list(TASKS[task])
        self.k = len(self.rows)
        self.dof = robot.dof
        self.wide = robot.dof >= self.k
        self.identity = np.eye(self.k if self.wide else self.dof)
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.model, self.data, self.tip = robot.model, robot.data, robot.tip_id
        bounded = respect_limits and bool(np.isfinite(robot._lower).any() or np.isfinite(robot._upper).any())
        self.lower = robot._lower if bounded else None
        self.upper = robot._upper if bounded else None

    def kinematics(self, q: np.ndarray):
        """(J task rows (k, dof), p (3,), R (3, 3)) at q: one Pinocchio pass."""
        jacobian = frame_jacobian(self.model, self.data, q, self.tip)
        placement = pin.updateFramePlacement(self.model, self.data, self.tip)
        if self.k < 6:
            jacobian = jacobian[self.rows]
        return jacobian, placement.translation, placement.rotation

    def step(self, jacobian: np.ndarray, error: np.ndarray, damping: float) -> np.ndarray:
        """The damped least-squares step: a Cholesky solve (LAPACK dposv) of the k x k or dof x dof system."""
        if self.wide:
            system = jacobian.dot(jacobian.T)
            system += damping * self.identity
            return jacobian.T.dot(_spd_solve(system, error))
        system = jacobian.T.dot(jacobian)
        system += damping * self.identity
        return _spd_solve(system, jacobian.T.dot(error))

    def pseudo_inverse(self, jacobian: np.ndarray, vector: np.ndarray) -> np.ndarray:
        """J^+ vector (dof,) for a task vector (k,): the least-squares, minimum-norm solution (damped by LAMBDA_FLOOR)."""
        return self.step(jacobian, vector, LAMBDA_FLOOR)

    def bounded_pseudo_inverse(self, q: np.ndarray, jacobian: np.ndarray, vector: np.ndarray, outward_only: bool = True) -> np.ndarray:
        """J^+ vector at q with the joints at a position bound that it pushes outward (or, outward_only False, every
        joint at a bound) frozen, as in ``bounded_step``'s active set: the first-order step of a path sliding on a limit."""
        dq = self.pseudo_inverse(jacobian, vector)
        if self.lower is None:
            return dq
        low, high = q <= self.lower + BOUND_SLACK, q >= self.upper - BOUND_SLACK
        blocked = (low | high) if not outward_only else ((low & (dq < 0)) | (high & (dq > 0)))
        return self.pseudo_inverse(jacobian * ~blocked, vector) if blocked.any() else dq

    def bounded_step(self, q: np.ndarray, jacobian: np.ndarray, error: np.ndarray, damping: float) -> np.ndarray:
        dq = self.step(jacobian, error, damping)
        if self.lower is None:
            return q + dq
        trial = q + dq
        if (trial >= self.lower).all() and (trial <= self.upper).all():
            return trial
        blocked = ((q <= self.lower) & (dq < 0)) | ((q >= self.upper) & (dq > 0))
        if blocked.any():  # freeze the joints pushed against their bound; the others take the step
            dq = self.step(jacobian * ~blocked, error, damping)
        return np.minimum(np.maximum(q + dq, self.lower), self.upper)

    def solve(self, q: np.ndarray, goal, state=None):
        """Iterate from q. state: (J, p, R) already evaluated at q (skips one Pinocchio pass).

        Returns (q, error, |error|, iterations, state at q)."""
        if state is None:
            if self.lower is not None:
                q = np.minimum(np.maximum(q, self.lower), self.upper)
            state = self.kinematics(q)
        jacobian, p, rotation = state
        error = error_of(p, rotation, goal, self.task)
        norm = math.sqrt(float(error @ error))
        mu = MU_INITIAL
        iterations = 0
        while norm > self.tolerance and iterations < self.max_iterations:
            iterations += 1
            trial = self.bounded_step(q, jacobian, error, mu * norm * norm + LAMBDA_FLOOR)
            trial_state = self.kinematics(trial)
            trial_error = error_of(trial_state[1], trial_state[2], goal, self.task)
            trial_norm = math.sqrt(float(trial_error @ trial_error))
            if trial_norm < norm:
                q, state, error, norm = trial, trial_state, trial_error, trial_norm
                jacobian = state[0]
                mu = max(mu * 0.1, MU_MIN)
            else:
                mu *= 10.0
                if mu > MU_MAX:
                    break
        return q, error, norm, iterations, state


def _spd_solve(system: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Solve a symmetric positive definite system (the damped normal equations) by Cholesky; least squares if it is not."""
    _, solution, info = _DPOSV(system, right)
    if info != 0:
        return np.linalg.lstsq(system, right, rcond=None)[0]
    return solution


# ---------- joint-limit avoidance in the null space, and jumps ----------


class _LimitAvoidance:
    """The self-motion of a redundant robot along a path, away from its position limits: Siciliano's gradient projection
    (Robotics, 2009, eq. 3.54) with his joint-range criterion

        w(q) = -1/(2n) sum_i ((q_i - qbar_i) / (q_max_i - q_min_i))^2      (qbar the middle of the range)

    over the n joints with both bounds finite. Per sample the seed of the corrector is q_(i-1) + dq_task + dq_0 with
    dq_task the predictor's step in the row space of J (its null-space part dropped) and

        dq_0 = k0 |dq_task| (I - J^+ J) grad w(q_(i-1)),    |dq_0| <= SELF_MOTION_SHARE |dq_task|

    (2-norms): the self-motion per unit of task-induced joint motion, so the joint path is geometric (the same for any
    timing law, and a held pose moves no joint), converging as the samples get finer; the corrector (which moves in the
    row space of J) keeps it on the task. A seed that does not converge falls back to the plain predictor."""

    def __init__(self, solver: _Solver, gain: float):
        self.solver = solver
        self.gain = float(gain)
        lower, upper = (solver.lower, solver.upper) if solver.lower is not None else (np.full(solver.dof, -np.inf), np.full(solver.dof, np.inf))
        self.bounded = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
        low, high = np.where(self.bounded, lower, 0.0), np.where(self.bounded, upper, 1.0)
        self.middle, self.range = (low + high) / 2, high - low
        count = int(self.bounded.sum())
        self.active = solver.wide and solver.dof > solver.k  # redundant: the predictor's self-motion is replaced
        self.pushes = self.active and count > 0 and self.gain > 0
        self.count = max(count, 1)
        self.largest_share = SELF_MOTION_SHARE if self.pushes else 0.0

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """grad w (dof,) [1/rad or 1/m]: zero for a joint without both bounds."""
        return np.where(self.bounded, -(q - self.middle) / (self.count * self.range**2), 0.0)

    def seed(self, previous: np.ndarray, jacobian: np.ndarray, predicted: np.ndarray, task_step: np.ndarray) -> np.ndarray:
        """The corrector's start for the next sample. jacobian: at previous; task_step: J^+ (r_i - r(previous))."""
        solver = self.solver
        step = predicted - previous
        along = solver.pseudo_inverse(jacobian, jacobian.dot(step)) if step.any() else task_step
        if _norm(along - task_step) > _norm(task_step):  # the extrapolation disagrees with the targets (uneven spacing)
            along = task_step
        if not self.pushes:
            return previous + along
        length = _norm(task_step)
        gradient = self.gradient(previous)
        drift = gradient - solver.pseudo_inverse(jacobian, jacobian.dot(gradient))  # (I - J^+ J) grad w
        drift *= self.gain * length
        size = _norm(drift)
        if size > SELF_MOTION_SHARE * length:
            drift *= SELF_MOTION_SHARE * length / size
        return previous + along + drift


def _norm(vector: np.ndarray) -> float:
    return math.sqrt(float(vector.dot(vector)))


def branch_switches(q: np.ndarray, explained: np.ndarray, threshold: float, times: np.ndarray | None = None) -> list[BranchSwitch]:
    """The jumps of a sampled joint path q (N, dof): the steps q_i - q_(i-1) whose largest joint component exceeds
    ``threshold`` (rad or m), or whose 2-norm exceeds JUMP_FACTOR explained[i] + JUMP_TOLERANCE, explained (N,) the
    step the task motion explains (the larger of the first-order steps J^+ dr at both ends, and the self-motion's
    share). A smooth path's step differs from that by O(h^2); a jump does not shrink as the samples get finer."""
    differences = np.diff(q, axis=0)
    largest = np.abs(differences).max(axis=1, initial=0.0)
    lengths = np.linalg.norm(differences, axis=1)
    allowed = JUMP_FACTOR * explained[1:] + JUMP_TOLERANCE
    switches = []
    for i in np.flatnonzero((largest > threshold) | (lengths > allowed)) + 1:
        joint = int(np.argmax(np.abs(differences[i - 1])))
        reason = f"above branch_jump {threshold:g}" if largest[i - 1] > threshold else "not explained by the task motion"
        switches.append(
            BranchSwitch(
                int(i),
                None if times is None else float(times[i]),
                float(abs(differences[i - 1, joint])),
                joint,
                q[i - 1].copy(),
                q[i].copy(),
                step=float(lengths[i - 1]),
                explained=float(allowed[i - 1]),
                reason=reason,
            )
        )
    return switches


# ---------- closed-form seeds ----------


def _closed_form_seeds(robot: Robot, goal, task: str, reference: np.ndarray, respect_limits: bool) -> list[np.ndarray]:
    """The robot's closed-form solutions for the target, revolute joints shifted by 2 pi to be nearest ``reference``,
    within the limits (when respected), nearest first."""
    if robot.closed_form is None or task == "pose":
        return []
    candidates = robot.closed_form(robot, np.asarray(goal, dtype=float), task)
    if not candidates:
        return []
    seeds = []
    two_pi = 2.0 * math.pi
    for candidate in candidates:
        q = np.array(candidate, dtype=float)
        shift = np.where(robot._revolute, two_pi * np.round((reference - q) / two_pi), 0.0)
        q = q + shift
        if respect_limits and not robot.within_limits(q, 1e-12):
            moved = q.copy()
            for j in np.flatnonzero(robot._revolute):  # the nearest 2 pi shift inside the range, if any
                if not robot._lower[j] - 1e-12 <= moved[j] <= robot._upper[j] + 1e-12:
                    k = (
                        math.ceil((robot._lower[j] - moved[j]) / two_pi)
                        if moved[j] < robot._lower[j]
                        else math.floor((robot._upper[j] - moved[j]) / two_pi)
                    )
                    moved[j] += two_pi * k
            if not robot.within_limits(moved, 1e-12):
                continue
            q = moved
        seeds.append(q)
    seeds.sort(key=lambda q: float(np.linalg.norm(q - reference)))
    return seeds


# ---------- public calls ----------


def inverse_kinematics(
    robot: Robot,
    target: Any,
    task: str,
    initial_configuration: Any,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    respect_limits: bool = True,
    closed_form: bool = True,
    restarts: int = 0,
    seed: int = 0,
) -> IKResult:
    """One configuration reaching ``target`` for ``task``, on the branch of ``initial_configuration``.

    target: planar (x, y, phi); planar_position (x, y); position (x, y, z); pose: (4, 4), pin.SE3 or
    (x, y, z, qx, qy, qz, qw). The iteration starts from the closed-form branch nearest initial_configuration when the
    robot has one (closed_form=True), else from initial_configuration (clipped into the limits when respected); then
    from ``restarts`` random configurations (numpy seed ``seed``) until one converges. Not converging is not an
    error here: ``converged`` is False and q is the best found (least residual)."""
    robot._task(task)
    goal = normalized_target(robot, target, task)
    start = robot.configuration(initial_configuration, "initial_configuration")
    _check_options(tolerance, max_iterations)
    solver = _Solver(robot, task, tolerance, max_iterations, respect_limits)
    starts = (_closed_form_seeds(robot, goal, task, start, respect_limits)[:1] if closed_form else []) + [start]
    rng = np.random.default_rng(seed)
    best, total = None, 0
    for attempt in range(len(starts) + max(0, int(restarts))):
        q0 = starts[attempt] if attempt < len(starts) else robot._random_configuration(rng)
        q, _, norm, iterations, _ = solver.solve(q0, goal)
        total += iterations
        if best is None or norm < best[1]:
            best = (q, norm)
        if norm <= tolerance:
            break
    q, norm = best
    return IKResult(q=np.array(q), residual=float(norm), iterations=total, converged=bool(norm <= tolerance))


def inverse_kinematics_along(
    robot: Robot,
    targets: Any,
    task: str,
    initial_configuration: Any,
    branch_jump_threshold: float = 0.5,
    *,
    times: Any = None,
    tolerance: float = DEFAULT_TOLERANCE,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    respect_limits: bool = True,
    closed_form: bool = True,
    joint_limit_gain: float | None = None,
) -> IKPath:
    """Configurations for a sequence of targets, each warm-started from the previous solution.

    targets: (N, k) task values (pose: (N, 7) x, y, z, qx, qy, qz, qw, or (N, 4, 4)), or a list of targets;
    initial_configuration picks the branch of the first sample; times: (N,) instants, only to name them in reports.
    Each sample starts from the cubic extrapolation of the last solutions; for a redundant robot only its step in the
    row space of J is kept, plus the self-motion away from the position limits (``_LimitAvoidance``, gain
    ``joint_limit_gain``, default JOINT_LIMIT_GAIN; 0: none, the pseudo-inverse path).
    A jump is reported in ``branch_switches`` (never hidden, ``branch_switches()``): a step whose largest joint
    component exceeds branch_jump_threshold (rad or m), or one longer than JUMP_FACTOR times the step the task motion
    explains. A sample that neither its warm start, the initial configuration nor a closed-form branch reaches raises
    ``Unreachable`` naming its index, time, target and residual."""
    robot._task(task)
    start = robot.configuration(initial_configuration, "initial_configuration")
    _check_options(tolerance, max_iterations)
    if not (isinstance(branch_jump_threshold, (int, float)) and branch_jump_threshold > 0):
        raise InvalidProblem(f"branch_jump_threshold must be a number > 0 (rad or m), got {branch_jump_threshold!r}", loc=("branch_jump_threshold",))
    goals = path_targets(robot, targets, task)
    count = len(goals)
    instants = None
    if times is not None:
        instants = finite_array(times, "times")
        if instants.shape != (count,):
            raise InvalidProblem(f"times has shape {instants.shape} but there are {count} targets", loc=("times",))
    solver = _Solver(robot, task, tolerance, max_iterations, respect_limits)
    use_closed_form = closed_form and robot.closed_form is not None and task != "pose"
    q_all = np.empty((count, robot.dof))
    residuals = np.empty(count)
    iterations = np.zeros(count, dtype=int)
    error_vectors = np.empty((count, len(TASKS[task])))
    gain = JOINT_LIMIT_GAIN if joint_limit_gain is None else joint_limit_gain
    avoidance = _LimitAvoidance(solver, gain) if not use_closed_form else None
    explained = np.zeros(count)  # the step from sample i - 1 to i that the task motion explains (2-norm, rad or m)
    previous, state = start, None
    for i, goal in enumerate(goals):
        seeds = _closed_form_seeds(robot, goal, task, previous, respect_limits)[:1] if use_closed_form else []
        predicted = _extrapolated(q_all, i) if i >= 2 else previous
        task_step = None
        if i >= 1:  # the joint step the task motion asks for, to first order: J+ (r_i - r(q_(i-1))) at q_(i-1)
            task_step = solver.bounded_pseudo_inverse(previous, state[0], error_of(state[1], state[2], goal, task))
        steps = 0
        if seeds:
            q, error, norm, steps, state = solver.solve(seeds[0], goal)
        else:
            norm = math.inf
            if avoidance is not None and avoidance.active and task_step is not None:
                # the predictor's step along the task, plus the self-motion away from the limits (Siciliano's
                # gradient projection), then the corrector; the plain predictor if that does not converge
                q, error, norm, steps, state = solver.solve(avoidance.seed(previous, state[0], predicted, task_step), goal)
            if norm > tolerance:
                q2, error2, norm2, steps2, state2 = solver.solve(predicted, goal, None if i >= 2 else state)
                steps += steps2
                if norm2 < norm:
                    q, error, norm, state = q2, error2, norm2, state2
        if norm > tolerance:  # the warm start failed: the first configuration's branch, then a closed form
            for fallback in [start] + ([] if seeds or not use_closed_form else _closed_form_seeds(robot, goal, task, start, respect_limits)[:1]):
                q2, error2, norm2, steps2, state2 = solver.solve(fallback, goal)
                steps += steps2
                if norm2 < norm:
                    q, error, norm, state = q2, error2, norm2, state2
                if norm <= tolerance:
                    break
        iterations[i] = steps
        if norm > tolerance:
            when = "" if instants is None else f" (t = {instants[i]:.9g} s)"
            shown = shown_target(goal, task)
            raise Unreachable(
                f"target {i}{when} of the {task} path is unreachable: {gap_message(task, error, state[1])} (residual {norm:.3g} after {steps} "
                f"iterations, tolerance {tolerance:g}{', within the joint position limits' if respect_limits else ''}); "
                f"target {[round(v, 9) for v in shown]}",
                loc=("targets", i),
                details={"index": i, "time": None if instants is None else float(instants[i]), "target": shown, "residual": float(norm)},
            )
        if task_step is not None:  # and at q_i, back to the previous target: the larger of the two first-order steps
            back = solver.bounded_pseudo_inverse(q, state[0], error_of(state[1], state[2], goals[i - 1], task), outward_only=False)
            explained[i] = max(_norm(task_step), _norm(back)) * (1.0 + (avoidance.largest_share if avoidance is not None else 0.0))
        q_all[i] = q
        residuals[i] = norm
        error_vectors[i] = error
        previous = q
    rows = TASKS[task]
    errors = np.zeros((count, 2))
    errors[:, 0] = np.linalg.norm(error_vectors[:, [i for i, r in enumerate(rows) if r < 3]], axis=1)
    if any(r >= 3 for r in rows):
        errors[:, 1] = np.linalg.norm(error_vectors[:, [i for i, r in enumerate(rows) if r >= 3]], axis=1)
    switches = branch_switches(q_all, explained, branch_jump_threshold, instants)
    return IKPath(
        q=q_all, residuals=residuals, iterations=iterations, task_errors=errors, threshold=float(branch_jump_threshold), branch_switches=switches
    )


_EXTRAPOLATION = {1: np.array([2.0, -1.0]), 2: np.array([3.0, -3.0, 1.0]), 3: np.array([4.0, -6.0, 4.0, -1.0])}
"""Weights of q_(i-1), q_(i-2), ... extrapolating a polynomial of degree 1, 2, 3 to sample i (unit index steps)."""


def _extrapolated(solutions: np.ndarray, i: int) -> np.ndarray:
    """The predictor of sample i: a smooth path sampled finely is met to O(h^4) by the cubic through the last four
    solutions, so the corrector usually needs no step at all (one Pinocchio pass to check the residual)."""
    weights = _EXTRAPOLATION[min(i - 1, 3)]
    return weights @ solutions[i - 1 : i - 1 - len(weights) : -1] if i > len(weights) else weights @ solutions[i - 1 :: -1][: len(weights)]


def _check_options(tolerance: float, max_iterations: int) -> None:
    if not (isinstance(tolerance, (int, float)) and 0 < tolerance < math.inf):
        raise InvalidProblem(f"tolerance must be a finite number > 0, got {tolerance!r}", loc=("tolerance",))
    if not (isinstance(max_iterations, int) and 1 <= max_iterations <= 10_000):
        raise InvalidProblem(f"max_iterations must be an integer in [1, 10000], got {max_iterations!r}", loc=("max_iterations",))
