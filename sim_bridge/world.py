"""pybullet world of the omni-soccer simulator: field, ball, robots, motors, encoders, kicker.

Pure Python (no rclpy); the ROS node of sim_bridge drives it. Chapter sections 2-3 (kinematics,
eq. 12-17 dynamics), 5.4 (passive odometry wheels) and 6 (three-head kicker).

API
---
``World(field: FieldGeometry, robots: Sequence[RobotSpec], *, params: SimParams | None = None,
kicker: KickerParams | None = None, seed: int = 0, ball: tuple[float, float] = (0.0, 0.0))``
(``ball``: where the ball starts, at rest; no robot may cover it);
``RobotSpec(team, name, pose, params)`` with ``team`` ``"cyan"`` or ``"magenta"``, ``name`` such
as ``"r1"``, ``pose = (x, y, theta)`` in the field frame and a
:class:`~omni_kinematics.geometry.RobotParams`. Robots are addressed by ``"<team>/<name>"``
(``"cyan/r1"``). :func:`default_robots` gives the 4 + 4 kick-off line-up.

* ``set_voltages(name, u)``: three motor voltages (V), held until changed; finite only (else
  ValueError), clipped to ``+-u_max``.
* ``kick(name, head, power) -> bool``: fire head 0/1/2 with power in [0, 1] (else ValueError).
  False when the head is not charged (nothing happens). A fired head sends a ball in its capture
  zone off at ``power * kick_speed_max`` (linear, 0..8 m/s by default) along the head direction,
  added to the velocity of the head point.
* ``set_handler(name, head, on)``: switch a head's ball handler.
* ``step(dt)``: advance ``dt`` s, a multiple of the physics step ``1 / physics_rate``.
* ``robot_state(name) -> (x, y, theta, vx, vy, omega)``: field frame, theta in [-pi, pi).
* ``encoder_angles(name) -> (phi1, phi2, phi3)``: cumulative passive-wheel angles, rad,
  multiples of ``2 pi / encoder_counts``.
* ``kicker_state(name) -> KickerState`` (fields of ``omni_msgs/KickerState``/``KickerHead``).
* ``ball_state() -> (x, y, z, vx, vy, vz)``; ``place_ball(x, y, *, vx=0, vy=0)``;
  ``place_robot(name, x, y, theta)``; ``last_touch() -> (team, robot) | None``; ``time`` (s).
* Extra read-outs for tests and tools: ``wheel_forces(name)`` (transmitted drive forces, N),
  ``slipping(name)`` (per drive wheel), ``last_touch_time``, ``robot_names``, ``physics_dt``,
  ``static_bodies`` (name -> pybullet body id), ``client_id``.
* ``close()``; a World is a context manager.

Physics
-------
* pybullet in DIRECT mode, one physics client per World (never the default client), so worlds
  coexist in one process. Default physics rate 500 Hz (the design's minimum): the robots' time
  constants are 0.2 s (turning) and 0.6 s (translation), so 2 ms steps reproduce eq. 15 to about
  0.1 %, and the rate is what sets the simulator's speed (bench/bench_sim.py).
* Field from :class:`~omni_runtime.field.FieldGeometry`: carpet (ground plane), each goal with two
  posts, crossbar, back and side nets and a roof, a flag post at each corner, low boundary walls
  at ``margin`` beyond the lines. Lines are for the camera only.
* Ball: a size-5 ball (``ball_radius``, ``ball_mass``) with the inertia of a thin shell
  (``2/3 m r^2``), restitution ``ball_restitution`` (combined with each surface's by product, as
  Bullet does) and rolling friction set so that a freely rolling ball decelerates at
  ``ball_rolling_decel`` (Bullet's rolling-friction torque is ``c N``, so
  ``c = decel r (1 + 2/3) / g``).
* Robots: cylinders of ``robot_radius`` 0.25 m (1963 cm^2 footprint, under the MSL 2000 cm^2)
  and ``robot_height`` 0.6 m, mass ``m`` and yaw inertia ``J`` from RobotParams. All robots are
  links of one fixed-base pybullet multibody, each robot a chain of joints x (prismatic), y
  (prismatic), yaw (revolute): roll, pitch and height are locked exactly, and the robot slides
  without friction (it does not touch the carpet; rollers are free). Robots collide with each
  other, the ball, goals, flags and walls.
* Motors (eq. 13-14): at every physics step, per drive wheel i, ``f_i = alpha U_i - beta V_i``
  with ``V_i`` the wheel's ground speed along its field-frame drive direction ``R(theta) D_i``
  (tangent, see :mod:`omni_kinematics.geometry`), from the body's velocity. The field-frame force
  ``sum f_i R(theta) D_i`` and torque ``L sum f_i`` go onto the x, y and yaw joints (the same as
  an external force at O and a torque). Ground-contact limit: a wheel transmits at most
  ``mu N_i``, ``N_i = m g / 3``; beyond it the wheel slips and transmits ``mu N_i`` with the sign
  of the wanted force. Without slip the robot follows
  :class:`omni_kinematics.dynamics.OmniDynamics`.
* Passive odometry wheels (section 5.4): three per robot at ``odo_offset`` from the drive wheels,
  distance ``odo_L``, radius ``odo_r``. Each physics step adds the angle increments that the body's
  true motion over the step produces (the exact inverse of
  :class:`omni_kinematics.odometry.PassiveOdometry`'s arc update), plus slip noise: a random walk
  of the contact point with std ``slip_noise * |a_i| * sqrt(dt)`` metres per step, ``a_i`` the
  acceleration of passive wheel i's contact point, from a per-World seeded generator. Read-outs
  are rounded to whole counts (``encoder_counts`` per revolution; zero-mean, at most half a
  count off, never accumulating). Drive-wheel slip does
  not reach these encoders: the chapter's reason for separate odometry wheels.
* Kicker and ball handler: state logic in :mod:`sim_bridge.kicker`. A held ball is placed
  kinematically at its head (``robot_radius + ball_radius + hold_gap`` from O, on the carpet)
  before every physics step, moving with the head point. It is lost (the head locked out for
  ``regrab_time``) beyond the dribble limits, or when it touches anything but the carpet
  (another robot, a post, a wall): the tackle rule.
* Last touch: from the ball's contact points after each physics step (the robot with the deepest
  contact if several), and the robot that captures or kicks the ball.
* Determinism: the same seed, initial state and command sequence give bit-identical states. The
  call order into pybullet is fixed, the generator is seeded and nothing depends on wall time.
  The seed only drives the encoder slip noise.

Departures
----------
* Kicker heads sit at 0, 120 and 240 deg in ``base_link`` (as ``omni_msgs`` define them), i.e. at
  the drive wheels' mounting angles; in the chapter each kicker is between two wheels. Wheels are
  not bodies here, so nothing collides.
* Slip caps the force (the issue's model); the wheel's own spin is not simulated, so the
  ``-beta V_i`` term uses the ground speed also while slipping.
* A held ball is placed, not simulated (no dribbler contact model).
* The motor force is ``alpha U - beta V`` (eq. 14), not the printed ``+ beta V`` of eq. 13, as in
  :mod:`omni_kinematics.dynamics`.
* Robots hover ``5 mm`` above the carpet (height locked by the joints) instead of standing on it:
  with free rollers the carpet exerts no force on the body other than the drive-wheel forces,
  which the motor model supplies. Each robot's x and y joints also carry two 1 g helper links
  (0.01 % of the mass, below anything the 5 % checks can see).
* Bullet's solver runs 20 iterations per step (pybullet's default is 50): same results in the
  tests, about a third less time per step.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from types import TracebackType
from typing import Any

import numpy as np
import pybullet as pb

from omni_kinematics.geometry import RobotParams, wheel_angles, wrap_angle
from omni_runtime.config import check_fields, from_mapping
from omni_runtime.field import FieldGeometry
from sim_bridge.kicker import (
    HEAD_ANGLES,
    Kicker,
    KickerParams,
    KickerState,
    check_head,
    check_power,
    zone_head,
)

__all__ = ["TEAMS", "RobotSpec", "SimParams", "World", "default_robots"]

TEAMS = ("cyan", "magenta")
MSL_FOOTPRINT_MAX = 0.2
"""Largest robot footprint, m^2 (2000 cm^2)."""

# Surface properties (Bullet combines friction and restitution of two bodies by product).
_CARPET = {"lateralFriction": 1.0, "restitution": 0.5, "rollingFriction": 0.0}
_BALL_FRICTION = 0.5
_ROBOT = {"lateralFriction": 0.3, "restitution": 0.6}  # bumper: ball bounces at about 0.5
_WALL = {"lateralFriction": 0.5, "restitution": 0.8}
_POST = {"lateralFriction": 0.5, "restitution": 0.8}
_NET = {"lateralFriction": 0.8, "restitution": 0.1}
_NET_THICKNESS = 0.02  # m
_WALL_THICKNESS = 0.1  # m
_ROBOT_CLEARANCE = 0.005  # m between the carpet and a robot's underside (no ground contact)
_TOUCH_DISTANCE = 1e-3  # m: a contact point at most this far apart counts as a touch
_DUMMY_MASS = 1e-3  # kg of each of the two helper links of the x and y joints
_SHELL = 2.0 / 3.0  # I / (m r^2) of a hollow ball
_NORMAL_BLOCK = 4096  # slip-noise normals drawn per refill (the sequence does not depend on it)
_DRIVE_COS = tuple(math.cos(a) for a in wheel_angles())
_DRIVE_SIN = tuple(math.sin(a) for a in wheel_angles())

# Collision groups (pybullet's AND filter: A and B meet when group A & mask B and group B & mask A):
# robots never touch the carpet (they slide on it, frictionless) and static bodies never meet each
# other or the carpet, so Bullet computes no contacts that have no effect.
_G_BALL, _G_STATIC, _G_ROBOT, _G_CARPET = 1, 2, 4, 8
_MASK = {
    _G_BALL: _G_BALL | _G_STATIC | _G_ROBOT | _G_CARPET,
    _G_STATIC: _G_BALL | _G_ROBOT,
    _G_ROBOT: _G_BALL | _G_STATIC | _G_ROBOT,
    _G_CARPET: _G_BALL,
}


@dataclass(frozen=True)
class SimParams:
    """Simulation parameters (SI units). Invalid values raise ValueError."""

    physics_rate: float = 500.0
    """Physics steps per second, Hz; >= 500."""
    mu: float = 0.8
    """Drive wheel-carpet friction coefficient: a wheel transmits at most mu m g / 3, -; > 0."""
    gravity: float = 9.81
    """m/s^2; > 0."""
    robot_radius: float = 0.25
    """Robot cylinder radius, m; footprint pi r^2 <= 0.2 m^2 (MSL)."""
    robot_height: float = 0.6
    """Robot cylinder height, m; > 0."""
    encoder_counts: int = 2048
    """Passive-wheel encoder counts per revolution; integer >= 1."""
    slip_noise: float = 0.001
    """Passive-wheel slip: std of the contact point's slip, m per sqrt(s) per m/s^2 of its
    acceleration; >= 0 (0: no noise)."""
    ball_rolling_decel: float = 0.3
    """Deceleration of a freely rolling ball (rolling friction), m/s^2; >= 0."""
    ball_restitution: float = 0.8
    """Ball restitution, in [0, 1] (Bullet multiplies it with the other surface's)."""
    boundary_height: float = 0.3
    """Height of the boundary walls at ``margin`` beyond the lines, m; > 0."""
    solver_iterations: int = 20
    """Bullet constraint-solver iterations per step; integer >= 1. (pybullet's default is 50;
    the few contacts of a match converge in 20, and the step is about a third cheaper.)"""

    def __post_init__(self) -> None:
        counts = ("encoder_counts", "solver_iterations")
        for name in counts:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"SimParams.{name} = {value!r} is invalid: must be an "
                                 "integer >= 1")
        check_fields(self, [f.name for f in fields(self) if f.name not in counts], -math.inf,
                     lo_open=True)
        checks = [
            ("physics_rate", self.physics_rate >= 500.0, ">= 500 Hz"),
            ("mu", self.mu > 0.0, "> 0"),
            ("gravity", self.gravity > 0.0, "> 0"),
            ("robot_radius", 0.0 < math.pi * self.robot_radius ** 2 <= MSL_FOOTPRINT_MAX,
             f"> 0 with footprint pi r^2 <= {MSL_FOOTPRINT_MAX} m^2 (r <= "
             f"{math.sqrt(MSL_FOOTPRINT_MAX / math.pi):.4f} m)"),
            ("robot_height", self.robot_height > 0.0, "> 0"),
            ("slip_noise", self.slip_noise >= 0.0, ">= 0"),
            ("ball_rolling_decel", self.ball_rolling_decel >= 0.0, ">= 0"),
            ("ball_restitution", 0.0 <= self.ball_restitution <= 1.0, "in [0, 1]"),
            ("boundary_height", self.boundary_height > 0.0, "> 0"),
        ]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"SimParams.{name} = {getattr(self, name)!r} is invalid: must "
                                 f"be {allowed}")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> SimParams:
        """From a YAML mapping; unknown keys are refused with the list of known ones."""
        return from_mapping(cls, data)


