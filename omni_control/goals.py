"""Motion goals: each gives the reference pose and twist at time t (input to eq. 25-29).

All positions, velocities and headings are in the *field* frame (x, y in m, theta in rad, counter-
clockwise), except a :class:`VelocityGoal` given in the *body* frame. ``t`` is the time since the
goal started, ``origin`` the field-frame pose ``(x, y, theta)`` the robot had then.

Every goal carries :class:`Limits` (speed and acceleration along the path, a rest-to-rest
trapezoidal profile), a :class:`Heading` mode and a :class:`Tolerance` used for its status by
:class:`omni_control.controller.OmniController`. Goals are immutable; bad values are refused with
ValueError at construction.

Heading modes (:class:`HeadingMode`):

* FIXED: a target heading (``None``: keep the start heading), reached along a trapezoidal profile
  in ``omega_max`` / ``alpha_max`` (both infinite by default: a step, as in the chapter's
  rotation experiment; the +-10 V limit of eq. 29 then bounds the turn rate).
* FACE_POINT: face a field point from the reference position.
* ALONG_PATH: the path tangent plus an offset.
* CONSTANT_RATE: turn at a constant rate from the start heading while the goal moves; the heading
  is held when the translation ends, so a finite goal can be reached.
"""

from __future__ import annotations

import bisect
import cmath
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum

from omni_kinematics.geometry import wrap_angle
from omni_runtime.config import check_range

Pose = tuple[float, float, float]
"""Field-frame pose ``(x, y, theta)``, m and rad."""
Point = tuple[float, float]
"""Field-frame point ``(x, y)``, m."""
TrajectoryFn = Callable[[float], tuple[float, float, float, float]]
"""``t -> (x, y, vx, vy)`` in the field frame, m and m/s."""

_FINITE = -math.inf  # check_range lower bound meaning "any finite number"


class HeadingMode(Enum):
    """How a goal chooses its reference heading."""

    FIXED = "fixed"
    FACE_POINT = "face_point"
    ALONG_PATH = "along_path"
    CONSTANT_RATE = "constant_rate"


class Frame(Enum):
    """Frame of a :class:`VelocityGoal`'s velocity."""

    FIELD = "field"
    BODY = "body"


@dataclass(frozen=True, slots=True)
class Reference:
    """Reference at one instant, field frame: position (m), velocity (m/s), heading (rad), rate."""

    x: float
    y: float
    vx: float
    vy: float
    theta: float
    omega: float

    def is_finite(self) -> bool:
        """True if every component is finite (a sum overflowing counts as not finite)."""
        return math.isfinite(self.x + self.y + self.vx + self.vy + self.theta + self.omega)


@dataclass(frozen=True)
class Limits:
    """Rest-to-rest limits: path speed m/s, path acceleration m/s^2, turn rate rad/s, rad/s^2.

    Each is > 0 and may be ``inf``.
    """

    v_max: float = 1.5
    a_max: float = 2.0
    omega_max: float = math.inf
    alpha_max: float = math.inf

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "omega_max", "alpha_max"):
            check_range("Limits", name, getattr(self, name), lo_open=True, allow_inf=True)


@dataclass(frozen=True)
class Tolerance:
    """When a goal counts as reached or blocked.

    Reached: the reference has ended and the pose stayed within ``position`` (m) and ``heading``
    (rad) of the final reference for ``settle_time`` (s); staying inside the tolerance that long
    is the "slow" test, robust to feedback noise where a differentiated speed is not. It is left
    again only beyond twice the tolerance (hysteresis).
    Blocked: some motor voltage at or above ``blocked_fraction * u_max`` for ``blocked_time`` (s)
    while the pose moved less than ``progress`` (m) and turned less than ``progress_angle`` (rad).
    """

    position: float = 0.03
    heading: float = 0.05
    settle_time: float = 0.2
    blocked_time: float = 1.0
    blocked_fraction: float = 0.5
    progress: float = 0.05
    progress_angle: float = 0.1

    def __post_init__(self) -> None:
        for name in ("position", "heading", "blocked_time", "progress", "progress_angle"):
            check_range("Tolerance", name, getattr(self, name), lo_open=True)
        check_range("Tolerance", "settle_time", self.settle_time)
        if not 0.0 < check_range("Tolerance", "blocked_fraction", self.blocked_fraction) <= 1.0:
            raise ValueError(
                f"Tolerance.blocked_fraction = {self.blocked_fraction!r} is invalid: "
                "allowed range (0, 1]"
            )


