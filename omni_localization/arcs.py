"""Vision self-localization by arcs (chapter 5.1.2, Fig. 10-11, eq. 33-34). Pure, no ROS.

Seen from a point P, two landmarks A and B subtend an angle omega; the P that see it lie on a
circle through A and B: one of the two circles C1, C2 of Fig. 10, mirror images across AB.
With the *signed* angle (CCW from the direction of B to the direction of A, which the bearings
give) the circle is unique (:meth:`Arc.circle` picks it; :func:`inscribed_circles` gives both).

The three observation angles (Fig. 11), from the bearings of one image:

- ``alpha_Goal = wrap(b_left - b_right)`` of the nearest goal (Arc 1, through its posts),
- ``beta_Goal  = wrap(b_far_centre - b_left)`` (Arc 2, through the far goal's centre and the
  near goal's left post),
- ``gamma_Goal = wrap(b_right - b_far_centre)`` (Arc 3, through the near right post and the far
  centre).

How the arcs are met (eq. 33): each arc is written as a generalised circle
``k |P|^2 + b . P + c = 0`` (``k = -sin omega``), which stays valid when an angle nears 0 or pi
and the circle becomes a straight line. Any two of the three arcs pass through a common
landmark Q (Arc 1 and 2 through the near left post, 1 and 3 through the near right post, 2 and 3
through the far centre), which is one of their two intersections P_1, P_2. The other is found by
inversion about Q: circles through Q become straight lines, two lines meet in one point by a
2x2 solve, and inverting back gives the intersection; this has no square root to lose precision
in and fails only when the arcs touch at Q (then there is no fix).

Eq. 34: of the intersections of Arc 1 with Arcs 2, 2', 3, 3' the pair ``P^{1,i}, P^{1,j}`` with
the smallest distance is the consistent set; it and any further intersection within
``neighbourhood`` of it (the Arc 2-3 point) are averaged ("averaging over the neighbouring
intersection points"). Using the signs (``use_sign``, the default) only Arcs 2 and 3 of the
measured orientation take part; without, the chapter's search over both circles of each angle
is done. Note: when the three angles come from three bearings of one image they sum to 2 pi and
the three arcs meet in one point exactly (three-point resection), noise or not; they disagree
only for angles measured separately, as in the sensitivity analysis of 5.2.

Heading: once P is known each landmark's field direction minus its bearing is the heading;
:func:`heading_from_bearings` averages them (weighted by distance: a position error turns the
direction to a far landmark least).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from omni_kinematics.geometry import wrap_angle
from omni_localization.sightings import (
    NoFix,
    Point,
    Sightings,
    check_goal,
    circular_mean,
    field_posts,
)
from omni_runtime.field import FieldGeometry

__all__ = [
    "Arc",
    "ArcSolution",
    "Circle",
    "Landmarks",
    "ObservationAngles",
    "arc_fix",
    "heading_from_bearings",
    "inscribed_circles",
    "intersections",
    "locate",
    "observation_angles",
    "second_intersection",
]

_EPS_LINE = 1e-12  # |k| below this: the arc is a straight line
_EPS_DET = 1e-10  # relative determinant below this: the arcs touch, no intersection point


@dataclass(frozen=True)
class Circle:
    """A circle in the field plane, m."""

    cx: float
    cy: float
    r: float


@dataclass(frozen=True)
class Arc:
    """The points P from which ``a`` is seen ``omega`` rad CCW of ``b`` (the arc of Fig. 10)."""

    a: Point
    b: Point
    omega: float
    """Signed inscribed angle, rad; wrapped into [-pi, pi)."""

    def coefficients(self) -> tuple[float, float, float, float]:
        """``(k, bx, by, c)`` of ``k |P|^2 + b . P + c = 0``, the arc's full generalised circle.

        From ``cross(B - P, A - P) cos w - dot(B - P, A - P) sin w = 0``; the equation also holds
        on the complementary arc (angle ``omega - pi``) on the other side of AB.
        """
        (ax, ay), (bx, by) = self.a, self.b
        c, s = math.cos(self.omega), math.sin(self.omega)
        dx, dy = ax - bx, ay - by
        return (-s, -c * dy + s * (ax + bx), c * dx + s * (ay + by),
                c * (bx * ay - by * ax) - s * (ax * bx + ay * by))

    @property
    def circle(self) -> Circle | None:
        """The one of C1, C2 that this signed angle lies on; None when it is a straight line."""
        k, bx, by, c = self.coefficients()
        if abs(k) < _EPS_LINE:
            return None
        cx, cy = -bx / (2.0 * k), -by / (2.0 * k)
        return Circle(cx, cy, math.sqrt(max(0.0, cx * cx + cy * cy - c / k)))

    def angle_at(self, p: Point) -> float:
        """The signed angle under which ``a`` is seen CCW of ``b`` from ``p``, rad."""
        return wrap_angle(math.atan2(self.a[1] - p[1], self.a[0] - p[0])
                          - math.atan2(self.b[1] - p[1], self.b[0] - p[0]))

    def contains(self, p: Point, tol: float = math.pi / 2.0) -> bool:
        """True when ``p`` sees the landmarks under ``omega`` (not its complement omega - pi).

        For a point of the circle the two differ by exactly pi, so a loose ``tol`` separates them.
        """
        return abs(wrap_angle(self.angle_at(p) - self.omega)) < tol


def inscribed_circles(a: Point, b: Point, omega: float) -> tuple[Circle | None, Circle | None]:
    """C1 and C2 of Fig. 10: the two circles through ``a``, ``b`` seeing them under ``|omega|``.

    C1 holds the points that see ``a`` CCW of ``b`` (positive signed angle), C2 the mirror image
    (negative). None for a circle that degenerates into the line AB (``omega`` 0 or pi).
    """
    w = abs(wrap_angle(omega))
    return Arc(a, b, w).circle, Arc(a, b, -w).circle


def second_intersection(q: Point, arc_j: Arc, arc_k: Arc) -> Point | None:
    """The intersection other than ``q`` of two arcs that both pass through ``q`` (eq. 33).

    Inversion about q maps each arc's circle to a line ``k + (2 k q + b) . P'' = 0``; the lines
    meet at P'' and ``P = q + P'' / |P''|^2``. None when the arcs touch at q, or meet only at
    infinity (both straight lines).
    """
    rows = []
    for arc in (arc_j, arc_k):
        k, bx, by, _ = arc.coefficients()
        rows.append((2.0 * k * q[0] + bx, 2.0 * k * q[1] + by, -k))
    (a1, b1, r1), (a2, b2, r2) = rows
    det = a1 * b2 - a2 * b1
    scale = math.hypot(a1, b1) * math.hypot(a2, b2)
    if not math.isfinite(det) or scale == 0.0 or abs(det) < _EPS_DET * scale:
        return None
    ux, uy = (r1 * b2 - r2 * b1) / det, (a1 * r2 - a2 * r1) / det
    n2 = ux * ux + uy * uy
    if not math.isfinite(n2) or n2 < 1e-18:
        return None
    return (q[0] + ux / n2, q[1] + uy / n2)


def intersections(arc_j: Arc, arc_k: Arc) -> list[Point]:
    """``P_1, P_2`` of eq. 33: where the full circles of two arcs meet (0, 1 or 2 points).

    Arcs with a common landmark use :func:`second_intersection`; others the radical line.
    """
    for q in (arc_j.a, arc_j.b):
        if q in (arc_k.a, arc_k.b):
            other = second_intersection(q, arc_j, arc_k)
            return [q] if other is None else [q, other]
    kj, bxj, byj, cj = arc_j.coefficients()
    kk, bxk, byk, ck = arc_k.coefficients()
    if abs(kk) > abs(kj):  # normalise by the larger |k|: the better-conditioned circle
        kj, bxj, byj, cj, kk, bxk, byk, ck = kk, bxk, byk, ck, kj, bxj, byj, cj
    if abs(kj) < _EPS_LINE:  # two straight lines
        det = bxj * byk - bxk * byj
        if abs(det) < _EPS_DET * math.hypot(bxj, byj) * math.hypot(bxk, byk):
            return []
        return [((-cj * byk + ck * byj) / det, (-bxj * ck + bxk * cj) / det)]
    bx, by, c = bxj / kj, byj / kj, cj / kj  # |P|^2 + b.P + c = 0
    # radical line: (b_k - k_k b) . P + (c_k - k_k c) = 0
    lx, ly, lc = bxk - kk * bx, byk - kk * by, ck - kk * c
    cx, cy = -bx / 2.0, -by / 2.0
    r2 = cx * cx + cy * cy - c
    n = math.hypot(lx, ly)
    if n == 0.0 or r2 < 0.0:
        return []
    dist = (lx * cx + ly * cy + lc) / n  # signed distance of the centre from the line
    h2 = r2 - dist * dist
    if h2 < 0.0:
        return []
    fx, fy = cx - dist * lx / n, cy - dist * ly / n
    h = math.sqrt(h2)
    tx, ty = -ly / n, lx / n
    if h == 0.0:
        return [(fx, fy)]
    return [(fx + h * tx, fy + h * ty), (fx - h * tx, fy - h * ty)]


@dataclass(frozen=True)
class ObservationAngles:
    """alpha_Goal, beta_Goal, gamma_Goal of one image (rad), and which goal is the near one."""

    near: str
    alpha: float
    beta: float
    gamma: float


@dataclass(frozen=True)
class Landmarks:
    """Field positions of the three points the arcs pass through, m."""

    near_left: Point
    near_right: Point
    far_centre: Point


@dataclass(frozen=True)
class ArcSolution:
    """The arc method's position (and heading, once computed) with its consistent set."""

    x: float
    y: float
    spread: float
    """Largest distance of an averaged intersection point from (x, y), m."""
    points: tuple[Point, ...]
    """The averaged intersection points."""
    theta: float = math.nan
    angles: ObservationAngles | None = None
    behind: bool = False
    """The robot was found behind the near goal's line (left and right posts swapped)."""