@dataclass(frozen=True)
class RobotSpec:
    """One robot: team (``cyan``/``magenta``), name (``r1``), field pose (x, y, theta), physics."""

    team: str
    name: str
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    params: RobotParams = field(default_factory=RobotParams)

    def __post_init__(self) -> None:
        if self.team not in TEAMS:
            raise ValueError(f"RobotSpec.team = {self.team!r} is invalid: must be one of {TEAMS}")
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise ValueError(f"RobotSpec.name = {self.name!r} is invalid: must be a non-empty "
                             "string without '/', e.g. 'r1'")
        pose = tuple(self.pose)
        if len(pose) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                     and math.isfinite(v) for v in pose):
            raise ValueError(f"RobotSpec {self.key}: pose {self.pose!r} must be three finite "
                             "numbers (x m, y m, theta rad)")
        object.__setattr__(self, "pose", (float(pose[0]), float(pose[1]), float(pose[2])))
        if not isinstance(self.params, RobotParams):
            raise ValueError(f"RobotSpec {self.key}: params must be a RobotParams, not "
                             f"{type(self.params).__name__}")

    @property
    def key(self) -> str:
        """The World's name of the robot, ``"<team>/<name>"``."""
        return f"{self.team}/{self.name}"


def default_robots(field: FieldGeometry | None = None,
                   params: RobotParams | None = None) -> list[RobotSpec]:
    """Four cyan robots r1..r4 in the -x half and four magenta in the +x half, facing the centre.

    r1 stands in front of its own goal; the others form a triangle behind the centre circle.
    """
    f = field or FieldGeometry()
    p = params or RobotParams()
    hl, hw = f.half_length, f.half_width
    spots = [(-hl + 0.5, 0.0), (-hl / 2.0, hw / 3.0), (-hl / 2.0, -hw / 3.0),
             (-f.centre_circle_radius - 0.5, 0.0)]
    out = [RobotSpec("cyan", f"r{i + 1}", (x, y, 0.0), p) for i, (x, y) in enumerate(spots)]
    out += [RobotSpec("magenta", f"r{i + 1}", (-x, -y, math.pi), p)
            for i, (x, y) in enumerate(spots)]
    return out