@dataclass(frozen=True)
class Heading:
    """Heading mode and its argument; build with the class methods."""

    mode: HeadingMode = HeadingMode.FIXED
    value: float | None = None
    """FIXED: target heading (None: keep); ALONG_PATH: offset (rad); CONSTANT_RATE: rad/s."""
    point: Point | None = None
    """FACE_POINT: the field point to face."""

    def __post_init__(self) -> None:
        if self.value is not None:
            check_range("Heading", "value", self.value, _FINITE)
        if (self.mode is HeadingMode.FACE_POINT) != (self.point is not None):
            raise ValueError(f"Heading: point = {self.point!r} must be given for FACE_POINT only")
        if self.point is not None:
            for i, c in enumerate(self.point):
                check_range("Heading", f"point[{i}]", c, _FINITE)
        if self.mode in (HeadingMode.ALONG_PATH, HeadingMode.CONSTANT_RATE) and self.value is None:
            raise ValueError(f"Heading: {self.mode.name} needs a value (offset or rate)")

    @classmethod
    def hold(cls) -> Heading:
        """Keep the heading the robot had at the start."""
        return cls()

    @classmethod
    def fixed(cls, theta: float) -> Heading:
        """Turn to field heading ``theta`` (rad)."""
        return cls(HeadingMode.FIXED, theta)

    @classmethod
    def face(cls, x: float, y: float) -> Heading:
        """Keep facing the field point ``(x, y)``."""
        return cls(HeadingMode.FACE_POINT, None, (x, y))

    @classmethod
    def along_path(cls, offset: float = 0.0) -> Heading:
        """Point along the direction of travel, plus ``offset`` (rad)."""
        return cls(HeadingMode.ALONG_PATH, offset)

    @classmethod
    def constant_rate(cls, rate: float) -> Heading:
        """Turn at ``rate`` rad/s while the goal moves."""
        return cls(HeadingMode.CONSTANT_RATE, rate)


def trapezoid_duration(distance: float, v_max: float, a_max: float, v0: float = 0.0) -> float:
    """Duration (s) of the trapezoidal (or triangular) profile over ``distance`` that starts at
    speed ``v0`` (default: at rest) and ends at rest."""
    if v0 > 0.0 and math.isfinite(a_max):
        return _profile_from(distance, v_max, a_max, v0)[3]
    return _profile(distance, v_max, a_max)[2]


def _profile_from(d: float, v: float, a: float, v0: float) -> tuple[float, float, float, float]:
    """(start speed, peak speed, acceleration time, total time) of the profile that starts at
    ``v0`` (clipped to ``v``). When the profile cannot stop within ``d`` at ``a`` it brakes
    harder, uniformly (``a_used = v0^2 / 2d``); that case has zero acceleration time and a
    negative peak marker, see :func:`trapezoid`."""
    v0 = min(v0, v)
    if d <= 0.0:
        return v0, 0.0, 0.0, 0.0
    if v0 * v0 >= 2.0 * a * d:  # must brake all the way
        return v0, -1.0, 0.0, 2.0 * d / v0
    vp = min(v, math.sqrt(a * d + 0.5 * v0 * v0))
    t1 = (vp - v0) / a
    cruise = d - (vp * vp - v0 * v0) / (2.0 * a) - vp * vp / (2.0 * a)
    return v0, vp, t1, t1 + max(0.0, cruise) / vp + vp / a


