"""Vision self-localization of one image: arcs, or the corner flag inside the ring (5.1-5.3).

:class:`VisionLocalizer` keeps the one piece of state the chapter's procedure has, the
hysteresis of Fig. 13: with the remembered pose within ``flag_inner`` of a corner flag it
changes to the flag (eq. 38), and back to the arcs only beyond ``flag_outer``. While the flag is
in use but not seen (or seen without a distance) it falls back to the arcs. Every fix carries a
covariance: for the arcs from the bearing noise through the numerical sensitivity at that very
place (5.2, :func:`sensitivity.fix_covariance`), for the flag from the distance and direction
noise. A fix outside the field plus the margin is impossible and refused (``garbage``).

Why the ring is 3 m (not the small ring Fig. 13 suggests): the three arc landmarks (the near
goal's posts, the far goal's centre) lie on one circle, centre (+-0.05, 0), radius 6.05 m; on it
the three arcs coincide and the position is undetermined (the "danger circle" of three-point
resection). Inside the field it runs from the touch line at |x| = 4.6 m to the near posts, i.e.
through each corner region, which is the weakness of Fig. 12. A 3 m ring around each flag
covers it but for the last few decimetres beside the posts; with the assumed 0.5 deg noise the
flag's error at 3 m (about 0.15 m, mostly the distance) is still far below the arcs' there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from omni_localization.arcs import arc_fix
from omni_localization.flags import flag_fix, flag_possible, nearest_flag_distance
from omni_localization.hysteresis import Hysteresis
from omni_localization.noise import DEFAULT_SIGMA_BEARING, AngularNoise
from omni_localization.sensitivity import fix_covariance
from omni_localization.sightings import (
    Fix,
    NoFix,
    Point,
    Pose,
    Sightings,
    check_flag,
    check_goal,
    sightings_at,
)
from omni_runtime.field import FieldGeometry

__all__ = ["ErrorStats", "LocalizerConfig", "VisionLocalizer", "vision_error"]


@dataclass(frozen=True)
class LocalizerConfig:
    """Settings of :class:`VisionLocalizer` (SI units, rad)."""

    sigma_bearing: float = DEFAULT_SIGMA_BEARING
    """Standard deviation of a bearing from vision, rad."""
    sigma_elevation: float = DEFAULT_SIGMA_BEARING
    """Standard deviation of an elevation (gives the flag distance noise), rad."""
    focus_height: float = 0.65
    """Mirror viewpoint height, m (for the flag distance noise)."""
    use_flags: bool = True
    """Use the corner flags inside the ring (5.3); False: arcs everywhere."""
    flag_inner: float = 3.0
    """Radius around a corner flag inside which the flag is used, m (see module docstring)."""
    flag_outer: float = 3.5
    """Radius beyond which the arcs are used again, m."""
    use_sign: bool = True
    """Pick each arc's circle by the angle's sign; False: the chapter's search (eq. 34)."""
    neighbourhood: float = 0.05
    """Intersections this close to the consistent pair join the average, m."""
    max_spread: float = 0.5
    """Consistent pairs farther apart are no fix, m."""
    margin: float | None = None
    """A fix farther outside the lines is impossible, m; None: the field's carpet margin."""

    def __post_init__(self) -> None:
        for name in ("sigma_bearing", "sigma_elevation", "focus_height", "neighbourhood",
                     "max_spread"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"LocalizerConfig.{name} = {v!r}: a finite number > 0 is needed")
        if not 0.0 <= self.flag_inner < self.flag_outer:
            raise ValueError(f"LocalizerConfig: flag_inner {self.flag_inner} must be >= 0 and "
                             f"less than flag_outer {self.flag_outer}")


