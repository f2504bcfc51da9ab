"""What the localization core is given and what it returns, in its own terms (pure, no ROS).

Input: the goals and corner flags of one omni-camera image as bearings in ``base_link`` (CCW from
the robot's front, rad), as ``omni_msgs/VisionObservations`` carries them. Output of one image:
a :class:`Fix` (a field-frame pose with its covariance) or a :class:`NoFix` saying why there is
none. :func:`sightings_at` is the forward model, the ideal observations of a pose, used by the
tests, the benches and the sensitivity analysis (5.2).

Conventions: a goal's *left* post is the one with the larger bearing, so that seen from the field
``alpha = wrap(left - right)`` lies in (0, pi); for the blue goal (+x) that is the +y post, for
the yellow goal (-x) the -y post. The goal's *centre* is the middle of its mouth on the goal line,
``FieldGeometry.goal_centre``; its bearing is that point's bearing.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_runtime.field import FieldGeometry

__all__ = [
    "FLAG_NAMES",
    "GOALS",
    "Fix",
    "FlagSighting",
    "GoalSighting",
    "NoFix",
    "Point",
    "Pose",
    "Sightings",
    "bearing_to",
    "check_flag",
    "check_goal",
    "circular_mean",
    "field_posts",
    "sightings_at",
]

Point = tuple[float, float]
Pose = tuple[float, float, float]
GOALS = ("yellow", "blue")
#: omni_msgs/FlagObservation order (FRONT = +x, the blue goal's end, whatever the team).
FLAG_NAMES = ("FRONT_LEFT", "FRONT_RIGHT", "BACK_LEFT", "BACK_RIGHT")
_BEARING_LIMIT = math.pi + 1e-9


@dataclass(frozen=True)
class GoalSighting:
    """One goal in one image: post and centre bearings in base_link (rad)."""

    goal: str
    """``yellow`` or ``blue``."""
    left: float
    """Bearing of the left post (the larger bearing), rad."""
    right: float
    """Bearing of the right post, rad."""
    centre: float
    """Bearing of the centre of the goal mouth, rad."""
    distance: float | None = None
    """Ground distance to the goal's centre (mirror model), m; None when not estimated."""
    occluded: bool = False
    """A robot hides part of the goal: its posts are not trusted."""
    confidence: float = 1.0


@dataclass(frozen=True)
class FlagSighting:
    """One corner flag in one image."""

    name: str | None
    """One of :data:`FLAG_NAMES`, or None when vision could not tell which corner."""
    bearing: float
    """Bearing of the flag's base in base_link, rad."""
    distance: float | None
    """Ground distance to the flag's base (vision's distance map), m; None when not estimated."""
    confidence: float = 1.0
    end: str | None = None
    """``FRONT`` (+x, blue-yellow-blue bands) or ``BACK`` from the bands when the corner is not
    named; None when unknown."""

    @property
    def field_end(self) -> str | None:
        """The end of the field this flag is at, from its name or else its bands."""
        return self.name.split("_")[0] if self.name is not None else self.end


@dataclass(frozen=True)
class Sightings:
    """The goals and flags of one image."""

    goals: tuple[GoalSighting, ...] = ()
    flags: tuple[FlagSighting, ...] = ()

    def goal(self, name: str) -> GoalSighting | None:
        """The trusted (non-occluded) sighting of goal ``name``, if any."""
        for g in self.goals:
            if g.goal == name and not g.occluded:
                return g
        return None


@dataclass(frozen=True)
class Fix:
    """A field-frame pose from one image, with its covariance (x, y, theta; m, rad)."""

    x: float
    y: float
    theta: float
    covariance: np.ndarray = field(compare=False)
    """3x3, x/y/theta, from the angular noise through the method's sensitivity."""
    method: str = "arcs"
    """``arcs`` (5.1.2) or ``flag`` (5.3)."""
    spread: float = 0.0
    """Largest distance of the averaged intersection points from the fix (eq. 34), m."""
    detail: str = ""

    @property
    def pose(self) -> Pose:
        return (self.x, self.y, self.theta)


@dataclass(frozen=True)
class NoFix:
    """No pose from this image, and why. ``garbage``: the input was impossible (count it)."""

    reason: str
    garbage: bool = False


def bearing_to(pose: Pose, point: Point) -> float:
    """Bearing of a field point seen from ``pose``, base_link, in [-pi, pi)."""
    return wrap_angle(math.atan2(point[1] - pose[1], point[0] - pose[0]) - pose[2])