def _profile(d: float, v: float, a: float) -> tuple[float, float, float]:
    """(peak speed, acceleration time, total time) of the profile; infinite limits allowed."""
    if d <= 0.0:
        return 0.0, 0.0, 0.0
    if math.isinf(a):
        return (math.inf, 0.0, 0.0) if math.isinf(v) else (v, 0.0, d / v)
    vp = min(v, math.sqrt(d * a))
    ta = vp / a
    return vp, ta, 2.0 * ta + (d - vp * ta) / vp


def trapezoid(distance: float, v_max: float, a_max: float, t: float,
              v0: float = 0.0) -> tuple[float, float]:
    """Distance covered and speed at time ``t`` on the profile over ``distance`` that starts at
    speed ``v0`` (default: at rest; a goal replacing a moving one continues at its speed) and
    ends at rest.

    Infinite ``a_max`` and ``v_max`` give a step; infinite ``a_max`` alone a constant speed.
    """
    if v0 > 0.0 and math.isfinite(a_max):
        v0, vp, t1, total = _profile_from(distance, v_max, a_max, v0)
        if t >= total:
            return distance, 0.0
        if t <= 0.0:
            return 0.0, v0
        if vp < 0.0:  # braking from v0 to rest over the distance
            brake = v0 / total
            return v0 * t - 0.5 * brake * t * t, v0 - brake * t
        if t < t1:
            return v0 * t + 0.5 * a_max * t * t, v0 + a_max * t
        rest = total - t
        if rest < vp / a_max:
            return distance - 0.5 * a_max * rest * rest, a_max * rest
        return v0 * t1 + 0.5 * a_max * t1 * t1 + vp * (t - t1), vp
    vp, ta, total = _profile(distance, v_max, a_max)
    if t >= total:
        return distance, 0.0
    if t <= 0.0:
        return 0.0, 0.0
    if t < ta:
        return 0.5 * a_max * t * t, a_max * t
    rest = total - t
    if rest < ta:
        return distance - 0.5 * a_max * rest * rest, a_max * rest
    return vp * (t - 0.5 * ta), vp


def _check_point(owner: str, name: str, p: Sequence[float]) -> Point:
    if len(p) != 2:
        raise ValueError(f"{owner}.{name} = {p!r} is invalid: a point (x, y) in m is needed")
    return (check_range(owner, f"{name}[0]", p[0], _FINITE),
            check_range(owner, f"{name}[1]", p[1], _FINITE))


# Translation part of a reference: x, y, vx, vy, path tangent angle, its rate.
_Motion = tuple[float, float, float, float, float, float]


@dataclass(frozen=True, kw_only=True)
class Goal:
    """Base of all goals: limits, heading mode, tolerance; subclasses give the translation."""

    limits: Limits = field(default_factory=Limits)
    heading: Heading = field(default_factory=Heading)
    tolerance: Tolerance = field(default_factory=Tolerance)

    def _motion(self, t: float, origin: Pose) -> _Motion:
        raise NotImplementedError

    def _motion_duration(self, origin: Pose) -> float:
        raise NotImplementedError

    def _heading_target(self, origin: Pose) -> float:
        h = self.heading
        return origin[2] if h.value is None else h.value

    def duration(self, origin: Pose) -> float:
        """Time (s) after which the reference stands still (``inf`` if never)."""
        d = self._motion_duration(origin)
        h = self.heading
        if h.mode is HeadingMode.FIXED:
            turn = abs(wrap_angle(self._heading_target(origin) - origin[2]))
            d = max(d, trapezoid_duration(turn, self.limits.omega_max, self.limits.alpha_max))
        return d

    def reference(self, t: float, origin: Pose) -> Reference:
        """Reference at ``t`` s after the start; before 0 it is the start of the motion."""
        x, y, vx, vy, along, along_rate = self._motion(t, origin)
        h = self.heading
        mode = h.mode
        if mode is HeadingMode.FIXED:
            delta = wrap_angle(self._heading_target(origin) - origin[2])
            s, w = trapezoid(abs(delta), self.limits.omega_max, self.limits.alpha_max, t)
            sign = 1.0 if delta >= 0.0 else -1.0
            theta, omega = origin[2] + sign * s, sign * w
        elif mode is HeadingMode.FACE_POINT:
            assert h.point is not None
            dx, dy = h.point[0] - x, h.point[1] - y
            r2 = dx * dx + dy * dy
            if r2 > 1e-12:
                theta, omega = math.atan2(dy, dx), (dy * vx - dx * vy) / r2
            else:  # on the point: no direction to face
                theta, omega = origin[2], 0.0
        elif mode is HeadingMode.ALONG_PATH:
            assert h.value is not None
            theta, omega = along + h.value, along_rate
        else:
            assert h.value is not None
            end = self._motion_duration(origin)
            tc = min(max(t, 0.0), end)
            theta = origin[2] + h.value * tc
            omega = h.value if 0.0 <= t < end else 0.0
        # A non-finite heading is passed on unwrapped: the controller refuses the reference.
        return Reference(x, y, vx, vy, wrap_angle(theta) if math.isfinite(theta) else theta, omega)