class VisionLocalizer:
    """One image -> a :class:`Fix` or a :class:`NoFix` (see module docstring)."""

    def __init__(self, geometry: FieldGeometry, config: LocalizerConfig | None = None) -> None:
        self.geometry = geometry
        self.config = config or LocalizerConfig()
        c = self.config
        self.ring = Hysteresis(c.flag_inner, c.flag_outer)
        self._noise = AngularNoise(c.sigma_bearing, c.sigma_elevation, c.focus_height)
        self._margin = geometry.margin if c.margin is None else c.margin

    @property
    def flag_mode(self) -> bool:
        """True while the flags are in use (inside the ring, with hysteresis)."""
        return self.config.use_flags and self.ring.active

    def screen(self, sightings: Sightings, memory: Pose) -> tuple[Sightings, list[str]]:
        """The possible sightings, and why each impossible one was dropped.

        Dropped: goals failing :func:`~omni_localization.sightings.check_goal`, flags failing
        :func:`~omni_localization.sightings.check_flag` and flags where none can be
        (:func:`~omni_localization.flags.flag_possible` with the remembered heading).
        """
        refused: list[str] = []
        goals = []
        for g in sightings.goals:
            why = check_goal(g)
            if why is None:
                goals.append(g)
            else:
                refused.append(why)
        flags = []
        for f in sightings.flags:
            why = check_flag(f)
            if why is None and math.isfinite(memory[2]) and not flag_possible(
                    f, memory[2], self.geometry, self._margin):
                why = (f"flag {f.name or 'UNKNOWN'} at {f.distance:.2f} m, bearing "
                       f"{f.bearing:.3f} rad: no corner flag can be there")
            if why is None:
                flags.append(f)
            else:
                refused.append(why)
        return Sightings(tuple(goals), tuple(flags)), refused

    def fix(self, sightings: Sightings, memory: Pose) -> Fix | NoFix:
        """The pose of this image; ``memory`` is the current estimate (quadrant, ring, side)."""
        c, g = self.config, self.geometry
        if c.use_flags and math.isfinite(memory[0]) and math.isfinite(memory[1]):
            self.ring.update(nearest_flag_distance(memory[0], memory[1], g))
        if self.flag_mode:
            ff = flag_fix(sightings, memory, g, sigma_bearing=c.sigma_bearing,
                          distance_sigma=self._noise.distance_sigma, margin=self._margin)
            if isinstance(ff, Fix) or ff.garbage:
                return ff
        behind = abs(memory[0]) > g.half_length if math.isfinite(memory[0]) else False
        sol = arc_fix(sightings, g, behind=behind, use_sign=c.use_sign,
                      neighbourhood=c.neighbourhood, max_spread=c.max_spread)
        if isinstance(sol, NoFix):
            return sol
        if not g.inside(sol.x, sol.y, self._margin):
            return NoFix(f"the arcs put the robot at ({sol.x:.2f}, {sol.y:.2f}), outside the "
                         "field", garbage=True)
        cov = fix_covariance(sightings, g, c.sigma_bearing, behind=behind,
                             near=sol.angles.near if sol.angles else None)
        if cov is None or not np.all(np.isfinite(cov)):
            cov = np.diag([100.0, 100.0, 1.0])  # a degenerate place: next to no information
        return Fix(sol.x, sol.y, sol.theta, cov, method="arcs", spread=sol.spread,
                   detail=f"near goal {sol.angles.near if sol.angles else '?'}")


@dataclass(frozen=True)
class ErrorStats:
    """Monte-Carlo accuracy of the vision fix at some points (see :func:`vision_error`)."""

    rms: np.ndarray
    """RMS position error per point over the draws that gave a fix, m (NaN: none did)."""
    no_fix: np.ndarray
    """Share of the draws per point that gave no fix."""
    flag_share: np.ndarray
    """Share of the fixes per point that came from a flag."""


def vision_error(geometry: FieldGeometry, points: Sequence[Point], noise: AngularNoise,
                 config: LocalizerConfig, *, draws: int, rng: np.random.Generator,
                 memory_heading_sigma: float = math.radians(2.0)) -> ErrorStats:
    """Vision-only error of :class:`VisionLocalizer` under ``noise``, per field point.

    Each draw: a random heading, the ideal sightings (:func:`sightings_at`) made noisy by
    ``noise``, a fresh localizer (its ring entered from outside) and as memory the true pose with
    the heading off by ``memory_heading_sigma`` (odometry's heading is good; the position is not
    taken from memory but for the quadrant and the ring).
    """
    rms = np.full(len(points), np.nan)
    no_fix = np.zeros(len(points))
    flag_share = np.zeros(len(points))
    for i, (x, y) in enumerate(points):
        sq, flags = [], 0
        for _ in range(draws):
            th = float(rng.uniform(-math.pi, math.pi))
            seen = noise.apply(sightings_at((x, y, th), geometry), rng)
            memory = (x, y, th + float(rng.normal(0.0, memory_heading_sigma)))
            loc = VisionLocalizer(geometry, config)
            f = loc.fix(loc.screen(seen, memory)[0], memory)
            if isinstance(f, Fix):
                sq.append((f.x - x) ** 2 + (f.y - y) ** 2)
                flags += f.method == "flag"
        no_fix[i] = 1.0 - len(sq) / draws
        if sq:
            rms[i] = math.sqrt(sum(sq) / len(sq))
            flag_share[i] = flags / len(sq)
    return ErrorStats(rms, no_fix, flag_share)
