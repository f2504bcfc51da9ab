"""Fusion of odometry and vision fixes into the field-frame pose (chapter 5.5). Pure, no ROS.

Both filters hold the pose ``(x, y, theta)`` in the field frame and its 3x3 covariance, and are
driven the same way: :meth:`predict` with each odometry increment, :meth:`update` with each
vision :class:`~omni_localization.sightings.Fix`.

The increment of two odometry poses (odom frame) is taken in the robot's frame at the first,
``(dx_body, dy_body, dtheta)`` (:func:`odometry_increment`), and applied at the current field
heading (:func:`apply_increment`): the odom-frame increment turned into the field frame by the
current heading. So a correction of the heading by vision turns all later odometry with it.

- :class:`WeightedFusion`, the chapter's procedure: step 2 moves the pose by odometry; step 3 at
  each vision fix, eq. 41, ``P = 0.9 P_odometry + 0.1 P_vision`` (the heading the same way,
  along the shorter way round); step 4 restarts odometry from P (the next increment is added to
  it). The covariance follows the same weights (independent errors assumed).
- :class:`EkfFusion`, a Kalman filter on the same model (the steps of filterpy's
  ``ExtendedKalmanFilter``): prediction through the increment's Jacobian with process noise
  growing with the distance and turn travelled and with time; update with the fix, whose noise
  is the AWGN of eq. 42-43 plus the fix's own covariance (the sensitivity of 5.2 scales it per
  position); residual and state heading wrapped; a fix whose Mahalanobis distance exceeds
  ``gate`` is refused and counted, and after ``reset_after`` refusals in a row the filter
  restarts from the fix (it was lost).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_localization.noise import AwgnNoise
from omni_localization.sightings import Fix, Pose

__all__ = [
    "FUSION_METHODS",
    "EkfFusion",
    "Fusion",
    "MotionNoise",
    "WeightedFusion",
    "apply_increment",
    "make_fusion",
    "odometry_increment",
]

Increment = tuple[float, float, float]


def odometry_increment(before: Pose, after: Pose) -> Increment:
    """The motion from odom pose ``before`` to ``after`` in the robot's frame at ``before``."""
    dx, dy = after[0] - before[0], after[1] - before[1]
    c, s = math.cos(before[2]), math.sin(before[2])
    return (c * dx + s * dy, -s * dx + c * dy, wrap_angle(after[2] - before[2]))


