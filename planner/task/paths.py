"""Task-space paths r(s): a straight line between two poses, or a smooth curve through timed waypoints.

A path is geometry only, parametrized by s in [0, 1]; the timing law s(t) (``planner.task.timing``) turns it
into a motion. ``evaluate(s)`` gives the pose and its first two derivatives *in s* as ``TaskSamples``;
``TaskSamples.timed(rate, acceleration)`` composes them with ds/dt and d2s/dt2:

    r_t = r_s ds/dt,    r_tt = r_ss (ds/dt)^2 + r_s d2s/dt2,

which holds for the orientation part too, with omega (world frame) in place of r_s (dR/ds = [omega_s]x R).

Task spaces and their vectors (m components, the rows of the task Jacobian):

| space | pose | velocity vector |
|---|---|---|
| planar | (x, y) and phi (rad, about z) | (x', y', phi') (m = 3) |
| position | (x, y, z) | (x', y', z') (m = 3) |
| pose | (x, y, z) and a rotation R | (v, omega), omega in the world frame (m = 6) |

- **line**: position A + (B - A) s; planar phi_A + (phi_B - phi_A) s (linear, as given: more than half a
  turn is kept); pose orientation by the geodesic (slerp) R_A Rot(r, s theta) (``planner.task.orientation``).
- **waypoints** at times t_0 < ... < t_N: waypoint i sits at s_i = (t_i - t_0) / (t_N - t_0); positions (and
  planar phi) by a natural C2 cubic spline in s (``planner.solve``, cubic_spline), orientations by scipy's C2
  ``RotationSpline``. Two waypoints give the line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..families.cubic_spline import FAMILY as CUBIC_SPLINE
from .orientation import Geodesic, orientation_error

POSITION_DIMENSION = {"planar": 2, "position": 3, "pose": 3}


@dataclass(frozen=True)
class PoseValue:
    """One pose: position (2,) planar or (3,); angle phi [rad] (planar) or None; rotation (3, 3) (pose) or None."""

    position: np.ndarray
    angle: float | None = None
    rotation: np.ndarray | None = None


@dataclass
class TaskSamples:
    """K poses with their first two derivatives (in s, or in t once ``timed``).

    position: (K, d) [m]; angle: (K,) [rad] (planar) or None; rotation: (K, 3, 3) (pose) or None;
    velocity, acceleration: (K, m) task vectors (module table: planar (x, y, phi), position (x, y, z),
    pose (v, omega) with omega in the world frame)."""

    space: str
    position: np.ndarray
    angle: np.ndarray | None
    rotation: np.ndarray | None
    velocity: np.ndarray
    acceleration: np.ndarray

    def __len__(self) -> int:
        return self.position.shape[0]

    def timed(self, rate: np.ndarray, acceleration: np.ndarray) -> TaskSamples:
        """The samples as a motion: derivatives in s composed with ds/dt (K,) and d2s/dt2 (K,)."""
        velocity = self.velocity * rate[:, None]
        return TaskSamples(
            self.space,
            self.position,
            self.angle,
            self.rotation,
            velocity,
            self.acceleration * (rate * rate)[:, None] + self.velocity * acceleration[:, None],
        )

    @property
    def linear_velocity(self) -> np.ndarray:
        """(K, d) the position part of the velocity vector."""
        return self.velocity[:, : self.position.shape[1]]

    @property
    def angular_velocity(self) -> np.ndarray:
        """(K, 1) phi' (planar), (K, 3) omega (pose), (K, 0) (position)."""
        return self.velocity[:, self.position.shape[1] :]

    @property
    def linear_acceleration(self) -> np.ndarray:
        return self.acceleration[:, : self.position.shape[1]]

    @property
    def angular_acceleration(self) -> np.ndarray:
        return self.acceleration[:, self.position.shape[1] :]

    def pose(self, k: int) -> PoseValue:
        return PoseValue(self.position[k], None if self.angle is None else float(self.angle[k]), None if self.rotation is None else self.rotation[k])

    def errors(self, other: TaskSamples) -> tuple[np.ndarray, np.ndarray]:
        """(position error [m] (K,), orientation error [rad] (K,)) of ``other`` against these poses (zeros for
        the position space's orientation). Planar angles compare modulo 2 pi."""
        position = np.linalg.norm(other.position - self.position, axis=1)
        if self.space == "planar":
            difference = other.angle - self.angle
            orientation = np.abs(np.angle(np.exp(1j * difference)))
        elif self.space == "pose":
            orientation = orientation_error(self.rotation, other.rotation)
        else:
            orientation = np.zeros_like(position)
        return position, orientation


