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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ..caps import CAPS
from ..errors import InvalidProblem, Unreachable
from .model import LWA, TASK_VALUE_SIZE, TASKS, Robot

DEFAULT_TOLERANCE = 1e-10
"""Target |e| (2-norm of the task error, m and rad) of a converged solution."""
DEFAULT_MAX_ITERATIONS = 100
LAMBDA_FLOOR = 1e-12
"""Smallest damping (m^2): keeps the step's system solvable at a singularity."""
MU_INITIAL, MU_MIN, MU_MAX = 1.0, 1e-6, 1e12
_DPOSV = lapack.get_lapack_funcs("posv", dtype=np.float64)
MAX_IK_SAMPLES = int(getattr(CAPS, "max_task_samples", CAPS.max_samples))
"""Largest number of targets of one ``inverse_kinematics_along``: the task plan's sample cap (``PLANNER_MAX_TASK_SAMPLES``)."""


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
    """Consecutive samples whose configurations differ by more than the threshold (a jump in joint ``joint``)."""

    index: int
    time: float | None
    jump: float
    joint: int
    before: np.ndarray
    after: np.ndarray

    def as_dict(self) -> dict:
        return {
            "index": self.index,
            "time": self.time,
            "jump": self.jump,
            "joint": self.joint,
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


# ---------- targets ----------


def normalized_target(robot: Robot, target: Any, task: str):
    """A target as the solver uses it: a (k,) array for planar / planar_position / position, (p (3,), R (3, 3)) for pose.

    A pose target is a (4, 4) homogeneous matrix, a pin.SE3, or (x, y, z, qx, qy, qz, qw)."""
    if task == "pose":
        if isinstance(target, pin.SE3):
            return np.array(target.translation), np.array(target.rotation)
        array = _finite_array(target, "target")
        if array.shape == (4, 4):
            rotation = array[:3, :3]
            if np.abs(rotation @ rotation.T - np.eye(3)).max() > 1e-6 or np.linalg.det(rotation) < 0:
                raise InvalidProblem("target: the upper-left 3x3 block of a pose must be a rotation matrix", loc=("target",))
            return array[:3, 3].copy(), rotation.copy()
        if array.shape == (7,):
            norm = float(np.linalg.norm(array[3:]))
            if abs(norm - 1.0) > 1e-6:
                raise InvalidProblem(f"target: the quaternion (qx, qy, qz, qw) must have unit norm, got {norm:.9g}", loc=("target",))
            qx, qy, qz, qw = array[3:] / norm
            return array[:3].copy(), pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()
        raise InvalidProblem(f"target: a pose is a 4x4 matrix or (x, y, z, qx, qy, qz, qw), got shape {array.shape}", loc=("target",))
    array = _finite_array(target, "target")
    size = TASK_VALUE_SIZE[task]
    if array.shape != (size,):
        raise InvalidProblem(f"target: a {task} target has {size} values, got shape {array.shape}", loc=("target",))
    return array


def _finite_array(value: Any, field_name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidProblem(f"{field_name} must be numbers", loc=(field_name,)) from None
    if not np.isfinite(array).all():
        raise InvalidProblem(f"{field_name} holds a non-finite number (NaN or infinity): targets must be finite", loc=(field_name,))
    return array


def task_error_vector(placement: pin.SE3, goal, task: str) -> np.ndarray:
    """Target minus achieved, world frame: (k,) with the task's rows (pose: p_t - p, log3(R_t R^T))."""
    return _error(placement.translation, placement.rotation, goal, task)


def _error(p: np.ndarray, rotation: np.ndarray, goal, task: str) -> np.ndarray:
    if task == "pose":
        target_p, target_r = goal
        error = np.empty(6)
        error[:3] = target_p - p
        error[3:] = pin.log3(target_r.dot(rotation.T))  # ndarray.dot: a third of matmul's overhead on 3x3
        return error
    if task == "position":
        return goal - p
    if task == "planar_position":
        return goal - p[:2]
    phi = math.atan2(rotation[1, 0], rotation[0, 0])
    delta = goal[2] - phi
    delta -= 2.0 * math.pi * math.floor((delta + math.pi) / (2.0 * math.pi))
    return np.array([goal[0] - p[0], goal[1] - p[1], delta])


def _shown_target(goal, task: str) -> list[float]:
    if task == "pose":
        p, rotation = goal
        return [*map(float, p), *map(float, pin.Quaternion(rotation).coeffs())]
    return [float(v) for v in goal]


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
        jacobian = pin.computeFrameJacobian(self.model, self.data, q, self.tip, LWA)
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
        error = _error(p, rotation, goal, self.task)
        norm = math.sqrt(float(error @ error))
        mu = MU_INITIAL
        iterations = 0
        while norm > self.tolerance and iterations < self.max_iterations:
            iterations += 1
            trial = self.bounded_step(q, jacobian, error, mu * norm * norm + LAMBDA_FLOOR)
            trial_state = self.kinematics(trial)
            trial_error = _error(trial_state[1], trial_state[2], goal, self.task)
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
) -> IKPath:
    """Configurations for a sequence of targets, each warm-started from the previous solution.

    targets: (N, k) task values (pose: (N, 7) x, y, z, qx, qy, qz, qw, or (N, 4, 4)), or a list of targets;
    initial_configuration picks the branch of the first sample; times: (N,) instants, only to name them in reports.
    A jump |q_i - q_(i-1)|_inf > branch_jump_threshold (rad or m) is reported as a branch switch (never hidden).
    A sample that neither its warm start, the initial configuration nor a closed-form branch reaches raises
    ``Unreachable`` naming its index, time, target and residual."""
    robot._task(task)
    start = robot.configuration(initial_configuration, "initial_configuration")
    _check_options(tolerance, max_iterations)
    if not (isinstance(branch_jump_threshold, (int, float)) and branch_jump_threshold > 0):
        raise InvalidProblem(f"branch_jump_threshold must be a number > 0 (rad or m), got {branch_jump_threshold!r}", loc=("branch_jump_threshold",))
    goals = _targets(robot, targets, task)
    count = len(goals)
    instants = None
    if times is not None:
        instants = _finite_array(times, "times")
        if instants.shape != (count,):
            raise InvalidProblem(f"times has shape {instants.shape} but there are {count} targets", loc=("times",))
    solver = _Solver(robot, task, tolerance, max_iterations, respect_limits)
    use_closed_form = closed_form and robot.closed_form is not None and task != "pose"
    q_all = np.empty((count, robot.dof))
    residuals = np.empty(count)
    iterations = np.zeros(count, dtype=int)
    error_vectors = np.empty((count, len(TASKS[task])))
    previous, state = start, None
    for i, goal in enumerate(goals):
        seeds = _closed_form_seeds(robot, goal, task, previous, respect_limits)[:1] if use_closed_form else []
        if seeds:
            q, error, norm, steps, state = solver.solve(seeds[0], goal)
        elif i >= 2:  # predictor: the polynomial through the last (up to 4) solutions, extrapolated one sample
            q, error, norm, steps, state = solver.solve(_extrapolated(q_all, i), goal)
        else:
            q, error, norm, steps, state = solver.solve(previous, goal, state)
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
            shown = _shown_target(goal, task)
            raise Unreachable(
                f"target {i}{when} of the {task} path is unreachable: residual {norm:.3g} after {steps} iterations "
                f"(tolerance {tolerance:g}){' within the joint position limits' if respect_limits else ''}; target {[round(v, 9) for v in shown]}",
                loc=("targets", i),
                details={"index": i, "time": None if instants is None else float(instants[i]), "target": shown, "residual": float(norm)},
            )
        q_all[i] = q
        residuals[i] = norm
        error_vectors[i] = error
        previous = q
    rows = TASKS[task]
    errors = np.zeros((count, 2))
    errors[:, 0] = np.linalg.norm(error_vectors[:, [i for i, r in enumerate(rows) if r < 3]], axis=1)
    if any(r >= 3 for r in rows):
        errors[:, 1] = np.linalg.norm(error_vectors[:, [i for i, r in enumerate(rows) if r >= 3]], axis=1)
    switches = []
    jumps = np.abs(np.diff(q_all, axis=0))
    for i in np.flatnonzero(jumps.max(axis=1, initial=0.0) > branch_jump_threshold) + 1:
        joint = int(np.argmax(jumps[i - 1]))
        switches.append(
            BranchSwitch(
                int(i), None if instants is None else float(instants[i]), float(jumps[i - 1, joint]), joint, q_all[i - 1].copy(), q_all[i].copy()
            )
        )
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


def _targets(robot: Robot, targets: Any, task: str) -> list:
    """The targets as the solver's goals; arrays are checked in one pass ((N, k), (N, 7) or (N, 4, 4) poses)."""
    items = targets
    if isinstance(targets, (list, tuple)) and targets and isinstance(targets[0], pin.SE3):
        items = [np.array(t.homogeneous) for t in targets]
    array = _finite_array(items, "targets")
    count = len(array) if array.ndim else 0
    if count == 0:
        raise InvalidProblem("targets is empty: give at least one target", loc=("targets",))
    if count > MAX_IK_SAMPLES:
        raise InvalidProblem(f"targets has {count} entries, above the cap {MAX_IK_SAMPLES} (PLANNER_MAX_TASK_SAMPLES)", loc=("targets",))
    size = TASK_VALUE_SIZE[task]
    if task == "pose" and array.shape[1:] == (4, 4):
        rotations = array[:, :3, :3]
        error = np.abs(rotations @ rotations.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2))
        bad = np.flatnonzero((error > 1e-6) | (np.linalg.det(rotations) < 0))
        if bad.size:
            raise InvalidProblem(f"targets[{bad[0]}]: the upper-left 3x3 block of a pose must be a rotation matrix", loc=("targets", int(bad[0])))
        return list(zip(array[:, :3, 3], rotations))
    if array.ndim != 2 or array.shape[1] != size:
        also = " or (N, 4, 4) poses" if task == "pose" else ""
        raise InvalidProblem(f"targets: give (N, {size}) {task} values{also}, got shape {array.shape}", loc=("targets",))
    if task == "pose":
        norms = np.linalg.norm(array[:, 3:], axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
        if bad.size:
            raise InvalidProblem(
                f"targets[{bad[0]}]: the quaternion (qx, qy, qz, qw) must have unit norm, got {norms[bad[0]]:.9g}", loc=("targets", int(bad[0]))
            )
        return [(row[:3], pin.Quaternion(row[6], row[3], row[4], row[5]).normalized().toRotationMatrix()) for row in array]
    return list(array)