def apply_increment(pose: Pose, inc: Increment) -> Pose:
    """``pose`` moved by a robot-frame increment (the inverse of :func:`odometry_increment`)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (pose[0] + c * inc[0] - s * inc[1], pose[1] + s * inc[0] + c * inc[1],
            wrap_angle(pose[2] + inc[2]))


@dataclass(frozen=True)
class MotionNoise:
    """Process noise of the odometry: variance per metre, per radian turned, per second."""

    per_metre: float = 1e-3
    """xy variance per metre travelled, m^2/m."""
    per_radian: float = 1e-3
    """heading variance per radian turned, rad^2/rad."""
    xy_per_second: float = 1e-4
    """xy variance per second (slip when pushed, a stalled wheel), m^2/s."""
    theta_per_second: float = 1e-4
    """heading variance per second, rad^2/s."""

    def variances(self, inc: Increment, dt: float) -> tuple[float, float]:
        """The xy and the heading variance added by increment ``inc`` over ``dt`` s."""
        dt = max(0.0, dt)
        return (self.per_metre * math.hypot(inc[0], inc[1]) + self.xy_per_second * dt,
                self.per_radian * abs(inc[2]) + self.theta_per_second * dt)

    def covariance(self, inc: Increment, dt: float) -> np.ndarray:
        q_xy, q_th = self.variances(inc, dt)
        return np.diag([q_xy, q_xy, q_th])


class Fusion(Protocol):
    """What the node needs of a filter."""

    rejected: int
    resets: int

    @property
    def pose(self) -> Pose: ...

    @property
    def covariance(self) -> np.ndarray: ...

    def predict(self, inc: Increment, dt: float) -> None: ...

    def update(self, fix: Fix) -> bool: ...


def _initial_cov(sigma_xy: float, sigma_theta: float) -> np.ndarray:
    return np.diag([sigma_xy ** 2, sigma_xy ** 2, sigma_theta ** 2])


class WeightedFusion:
    """Eq. 41 (see module docstring): ``P = (1 - w) P_odometry + w P_vision``, w = 0.1."""

    def __init__(self, pose: Pose, *, weight_vision: float = 0.1,
                 motion: MotionNoise | None = None, noise: AwgnNoise | None = None,
                 initial_sigma_xy: float = 0.1, initial_sigma_theta: float = 0.05,
                 use_fix_covariance: bool = True) -> None:
        if not 0.0 <= weight_vision <= 1.0:
            raise ValueError(f"WeightedFusion: weight_vision {weight_vision!r} must be in [0, 1]")
        self.weight = weight_vision
        self.motion = motion or MotionNoise()
        self.noise = noise or AwgnNoise()
        self.use_fix_covariance = use_fix_covariance
        self._pose = (pose[0], pose[1], wrap_angle(pose[2]))
        self._cov = _initial_cov(initial_sigma_xy, initial_sigma_theta)
        self.rejected = 0
        self.resets = 0

    @property
    def pose(self) -> Pose:
        return self._pose

    @property
    def covariance(self) -> np.ndarray:
        return self._cov.copy()

    def predict(self, inc: Increment, dt: float) -> None:
        """Step 2: odometry from the last computed position."""
        self._pose = apply_increment(self._pose, inc)
        self._cov = self._cov + self.motion.covariance(inc, dt)

    def update(self, fix: Fix) -> bool:
        """Steps 3-4: eq. 41; odometry continues from the result. Always accepted."""
        w = self.weight
        x, y, th = self._pose
        self._pose = ((1.0 - w) * x + w * fix.x, (1.0 - w) * y + w * fix.y,
                      wrap_angle(th + w * wrap_angle(fix.theta - th)))
        r = self.noise.covariance()
        if self.use_fix_covariance:
            r = r + fix.covariance
        self._cov = (1.0 - w) ** 2 * self._cov + w * w * r
        return True


def _residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    y = a - b
    y[2, 0] = wrap_angle(float(y[2, 0]))
    return y


_H = np.eye(3)


class EkfFusion:
    """Extended Kalman filter on (x, y, theta) (see module docstring).

    The steps are filterpy's ``ExtendedKalmanFilter`` (predict: ``x = f(x, u)``,
    ``P = F P F^T + Q``; update: ``K = P H^T (H P H^T + R)^-1``, ``x = x + K y``,
    ``P = (I - K H) P (I - K H)^T + K R K^T``, the Joseph form), written out with the same numpy
    calls in the same order, but without its bookkeeping (prior and posterior copies, a deep
    copy of z, a 3x1 state array), as the filter runs 100 times a second in every robot. The
    state is three floats (the motion model and the residual are float arithmetic either way);
    the covariance products stay numpy's. One departure: ``(H P H^T + R)^-1`` is
    ``numpy.linalg.inv``, where filterpy calls ``scipy.linalg.inv``: importing ``scipy.linalg``
    cost every robot's process 0.2-0.36 s of CPU at start-up, and it was the only scipy there.
    The two inverses differ in the last bits (LAPACK ``gesv`` against ``getri``), so this filter
    agrees with filterpy's to about 1e-15 relative, no longer to the bit.
    """

    def __init__(self, pose: Pose, *, motion: MotionNoise | None = None,
                 noise: AwgnNoise | None = None, initial_sigma_xy: float = 0.1,
                 initial_sigma_theta: float = 0.05, gate: float = 4.0, reset_after: int = 30,
                 use_fix_covariance: bool = True) -> None:
        if not (gate > 0.0):
            raise ValueError(f"EkfFusion: gate {gate!r} must be > 0 (Mahalanobis distance)")
        self.motion = motion or MotionNoise()
        self.noise = noise or AwgnNoise()
        self.gate = gate
        self.reset_after = reset_after
        self.use_fix_covariance = use_fix_covariance
        self._x: Pose = (float(pose[0]), float(pose[1]), wrap_angle(pose[2]))
        self._P = _initial_cov(initial_sigma_xy, initial_sigma_theta)
        self._F = np.eye(3)  # the motion Jacobian, its two entries set by each predict
        self._Q = np.zeros((3, 3))  # the process noise, its diagonal set by each predict
        self.rejected = 0
        self.resets = 0
        self.in_a_row = 0
        self.last_distance = math.nan
        """Mahalanobis distance of the last fix offered."""

    @property
    def pose(self) -> Pose:
        return self._x

    @property
    def covariance(self) -> np.ndarray:
        return self._P.copy()

    def predict(self, inc: Increment, dt: float) -> None:
        """The odometry increment through the motion model (:func:`apply_increment`) and its
        Jacobian ``F``; process noise ``Q`` of :class:`MotionNoise`."""
        th = self._x[2]
        c, s = math.cos(th), math.sin(th)
        F, Q = self._F, self._Q
        F[0, 2] = -s * inc[0] - c * inc[1]
        F[1, 2] = c * inc[0] - s * inc[1]
        q_xy, q_th = self.motion.variances(inc, dt)
        Q[0, 0] = Q[1, 1] = q_xy
        Q[2, 2] = q_th
        self._x = apply_increment(self._x, inc)
        self._P = np.dot(F, self._P).dot(F.T) + Q

    def _measurement_cov(self, fix: Fix) -> np.ndarray:
        r = self.noise.covariance()
        if self.use_fix_covariance:
            r = r + fix.covariance
        return r

    def update(self, fix: Fix) -> bool:
        """Fuse ``fix``; False (and counted) when it lies beyond the gate."""
        z = np.array([[fix.x], [fix.y], [fix.theta]])
        R = self._measurement_cov(fix)
        x0, x1, x2 = self._x
        y = _residual(z, np.array([[x0], [x1], [x2]]))
        P = self._P
        S = P + R
        try:
            d2 = float((y.T @ np.linalg.solve(S, y))[0, 0])
        except np.linalg.LinAlgError:
            d2 = math.inf
        self.last_distance = math.sqrt(max(0.0, d2))
        if not self.last_distance <= self.gate:
            self.rejected += 1
            self.in_a_row += 1
            if self.reset_after > 0 and self.in_a_row >= self.reset_after:
                self._x = (float(z[0, 0]), float(z[1, 0]), float(z[2, 0]))
                self._P = R.copy()
                self.resets += 1
                self.in_a_row = 0
            return False
        self.in_a_row = 0
        PHT = np.dot(P, _H.T)
        SI = np.linalg.inv(np.dot(_H, PHT) + R)
        K = PHT.dot(SI)
        k0, k1, k2 = np.dot(K, y).ravel().tolist()
        I_KH = _H - np.dot(K, _H)
        P = np.dot(I_KH, P).dot(I_KH.T) + np.dot(K, R).dot(K.T)
        self._x = (x0 + k0, x1 + k1, wrap_angle(x2 + k2))
        self._P = 0.5 * (P + P.T)
        return True


FUSION_METHODS = ("eq41", "ekf")


def make_fusion(method: str, pose: Pose, *, motion: MotionNoise | None = None,
                noise: AwgnNoise | None = None, initial_sigma_xy: float = 0.1,
                initial_sigma_theta: float = 0.05, gate: float = 4.0, reset_after: int = 30,
                weight_vision: float = 0.1, use_fix_covariance: bool = True) -> Fusion:
    """The filter named ``method``: ``eq41`` (:class:`WeightedFusion`) or ``ekf``."""
    if method == "eq41":
        return WeightedFusion(pose, weight_vision=weight_vision, motion=motion, noise=noise,
                              initial_sigma_xy=initial_sigma_xy,
                              initial_sigma_theta=initial_sigma_theta,
                              use_fix_covariance=use_fix_covariance)
    if method == "ekf":
        return EkfFusion(pose, motion=motion, noise=noise, initial_sigma_xy=initial_sigma_xy,
                         initial_sigma_theta=initial_sigma_theta, gate=gate,
                         reset_after=reset_after, use_fix_covariance=use_fix_covariance)
    raise ValueError(f"fusion method {method!r} is not one of {', '.join(FUSION_METHODS)}")