class LinePath:
    """The straight line from start to goal (PoseValue each) in one task space, s in [0, 1]."""

    kind = "line"

    def __init__(self, space: str, start: PoseValue, goal: PoseValue):
        self.space, self.start, self.goal = space, start, goal
        self.displacement = goal.position - start.position
        self.length = float(np.linalg.norm(self.displacement))  # [m]
        self.geodesic = Geodesic(start.rotation, goal.rotation) if space == "pose" else None
        if space == "planar":
            self.turn = goal.angle - start.angle
            self.angle = abs(self.turn)  # [rad]
        elif space == "pose":
            self.angle = self.geodesic.angle
        else:
            self.angle = 0.0
        self.knots = np.array([0.0, 1.0])
        """The s of the path's given poses."""

    def evaluate(self, s) -> TaskSamples:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = s.size
        position = self.start.position + np.outer(s, self.displacement)
        angle = rotation = None
        first = [np.broadcast_to(self.displacement, (k, self.displacement.size))]
        if self.space == "planar":
            angle = self.start.angle + s * self.turn
            first.append(np.full((k, 1), self.turn))
        elif self.space == "pose":
            rotation = self.geodesic.at(s)
            first.append(np.broadcast_to(self.geodesic.angular_rate, (k, 3)))
        velocity = np.concatenate(first, axis=1)
        return TaskSamples(self.space, position, angle, rotation, velocity, np.zeros_like(velocity))

    def linear_rate(self, s: float) -> float:
        """|dp/ds| at s [m]."""
        return self.length

    def angular_rate(self, s: float) -> float:
        """|d(orientation)/ds| at s [rad]."""
        return self.angle

    def describe(self) -> dict:
        out = {"type": "line", "length": self.length, "angle": self.angle}
        if self.geodesic is not None:
            out["axis"] = self.geodesic.axis.tolist()
            out["world_axis"] = self.geodesic.world_axis.tolist()
        return out


class WaypointsPath:
    """A C2 curve through poses (PoseValue each) at waypoint times (N,) [s]; s_i = (t_i - t_0) / (t_N - t_0)."""

    kind = "waypoints"

    def __init__(self, space: str, times: np.ndarray, poses: list[PoseValue]):
        from scipy.spatial.transform import Rotation, RotationSpline

        from ..plan import solve

        self.space, self.times, self.poses = space, np.asarray(times, dtype=float), poses
        self.knots = (self.times - self.times[0]) / (self.times[-1] - self.times[0])
        self.knots[-1] = 1.0
        values = np.array([p.position for p in poses])
        if space == "planar":
            values = np.column_stack([values, [p.angle for p in poses]])
        boundary = "natural" if len(poses) > 2 else "clamped"
        body = {"method": CUBIC_SPLINE.name, "times": self.knots.tolist(), "positions": values.tolist(), "boundary": boundary}
        if boundary == "clamped":  # two poses: the line (end slopes of the chord)
            chord = (values[1] - values[0]).tolist()
            body.update(start_velocity=chord, end_velocity=chord)
        self.curve = solve(body, time_scaling="none").trajectory
        self.rotations = None
        if space == "pose":
            self.rotations = RotationSpline(self.knots, Rotation.from_matrix(np.array([p.rotation for p in poses])))
        samples = self.evaluate(np.linspace(0.0, 1.0, 64 * len(poses)))
        self._speeds = np.linalg.norm(samples.linear_velocity, axis=1), np.linalg.norm(samples.angular_velocity, axis=1)

    def evaluate(self, s) -> TaskSamples:
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
        d = self.poses[0].position.size
        values = self.curve.evaluate_orders(s, 3)  # (3, K, d or d + 1)
        position = values[0][:, :d]
        angle = values[0][:, d] if self.space == "planar" else None
        velocity, acceleration = values[1], values[2]
        rotation = None
        if self.space == "pose":
            rotation = self.rotations(s).as_matrix()
            omega = np.einsum("kij,kj->ki", rotation, self.rotations(s, 1))  # body rate to world frame
            alpha = np.einsum("kij,kj->ki", rotation, self.rotations(s, 2))  # d/ds (R w_b) = R dw_b/ds (w_b x w_b = 0)
            velocity = np.concatenate([velocity, omega], axis=1)
            acceleration = np.concatenate([acceleration, alpha], axis=1)
        return TaskSamples(self.space, position, angle, rotation, velocity, acceleration)

    def linear_rate(self, s: float) -> float:
        return float(np.linalg.norm(self.evaluate(s).linear_velocity[0]))

    def angular_rate(self, s: float) -> float:
        return float(np.linalg.norm(self.evaluate(s).angular_velocity[0]))

    @property
    def length(self) -> float:
        """Arc length [m] (trapezoidal on 64 samples per waypoint)."""
        return float(np.trapezoid(self._speeds[0], dx=1.0 / (self._speeds[0].size - 1)))

    @property
    def angle(self) -> float:
        """Total rotation [rad] along the path (trapezoidal)."""
        return float(np.trapezoid(self._speeds[1], dx=1.0 / (self._speeds[1].size - 1)))

    def describe(self) -> dict:
        return {"type": "waypoints", "length": self.length, "angle": self.angle, "knots": self.knots.tolist()}