def observation_angles(sightings: Sightings, *, near: str | None = None
                       ) -> ObservationAngles | NoFix:
    """alpha, beta, gamma of 5.1.2 from the two goals' bearings.

    The near goal is ``near`` or else the goal subtending the larger angle alpha, a first guess
    of the chapter's "nearest goal" (wrong near the corners; :func:`arc_fix` corrects it). Both
    goals must be seen and not occluded; impossible sightings give a NoFix marked ``garbage``.
    """
    goals = {g: sightings.goal(g) for g in ("yellow", "blue")}
    for g in goals.values():
        if g is not None and (why := check_goal(g)) is not None:
            return NoFix(why, garbage=True)
    yellow, blue = goals["yellow"], goals["blue"]
    if yellow is None or blue is None:
        return NoFix("both goals are needed, unoccluded, for the arcs")
    a_y, a_b = wrap_angle(yellow.left - yellow.right), wrap_angle(blue.left - blue.right)
    if near is None:
        near = "blue" if a_b >= a_y else "yellow"
    n, f = (blue, yellow) if near == "blue" else (yellow, blue)
    return ObservationAngles(near, wrap_angle(n.left - n.right), wrap_angle(f.centre - n.left),
                             wrap_angle(n.right - f.centre))


def locate(angles: ObservationAngles, marks: Landmarks, *, use_sign: bool = True,
           neighbourhood: float = 0.05, max_spread: float = 0.5) -> ArcSolution | NoFix:
    """The position from the three arcs: intersections (eq. 33), consistent set (eq. 34), mean.

    ``neighbourhood`` (m): a further intersection this close to the consistent pair joins the
    average. ``max_spread`` (m): a consistent pair farther apart than this is no fix.
    """
    vals = (angles.alpha, angles.beta, angles.gamma)
    if not all(math.isfinite(v) for v in vals):
        return NoFix("non-finite observation angle", garbage=True)
    L, R, C = marks.near_left, marks.near_right, marks.far_centre
    arc1 = Arc(L, R, angles.alpha)
    if use_sign:
        arcs2, arcs3 = [Arc(C, L, angles.beta)], [Arc(R, C, angles.gamma)]
    else:  # the chapter's search: both circles, 2 and 2', 3 and 3'
        b, g = abs(wrap_angle(angles.beta)), abs(wrap_angle(angles.gamma))
        arcs2, arcs3 = [Arc(C, L, b), Arc(C, L, -b)], [Arc(R, C, g), Arc(R, C, -g)]
    cand2 = [(a2, p) for a2 in arcs2 if (p := second_intersection(L, arc1, a2)) is not None]
    cand3 = [(a3, p) for a3 in arcs3 if (p := second_intersection(R, arc1, a3)) is not None]
    best: tuple[float, Arc, Point, Arc, Point] | None = None
    for a2, p2 in cand2:
        for a3, p3 in cand3:
            d = math.dist(p2, p3)
            if best is None or d < best[0]:
                best = (d, a2, p2, a3, p3)
    if best is None:
        return NoFix("the arcs do not intersect (degenerate configuration)")
    d_min, a2, p2, a3, p3 = best
    if d_min > max_spread:
        return NoFix(f"the arcs do not meet: nearest intersections {d_min:.2f} m apart")
    points = [p2, p3]
    mid = ((p2[0] + p3[0]) / 2.0, (p2[1] + p3[1]) / 2.0)
    p23 = second_intersection(C, a2, a3)
    if p23 is not None and math.dist(p23, mid) <= max(neighbourhood, d_min):
        points.append(p23)
    x = sum(p[0] for p in points) / len(points)
    y = sum(p[1] for p in points) / len(points)
    if not (math.isfinite(x) and math.isfinite(y)):
        return NoFix("the arcs meet at infinity (degenerate configuration)")
    if not all(arc.contains((x, y)) for arc in (arc1, a2, a3)):
        return NoFix("the arcs meet on the complementary side (inconsistent angles)")
    spread = max(math.dist(p, (x, y)) for p in points)
    return ArcSolution(x, y, spread, tuple(points), angles=angles)


