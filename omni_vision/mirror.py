"""The omni-camera's hyperbolic mirror model (chapter 5.1.1, eq. 31-32), shared by the simulator's
renderer (``sim_bridge.camera``) and by vision. Pure numpy, no ROS.

Conventions (the contract between the renderer and vision)
-----------------------------------------------------------
- **Viewpoint**: the mirror's inner focus, on the robot's vertical axis at ``focus_height`` above
  the carpet. Every angle below is seen from there.
- **bearing**: the direction of a point in the robot's ``base_link`` frame, counter-clockwise from
  +x (the robot's front), in [-pi, pi) (normalised by ``omni_kinematics.geometry.wrap_angle``).
- **elevation**: ``atan2(z - focus_height, ground_distance)`` with ``ground_distance`` the
  horizontal distance from the robot's axis; negative below the horizon, 0 at the horizon.
- **pixel** ``(u, v)``: ``u`` to the right (column), ``v`` down (row), pixel centres at integer
  coordinates, origin at the top-left pixel's centre. The image is the view from above:
  ``u = cx + r cos(bearing)``, ``v = cy - r sin(bearing)``, so the robot's front (+x) is to the
  right of the image centre and its left (+y) is up.
- **radius** ``r`` (px from ``(cx, cy)``) is linear in the elevation, as the chapter states
  ("a linear mapping between the angle of elevation phi and the radial distance rho")::

      r = r_min + k (elevation - min_elevation)
      k = (r_max - r_min) / (max_elevation - min_elevation)

  The mirror images elevations in [min_elevation, max_elevation], i.e. radii in [r_min, r_max].
  Inside ``r_min`` the mirror shows the robot itself and the camera (the renderer masks that disc);
  outside ``r_max`` there is no mirror. The functions extrapolate the linear map beyond the
  annulus; :meth:`MirrorModel.visible` and :meth:`MirrorModel.in_mirror` say whether a point or a
  pixel is really imaged.
- **ground distance of a pixel**: ``focus_height / tan(-elevation)`` for elevation < 0; ``inf`` at
  and above the horizon (``math.inf`` / ``np.inf``, never None, so arrays stay float); ``0.0`` for
  the extrapolated elevations <= -pi/2 (the image centre).

What is taken from eq. 32
-------------------------
Eq. 32, ``x^2/233.3 - y^2/1135.7 = -6.25`` (mm^2; eq. 31 scaled down by 2.5 in length), is the
hyperbola ``y^2/a^2 - x^2/b^2 = 1`` with ``a^2 = 1135.7 * 6.25`` and ``b^2 = 233.3 * 6.25`` mm^2:
``a = 84.25`` mm, ``b = 38.19`` mm, ``c = sqrt(a^2 + b^2) = 92.50`` mm. The mirror is the sheet
``y = +a sqrt(1 + x^2 / b^2)`` (convex side down); a ray aimed at its focus F1 = (0, +c) is
reflected into the other focus F2 = (0, -c), where the camera's pinhole sits. Hence:

- the single effective viewpoint is F1, at ``focus_height`` (0.65 m by default, on a 0.6-0.7 m
  robot), and the camera looks up from ``2c = 0.185 m`` below it (:attr:`camera_below_focus`);
- a ray through F1 meets the mirror only below the asymptote's elevation ``atan(a / b) = 65.6
  deg``: ``max_elevation`` must stay below it;
- the rim needed for ``max_elevation`` follows (:meth:`mirror_point`): 21.1 mm for the default
  +10 deg (a 42 mm mirror: the "compact mirror" of the chapter); the camera then needs a half
  field of view of 6.4 deg (:meth:`camera_angle`);
- the image centre is the mirror's vertex, the view straight down (elevation -90 deg). The default
  ``r_min`` keeps that: the linear map passes through r = 0 at -90 deg.

Departures, documented
----------------------
- The exact projection of this mirror through a pinhole at F2 is not linear in the elevation: with
  the defaults it lies up to 13.7 px (of 117.5) inside the linear map, at -28 deg
  (:meth:`exact_radius` computes it). The model uses the linear map, as the chapter does (it is
  the property the mirror was chosen for, and what vision relies on: "angles are preserved").
  Bearings are exact in both.
- "An image with a diameter of 3.5 m on the field" cannot bound the view: a ground disc of 1.75 m
  radius seen from 0.65 m ends at -20 deg, below every goal more than 2.5 m away, while 5.1.2
  measures goals from everywhere on the field. The model looks up to +10 deg instead (the 1 m top
  of a goal or flag is in view from 2 m on, and at 15 m needs only +1.3 deg). The 3.5 m disc is the
  near region where ground distances are usable: with the defaults it fills the radii up to
  82 px (:meth:`ground_distance_to_radius` of 1.75 m).
- ``min_elevation`` (-75 deg by default: ground 0.17 m from the axis, under the robot's own body)
  is not in the chapter; it bounds the masked centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypeAlias

import numpy as np

from omni_kinematics.geometry import wrap_angle

__all__ = [
    "EQ32_A_MM",
    "EQ32_B_MM",
    "EQ32_C_MM",
    "ArrayLike",
    "MirrorModel",
]

ArrayLike: TypeAlias = "np.ndarray | float"
"""A numpy array or a float; the ``*_array`` methods broadcast their arguments."""

EQ32_A_MM = math.sqrt(1135.7 * 6.25)
"""Eq. 32 hyperbola: semi-axis along the mirror's axis, mm (84.25)."""
EQ32_B_MM = math.sqrt(233.3 * 6.25)
"""Eq. 32 hyperbola: conjugate semi-axis, mm (38.19)."""
EQ32_C_MM = math.sqrt(EQ32_A_MM ** 2 + EQ32_B_MM ** 2)
"""Eq. 32 hyperbola: distance of each focus from its centre, mm (92.50)."""