def _finite(values: Sequence[float]) -> bool:
    return all(isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
               and math.isfinite(v) for v in values)


class World:
    """The simulated field with ball and robots; see the module docstring for the API."""

    def __init__(self, field: FieldGeometry, robots: Sequence[RobotSpec], *,
                 params: SimParams | None = None, kicker: KickerParams | None = None,
                 seed: int = 0, ball: tuple[float, float] = (0.0, 0.0)) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"World: seed {seed!r} must be an integer >= 0")
        self.field = field
        self.params = params or SimParams()
        self.kicker_params = kicker or KickerParams()
        self._specs = tuple(robots)
        for s in self._specs:
            if not isinstance(s, RobotSpec):
                raise ValueError(f"World: robots must be RobotSpec, got {s!r}")
        keys = [s.key for s in self._specs]
        if len(set(keys)) != len(keys):
            raise ValueError(f"World: robot names {keys} are not unique")
        self._index = {k: i for i, k in enumerate(keys)}
        self._n = len(keys)
        if len(ball) != 2 or not _finite(ball):
            raise ValueError(f"World: ball = {ball!r} must be two finite numbers (x, y) in m")
        self._check_initial_poses(float(ball[0]), float(ball[1]))

        sp = self.params
        self._h = 1.0 / sp.physics_rate
        self._steps = 0
        self._rng = np.random.default_rng(seed)
        self._q_enc = 2.0 * math.pi / sp.encoder_counts
        self._cid = -1
        self._cid = pb.connect(pb.DIRECT)
        if self._cid < 0:
            raise RuntimeError("World: pybullet could not start a DIRECT physics client")
        cid = self._cid
        pb.setGravity(0.0, 0.0, -sp.gravity, physicsClientId=cid)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self._h, numSubSteps=0, numSolverIterations=sp.solver_iterations,
            deterministicOverlappingPairs=1, restitutionVelocityThreshold=0.2,
            collisionFilterMode=0, physicsClientId=cid)
        self._static: dict[str, int] = {}
        self._build_field()
        self._build_ball()
        self._build_robots()

        # Per-robot constants and state as plain lists: the per-step work is a few dozen float
        # operations per robot, where numpy's per-call overhead would cost more than the maths.
        rp = [s.params for s in self._specs]
        self._alpha = [p.alpha for p in rp]
        self._beta = [p.beta for p in rp]
        self._L = [p.L for p in rp]
        self._cap = [sp.mu * p.m * sp.gravity / 3.0 for p in rp]
        self._umax = [p.u_max for p in rp]
        self._odo = [(p.odo_L, p.odo_r, tuple(math.cos(b) for b in wheel_angles(p.odo_offset)),
                      tuple(math.sin(b) for b in wheel_angles(p.odo_offset))) for p in rp]
        self._u = [[0.0, 0.0, 0.0] for _ in rp]
        self._f = [(0.0, 0.0, 0.0) for _ in rp]
        self._slip = [(False, False, False) for _ in rp]
        self._phi = [[0.0, 0.0, 0.0] for _ in rp]
        self._normals: list[float] = []
        self._normal_at = 0
        self._q: list[float] = [0.0] * (3 * self._n)  # x, y, theta (unwrapped) per robot
        self._v: list[float] = [0.0] * (3 * self._n)  # vx, vy, omega per robot
        self._read_robots(encoders=False)

        self._kickers = [Kicker(self.kicker_params) for _ in range(self._n)]
        kp = self.kicker_params
        r_ball = field.ball_radius
        self._hold_dist = sp.robot_radius + r_ball + kp.hold_gap
        self._reach = (sp.robot_radius + r_ball - kp.capture_back,
                       sp.robot_radius + r_ball + kp.capture_depth)
        self._holder: int | None = None
        self._handlers_on = False  # any handler of any robot on
        self._last_touch: int | None = None
        self._last_touch_time: float | None = None

    # --- construction ---------------------------------------------------------------------

    def _check_initial_poses(self, bx: float, by: float) -> None:
        self._check_inside("World: ball", bx, by, self.field.ball_radius)
        self._ball_start = (bx, by)
        d_ball = self.params.robot_radius + self.field.ball_radius
        for s in self._specs:
            self._check_inside(s.key, s.pose[0], s.pose[1], self.params.robot_radius)
            if math.hypot(s.pose[0] - bx, s.pose[1] - by) < d_ball:
                raise ValueError(f"World: robot {s.key} at {s.pose[:2]} covers the ball at "
                                 f"({bx}, {by}); start the ball elsewhere with ball=(x, y)")
        d_min = 2.0 * self.params.robot_radius
        for i, a in enumerate(self._specs):
            for b in self._specs[i + 1:]:
                if math.hypot(a.pose[0] - b.pose[0], a.pose[1] - b.pose[1]) < d_min:
                    raise ValueError(f"World: robots {a.key} at {a.pose[:2]} and {b.key} at "
                                     f"{b.pose[:2]} overlap (centres closer than {d_min} m)")

    def _check_inside(self, what: str, x: float, y: float, radius: float) -> None:
        f = self.field
        lim_x, lim_y = f.half_length + f.margin - radius, f.half_width + f.margin - radius
        if not (abs(x) <= lim_x and abs(y) <= lim_y):
            raise ValueError(f"{what}: position ({x}, {y}) is outside the boundary: |x| <= "
                             f"{lim_x:.3f} m and |y| <= {lim_y:.3f} m are allowed")

    def _static_body(self, name: str, shape: int, pos: Sequence[float],
                     surface: Mapping[str, float], orn: Sequence[float] = (0, 0, 0, 1),
                     group: int = _G_STATIC) -> None:
        cid = self._cid
        body = pb.createMultiBody(0.0, shape, -1, list(pos), list(orn), physicsClientId=cid)
        pb.changeDynamics(body, -1, physicsClientId=cid, **surface)
        pb.setCollisionFilterGroupMask(body, -1, group, _MASK[group], physicsClientId=cid)
        self._static[name] = body

    def _box(self, half: Sequence[float]) -> int:
        return int(pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(half),
                                           physicsClientId=self._cid))

    def _cylinder(self, radius: float, height: float) -> int:
        return int(pb.createCollisionShape(pb.GEOM_CYLINDER, radius=radius, height=height,
                                           physicsClientId=self._cid))

    def _build_field(self) -> None:
        f, cid = self.field, self._cid
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        self._static_body("carpet", plane, (0, 0, 0), _CARPET, group=_G_CARPET)
        self._carpet = self._static["carpet"]
        # Boundary: inner faces at margin beyond the lines.
        t, hb = _WALL_THICKNESS, self.params.boundary_height
        bx, by = f.half_length + f.margin + t / 2.0, f.half_width + f.margin + t / 2.0
        along_x = self._box((bx + t / 2.0, t / 2.0, hb / 2.0))
        along_y = self._box((t / 2.0, by + t / 2.0, hb / 2.0))
        self._static_body("boundary_left", along_x, (0, by, hb / 2.0), _WALL)
        self._static_body("boundary_right", along_x, (0, -by, hb / 2.0), _WALL)
        self._static_body("boundary_yellow", along_y, (-bx, 0, hb / 2.0), _WALL)
        self._static_body("boundary_blue", along_y, (bx, 0, hb / 2.0), _WALL)
        # Goals: posts on the goal line, crossbar, nets (sides, back, roof) goal_depth deep.
        pr, gh, gd, tn = f.post_radius, f.goal_height, f.goal_depth, _NET_THICKNESS
        post = self._cylinder(pr, gh)
        span = f.goal_width / 2.0 + pr  # post centre |y|
        bar = self._cylinder(pr, 2.0 * span)
        bar_orn = pb.getQuaternionFromEuler((math.pi / 2.0, 0.0, 0.0))
        side = self._box((gd / 2.0, tn / 2.0, gh / 2.0))
        back = self._box((tn / 2.0, span + tn / 2.0, gh / 2.0))
        roof = self._box((gd / 2.0, span, tn / 2.0))
        for goal in ("yellow", "blue"):
            gx, _ = f.goal_centre(goal)
            sgn = math.copysign(1.0, gx)
            (lx, ly), (rx, ry) = f.goal_posts(goal)
            self._static_body(f"goal_{goal}_post_left", post, (lx, ly, gh / 2.0), _POST)
            self._static_body(f"goal_{goal}_post_right", post, (rx, ry, gh / 2.0), _POST)
            self._static_body(f"goal_{goal}_crossbar", bar, (gx, 0.0, gh - pr), _POST, bar_orn)
            cx = gx + sgn * gd / 2.0
            self._static_body(f"goal_{goal}_net_left", side, (cx, span, gh / 2.0), _NET)
            self._static_body(f"goal_{goal}_net_right", side, (cx, -span, gh / 2.0), _NET)
            self._static_body(f"goal_{goal}_net_back", back,
                              (gx + sgn * (gd + tn / 2.0), 0.0, gh / 2.0), _NET)
            self._static_body(f"goal_{goal}_net_roof", roof, (cx, 0.0, gh - tn / 2.0), _NET)
        flag = self._cylinder(f.flag_radius, f.flag_height)
        for fl in f.flags():
            self._static_body(f"flag_{fl.name.lower()}", flag, (fl.x, fl.y, f.flag_height / 2.0),
                              _POST)

    def _build_ball(self) -> None:
        f, sp, cid = self.field, self.params, self._cid
        r, m = f.ball_radius, f.ball_mass
        shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=r, physicsClientId=cid)
        bx, by = self._ball_start
        self._ball = pb.createMultiBody(m, shape, -1, [bx, by, r], [0, 0, 0, 1],
                                        useMaximalCoordinates=True, physicsClientId=cid)
        inertia = _SHELL * m * r * r
        # Rolling: torque limit c N, deceleration c g / (r (1 + I / (m r^2))); carpet friction 1.
        c = sp.ball_rolling_decel * r * (1.0 + _SHELL) / sp.gravity
        # mass is passed with the inertia: pybullet zeroes a rigid body's mass otherwise.
        pb.changeDynamics(self._ball, -1, mass=m, localInertiaDiagonal=[inertia] * 3,
                          lateralFriction=_BALL_FRICTION, rollingFriction=c,
                          spinningFriction=c, restitution=sp.ball_restitution,
                          linearDamping=0.0, angularDamping=0.0,
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                          physicsClientId=cid)
        pb.setCollisionFilterGroupMask(self._ball, -1, _G_BALL, _MASK[_G_BALL],
                                       physicsClientId=cid)

    def _build_robots(self) -> None:
        self._robots = -1
        self._joints = list(range(3 * self._n))
        self._link_robot = {3 * k + 2: k for k in range(self._n)}
        if not self._n:
            return
        sp, cid = self.params, self._cid
        shape = self._cylinder(sp.robot_radius, sp.robot_height)
        z = _ROBOT_CLEARANCE + sp.robot_height / 2.0
        masses: list[float] = []
        shapes: list[int] = []
        positions: list[list[float]] = []
        parents: list[int] = []
        types: list[int] = []
        axes: list[list[float]] = []
        for k, s in enumerate(self._specs):
            masses += [_DUMMY_MASS, _DUMMY_MASS, s.params.m]
            shapes += [-1, -1, shape]
            positions += [[0.0, 0.0, z], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
            parents += [0, 3 * k + 1, 3 * k + 2]  # 0: the base; j + 1: link j
            types += [pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC, pb.JOINT_REVOLUTE]
            axes += [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        nl = len(masses)
        self._robots = pb.createMultiBody(
            0.0, -1, -1, [0.0, 0.0, 0.0], [0, 0, 0, 1],
            linkMasses=masses, linkCollisionShapeIndices=shapes, linkVisualShapeIndices=[-1] * nl,
            linkPositions=positions, linkOrientations=[[0, 0, 0, 1]] * nl,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * nl,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * nl, linkParentIndices=parents,
            linkJointTypes=types, linkJointAxis=axes, flags=pb.URDF_USE_SELF_COLLISION,
            physicsClientId=cid)
        rb = self._robots
        for j in self._joints:
            pb.changeDynamics(rb, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                              physicsClientId=cid)
        for k, s in enumerate(self._specs):
            p, link = s.params, 3 * k + 2
            roll = p.m * (3.0 * sp.robot_radius ** 2 + sp.robot_height ** 2) / 12.0
            pb.changeDynamics(rb, link, mass=p.m, localInertiaDiagonal=[roll, roll, p.J],
                              physicsClientId=cid, **_ROBOT)
            pb.setCollisionFilterGroupMask(rb, link, _G_ROBOT, _MASK[_G_ROBOT],
                                           physicsClientId=cid)
            self._reset_joints(k, *s.pose)
        # Free the joints of pybullet's default velocity motors.
        pb.setJointMotorControlArray(rb, self._joints, pb.VELOCITY_CONTROL,
                                     forces=[0.0] * nl, physicsClientId=cid)

    def _reset_joints(self, k: int, x: float, y: float, theta: float) -> None:
        for j, value in enumerate((x, y, theta)):
            pb.resetJointState(self._robots, 3 * k + j, value, 0.0, physicsClientId=self._cid)

    # --- lifetime -------------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if self._cid >= 0:
            pb.disconnect(physicsClientId=self._cid)
            self._cid = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown pybullet may be gone
            self.close()

    def _alive(self) -> int:
        if self._cid < 0:
            raise ValueError("World: this world is closed")
        return self._cid

    # --- names ----------------------------------------------------------------------------

    @property
    def robot_names(self) -> tuple[str, ...]:
        return tuple(s.key for s in self._specs)

    @property
    def physics_dt(self) -> float:
        """Physics step, s."""
        return self._h

    @property
    def time(self) -> float:
        """Sim time, s (physics steps times the step)."""
        return self._steps * self._h

    @property
    def client_id(self) -> int:
        """The pybullet physics client of this world (read-only use)."""
        return self._cid

    @property
    def static_bodies(self) -> Mapping[str, int]:
        """pybullet body ids of the carpet, walls, goal parts and flags, by name."""
        return dict(self._static)

    def _robot(self, name: str) -> int:
        k = self._index.get(name) if isinstance(name, str) else None
        if k is None:
            raise ValueError(f"unknown robot {name!r}; robots are: {', '.join(self._index)}")
        return k

    # --- commands -------------------------------------------------------------------------

    def set_voltages(self, name: str, u: Sequence[float]) -> None:
        """Set ``name``'s three motor voltages (V), held until changed; clipped to +-u_max."""
        k = self._robot(name)
        if isinstance(u, (str, bytes)) or len(u) != 3 or not _finite(u):
            raise ValueError(f"set_voltages({name!r}): voltages {u!r} are invalid: three finite "
                             "numbers (V) are needed")
        lim = self._umax[k]
        self._u[k] = [max(-lim, min(lim, float(v))) for v in u]

    def set_handler(self, name: str, head: int, on: bool) -> None:
        """Switch the ball handler of ``name``'s head 0/1/2 on or off."""
        k = self._robot(name)
        try:
            check_head(head)
        except ValueError as e:
            raise ValueError(f"set_handler({name!r}): {e}") from None
        if self._kickers[k].set_handler(head, on) and self._holder == k:
            self._holder = None
        self._handlers_on = any(kc.any_handler_on for kc in self._kickers)

    def kick(self, name: str, head: int, power: float) -> bool:
        """Fire ``name``'s head 0/1/2 at ``power`` in [0, 1]; False when it is not charged.

        A ball in the head's capture zone leaves at ``power * kick_speed_max`` along the head
        direction plus the head point's velocity, rolling.
        """
        k = self._robot(name)
        cid = self._alive()
        try:
            check_head(head)
            check_power(power)
        except ValueError as e:
            raise ValueError(f"kick({name!r}): {e}") from None
        present = self._present_head(k)
        speed = self._kickers[k].fire(head, power, self.time)
        if speed is None:
            return False
        if self._holder == k and self._kickers[k].held is None:
            self._holder = None
        if present == head:
            if self._holder is not None and self._holder != k:  # kicked off another's handler
                self._kickers[self._holder].drop(self.time)
                self._holder = None
            x, y, th = self._q[3 * k:3 * k + 3]
            vx, vy, w = self._v[3 * k:3 * k + 3]
            (bx, by, _), _ = pb.getBasePositionAndOrientation(self._ball, physicsClientId=cid)
            a = th + HEAD_ANGLES[head]
            kvx = vx - w * (by - y) + speed * math.cos(a)
            kvy = vy + w * (bx - x) + speed * math.sin(a)
            r = self.field.ball_radius
            pb.resetBaseVelocity(self._ball, [kvx, kvy, 0.0], [-kvy / r, kvx / r, 0.0],
                                 physicsClientId=cid)
            self._touch(k)
        return True

    def place_ball(self, x: float, y: float, *, vx: float = 0.0, vy: float = 0.0) -> None:
        """Put the ball on the carpet at (x, y), rolling at (vx, vy); clears the last touch."""
        cid = self._alive()
        if not _finite((x, y, vx, vy)):
            raise ValueError(f"place_ball: ({x!r}, {y!r}) with velocity ({vx!r}, {vy!r}) must "
                             "be finite numbers (m, m/s)")
        r = self.field.ball_radius
        self._check_inside("place_ball", x, y, r)
        if self._holder is not None:
            self._kickers[self._holder].release()
            self._holder = None
        pb.resetBasePositionAndOrientation(self._ball, [x, y, r], [0, 0, 0, 1],
                                           physicsClientId=cid)
        pb.resetBaseVelocity(self._ball, [vx, vy, 0.0], [-vy / r, vx / r, 0.0],
                             physicsClientId=cid)
        self._last_touch = None
        self._last_touch_time = None

    def place_robot(self, name: str, x: float, y: float, theta: float) -> None:
        """Move ``name`` to the field pose (x, y, theta) at rest; encoders do not count the jump.

        A ball it held is dropped. Overlaps with other robots are not checked: contacts push
        overlapping robots apart.
        """
        k = self._robot(name)
        self._alive()
        if not _finite((x, y, theta)):
            raise ValueError(f"place_robot({name!r}): pose ({x!r}, {y!r}, {theta!r}) must be "
                             "finite numbers (m, m, rad)")
        self._check_inside(f"place_robot({name!r})", x, y, self.params.robot_radius)
        if self._holder == k:
            self._kickers[k].drop(self.time)
            self._holder = None
        self._reset_joints(k, float(x), float(y), float(theta))
        self._q[3 * k:3 * k + 3] = [float(x), float(y), float(theta)]
        self._v[3 * k:3 * k + 3] = [0.0, 0.0, 0.0]

    # --- read-outs ------------------------------------------------------------------------

    def robot_state(self, name: str) -> tuple[float, float, float, float, float, float]:
        """``(x, y, theta, vx, vy, omega)`` in the field frame (m, rad, m/s, rad/s)."""
        k = self._robot(name)
        x, y, th = self._q[3 * k:3 * k + 3]
        vx, vy, w = self._v[3 * k:3 * k + 3]
        return (float(x), float(y), wrap_angle(float(th)), float(vx), float(vy), float(w))

    def encoder_angles(self, name: str) -> tuple[float, float, float]:
        """Cumulative passive-wheel angles (rad), rounded to whole counts (``2 pi / counts``)."""
        k = self._robot(name)
        q = self._q_enc
        a, b, c = (round(v / q) * q for v in self._phi[k])
        return (a, b, c)

    def wheel_forces(self, name: str) -> tuple[float, float, float]:
        """Drive forces transmitted in the last physics step, N (capped at mu m g / 3)."""
        return self._f[self._robot(name)]

    def slipping(self, name: str) -> tuple[bool, bool, bool]:
        """Per drive wheel: did it want more than mu m g / 3 in the last physics step?"""
        return self._slip[self._robot(name)]

    def ball_state(self) -> tuple[float, float, float, float, float, float]:
        """``(x, y, z, vx, vy, vz)`` of the ball centre in the field frame (m, m/s)."""
        cid = self._alive()
        (x, y, z), _ = pb.getBasePositionAndOrientation(self._ball, physicsClientId=cid)
        (vx, vy, vz), _ = pb.getBaseVelocity(self._ball, physicsClientId=cid)
        return (x, y, z, vx, vy, vz)

    def kicker_state(self, name: str) -> KickerState:
        """The kicker of ``name`` now (``omni_msgs/KickerState`` fields)."""
        k = self._robot(name)
        self._alive()
        return self._kickers[k].state(self.time, self._present_head(k))

    def last_touch(self) -> tuple[str, str] | None:
        """``(team, robot)`` of the robot that touched the ball last, None since placement."""
        if self._last_touch is None:
            return None
        s = self._specs[self._last_touch]
        return (s.team, s.name)

    @property
    def last_touch_time(self) -> float | None:
        """Sim time of the last touch, s."""
        return self._last_touch_time

    def _present_head(self, k: int) -> int | None:
        """The head of robot k whose capture zone holds the ball (the handler sensor)."""
        if self._holder == k:
            return self._kickers[k].held
        (bx, by, bz), _ = pb.getBasePositionAndOrientation(self._ball, physicsClientId=self._cid)
        if bz - self.field.ball_radius > self.kicker_params.capture_height:
            return None
        return self._zone(k, bx, by)

    def _zone(self, k: int, bx: float, by: float) -> int | None:
        x, y, th = self._q[3 * k:3 * k + 3]
        c, s = math.cos(th), math.sin(th)
        dx, dy = bx - x, by - y
        return zone_head(c * dx + s * dy, c * dy - s * dx, self._reach[0], self._reach[1],
                         self.kicker_params.capture_half_width)

    def _touch(self, k: int) -> None:
        self._last_touch = k
        self._last_touch_time = self.time

    # --- stepping -------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Advance by ``dt`` s, a whole number (>= 0) of physics steps."""
        self._alive()
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) \
                or dt < 0.0:
            raise ValueError(f"step: dt = {dt!r} s must be a finite number >= 0")
        n = round(dt / self._h)
        if abs(n * self._h - dt) > 1e-9 * max(1.0, dt):
            raise ValueError(f"step: dt = {dt!r} s is not a multiple of the physics step "
                             f"{self._h} s ({self.params.physics_rate:g} Hz)")
        for _ in range(n):
            self._physics_step()

    def _physics_step(self) -> None:
        cid = self._cid
        if self._n:
            self._apply_motors()
        if self._holder is not None:
            self._place_held()
        pb.stepSimulation(physicsClientId=cid)
        self._steps += 1
        if self._n:
            self._read_robots(encoders=True)
        self._ball_contacts()
        if self._holder is not None:
            k = self._holder
            vx, vy, w = self._v[3 * k:3 * k + 3]
            if self._kickers[k].must_drop(math.hypot(vx, vy), w):
                self._kickers[k].drop(self.time)
                self._holder = None
        else:
            self._try_capture()

    def _apply_motors(self) -> None:
        """Eq. 13-14 per wheel with the ground-contact limit; force and torque onto the joints.

        Worked in the body frame: wheel i's drive direction is ``(-sin a_i, cos a_i)`` there, so
        ``V_i = -sin a_i vx_b + cos a_i vy_b + L omega`` (eq. 10) and the field force is
        ``R(theta) sum f_i D_i``.
        """
        q, v = self._q, self._v
        out = [0.0] * (3 * self._n)
        cos, sin = math.cos, math.sin
        for k in range(self._n):
            j = 3 * k
            th = q[j + 2]
            vx, vy, w = v[j], v[j + 1], v[j + 2]
            c, s = cos(th), sin(th)
            vbx, vby = c * vx + s * vy, c * vy - s * vx
            alpha, beta, L, cap = self._alpha[k], self._beta[k], self._L[k], self._cap[k]
            u = self._u[k]
            f = [0.0, 0.0, 0.0]
            slip = [False, False, False]
            fx = fy = fs = 0.0
            for i in range(3):
                fi = alpha * u[i] - beta * (_DRIVE_COS[i] * vby - _DRIVE_SIN[i] * vbx + L * w)
                if fi > cap:
                    fi, slip[i] = cap, True
                elif fi < -cap:
                    fi, slip[i] = -cap, True
                f[i] = fi
                fx -= _DRIVE_SIN[i] * fi
                fy += _DRIVE_COS[i] * fi
                fs += fi
            out[j], out[j + 1], out[j + 2] = c * fx - s * fy, s * fx + c * fy, L * fs
            self._f[k] = (f[0], f[1], f[2])
            self._slip[k] = (slip[0], slip[1], slip[2])
        pb.setJointMotorControlArray(self._robots, self._joints, pb.TORQUE_CONTROL,
                                     forces=out, physicsClientId=self._cid)

    def _read_robots(self, encoders: bool) -> None:
        if not self._n:
            return
        st = pb.getJointStates(self._robots, self._joints, physicsClientId=self._cid)
        q = [j[0] for j in st]
        v = [j[1] for j in st]
        if encoders:
            self._integrate_encoders(q, v)
        self._q, self._v = q, v

    def _gauss(self, count: int) -> list[float]:
        """``count`` standard normals from the world's generator, drawn in fixed-size blocks."""
        i = self._normal_at
        if i + count > len(self._normals):
            self._normals = self._normals[i:] + self._rng.standard_normal(_NORMAL_BLOCK).tolist()
            i = 0
        self._normal_at = i + count
        return self._normals[i:i + count]

    def _integrate_encoders(self, q: list[float], v: list[float]) -> None:
        """Passive-wheel angle increments of this step (inverse of PassiveOdometry's arc update).

        The field displacement over a step of constant body twist is the body-frame one turned
        by the midpoint heading and shortened by ``sin(h)/h``, ``h = d_theta / 2``; the wheel
        increments are eq. 11 in the body frame with the passive wheels' L, r and offset. Slip
        noise: see the module docstring.
        """
        q0, v0, h = self._q, self._v, self._h
        noise = self.params.slip_noise
        gauss = self._gauss(3 * self._n) if noise > 0.0 else None
        scale = noise * math.sqrt(h)
        cos, sin, hypot = math.cos, math.sin, math.hypot
        for k in range(self._n):
            j = 3 * k
            dx, dy, dth = q[j] - q0[j], q[j + 1] - q0[j + 1], q[j + 2] - q0[j + 2]
            half = 0.5 * dth
            chord = sin(half) / half if abs(half) > 1e-3 else 1.0 - half * half / 6.0
            mid = q0[j + 2] + half
            c, s = cos(mid), sin(mid)
            dxb, dyb = (c * dx + s * dy) / chord, (c * dy - s * dx) / chord
            odo_L, odo_r, cb, sb = self._odo[k]
            phi = self._phi[k]
            rot = odo_L * dth
            for i in range(3):
                phi[i] += (cb[i] * dyb - sb[i] * dxb + rot) / odo_r
            if gauss is None:
                continue
            # Contact-point acceleration a + alpha z x r_i - omega^2 r_i, in the body frame.
            c, s = cos(q[j + 2]), sin(q[j + 2])
            ax, ay = (v[j] - v0[j]) / h, (v[j + 1] - v0[j + 1]) / h
            abx, aby = c * ax + s * ay, c * ay - s * ax
            alpha, w2 = (v[j + 2] - v0[j + 2]) / h, v[j + 2] * v[j + 2]
            for i in range(3):
                rx, ry = odo_L * cb[i], odo_L * sb[i]
                acc = hypot(abx - alpha * ry - w2 * rx, aby + alpha * rx - w2 * ry)
                phi[i] += scale * acc / odo_r * gauss[j + i]

    def _place_held(self) -> None:
        """Put the held ball at its head, moving with the head point, rolling."""
        k = self._holder
        assert k is not None
        kick = self._kickers[k]
        assert kick.held is not None
        x, y, th = self._q[3 * k:3 * k + 3]
        vx, vy, w = self._v[3 * k:3 * k + 3]
        a = th + HEAD_ANGLES[kick.held]
        ox, oy = self._hold_dist * math.cos(a), self._hold_dist * math.sin(a)
        pvx, pvy = vx - w * oy, vy + w * ox
        r, cid = self.field.ball_radius, self._cid
        pb.resetBasePositionAndOrientation(self._ball, [x + ox, y + oy, r], [0, 0, 0, 1],
                                           physicsClientId=cid)
        pb.resetBaseVelocity(self._ball, [pvx, pvy, 0.0], [-pvy / r, pvx / r, 0.0],
                             physicsClientId=cid)

    def _ball_contacts(self) -> None:
        """Last touch from the ball's contacts; a held ball touching anything but carpet is lost."""
        ball, robots, holder = self._ball, self._robots, self._holder
        best: int | None = None
        best_d = _TOUCH_DISTANCE
        tackled = False
        for cp in pb.getContactPoints(bodyA=ball, physicsClientId=self._cid):
            if cp[8] > _TOUCH_DISTANCE:
                continue
            other, link = (cp[2], cp[4]) if cp[1] == ball else (cp[1], cp[3])
            if other == self._carpet:
                continue
            k = self._link_robot.get(link) if other == robots else None
            if k is not None and k == holder:
                continue
            tackled = True
            if k is not None and cp[8] <= best_d:
                best, best_d = k, cp[8]
        if best is not None:
            self._touch(best)
        if tackled and holder is not None:
            self._kickers[holder].drop(self.time)
            self._holder = None

    def _try_capture(self) -> None:
        """A head with its handler on takes a slow ball in its zone (robot order decides ties)."""
        if not self._handlers_on:
            return
        kickers = self._kickers
        cid = self._cid
        (bx, by, bz), _ = pb.getBasePositionAndOrientation(self._ball, physicsClientId=cid)
        if bz - self.field.ball_radius > self.kicker_params.capture_height:
            return
        (bvx, bvy, _), _ = pb.getBaseVelocity(self._ball, physicsClientId=cid)
        now = self.time
        q = self._q
        far = self._reach[1] ** 2 + self.kicker_params.capture_half_width ** 2
        for k, kc in enumerate(kickers):
            if not kc.any_handler_on or (bx - q[3 * k]) ** 2 + (by - q[3 * k + 1]) ** 2 > far:
                continue
            head = self._zone(k, bx, by)
            if head is None:
                continue
            x, y, _ = self._q[3 * k:3 * k + 3]
            vx, vy, w = self._v[3 * k:3 * k + 3]
            rel = math.hypot(bvx - (vx - w * (by - y)), bvy - (vy + w * (bx - x)))
            if kc.can_capture(head, now, math.hypot(vx, vy), w, rel):
                kc.capture(head)
                self._holder = k
                self._touch(k)
                return