def heading_from_bearings(position: Point, landmarks: Sequence[tuple[Point, float]]) -> float:
    """The heading that makes each landmark's bearing fit, seen from ``position`` (rad).

    ``landmarks``: (field point, bearing in base_link). Mean direction of
    ``atan2(point - position) - bearing``, weighted by distance; NaN without landmarks.
    """
    angles, weights = [], []
    for (lx, ly), b in landmarks:
        d = math.hypot(lx - position[0], ly - position[1])
        if d > 1e-9 and math.isfinite(b):
            angles.append(math.atan2(ly - position[1], lx - position[0]) - b)
            weights.append(d)
    return circular_mean(angles, weights)


def _goal_landmarks(sightings: Sightings, geometry: FieldGeometry, behind: str | None
                    ) -> list[tuple[Point, float]]:
    marks: list[tuple[Point, float]] = []
    for g in sightings.goals:
        if g.occluded or check_goal(g) is not None:
            continue
        left, right = field_posts(g.goal, geometry, behind=g.goal == behind)
        marks += [(left, g.left), (right, g.right), (geometry.goal_centre(g.goal), g.centre)]
    return marks


def _nearer_goal(x: float) -> str:
    return "blue" if x >= 0.0 else "yellow"


def arc_fix(sightings: Sightings, geometry: FieldGeometry, *, behind: bool = False,
            near: str | None = None, use_sign: bool = True, neighbourhood: float = 0.05,
            max_spread: float = 0.5, located: dict[Any, ArcSolution | NoFix] | None = None
            ) -> ArcSolution | NoFix:
    """Position and heading of the robot from the goals of one image (5.1.2).

    The near goal is ``near`` or else the nearest goal to the fix, found self-consistently: a
    first fix with the goal subtending the larger angle, and, when that fix lies nearer the
    other goal, a second one with that goal as the near one (near a corner the goal seen under
    the larger angle is the far one, and its arcs are several times more sensitive there).

    The posts are taken as seen from the field, or, with ``behind`` (the caller's memory puts
    the robot behind the near goal's line, in the margin), as seen from behind, where left and
    right swap. Three bearings cannot tell the two cases apart; a fix on the wrong side of the
    line for its assignment is refused.

    ``located``: a dict the caller keeps across calls to remember :func:`locate`'s results by
    its inputs (:func:`~omni_localization.sensitivity.fix_covariance`: a far goal's post
    bearings leave the three angles, so the position, as they were).
    """
    first = _arc_fix(sightings, geometry, behind, near, use_sign, neighbourhood, max_spread,
                     located)
    if near is not None or not isinstance(first, ArcSolution) or first.angles is None:
        return first
    nearest = _nearer_goal(first.x)
    if nearest == first.angles.near:
        return first
    second = _arc_fix(sightings, geometry, behind, nearest, use_sign, neighbourhood, max_spread,
                      located)
    if isinstance(second, ArcSolution) and _nearer_goal(second.x) == nearest:
        return second
    return first


