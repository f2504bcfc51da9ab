"""Localization from a corner flag (chapter 5.3, eq. 38, Fig. 13). Pure, no ROS.

Near the corners the arcs are most sensitive to noise (5.2), so the nearest corner flag is used:

1. the quadrant (Front/Back, Left/Right) from the goals and the memory: the two goal centres'
   bearings, turned into the field frame by the remembered heading, are two rays that meet at
   the robot (:func:`rough_position`); where they are nearly parallel (the robot near the long
   axis) the remembered position decides;
2. the quadrant's flag; a sighting is used when vision named that flag, named the flag at the
   same end or saw that end's bands (the colour bands tell the ends apart, not left from
   right), or could tell neither; of several, the nearest;
3. eq. 38, ``(x, y) = (X_flag, Y_flag) + R (cos phi, sin phi)`` with R the distance vision
   estimated and ``phi = bearing + heading + pi`` the field direction from the flag to the robot.
   The heading starts from the memory and is refined from the goal bearings at the new position
   (:func:`arcs.heading_from_bearings`) until it settles (each round shrinks the heading error
   by about R over the goals' distance).

Flag names follow ``omni_msgs/FlagObservation``: FRONT is +x (the blue goal's end) whatever the
team, LEFT is +y. When to use the flag (the hysteresis ring of Fig. 13) is the caller's choice,
see :class:`~omni_localization.hysteresis.Hysteresis`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_localization.arcs import heading_from_bearings
from omni_localization.sightings import (
    Fix,
    FlagSighting,
    NoFix,
    Point,
    Pose,
    Sightings,
    check_flag,
    check_goal,
    field_posts,
)
from omni_runtime.field import FieldGeometry, Flag

__all__ = [
    "flag_fix",
    "flag_of_quadrant",
    "flag_position",
    "flag_possible",
    "nearest_flag_distance",
    "quadrant",
    "rough_position",
]

_MIN_RAY_ANGLE = math.radians(10.0)  # rays from the goal centres closer than this to parallel


def flag_position(flag: Point, bearing: float, distance: float, heading: float) -> Point:
    """Eq. 38: the robot at ``distance`` from the flag, in the direction ``bearing + heading + pi``.
    """
    phi = bearing + heading + math.pi
    return (flag[0] + distance * math.cos(phi), flag[1] + distance * math.sin(phi))


def rough_position(sightings: Sightings, heading: float, geometry: FieldGeometry
                   ) -> Point | None:
    """Where the rays back from both goal centres meet, with a known heading; None if unsure."""
    rays = []
    for name in ("yellow", "blue"):
        g = sightings.goal(name)
        if g is None or check_goal(g) is not None:
            return None
        rays.append((geometry.goal_centre(name), wrap_angle(g.centre + heading)))
    (p1, a1), (p2, a2) = rays
    u1, u2 = (math.cos(a1), math.sin(a1)), (math.cos(a2), math.sin(a2))
    cross = u1[0] * u2[1] - u1[1] * u2[0]
    if abs(cross) < math.sin(_MIN_RAY_ANGLE):
        return None
    # robot = p1 - t1 u1 = p2 - t2 u2  ->  t1 u1 - t2 u2 = p1 - p2
    dx, dy = p1[0] - p2[0], p1[1] - p2[1]
    t1 = (dx * (-u2[1]) - dy * (-u2[0])) / (u1[0] * (-u2[1]) - u1[1] * (-u2[0]))
    if t1 <= 0.0:
        return None
    return (p1[0] - t1 * u1[0], p1[1] - t1 * u1[1])


def quadrant(sightings: Sightings, memory: Pose, geometry: FieldGeometry) -> tuple[int, int]:
    """(sign x, sign y), each +1 or -1: Front/Back and Left/Right of the robot (5.3 step 1)."""
    rough = rough_position(sightings, memory[2], geometry)
    x, y = rough if rough is not None else memory[:2]
    return (1 if x >= 0.0 else -1, 1 if y >= 0.0 else -1)


def flag_of_quadrant(q: tuple[int, int], geometry: FieldGeometry) -> Flag:
    """The corner flag of quadrant ``q``."""
    for f in corner_flags(geometry):
        if (f.x > 0) == (q[0] > 0) and (f.y > 0) == (q[1] > 0):
            return f
    raise AssertionError("FieldGeometry.flags() lacks a corner")


_last_flags: tuple[FieldGeometry | None, tuple[Flag, ...]] = (None, ())


def corner_flags(geometry: FieldGeometry) -> tuple[Flag, ...]:
    """``geometry.flags()``, kept for the last geometry asked about (the localizer asks for
    every flag sighting and every image with the same one; the flags are immutable)."""
    global _last_flags
    last, flags = _last_flags
    if last is not geometry:
        flags = geometry.flags()
        _last_flags = (geometry, flags)
    return flags


def nearest_flag_distance(x: float, y: float, geometry: FieldGeometry) -> float:
    """Distance from (x, y) to the nearest corner flag, m (the radius of Fig. 13's rings)."""
    return min(math.hypot(f.x - x, f.y - y) for f in corner_flags(geometry))


def _same_end(s: FlagSighting, flag: Flag) -> bool:
    end = s.field_end
    return end is None or end == flag.name.split("_")[0]


def _usable(s: FlagSighting, flag: Flag) -> bool:
    return s.distance is not None and check_flag(s) is None and _same_end(s, flag)


def flag_possible(s: FlagSighting, heading: float, geometry: FieldGeometry,
                  margin: float | None = None) -> bool:
    """False for "a flag where none can be": every flag it may be (by its name's end, or any
    when unnamed) puts the robot (eq. 38, with ``heading``) outside the field plus ``margin``.
    A sighting without a distance is possible.
    """
    if s.distance is None:
        return True
    margin = geometry.margin if margin is None else margin
    for flag in corner_flags(geometry):
        if _same_end(s, flag):
            p = flag_position((flag.x, flag.y), s.bearing, s.distance, heading)
            if geometry.inside(*p, margin):
                return True
    return False


def _goal_marks(sightings: Sightings, geometry: FieldGeometry) -> list[tuple[Point, float]]:
    marks: list[tuple[Point, float]] = []
    for g in sightings.goals:
        if g.occluded or check_goal(g) is not None:
            continue
        left, right = field_posts(g.goal, geometry)
        marks += [(left, g.left), (right, g.right), (geometry.goal_centre(g.goal), g.centre)]
    return marks


def flag_fix(sightings: Sightings, memory: Pose, geometry: FieldGeometry, *,
             sigma_bearing: float, distance_sigma: Callable[[float], float] | None = None,
             distance_sigma_rel: float = 0.05, sigma_heading_memory: float = 0.05,
             margin: float | None = None, rounds: int = 20) -> Fix | NoFix:
    """The pose from the quadrant's flag (5.3); ``memory`` is the last estimated pose.

    The covariance: ``distance_sigma(R)`` (or ``distance_sigma_rel`` times R) along the ray, and
    ``R`` times the direction's noise (bearing and heading) across it. A position outside the
    field plus ``margin`` (default the carpet's margin) is impossible: a NoFix marked garbage.
    """
    q = quadrant(sightings, memory, geometry)
    flag = flag_of_quadrant(q, geometry)
    seen = [s for s in sightings.flags if _usable(s, flag)]
    if not seen:
        return NoFix(f"flag {flag.name} not seen with a distance")
    s = min(seen, key=lambda f: f.distance or math.inf)
    assert s.distance is not None
    R = s.distance
    marks = _goal_marks(sightings, geometry)
    theta = memory[2]
    p = flag_position((flag.x, flag.y), s.bearing, R, theta)
    for _ in range(rounds if marks else 0):
        refined = heading_from_bearings(p, marks)
        if not math.isfinite(refined):
            break
        step, theta = wrap_angle(refined - theta), refined
        p = flag_position((flag.x, flag.y), s.bearing, R, theta)
        if abs(step) < 1e-12:
            break
    margin = geometry.margin if margin is None else margin
    if not (math.isfinite(p[0]) and math.isfinite(p[1])) or not geometry.inside(*p, margin):
        return NoFix(f"flag {flag.name} at {R:.2f} m puts the robot at ({p[0]:.2f}, {p[1]:.2f}), "
                     "outside the field", garbage=True)
    sig_th = sigma_bearing / math.sqrt(max(1, len(marks))) if marks else sigma_heading_memory
    sig_r = distance_sigma(R) if distance_sigma is not None else distance_sigma_rel * R
    sig_t = R * math.hypot(sigma_bearing, sig_th)
    phi = s.bearing + theta + math.pi
    u = np.array([math.cos(phi), math.sin(phi)])
    v = np.array([-u[1], u[0]])
    cov = np.zeros((3, 3))
    cov[:2, :2] = sig_r ** 2 * np.outer(u, u) + sig_t ** 2 * np.outer(v, v)
    cov[2, 2] = sig_th ** 2
    return Fix(p[0], p[1], wrap_angle(theta), cov, method="flag", detail=flag.name)
