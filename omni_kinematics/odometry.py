"""Odometry from the three passive encoder wheels (chapter section 5.4, eq. 39-40).

The passive wheels sit at ``odo_offset`` (pi/3) from the drive wheels, at distance ``odo_L`` from O,
with radius ``odo_r``. Their speeds follow eq. 11 with those values: ``phi_dot = M S_dot``,
``M = W(theta, odo_L, odo_offset) / odo_r``. The closed-form inverse (see
:func:`omni_kinematics.geometry.wheel_matrix_inverse`) is, with ``b_i = a_i + odo_offset``::

    x_dot     = (2 r / 3) * sum_i -sin(theta + b_i) phi_dot_i
    y_dot     = (2 r / 3) * sum_i  cos(theta + b_i) phi_dot_i
    theta_dot = r / (3 L) * sum_i phi_dot_i                                   (eq. 39, third row)

Written out in the chapter's form of eq. 39 (``k = 1 / (3 sin(pi/3))``, one sign corrected)::

    x_dot = r k [(cos(pi/3 + t) - cos(pi/3 - t)) p1 + (-cos t - cos(pi/3 + t)) p2
                 + (cos t + cos(pi/3 - t)) p3]
    y_dot = r k [(sin(pi/3 - t) + sin(pi/3 + t)) p1 + (-sin t - sin(pi/3 + t)) p2
                 + (sin t - sin(pi/3 - t)) p3]

Disagreements with the printed eq. 39, found against the geometry (and tested):

* The p1 term of the y row is printed ``sin(pi/3 - t) - sin(pi/3 + t)`` (= -sin t); the geometry
  needs ``sin(pi/3 - t) + sin(pi/3 + t)`` (= sqrt(3) cos t). Corrected above.
* With ``t = theta`` the printed rows are the inverse for wheels at 0, 2pi/3, 4pi/3, i.e. with no
  offset. For the passive wheels at offset pi/3 they hold with ``t = theta + pi/3`` (the heading of
  passive wheel 1); the theta row is unaffected.
* Eq. 40, ``theta = r/(3L) (phi1 + phi2 + phi3)``, holds only from theta = 0 with zeroed encoders;
  here theta is integrated from increments.
"""

from __future__ import annotations

import math

import numpy as np

from omni_kinematics.geometry import (
    RobotParams,
    Vector3,
    wheel_angles,
    wheel_matrix,
    wheel_matrix_inverse,
    wrap_angle,
)

_ODO_OFFSET = math.pi / 3.0


def passive_wheel_matrix(
    theta: float, odo_L: float, odo_r: float, offset: float = _ODO_OFFSET
) -> np.ndarray:
    """``M = W(theta, odo_L, offset) / odo_r`` (3x3): passive wheel rates from the field twist."""
    return wheel_matrix(theta, odo_L, offset) / odo_r


def passive_wheel_matrix_inverse(
    theta: float, odo_L: float, odo_r: float, offset: float = _ODO_OFFSET
) -> np.ndarray:
    """``M^-1`` (3x3): field twist from passive wheel rates; eq. 39 (corrected) at offset pi/3."""
    return odo_r * wheel_matrix_inverse(theta, odo_L, offset)