def field_posts(goal: str, geometry: FieldGeometry, *, behind: bool = False
                ) -> tuple[Point, Point]:
    """The field positions of ``goal``'s (left, right) posts as seen from the field.

    ``behind``: seen from behind the goal line (in the margin), where left and right swap.
    """
    plus, minus = geometry.goal_posts(goal)
    left, right = (plus, minus) if goal == "blue" else (minus, plus)
    return (right, left) if behind else (left, right)


def sightings_at(pose: Pose, geometry: FieldGeometry, *, flags: bool = True,
                 flag_distances: bool = True) -> Sightings:
    """The ideal sightings of both goals (and the four flags) from ``pose``: the forward model."""
    goals = []
    for name in GOALS:
        a, b = (bearing_to(pose, p) for p in geometry.goal_posts(name))
        left, right = (a, b) if wrap_angle(a - b) > 0.0 else (b, a)
        centre = geometry.goal_centre(name)
        goals.append(GoalSighting(name, left, right, bearing_to(pose, centre),
                                  math.dist(pose[:2], centre)))
    seen = []
    if flags:
        for f in geometry.flags():
            d = math.hypot(f.x - pose[0], f.y - pose[1])
            seen.append(FlagSighting(f.name, bearing_to(pose, (f.x, f.y)),
                                     d if flag_distances else None))
    return Sightings(tuple(goals), tuple(seen))


def _bearing_ok(b: float) -> bool:
    return isinstance(b, (int, float)) and math.isfinite(b) and abs(b) <= _BEARING_LIMIT


@functools.lru_cache(maxsize=256)
def check_goal(g: GoalSighting) -> str | None:
    """None for a possible goal sighting, else what is impossible about it (remembered for the
    last sightings checked: a fix and its covariance check the same ones a dozen times).

    Refused: an unknown goal, a non-finite bearing or one outside [-pi, pi], posts with
    ``left - right`` not in (0, pi) (left must be the larger bearing), a centre bearing outside
    the posts' span, a negative or non-finite distance.
    """
    if g.goal not in GOALS:
        return f"goal {g.goal!r} is not one of {', '.join(GOALS)}"
    for what, b in (("left", g.left), ("right", g.right), ("centre", g.centre)):
        if not _bearing_ok(b):
            return f"{g.goal} goal {what} bearing {b!r} is not a finite angle in [-pi, pi)"
    alpha = wrap_angle(g.left - g.right)
    if not 0.0 < alpha < math.pi:
        return (f"{g.goal} goal: left bearing {g.left:.4f} is not larger than right "
                f"{g.right:.4f} (left - right must lie in (0, pi))")
    # the centre's bearing lies between the posts' (a small slack for the blob's noise)
    slack = 0.25 * alpha + 0.02
    if not -slack <= wrap_angle(g.centre - g.right) <= alpha + slack:
        return (f"{g.goal} goal: centre bearing {g.centre:.4f} is not between the posts "
                f"({g.right:.4f} .. {g.left:.4f})")
    if g.distance is not None and not (math.isfinite(g.distance) and g.distance >= 0.0):
        return f"{g.goal} goal distance {g.distance!r} is not a finite distance >= 0"
    return None


def check_flag(f: FlagSighting) -> str | None:
    """None for a possible flag sighting, else what is impossible about it."""
    if f.name is not None and f.name not in FLAG_NAMES:
        return f"flag {f.name!r} is not one of {', '.join(FLAG_NAMES)} or unknown"
    if f.end is not None and f.end not in ("FRONT", "BACK"):
        return f"flag end {f.end!r} is not FRONT, BACK or unknown"
    if f.name is not None and f.end is not None and not f.name.startswith(f.end):
        return f"flag {f.name} is not at the {f.end} end its bands say"
    if not _bearing_ok(f.bearing):
        return f"flag bearing {f.bearing!r} is not a finite angle in [-pi, pi)"
    if f.distance is not None and not (math.isfinite(f.distance) and f.distance > 0.0):
        return f"flag distance {f.distance!r} is not a finite distance > 0"
    return None


def circular_mean(angles: Sequence[float], weights: Sequence[float] | None = None) -> float:
    """Weighted mean direction of ``angles`` (rad), in [-pi, pi); NaN for no angles."""
    if not angles:
        return math.nan
    w = [1.0] * len(angles) if weights is None else list(weights)
    s = sum(wi * math.sin(a) for wi, a in zip(w, angles, strict=True))
    c = sum(wi * math.cos(a) for wi, a in zip(w, angles, strict=True))
    if s == 0.0 and c == 0.0:
        return math.nan
    return wrap_angle(math.atan2(s, c))