_HALF_PI = math.pi / 2.0
_ASYMPTOTE = math.atan(EQ32_A_MM / EQ32_B_MM)


def _fail(name: str, value: object, needed: str) -> ValueError:
    return ValueError(f"MirrorModel.{name} = {value!r}: {needed}")


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise _fail(name, value, "a finite number is needed")
    return float(value)


@dataclass(frozen=True)
class MirrorModel:
    """Linear elevation-to-radius model of the omni-camera (eq. 31-32; conventions: module doc).

    ``cx``, ``cy``, ``r_min``, ``r_max`` left as None are derived: the image centre
    ``((width - 1) / 2, (height - 1) / 2)``; ``r_max`` 2 px inside the nearest image border;
    ``r_min`` such that the linear map passes through r = 0 at elevation -90 deg (the mirror's
    vertex). Out-of-range or non-finite values raise ValueError naming the field.
    """

    width: int = 240
    """Image width, px (>= 16); 240 x 240 keeps rendering under 2 ms and vision near 300/s."""
    height: int = 240
    """Image height, px (>= 16)."""
    focus_height: float = 0.65
    """Height of the mirror's focus (the viewpoint) above the carpet, m; in (0, 5]."""
    min_elevation: float = math.radians(-75.0)
    """Lowest elevation the mirror images (at r_min), rad; in (-pi/2, max_elevation)."""
    max_elevation: float = math.radians(10.0)
    """Highest elevation the mirror images (at r_max), rad; below the asymptote atan(a/b)."""
    cx: float | None = None
    """Image column of the mirror's axis, px; None: (width - 1) / 2."""
    cy: float | None = None
    """Image row of the mirror's axis, px; None: (height - 1) / 2."""
    r_max: float | None = None
    """Image radius of max_elevation, px; None: 2 px inside the nearest border."""
    r_min: float | None = None
    """Image radius of min_elevation, px, in [0, r_max); None: linear map through 0 at -90 deg."""

    u0: float = field(init=False, repr=False)
    """Resolved ``cx``."""
    v0: float = field(init=False, repr=False)
    """Resolved ``cy``."""
    rho_min: float = field(init=False, repr=False)
    """Resolved ``r_min``."""
    rho_max: float = field(init=False, repr=False)
    """Resolved ``r_max``."""
    k: float = field(init=False, repr=False)
    """Slope of the linear map, px per rad."""

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 16 \
                    or value > 8192:
                raise _fail(name, value, "an integer number of pixels in [16, 8192] is needed")
        h = _finite("focus_height", self.focus_height)
        if not 0.0 < h <= 5.0:
            raise _fail("focus_height", self.focus_height, "a height in (0, 5] m is needed")
        lo = _finite("min_elevation", self.min_elevation)
        hi = _finite("max_elevation", self.max_elevation)
        if lo <= -_HALF_PI:
            raise _fail("min_elevation", lo, "an elevation above -pi/2 rad is needed")
        if not hi < _ASYMPTOTE:
            raise _fail("max_elevation", hi, f"an elevation below the eq. 32 mirror's asymptote "
                                             f"{_ASYMPTOTE:.4f} rad is needed")
        if not lo < hi:
            raise _fail("min_elevation", lo, f"must be less than max_elevation {hi}")
        u0 = (self.width - 1) / 2.0 if self.cx is None else _finite("cx", self.cx)
        v0 = (self.height - 1) / 2.0 if self.cy is None else _finite("cy", self.cy)
        if not 0.0 <= u0 <= self.width - 1:
            raise _fail("cx", self.cx, f"a column inside the image [0, {self.width - 1}] is needed")
        if not 0.0 <= v0 <= self.height - 1:
            raise _fail("cy", self.cy, f"a row inside the image [0, {self.height - 1}] is needed")
        border = min(u0, v0, self.width - 1 - u0, self.height - 1 - v0)
        if self.r_max is None:
            rho_max = border - 2.0
            if rho_max <= 0.0:
                raise _fail("cx", self.cx, "leaves no room for the mirror: set r_max")
        else:
            rho_max = _finite("r_max", self.r_max)
            if rho_max <= 0.0:
                raise _fail("r_max", self.r_max, "a radius > 0 px is needed")
        if self.r_min is None:
            rho_min = rho_max * (lo + _HALF_PI) / (hi + _HALF_PI)
        else:
            rho_min = _finite("r_min", self.r_min)
            if not 0.0 <= rho_min < rho_max:
                raise _fail("r_min", self.r_min, f"a radius in [0, r_max = {rho_max}) px is needed")
        for name, value in (("width", self.width), ("height", self.height)):
            object.__setattr__(self, name, int(value))
        object.__setattr__(self, "focus_height", h)
        object.__setattr__(self, "min_elevation", lo)
        object.__setattr__(self, "max_elevation", hi)
        object.__setattr__(self, "u0", u0)
        object.__setattr__(self, "v0", v0)
        object.__setattr__(self, "rho_min", rho_min)
        object.__setattr__(self, "rho_max", rho_max)
        object.__setattr__(self, "k", (rho_max - rho_min) / (hi - lo))

    # ---- physical quantities from eq. 32 ---------------------------------------------------
    @property
    def camera_below_focus(self) -> float:
        """Distance from the mirror focus F1 down to the camera's pinhole at F2 (2c), m."""
        return 2.0 * EQ32_C_MM / 1000.0

    @staticmethod
    def mirror_point(elevation: float) -> tuple[float, float]:
        """Where a ray through F1 at ``elevation`` meets the eq. 32 mirror: (radius, height above
        F1), m. Raises ValueError at or above the asymptote (the ray misses the mirror)."""
        if not -_HALF_PI <= elevation < _ASYMPTOTE:
            raise ValueError(f"mirror_point: elevation {elevation!r} rad must be in "
                             f"[-pi/2, {_ASYMPTOTE:.4f}) (below the eq. 32 asymptote)")
        a2, b2, c = EQ32_A_MM ** 2, EQ32_B_MM ** 2, EQ32_C_MM
        s_, c_ = math.sin(elevation), math.cos(elevation)
        # (c + s sin)^2 / a^2 - (s cos)^2 / b^2 = 1, solved for the ray length s > 0
        qa = s_ * s_ / a2 - c_ * c_ / b2
        qb = 2.0 * c * s_ / a2
        qc = b2 / a2
        s = (-qb - math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
        return s * c_ / 1000.0, s * s_ / 1000.0

    @classmethod
    def camera_angle(cls, elevation: float) -> float:
        """Angle off the camera's axis (at F2) under which the mirror point of ``elevation``
        appears, rad."""
        x, z = cls.mirror_point(elevation)
        return math.atan2(x, z + 2.0 * EQ32_C_MM / 1000.0)

    def exact_radius(self, elevation: float) -> float:
        """Image radius of ``elevation`` under the exact eq. 32 mirror and a pinhole camera at F2
        whose focal length puts ``max_elevation`` at ``r_max``, px (for judging the linear map)."""
        f = self.rho_max / math.tan(self.camera_angle(self.max_elevation))
        return f * math.tan(self.camera_angle(elevation))

    # ---- scalar mapping ----------------------------------------------------------------------
    def elevation_to_radius(self, elevation: float) -> float:
        """Image radius of an elevation, px (the linear map; extrapolates outside the range)."""
        return self.rho_min + self.k * (elevation - self.min_elevation)

    def radius_to_elevation(self, radius: float) -> float:
        """Elevation imaged at ``radius`` px from the centre, rad (inverse of the linear map)."""
        return self.min_elevation + (radius - self.rho_min) / self.k

    def elevation(self, distance: float, height: float) -> float:
        """Elevation of a point ``distance`` m from the robot's axis and ``height`` m up, rad."""
        return math.atan2(height - self.focus_height, distance)

    def ground_distance_to_radius(self, distance: float) -> float:
        """Image radius of a carpet point ``distance`` m from the robot's axis, px."""
        return self.elevation_to_radius(self.elevation(distance, 0.0))

    def project(self, bearing: float, distance: float, height: float) -> tuple[float, float]:
        """Pixel ``(u, v)`` of a point at ``bearing`` (rad, base_link), ``distance`` m from the
        robot's axis and ``height`` m above the carpet. Not checked for visibility: see
        :meth:`visible`."""
        r = self.elevation_to_radius(self.elevation(distance, height))
        return self.u0 + r * math.cos(bearing), self.v0 - r * math.sin(bearing)

    def pixel_radius(self, u: float, v: float) -> float:
        """Distance of pixel ``(u, v)`` from the image centre, px."""
        return math.hypot(u - self.u0, v - self.v0)

    def pixel_to_bearing(self, u: float, v: float) -> float:
        """Bearing of pixel ``(u, v)`` in base_link, rad in [-pi, pi) (0 at the centre)."""
        return wrap_angle(math.atan2(self.v0 - v, u - self.u0))

    def pixel_to_elevation(self, u: float, v: float) -> float:
        """Elevation imaged at pixel ``(u, v)``, rad (extrapolated outside the mirror)."""
        return self.radius_to_elevation(self.pixel_radius(u, v))

    def pixel_to_ground_distance(self, u: float, v: float) -> float:
        """Ground distance of a carpet point imaged at ``(u, v)``, m; ``math.inf`` at and above
        the horizon, 0.0 where the extrapolated elevation is <= -pi/2."""
        e = self.pixel_to_elevation(u, v)
        if e >= 0.0:
            return math.inf
        if e <= -_HALF_PI:
            return 0.0
        return self.focus_height / math.tan(-e)

    def visible(self, distance: float, height: float) -> bool:
        """True when the mirror images a point at ``distance`` m and ``height`` m, i.e. its
        elevation lies in [min_elevation, max_elevation] (occlusion is not considered)."""
        if not (math.isfinite(distance) and math.isfinite(height)) or distance < 0.0:
            return False
        e = self.elevation(distance, height)
        return self.min_elevation <= e <= self.max_elevation

    def in_mirror(self, u: float, v: float) -> bool:
        """True when pixel ``(u, v)`` lies in the imaged annulus [r_min, r_max]."""
        return self.rho_min <= self.pixel_radius(u, v) <= self.rho_max

    # ---- vectorised mapping (same definitions; arguments broadcast) --------------------------
    def elevation_to_radius_array(self, elevation: ArrayLike) -> np.ndarray:
        """:meth:`elevation_to_radius` for arrays."""
        return self.rho_min + self.k * (np.asarray(elevation, dtype=float) - self.min_elevation)

    def radius_to_elevation_array(self, radius: ArrayLike) -> np.ndarray:
        """:meth:`radius_to_elevation` for arrays."""
        return self.min_elevation + (np.asarray(radius, dtype=float) - self.rho_min) / self.k

    def elevation_array(self, distance: ArrayLike, height: ArrayLike) -> np.ndarray:
        """:meth:`elevation` for arrays."""
        return np.arctan2(np.asarray(height, dtype=float) - self.focus_height,
                          np.asarray(distance, dtype=float))

    def project_array(self, bearing: ArrayLike, distance: ArrayLike,
                      height: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`project` for arrays: ``(u, v)``."""
        r = self.elevation_to_radius_array(self.elevation_array(distance, height))
        b = np.asarray(bearing, dtype=float)
        return self.u0 + r * np.cos(b), self.v0 - r * np.sin(b)

    def pixel_radius_array(self, u: ArrayLike, v: ArrayLike) -> np.ndarray:
        """:meth:`pixel_radius` for arrays."""
        return np.hypot(np.asarray(u, dtype=float) - self.u0, np.asarray(v, dtype=float) - self.v0)

    def pixel_to_bearing_array(self, u: ArrayLike, v: ArrayLike) -> np.ndarray:
        """:meth:`pixel_to_bearing` for arrays, in [-pi, pi)."""
        b = np.arctan2(self.v0 - np.asarray(v, dtype=float), np.asarray(u, dtype=float) - self.u0)
        # arctan2 is already in (-pi, pi]; only its end +pi belongs to -pi, as in wrap_angle
        return np.where(b >= math.pi, -math.pi, b)

    def pixel_to_elevation_array(self, u: ArrayLike, v: ArrayLike) -> np.ndarray:
        """:meth:`pixel_to_elevation` for arrays."""
        return self.radius_to_elevation_array(self.pixel_radius_array(u, v))

    def pixel_to_ground_distance_array(self, u: ArrayLike, v: ArrayLike) -> np.ndarray:
        """:meth:`pixel_to_ground_distance` for arrays (``np.inf`` at and above the horizon)."""
        e = self.pixel_to_elevation_array(u, v)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = self.focus_height / np.tan(-np.clip(e, -_HALF_PI, 0.0))
        d = np.where(e >= 0.0, np.inf, d)
        return np.where(e <= -_HALF_PI, 0.0, d)

    def visible_array(self, distance: ArrayLike, height: ArrayLike) -> np.ndarray:
        """:meth:`visible` for arrays (bool)."""
        dist = np.asarray(distance, dtype=float)
        hgt = np.asarray(height, dtype=float)
        with np.errstate(invalid="ignore"):
            e = self.elevation_array(dist, hgt)
            ok = np.isfinite(dist) & np.isfinite(hgt) & (dist >= 0.0)
            return ok & (e >= self.min_elevation) & (e <= self.max_elevation)

    def in_mirror_array(self, u: ArrayLike, v: ArrayLike) -> np.ndarray:
        """:meth:`in_mirror` for arrays (bool)."""
        r = self.pixel_radius_array(u, v)
        return (r >= self.rho_min) & (r <= self.rho_max)
