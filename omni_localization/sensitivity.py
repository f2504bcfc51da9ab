"""Sensitivity of the arc method to angular noise (chapter 5.2, eq. 35-37, Fig. 12). Pure, no ROS.

For a position P = (x, y) = f(alpha, beta, gamma) the partial derivatives are taken numerically
(central differences, each angle perturbed alone as in eq. 36, through :func:`arcs.locate`, so
the chapter's consistent-set averaging is part of the map). From them:

- the relative sensitivity of eq. 37, ``S_{a_j}^{p_i} = (a_j / p_i) dp_i/da_j`` for the
  coordinates p = (x, y) and angles a = (alpha, beta, gamma); it is undefined (NaN) where a
  coordinate is 0, as the definition divides by it;
- the absolute position error per radian of angle noise, ``sqrt(sum_ij (dp_i/da_j)^2)`` m/rad:
  with independent noise of sigma rad on each angle the RMS position error is sigma times it.
  This is the figure drawn as the map of Fig. 12 (``bench/bench_localization.py``).

:func:`fix_covariance` gives the covariance of a whole fix (x, y, theta) for independent noise
on the six goal bearings of an image (the noise vision really has), by the same numerical
Jacobian through :func:`arcs.arc_fix`; the fusion uses it as the per-position measurement noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_localization.arcs import (
    ArcSolution,
    Landmarks,
    ObservationAngles,
    arc_fix,
    locate,
    observation_angles,
)
from omni_localization.sightings import GoalSighting, NoFix, Sightings, field_posts, sightings_at
from omni_runtime.field import FieldGeometry

__all__ = [
    "SensitivityMap",
    "angle_jacobian",
    "error_per_radian",
    "fix_covariance",
    "relative_sensitivity",
    "sensitivity_map",
]


def _landmarks(angles: ObservationAngles, geometry: FieldGeometry) -> Landmarks:
    far = "yellow" if angles.near == "blue" else "blue"
    left, right = field_posts(angles.near, geometry)
    return Landmarks(left, right, geometry.goal_centre(far))


def angle_jacobian(x: float, y: float, geometry: FieldGeometry, *, h: float = 1e-6
                   ) -> tuple[np.ndarray, ObservationAngles] | None:
    """``d(x, y)/d(alpha, beta, gamma)`` (2x3, m/rad) at (x, y), and the angles there.

    None where the arc method has no fix for a perturbed angle (a degenerate place).
    """
    angles = observation_angles(sightings_at((x, y, 0.0), geometry, flags=False),
                                near="blue" if x >= 0.0 else "yellow")  # as arc_fix chooses
    if isinstance(angles, NoFix):
        return None
    marks = _landmarks(angles, geometry)
    J = np.empty((2, 3))
    base = (angles.alpha, angles.beta, angles.gamma)
    for j in range(3):
        cols = []
        for step in (h, -h):
            vals = list(base)
            vals[j] += step
            sol = locate(ObservationAngles(angles.near, *vals), marks)
            if isinstance(sol, NoFix):
                return None
            cols.append((sol.x, sol.y))
        J[:, j] = [(cols[0][0] - cols[1][0]) / (2 * h), (cols[0][1] - cols[1][1]) / (2 * h)]
    return J, angles


def relative_sensitivity(x: float, y: float, J: np.ndarray, angles: ObservationAngles
                         ) -> np.ndarray:
    """Eq. 37: ``S[i, j] = (a_j / p_i) dp_i/da_j`` (2x3, dimensionless); NaN where p_i = 0."""
    a = np.array([angles.alpha, angles.beta, angles.gamma])
    p = np.array([x, y])
    with np.errstate(divide="ignore", invalid="ignore"):
        S = J * a[None, :] / p[:, None]
    S[np.abs(p) < 1e-12, :] = np.nan
    return S


def error_per_radian(J: np.ndarray) -> float:
    """RMS position error per radian of independent noise on each angle, m/rad."""
    return float(np.sqrt(np.sum(J * J)))


@dataclass(frozen=True)
class SensitivityMap:
    """The sensitivity over a grid: ``error[i, j]`` and ``S[i, j]`` at ``(xs[j], ys[i])``."""

    xs: np.ndarray
    ys: np.ndarray
    error: np.ndarray
    """Position error per radian of angle noise (m/rad); NaN where there is no fix."""
    S: np.ndarray
    """Relative sensitivities of eq. 37, shape (len(ys), len(xs), 2, 3)."""

    def max_relative(self) -> np.ndarray:
        """The largest |S| over coordinates and angles at each grid point (NaN-aware)."""
        flat = np.abs(self.S).reshape(*self.S.shape[:2], 6)
        out = np.full(self.S.shape[:2], np.nan)
        ok = ~np.all(np.isnan(flat), axis=2)
        out[ok] = np.nanmax(flat[ok], axis=1)
        return out


def sensitivity_map(geometry: FieldGeometry, xs: Sequence[float] | np.ndarray,
                    ys: Sequence[float] | np.ndarray, *,
                    h: float = 1e-6) -> SensitivityMap:
    """Eq. 35-37 over the grid ``xs`` x ``ys`` (field frame, m)."""
    X, Y = np.asarray(xs, float), np.asarray(ys, float)
    err = np.full((len(Y), len(X)), np.nan)
    S = np.full((len(Y), len(X), 2, 3), np.nan)
    for i, y in enumerate(Y):
        for j, x in enumerate(X):
            res = angle_jacobian(float(x), float(y), geometry, h=h)
            if res is None:
                continue
            J, angles = res
            err[i, j] = error_per_radian(J)
            S[i, j] = relative_sensitivity(float(x), float(y), J, angles)
    return SensitivityMap(X, Y, err, S)


def fix_covariance(sightings: Sightings, geometry: FieldGeometry, sigma_bearing: float, *,
                   behind: bool = False, near: str | None = None, h: float = 1e-5
                   ) -> np.ndarray | None:
    """Covariance (3x3, x/y/theta) of :func:`arcs.arc_fix` for iid bearing noise ``sigma_bearing``.

    Linearised: ``sigma^2 J J^T`` with J the numerical Jacobian of the fix with respect to the
    six bearings (left, right, centre of both goals), with the near goal ``near`` (the one the
    fix used) held. None where a perturbed fix fails.

    J is taken by forward differences (step ``h``): seven fixes, the unperturbed one and one per
    bearing, where central differences took twelve. This runs for every arcs fix (30 a second
    in every robot): 0.54 -> 0.30 ms a fix. The truncation error, of the order of ``h`` times
    the fix's curvature, stayed under 4e-5 of the covariance's largest entry against central
    differences (300 random poses), far below what a covariance needs.
    """
    cols = []
    located: dict[Any, Any] = {}
    base = arc_fix(sightings, geometry, behind=behind, near=near, located=located)
    if not isinstance(base, ArcSolution):
        return None
    for gi, g in enumerate(sightings.goals):
        for which in range(3):
            b = [g.left, g.right, g.centre]
            b[which] += h
            goals = list(sightings.goals)
            goals[gi] = GoalSighting(g.goal, b[0], b[1], b[2], g.distance, g.occluded,
                                     g.confidence)
            sol = arc_fix(Sightings(tuple(goals), sightings.flags), geometry, behind=behind,
                          near=near, located=located)
            if not isinstance(sol, ArcSolution):
                return None
            cols.append([(sol.x - base.x) / h, (sol.y - base.y) / h,
                         wrap_angle(sol.theta - base.theta) / h])
    if not cols:
        return None
    J = np.array(cols).T
    return sigma_bearing * sigma_bearing * (J @ J.T)