def _arc_fix(sightings: Sightings, geometry: FieldGeometry, behind: bool, near: str | None,
             use_sign: bool, neighbourhood: float, max_spread: float,
             located: dict[Any, ArcSolution | NoFix] | None) -> ArcSolution | NoFix:
    angles = observation_angles(sightings, near=near)
    if isinstance(angles, NoFix):
        return angles
    far = "yellow" if angles.near == "blue" else "blue"
    sign = 1.0 if angles.near == "blue" else -1.0  # +1: the near goal line is at +x
    left, right = field_posts(angles.near, geometry, behind=behind)
    marks = Landmarks(left, right, geometry.goal_centre(far))
    key = (angles, marks, use_sign, neighbourhood, max_spread)
    sol = None if located is None else located.get(key)
    if sol is None:
        sol = locate(angles, marks, use_sign=use_sign, neighbourhood=neighbourhood,
                     max_spread=max_spread)
        if located is not None:
            located[key] = sol
    if isinstance(sol, NoFix):
        return sol
    if (sign * (sol.x - sign * geometry.half_length) > 0.0) != behind:
        return NoFix("the arcs put the robot on the other side of the near goal's line")
    theta = heading_from_bearings(
        (sol.x, sol.y), _goal_landmarks(sightings, geometry, angles.near if behind else None))
    if not math.isfinite(theta):
        return NoFix("no heading from the bearings")
    return ArcSolution(sol.x, sol.y, sol.spread, sol.points, theta, angles, behind)