_Polyline = tuple[tuple[Point, ...], tuple[float, ...]]


def _polyline(points: Sequence[Point]) -> _Polyline:
    """The points without consecutive repeats, and their cumulative lengths (m)."""
    pts = [points[0]]
    for p in points[1:]:
        if p != pts[-1]:
            pts.append(p)
    cum = [0.0]
    for a, b in itertools.pairwise(pts):
        cum.append(cum[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
    return tuple(pts), tuple(cum)


@dataclass(frozen=True, kw_only=True)
class _PolylineGoal(Goal):
    """Straight segments, one trapezoidal profile along the whole length, from ``v0`` to rest.

    ``v0`` (m/s, along the path) is the speed a goal starts with when it replaces the goal of a
    moving robot (set by the controller); 0 for a robot at rest.
    """

    v0: float = 0.0

    def _points(self, origin: Pose) -> _Polyline:
        raise NotImplementedError

    def polyline(self, origin: Pose) -> _Polyline:
        """The path's points (from ``origin`` where the goal starts there) and cumulative
        lengths, m."""
        return self._points(origin)

    def _motion(self, t: float, origin: Pose) -> _Motion:
        pts, cum = self._points(origin)
        total = cum[-1]
        if total <= 0.0:
            return pts[0][0], pts[0][1], 0.0, 0.0, origin[2], 0.0
        s, v = trapezoid(total, self.limits.v_max, self.limits.a_max, t, self.v0)
        i = min(bisect.bisect_right(cum, s) - 1, len(pts) - 2)
        (x0, y0), (x1, y1) = pts[i], pts[i + 1]
        seg = cum[i + 1] - cum[i]
        ux, uy = (x1 - x0) / seg, (y1 - y0) / seg
        ds = s - cum[i]
        return x0 + ds * ux, y0 + ds * uy, v * ux, v * uy, math.atan2(uy, ux), 0.0

    def _motion_duration(self, origin: Pose) -> float:
        return trapezoid_duration(self._points(origin)[1][-1], self.limits.v_max,
                                  self.limits.a_max, self.v0)


@dataclass(frozen=True, kw_only=True)
class PointGoal(_PolylineGoal):
    """Go to ``target`` (field frame, m) on a straight line from wherever the robot starts."""

    target: Point

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", _check_point("PointGoal", "target", self.target))

    def _points(self, origin: Pose) -> _Polyline:
        # The controller asks with the same origin (the pose the goal started from) at every
        # step: the last answer is kept, the same tuple.
        start = (origin[0], origin[1])
        last = self.__dict__.get("_last_points")
        if last is not None and last[0] == start:
            line: _Polyline = last[1]
            return line
        line = _polyline((start, self.target))
        object.__setattr__(self, "_last_points", (start, line))
        return line


@dataclass(frozen=True, kw_only=True)
class LineGoal(_PolylineGoal):
    """Straight line from ``start`` to ``end`` (field frame, m); the robot is pulled to ``start``
    first if it is elsewhere."""

    start: Point
    end: Point

    def __post_init__(self) -> None:
        line = _polyline((_check_point("LineGoal", "start", self.start),
                          _check_point("LineGoal", "end", self.end)))
        object.__setattr__(self, "_line", line)

    def _points(self, origin: Pose) -> _Polyline:
        line: _Polyline = self.__dict__["_line"]
        return line


@dataclass(frozen=True, kw_only=True)
class PathGoal(_PolylineGoal):
    """Follow field-frame ``waypoints`` (>= 2, m) as straight segments. Corners are passed at
    profile speed (ALONG_PATH headings jump there): for a smooth curve sample it densely or use a
    :class:`TrajectoryGoal`."""

    waypoints: tuple[Point, ...]

    def __post_init__(self) -> None:
        if len(self.waypoints) < 2:
            raise ValueError(
                f"PathGoal.waypoints has {len(self.waypoints)} points; at least 2 are needed"
            )
        pts = tuple(_check_point("PathGoal", f"waypoints[{i}]", p)
                    for i, p in enumerate(self.waypoints))
        object.__setattr__(self, "_line", _polyline(pts))

    def _points(self, origin: Pose) -> _Polyline:
        line: _Polyline = self.__dict__["_line"]
        return line


_SAMPLES = 400  # TrajectoryGoal: samples checked against the limits at construction
_SLACK = 1.02  # allowed excess on sampled limits (finite differences of the velocity)


@dataclass(frozen=True, kw_only=True)
class TrajectoryGoal(Goal):
    """A time-parameterised field-frame trajectory ``fn(t) -> (x, y, vx, vy)`` on [0, duration].

    Before 0 and after ``duration`` the reference stands at the end points with zero velocity.
    The limits are checked on ``_SAMPLES`` samples at construction (speed exactly; acceleration
    from differences of the returned velocity, 2 % slack): a trajectory that breaks them, or
    returns a non-finite value there, is refused. The path tangent for ALONG_PATH is the velocity
    direction, or the direction of the displacement where the reference is at rest.
    """

    fn: TrajectoryFn
    duration_s: float

    def __post_init__(self) -> None:
        T = check_range("TrajectoryGoal", "duration_s", self.duration_s)
        lim = self.limits
        last: tuple[float, float] | None = None
        dt = T / _SAMPLES
        for k in range(_SAMPLES + 1):
            t = k * dt
            x, y, vx, vy = self.fn(t)
            if not math.isfinite(x + y + vx + vy):
                raise ValueError(f"TrajectoryGoal.fn({t:.6g}) = {(x, y, vx, vy)!r} is not finite")
            if math.hypot(vx, vy) > lim.v_max * _SLACK:
                raise ValueError(f"TrajectoryGoal: speed {math.hypot(vx, vy):.4g} m/s at "
                                 f"t = {t:.4g} s exceeds Limits.v_max = {lim.v_max} m/s")
            if last is not None and dt > 0.0:
                acc = math.hypot(vx - last[0], vy - last[1]) / dt
                if acc > lim.a_max * _SLACK:
                    raise ValueError(f"TrajectoryGoal: acceleration {acc:.4g} m/s^2 near "
                                     f"t = {t:.4g} s exceeds Limits.a_max = {lim.a_max} m/s^2")
            last = (vx, vy)

    def _tangent(self, t: float) -> float:
        T = self.duration_s
        tc = min(max(t, 0.0), T)
        _, _, vx, vy = self.fn(tc)
        if vx * vx + vy * vy > 1e-12:
            return math.atan2(vy, vx)
        h = 1e-3 * max(T, 1e-3)
        (xa, ya, _, _), (xb, yb, _, _) = self.fn(max(tc - h, 0.0)), self.fn(min(tc + h, T))
        return math.atan2(yb - ya, xb - xa)

    def _motion(self, t: float, origin: Pose) -> _Motion:
        T = self.duration_s
        x, y, vx, vy = self.fn(min(max(t, 0.0), T))
        if not 0.0 <= t <= T:
            vx = vy = 0.0
        along, along_rate = 0.0, 0.0
        if self.heading.mode is HeadingMode.ALONG_PATH:
            along = self._tangent(t)
            h = 1e-3
            if 0.0 <= t <= T:
                along_rate = wrap_angle(self._tangent(t + h) - self._tangent(t - h)) / (2.0 * h)
        return x, y, vx, vy, along, along_rate

    def _motion_duration(self, origin: Pose) -> float:
        return self.duration_s


def sinusoid(center: Point = (0.0, 0.0), wavelength: float = 5.0, amplitude: float = 3.5,
             periods: float = 1.0, *, limits: Limits | None = None,
             heading: Heading | None = None, tolerance: Tolerance | None = None,
             field_size: tuple[float, float] = (12.0, 8.0)) -> TrajectoryGoal:
    """The chapter's curve A (section 8), travelled along +x over ``periods`` wavelengths:
    ``y = cy + (amplitude / 2) sin(2 pi (x - x0) / wavelength)``, centred on ``center``.

    ``amplitude`` is read as **peak-to-peak** (3.5 m gives y in [cy - 1.75, cy + 1.75]): the
    chapter runs curves B and C beside A on the same 12 m x 8 m field, which a 7 m-wide curve A
    would not leave room for. The curve must lie inside ``field_size`` (length along x, width
    along y, centred at the origin); otherwise ValueError.

    Timing: x follows a rest-to-rest trapezoid whose speed and acceleration are chosen so the
    path speed stays <= ``v_max`` and the path acceleration <= ``a_max``
    (``|a| <= x_dd sqrt(1 + c^2) + x_d^2 A k^2`` with ``c = A k`` the largest slope).
    """
    cx, cy = _check_point("sinusoid", "center", center)
    lam = check_range("sinusoid", "wavelength", wavelength, lo_open=True)
    A = 0.5 * check_range("sinusoid", "amplitude", amplitude)
    n = check_range("sinusoid", "periods", periods, lo_open=True)
    lim = limits or Limits()
    length = n * lam
    x0 = cx - 0.5 * length
    half_l, half_w = 0.5 * field_size[0], 0.5 * field_size[1]
    if x0 < -half_l or x0 + length > half_l or abs(cy) + A > half_w:
        raise ValueError(
            f"sinusoid: x in [{x0:.3g}, {x0 + length:.3g}] m, y in [{cy - A:.3g}, {cy + A:.3g}] m "
            f"leaves the {field_size[0]} m x {field_size[1]} m field centred at the origin"
        )
    k = 2.0 * math.pi / lam
    c = A * k
    grow = math.sqrt(1.0 + c * c)
    vx_max = lim.v_max / grow
    ax_max = lim.a_max / (2.0 * grow)
    if A > 0.0:
        vx_max = min(vx_max, math.sqrt(0.5 * lim.a_max / (A * k * k)))
    T = trapezoid_duration(length, vx_max, ax_max)

    def fn(t: float) -> tuple[float, float, float, float]:
        s, v = trapezoid(length, vx_max, ax_max, t)
        ph = k * s
        return x0 + s, cy + A * math.sin(ph), v, A * k * math.cos(ph) * v

    return TrajectoryGoal(fn=fn, duration_s=T, limits=lim, heading=heading or Heading(),
                          tolerance=tolerance or Tolerance())


def _phi1(z: complex) -> complex:
    """``int_0^1 e^(z s) ds``, series near 0 where the closed form cancels."""
    if z == 0:
        return 1.0
    if abs(z) < 0.5:
        return sum(z**n / math.factorial(n + 1) for n in range(14))
    return (cmath.exp(z) - 1.0) / z


def _phi2(z: complex) -> complex:
    """``int_0^1 s e^(z s) ds``, series near 0 where the closed form cancels."""
    if z == 0:
        return 0.5
    if abs(z) < 0.5:
        return sum(z**n / (math.factorial(n) * (n + 2)) for n in range(14))
    return (cmath.exp(z) * (z - 1.0) + 1.0) / (z * z)


@dataclass(frozen=True, kw_only=True)
class VelocityGoal(Goal):
    """Move at ``velocity`` (vx, vy, m/s) in the ``frame`` given, for ``duration_s`` (inf: until
    replaced), ramping up from rest and down to rest within ``Limits.a_max``.

    In the BODY frame the velocity turns with the reference heading, which must then be
    ``Heading.hold()`` or ``Heading.constant_rate(w)``; the reference position is the exact
    integral (``int g(t) e^(i w t) dt`` for the piecewise-linear speed ramp ``g``).
    """

    velocity: Point
    frame: Frame = Frame.FIELD
    duration_s: float = math.inf

    def __post_init__(self) -> None:
        vx, vy = _check_point("VelocityGoal", "velocity", self.velocity)
        object.__setattr__(self, "velocity", (vx, vy))
        D = check_range("VelocityGoal", "duration_s", self.duration_s, allow_inf=True)
        speed = math.hypot(vx, vy)
        if speed > self.limits.v_max:
            raise ValueError(f"VelocityGoal.velocity = {self.velocity!r}: speed {speed:.4g} m/s "
                             f"exceeds Limits.v_max = {self.limits.v_max} m/s")
        h = self.heading
        if self.frame is Frame.BODY and not (
            h.mode is HeadingMode.CONSTANT_RATE or (h.mode is HeadingMode.FIXED and h.value is None)
        ):
            raise ValueError(f"VelocityGoal: a BODY-frame velocity needs Heading.hold() or "
                             f"Heading.constant_rate(w); got {h!r}")
        # Speed fraction g(t): pieces (t_a, t_b, g_a, slope).
        ramp = speed / self.limits.a_max
        if ramp <= 0.0:
            pieces = [(0.0, D, 1.0, 0.0)]
        else:
            up = min(ramp, 0.5 * D)
            top = up / ramp
            pieces = [(0.0, up, 0.0, 1.0 / ramp), (up, D - up, top, 0.0)]
            if math.isfinite(D):
                pieces.append((D - up, D, top, -1.0 / ramp))
        object.__setattr__(self, "_pieces", tuple(pieces))

    def _rate(self) -> float:
        h = self.heading
        if self.frame is Frame.BODY and h.mode is HeadingMode.CONSTANT_RATE:
            assert h.value is not None
            return h.value
        return 0.0

    def _motion(self, t: float, origin: Pose) -> _Motion:
        vx, vy = self.velocity
        c = complex(vx, vy)
        w = self._rate()
        if self.frame is Frame.BODY:
            c *= cmath.exp(1j * origin[2])
        disp, g = 0j, 0.0
        pieces: tuple[tuple[float, float, float, float], ...] = self.__dict__["_pieces"]
        for ta, tb, ga, k in pieces:
            if t <= ta:
                break
            T = min(t, tb) - ta
            z = 1j * w * T
            disp += cmath.exp(1j * w * ta) * (ga * T * _phi1(z) + k * T * T * _phi2(z))
            if t <= tb:
                g = ga + k * T
        p = c * disp
        v = c * cmath.exp(1j * w * t) * g
        along = cmath.phase(c * cmath.exp(1j * w * min(t, self.duration_s)))
        return origin[0] + p.real, origin[1] + p.imag, v.real, v.imag, along, w if g > 0.0 else 0.0

    def _motion_duration(self, origin: Pose) -> float:
        return self.duration_s
