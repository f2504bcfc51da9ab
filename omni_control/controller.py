"""The robot's motion controller (chapter section 4.3, eq. 25-30), pure Python, no ROS.

Per control step, with the field-frame pose ``(x, y, theta)`` fed back and the goal's reference:

1. Position PID on the field-frame error vector (eq. 25-26), one :class:`~omni_control.pid.PID`
   per axis: ``V = K_p e + K_I int e dt + K_D de/dt``. Two corrections to the printed equations:
   eq. 25 writes ``e = [x y] - [x' y']`` (measured minus desired), which with eq. 26-27 would push
   the robot away from the target, so ``e = desired - measured`` is used; and eq. 26's
   ``K_I int de/dt`` is a typo for ``K_I int e dt`` (the integral of the error's derivative would
   just be the error again, and eq. 18/21 are a PID). The derivative acts on the measurement,
   with the reference's own velocity, see :mod:`omni_control.pid`.
2. Velocity feed-forward (beyond the chapter): ``V += (beta / alpha) v_ref`` and
   ``w += (beta L / alpha) omega_ref``, the voltages that exactly cancel the motors' back-EMF
   force ``beta V_i`` (eq. 14) at the reference speed. Without it the PID must first build up an
   error to supply them, about 9 V per m/s for the default robot: with the chapter's
   ``K_p = 1 V/m`` that is metres of lag on a moving reference.
3. Projection on each wheel (eq. 27): ``v_i = V^T R(theta) D_i`` with
   :func:`omni_kinematics.geometry.drive_directions`, which gives ``R(theta) D_i``.
4. Heading PD (eq. 28-29) on the wrapped error, plus feed-forward, limited to ``+-w_max``
   (the chapter's +-10 V).
5. Mixing (eq. 30) ``u_i = s v_i + w`` with motor saturation at ``u_max`` that keeps the direction
   of motion: the heading part has priority within its +-10 V, and the translational part is
   scaled by one factor ``s``, the largest ``s <= 1`` with ``|s v_i + w| <= u_max`` on every wheel,
   so the ratios of the ``v_i`` (hence the direction of the translational force,
   ``alpha sum u_i R D_i = 1.5 alpha s V``) are unchanged. While ``s < 1`` the position integral
   is frozen (conditional anti-windup).

Faults: a non-finite pose or time, a non-finite reference from the goal, or a non-finite
computed voltage gives zero voltages (not "hold last": a stale command on a robot whose pose is
unknown drives it blind) and ``Status.FAULT`` with the reason. A bad input leaves the internal
state untouched; a non-finite computed voltage (only possible with absurd magnitudes) resets the
PIDs. The voltages returned are always finite and within ``+-u_max``.

Time: ``dt`` is the difference of the times given to :meth:`OmniController.step`, clamped to
``[0, dt_max]``; a step with ``dt <= 0`` (repeated or backward time) integrates nothing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from omni_control.goals import Goal, Pose, Reference
from omni_control.goals import _PolylineGoal as PolylineGoal
from omni_control.pid import PID, HeadingPD
from omni_kinematics.geometry import RobotParams, drive_direction_rows, wrap_angle
from omni_runtime.config import check_fields, check_range


class Status(Enum):
    """State of the current goal, as reported with every output."""

    IDLE = "idle"
    """No goal: zero voltages."""
    MOVING = "moving"
    REACHED = "reached"
    BLOCKED = "blocked"
    """Commanded hard, no progress (see :class:`omni_control.goals.Tolerance`)."""
    FAULT = "fault"
    """Non-finite input or result: zero voltages, see ``ControlOutput.fault``."""


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """Motor voltages ``u`` (V, wheels 1-3), the goal status and the reference used."""

    u: tuple[float, float, float]
    status: Status
    reference: Reference | None = None
    fault: str = ""


_ZERO = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ControlGains:
    """Gains of eq. 26 (position, field frame) and eq. 29 (heading).

    The defaults are the chapter's values (section 4.1-4.2): position ``K_p = 1 V/m``,
    ``K_I = 1 V/(m s)``, ``K_D = 10 V s/m``; heading ``K_p = 100 V/rad``, ``K_D = 10 V s/rad``,
    output limit 10 V. They are weak for the default robot; calibration is meant to replace them
    (see :meth:`tuned`). ``tau_xy``, ``tau_theta`` (s) are the derivative filter time constants and
    ``feedforward`` scales the velocity feed-forward (1: model-exact, 0: the chapter's pure PID).
    All values must be finite and >= 0.
    """

    kp_xy: float = 1.0
    ki_xy: float = 1.0
    kd_xy: float = 10.0
    kp_theta: float = 100.0
    kd_theta: float = 10.0
    w_max: float = 10.0
    tau_xy: float = 0.02
    tau_theta: float = 0.02
    feedforward: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def chapter(cls) -> ControlGains:
        """The chapter's gains (the defaults)."""
        return cls()

    @classmethod
    def from_poles(cls, params: RobotParams, p_xy: float, p_theta: float,
                   **others: float) -> ControlGains:
        """Pole placement on the chapter's decoupled models (eq. 19-24, with alpha kept).

        Position: ``m x_dd + 1.5 beta x_dot = 1.5 alpha V`` (the force of eq. 27's projection is
        ``alpha sum v_i R D_i = 1.5 alpha V``) with the PID gives eq. 21's characteristic
        polynomial; a triple pole at ``-p_xy`` sets ``K_D = (3 m p - 1.5 beta) / (1.5 alpha)``,
        ``K_p = 3 m p^2 / (1.5 alpha)``, ``K_I = m p^3 / (1.5 alpha)``. Heading (eq. 22-24):
        ``J th_dd + 3 beta L^2 th_dot = 3 alpha L w``, a double pole at ``-p_theta``. Gains that
        come out negative (poles slower than the open loop's damping) are set to 0.
        """
        m, J, L, a, b = params.m, params.J, params.L, params.alpha, params.beta
        g = 1.5 * a
        return cls(
            kp_xy=3.0 * m * p_xy**2 / g,
            ki_xy=m * p_xy**3 / g,
            kd_xy=max(0.0, (3.0 * m * p_xy - 1.5 * b) / g),
            kp_theta=J * p_theta**2 / (3.0 * a * L),
            kd_theta=max(0.0, (2.0 * J * p_theta - 3.0 * b * L * L) / (3.0 * a * L)),
            **others,
        )

    @classmethod
    def tuned(cls, params: RobotParams | None = None) -> ControlGains:
        """Gains for the default :class:`RobotParams`, found by ``bench/bench_control.py --sweep``.

        :meth:`from_poles` with ``p_xy = 3 /s``, ``p_theta = 9 /s`` and derivative filters of
        0.1 s (position) and 0.01 s (heading), i.e. ``K_p = 144 V/m``, ``K_I = 144 V/(m s)``,
        ``K_D = 38.8 V s/m``, heading ``K_p = 32.4 V/rad``, ``K_D = 5.36 V s/rad``. The sweep
        covered ``p_xy`` in 1-5 /s, ``p_theta`` in 6-24 /s and the filter constants in 0.01-0.1 s,
        and minimised the sum of the section-8 measures (line deviation and final error, rotation
        error, sinusoid deviation), each over the chapter's figure, under 1 cm / 0.01 rad feedback
        noise, among gains that turn pi/2 (95 %) within 0.75 s. Pass other ``params`` to place
        the same poles for another robot.
        """
        return cls.from_poles(params or RobotParams(), 3.0, 9.0, tau_xy=0.1, tau_theta=0.01)


class OmniController:
    """Eq. 25-30 with goals, saturation, feed-forward and status; one instance per robot.

    ``step`` is the hot path: plain floats (``drive_direction_rows``, no arrays).
    """

    def __init__(self, params: RobotParams | None = None, gains: ControlGains | None = None,
                 *, dt_max: float = 0.1) -> None:
        self._params = p = params or RobotParams()
        self._gains = g = gains or ControlGains()
        self._dt_max = check_range("OmniController", "dt_max", dt_max, lo_open=True)
        self._u_max = p.u_max
        self._w_max = min(g.w_max, p.u_max)
        self._kv = g.feedforward * p.beta / p.alpha
        self._kw = g.feedforward * p.beta * p.L / p.alpha
        self._pid_x = PID(g.kp_xy, g.ki_xy, g.kd_xy, tau=g.tau_xy, i_limit=p.u_max)
        self._pid_y = PID(g.kp_xy, g.ki_xy, g.kd_xy, tau=g.tau_xy, i_limit=p.u_max)
        self._pid_th = HeadingPD(g.kp_theta, g.kd_theta, tau=g.tau_theta, limit=self._w_max)
        self._goal: Goal | None = None
        self._last_ref: Reference | None = None
        self._t_last: float | None = None
        self._saturated = False
        self._new_goal()

    def _new_goal(self) -> None:
        self._origin: Pose | None = None
        self._t0 = 0.0
        self._t_end = math.inf
        self._final: Reference | None = None
        self._inside_since: float | None = None
        self._reached = False
        self._hard_since: tuple[float, float, float, float] | None = None

    @property
    def params(self) -> RobotParams:
        """The robot's parameters (feed-forward, voltage limit); fixed for this instance."""
        return self._params

    @property
    def gains(self) -> ControlGains:
        """The gains; fixed for this instance (make a new controller to change them)."""
        return self._gains

    @property
    def goal(self) -> Goal | None:
        """The current goal (None: idle)."""
        return self._goal

    @property
    def integral(self) -> tuple[float, float]:
        """The position integrals (x, y), V, for diagnostics."""
        return (self._pid_x.integral, self._pid_y.integral)

    def set_goal(self, goal: Goal | None) -> None:
        """Start ``goal`` at the next step, from the pose given then; None stops (IDLE).

        The PID state carries over from goal to goal, so a replaced goal gives no bump.
        """
        self._goal = goal
        self._new_goal()
        if goal is None:
            self.reset()

    def reset(self) -> None:
        """Forget the PID states and the time base (the goal stays)."""
        for pid in (self._pid_x, self._pid_y, self._pid_th):
            pid.reset()
        self._t_last = None
        self._last_ref = None
        self._saturated = False

    def _continued(self, goal: Goal, x: float, y: float) -> Goal:
        """A path goal that replaces the goal of a moving robot starts at the speed the last
        reference had along the new path, instead of from rest (else a target updated often,
        e.g. a keeper following the ball, would never get up to speed)."""
        ref = self._last_ref
        if ref is None or not isinstance(goal, PolylineGoal) or goal.v0 > 0.0:
            return goal
        points, _ = goal.polyline((x, y, 0.0))
        (x0, y0), (tx, ty) = points[0], points[1] if len(points) > 1 else points[0]
        d = math.hypot(tx - x0, ty - y0)
        if d < 1e-6:
            return goal
        along = (ref.vx * (tx - x0) + ref.vy * (ty - y0)) / d
        if along <= 1e-3:
            return goal
        return dataclasses.replace(goal, v0=min(along, goal.limits.v_max))

    def step(self, pose: Sequence[float], t: float) -> ControlOutput:
        """Voltages for the field-frame ``pose`` ``(x, y, theta)`` measured at time ``t`` (s)."""
        x, y, th = pose
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and math.isfinite(t)):
            return ControlOutput(_ZERO, Status.FAULT, None, f"non-finite pose {tuple(pose)!r} "
                                 f"or time {t!r}")
        goal = self._goal
        if goal is None:
            return ControlOutput(_ZERO, Status.IDLE)
        th = wrap_angle(th)  # keeps every heading difference below bounded
        if self._origin is None:
            self._origin = (x, y, th)
            goal = self._goal = self._continued(goal, x, y)
            self._t0 = t
            self._t_end = goal.duration(self._origin)
            if math.isfinite(self._t_end):
                final = goal.reference(self._t_end, self._origin)
                self._final = final if final.is_finite() else None
        ref = goal.reference(t - self._t0, self._origin)
        if not ref.is_finite():
            return ControlOutput(_ZERO, Status.FAULT, None, f"non-finite reference {ref!r}")
        dt = 0.0 if self._t_last is None else min(max(t - self._t_last, 0.0), self._dt_max)

        sat = self._saturated
        Vx = self._pid_x.step(ref.x, x, dt, ref.vx, sat) + self._kv * ref.vx
        Vy = self._pid_y.step(ref.y, y, dt, ref.vy, sat) + self._kv * ref.vy
        w = self._pid_th.step(ref.theta, th, dt, ref.omega) + self._kw * ref.omega
        w = min(max(w, -self._w_max), self._w_max)
        (d1x, d1y), (d2x, d2y), (d3x, d3y) = drive_direction_rows(th)
        v1, v2, v3 = d1x * Vx + d1y * Vy, d2x * Vx + d2y * Vy, d3x * Vx + d3y * Vy  # eq. 27
        # Largest s <= 1 with |s v_i + w| <= u_max on every wheel (|w| <= u_max, so s >= 0).
        lim = self._u_max
        s = 1.0
        for v in (v1, v2, v3):
            room = lim - w if v > 0.0 else lim + w
            if abs(v) * s > room:
                s = room / abs(v)
        u = (min(max(s * v1 + w, -lim), lim),  # eq. 30; the clip only absorbs rounding
             min(max(s * v2 + w, -lim), lim),
             min(max(s * v3 + w, -lim), lim))
        if not math.isfinite(u[0] + u[1] + u[2]):
            self.reset()
            return ControlOutput(_ZERO, Status.FAULT, ref, "non-finite voltage; PIDs reset")
        self._saturated = s < 1.0
        self._t_last = t
        self._last_ref = ref
        return ControlOutput(u, self._status(x, y, th, t, u), ref)

    def _status(self, x: float, y: float, th: float, t: float, u: tuple[float, ...]) -> Status:
        assert self._goal is not None
        tol = self._goal.tolerance
        final = self._final
        if final is not None and t - self._t0 >= self._t_end:
            dist = math.hypot(final.x - x, final.y - y)
            turn = abs(wrap_angle(final.theta - th))
            scale = 2.0 if self._reached else 1.0  # hysteresis: leave only at twice the tolerance
            if dist <= scale * tol.position and turn <= scale * tol.heading:
                if self._inside_since is None:
                    self._inside_since = t
                if t - self._inside_since >= tol.settle_time:
                    self._reached = True
            else:
                self._inside_since = None
                self._reached = False
        if self._reached:
            self._hard_since = None
            return Status.REACHED
        if max(abs(u[0]), abs(u[1]), abs(u[2])) >= tol.blocked_fraction * self._u_max:
            h = self._hard_since
            if h is None or (math.hypot(x - h[0], y - h[1]) > tol.progress
                             or abs(wrap_angle(th - h[2])) > tol.progress_angle):
                self._hard_since = (x, y, th, t)
            elif t - h[3] >= tol.blocked_time:
                return Status.BLOCKED
        else:
            self._hard_since = None
        return Status.MOVING
