"""Noise models of the localization (pure, no ROS).

- :class:`AwgnNoise`: the chapter's 2-D additive white Gaussian noise on a self-localization
  output (5.5, eq. 42-43), with ``sigma_x``, ``sigma_y`` (and a heading sigma for the filter);
  the fusion takes its covariance as the base measurement noise of a vision fix.
- :class:`AngularNoise`: noise on what vision measures, for tests and benches: independent
  Gaussian noise on every bearing, and on the elevation of a flag's base, which the mirror's
  ground-distance map (``d = h / tan(-elevation)``, eq. 32's linear map) turns into a distance
  error ``sigma_d = (h^2 + d^2) / h * sigma_elevation``. The chapter states no figure for the
  angular noise; :data:`DEFAULT_SIGMA_BEARING` (0.5 deg) is this project's assumption, one
  sample of the renderer's 0.5 deg bearing grid.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_localization.sightings import FlagSighting, GoalSighting, Sightings

__all__ = ["DEFAULT_SIGMA_BEARING", "AngularNoise", "AwgnNoise"]

DEFAULT_SIGMA_BEARING = math.radians(0.5)
"""Assumed standard deviation of a bearing measured by vision, rad."""


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} = {value!r}: a finite number > 0 is needed")
    return float(value)


@dataclass(frozen=True)
class AwgnNoise:
    """Eq. 42-43: ``n_g(x, y) = exp(-(x^2/2sx^2 + y^2/2sy^2)) / (2 pi sx sy)``."""

    sigma_x: float = 0.05
    """m."""
    sigma_y: float = 0.05
    """m."""
    sigma_theta: float = 0.03
    """Heading noise (not in the chapter, which fuses positions only), rad."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _positive(f"AwgnNoise.{f.name}",
                                                       getattr(self, f.name)))

    def density(self, dx: float, dy: float) -> float:
        """Eq. 42: the noise density at offset (dx, dy), 1/m^2."""
        sx, sy = self.sigma_x, self.sigma_y
        return math.exp(-(dx * dx / (2 * sx * sx) + dy * dy / (2 * sy * sy))) / (
            2.0 * math.pi * sx * sy)

    def likelihood(self, x: float, y: float, x0: float, y0: float) -> float:
        """Eq. 43: the probability density of the robot being at (x, y) given a fix (x0, y0)."""
        return self.density(x - x0, y - y0)

    def covariance(self) -> np.ndarray:
        """diag(sigma_x^2, sigma_y^2, sigma_theta^2)."""
        return np.diag([self.sigma_x ** 2, self.sigma_y ** 2, self.sigma_theta ** 2])

    def sample(self, rng: np.random.Generator, x0: float, y0: float) -> tuple[float, float]:
        """A noisy position ``(x0, y0) + n_g``."""
        return (x0 + float(rng.normal(0.0, self.sigma_x)),
                y0 + float(rng.normal(0.0, self.sigma_y)))


@dataclass(frozen=True)
class AngularNoise:
    """Gaussian noise on vision's angles: bearings, and flag elevations (distances)."""

    sigma_bearing: float = DEFAULT_SIGMA_BEARING
    """rad."""
    sigma_elevation: float = DEFAULT_SIGMA_BEARING
    """rad; turns into the flag distance error."""
    focus_height: float = 0.65
    """Height of the mirror's viewpoint above the carpet, m (omni_vision.mirror default)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _positive(f"AngularNoise.{f.name}",
                                                       getattr(self, f.name)))

    def distance_sigma(self, distance: float) -> float:
        """Standard deviation of a ground distance from the elevation noise, m."""
        h = self.focus_height
        return (h * h + distance * distance) / h * self.sigma_elevation

    def _distance(self, d: float, rng: np.random.Generator) -> float:
        h = self.focus_height
        elev = math.atan2(h, d) + float(rng.normal(0.0, self.sigma_elevation))
        return h / math.tan(elev) if 0.0 < elev < math.pi / 2 else math.inf

    def apply(self, sightings: Sightings, rng: np.random.Generator) -> Sightings:
        """Noisy copies: every bearing and flag distance perturbed; posts relabelled by bearing.

        As vision names the post with the larger bearing "left", a noise large enough to swap
        the posts' order swaps their labels.
        """
        s = self.sigma_bearing
        goals = []
        for g in sightings.goals:
            a, b, c = (wrap_angle(v + float(rng.normal(0.0, s))) for v in (g.left, g.right,
                                                                           g.centre))
            left, right = (a, b) if wrap_angle(a - b) > 0.0 else (b, a)
            goals.append(GoalSighting(g.goal, left, right, c, g.distance, g.occluded,
                                      g.confidence))
        flags = []
        for f in sightings.flags:
            d = None if f.distance is None else self._distance(f.distance, rng)
            flags.append(FlagSighting(f.name, wrap_angle(f.bearing + float(rng.normal(0.0, s))),
                                      d if d is None or math.isfinite(d) else None, f.confidence))
        return Sightings(tuple(goals), tuple(flags))