class PassiveOdometry:
    """Field-frame pose from cumulative passive-wheel encoder angles (eq. 39).

    Each :meth:`update` takes the increments since the previous one. Because ``M(theta) S_dot``
    equals ``M(0)`` times the body-frame twist, the increments give the body-frame displacement
    ``d_b`` and ``d_theta`` exactly. The field displacement is ``d_b`` turned by the midpoint
    heading ``theta + d_theta / 2`` and scaled by the chord factor ``sin(h) / h``,
    ``h = d_theta / 2``: this is the exact arc for an increment of constant body twist (the
    midpoint heading alone is off by that factor, about ``d_theta^2 / 24``).
    """

    def __init__(
        self, params: RobotParams, x: float = 0.0, y: float = 0.0, theta: float = 0.0
    ) -> None:
        self._L, self._r = params.odo_L, params.odo_r
        b = wheel_angles(params.odo_offset)
        self._sin = tuple(math.sin(a) for a in b)
        self._cos = tuple(math.cos(a) for a in b)
        self._last: tuple[float, float, float] | None = None
        self._distance = 0.0
        self._rotation = 0.0
        self._x = self._y = self._theta = 0.0
        self.reset(x, y, theta)

    @property
    def x(self) -> float:
        """Field-frame x, m."""
        return self._x

    @property
    def y(self) -> float:
        """Field-frame y, m."""
        return self._y

    @property
    def theta(self) -> float:
        """Field-frame heading in [-pi, pi), rad."""
        return self._theta

    @property
    def distance(self) -> float:
        """Total translational path length since construction, m (not cleared by :meth:`reset`)."""
        return self._distance

    @property
    def rotation(self) -> float:
        """Total absolute heading change since construction, rad (not cleared by reset)."""
        return self._rotation

    def reset(self, x: float, y: float, theta: float) -> None:
        """Set the field-frame pose (e.g. to a fused estimate); the encoder latch is kept."""
        if not all(math.isfinite(v) for v in (x, y, theta)):
            raise ValueError(f"PassiveOdometry.reset: pose {(x, y, theta)!r} must be finite")
        self._x, self._y, self._theta = float(x), float(y), wrap_angle(theta)

    def _body_displacement(self, d: Vector3) -> tuple[float, float, float]:
        """Body-frame ``(dx_b, dy_b, d_theta)`` from wheel angle increments (eq. 39 at theta=0)."""
        s, c = self._sin, self._cos
        k = 2.0 * self._r / 3.0
        dx = -k * (s[0] * d[0] + s[1] * d[1] + s[2] * d[2])
        dy = k * (c[0] * d[0] + c[1] * d[1] + c[2] * d[2])
        return (dx, dy, self._r * (d[0] + d[1] + d[2]) / (3.0 * self._L))

    def body_twist(self, dangles: Vector3, dt: float) -> tuple[float, float, float]:
        """Mean body-frame twist ``(vx_b, vy_b, omega)`` over ``dt`` s from angle increments."""
        _check_angles(dangles)
        if not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"PassiveOdometry.body_twist: dt = {dt!r} s must be finite and > 0")
        dx, dy, dth = self._body_displacement(dangles)
        return (dx / dt, dy / dt, dth / dt)

    #: the largest wheel-angle increment between two readings that is taken as motion, rad
    #: (about 1.5 m of wheel travel at the default 0.03 m wheel: no robot rolls that far
    #: between two encoder readings); a larger one is an encoder reset or a bad reading
    MAX_INCREMENT = 50.0

    def update(self, angles: Vector3) -> tuple[float, float, float]:
        """Integrate cumulative encoder angles (rad); return the field pose ``(x, y, theta)``.

        The first call only latches the angles. Non-finite angles raise ValueError and leave the
        state unchanged. An increment above :attr:`MAX_INCREMENT` (or one that overflows)
        latches the new angles without moving and raises ValueError: after one bad reading
        the next good one is refused the same way, and the one after integrates again.
        """
        _check_angles(angles)
        a0, a1, a2 = float(angles[0]), float(angles[1]), float(angles[2])
        last, self._last = self._last, (a0, a1, a2)
        if last is None:
            return (self._x, self._y, self._theta)
        d = (a0 - last[0], a1 - last[1], a2 - last[2])
        top = self.MAX_INCREMENT
        if not (abs(d[0]) <= top and abs(d[1]) <= top and abs(d[2]) <= top):  # NaN too
            raise ValueError(f"PassiveOdometry: wheel-angle increments {d!r} rad exceed "
                             f"{self.MAX_INCREMENT} rad: encoders re-latched")
        dx, dy, dth = self._body_displacement(d)
        h = 0.5 * dth
        chord = math.sin(h) / h if abs(h) > 1e-6 else 1.0 - h * h / 6.0
        c, s = math.cos(self._theta + h), math.sin(self._theta + h)
        self._x += chord * (c * dx - s * dy)
        self._y += chord * (s * dx + c * dy)
        self._theta = wrap_angle(self._theta + dth)
        self._distance += math.hypot(dx, dy)
        self._rotation += abs(dth)
        return (self._x, self._y, self._theta)


def _check_angles(angles: Vector3) -> None:
    if len(angles) != 3:
        raise ValueError(f"PassiveOdometry: {len(angles)} wheel angles given; 3 are needed")
    a0, a1, a2 = angles
    if not (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)):
        raise ValueError(f"PassiveOdometry: wheel angles {tuple(angles)!r} must be finite (rad)")
