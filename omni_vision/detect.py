"""Goals, corner flags, ball and robots in one omni-camera image (chapter 5.1.2, 5.2, 5.3, 7.1).

Pure numpy/OpenCV, no ROS. :class:`VisionDetector` classifies and unwarps the image into the polar
domain (``omni_vision.segmentation``: a row is a bearing interval, a column an image radius) and
extracts, in ``base_link`` (bearings counter-clockwise from the robot's front, in [-pi, pi)):

Goals (5.1.2: the posts give alpha, beta, gamma_Goal)
    The rows holding the goal's colour (and not a flag's two colours) form runs; the largest run
    is the seed and the region grows across a gap to the next run when the gap is no real field
    (no carpet or line where the goal's foot would be: an occluder cuts the goal, 7.1). The
    region's two outer boundaries are the outer tangents of the posts, located to a fraction of
    a row by the share of the boundary rows the goal colour fills (the area under the edge).
    The contract with localization: ``left_bearing`` / ``right_bearing`` are the bearings of the
    post *centres* (``FieldGeometry.goal_posts``), left being the larger bearing; the colour
    edge is moved inward by ``asin(post_radius / d)``, ``d`` the post's distance from its foot
    (the lowest goal pixel at the edge, ground distance by the mirror model, plus the post
    radius), or from its top (the goal's known height) when the foot is hidden.
    The goal is ``occluded`` (its posts not trusted, 7.1), with its confidence cut, when the
    region grew across a gap, a robot or dark obstacle overlaps or touches one of its post edges,
    a flag touches it, no field is seen beside a post's foot, a post's foot is hidden by
    something other than the ball, or the top profile jumps.
    The centre is the midpoint of the two posts placed at their distances (its bearing and
    distance; a post without a distance takes the other's); without any distance, the middle
    of the two post bearings and no distance.

Corner flags (5.3)
    Rows holding both goal colours are a flag (a goal never holds both). Its three bands, bottom
    (small radius) to top, give the end: blue-yellow-blue at +x (FRONT_*), yellow-blue-yellow at
    -x (BACK_*), as ``FieldGeometry.flags()``. Left or right follows from the goal of the same
    end when it is seen (a +x flag counter-clockwise of the blue goal is FRONT_LEFT; a -x flag
    clockwise of the yellow goal is BACK_LEFT), or from the other flag of that end, else the
    flag stays unnamed (localization resolves it from memory). The distance to the flag's base
    comes from a :class:`FlagDistanceMap` of the image radius of the flag's base, built from
    calibration images at known distances (:func:`build_flag_distance_map`: the chapter's
    "non-linear map constructed experimentally"); without one, from the mirror model.

Ball and robots
    8-connected regions of orange, and of dark + team-marker colours. A bearing is the middle of
    the region's bearing interval. The ball's distance is its contact point's: the lowest pixel
    is the ray tangent to the ball from below, and with the ball on the carpet the tangency gives
    ``d = (R + (h - R) cos e) / (-sin e)`` (R ball radius, h focus height, e the elevation of the
    lowest pixel's lower boundary); averaged with the estimate from the middle of the region's
    radial extent (the ball centre's elevation, since the map is linear in elevation). A robot's
    distance is that of its nearest ground point (its lowest pixel). A region with the cyan or
    magenta marker is a robot of that team, any other dark region an obstacle (a dark region
    wider than 150 deg is a dark frame or a covered lens, not a body). A distance is given only
    when the carpet is seen just below the lowest pixel (else the foot is hidden).

Every bearing is finite and wrapped to [-pi, pi); distances are finite and > 0 or None;
confidences lie in [0, 1]. Sizes are areas in image pixels (each polar sample counted with the
image area it stands for).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_runtime.field import FieldGeometry
from omni_vision.mirror import MirrorModel
from omni_vision.segmentation import (
    Blob,
    ColourClass,
    ColourTable,
    ColourThresholds,
    LabelBox,
    PixelOrder,
    PolarSampler,
    blobs_in_box,
    circular_runs,
)

__all__ = [
    "GOALS",
    "OBJECT_KINDS",
    "CalibrationSample",
    "Detections",
    "FlagDetection",
    "FlagDistanceMap",
    "GoalDetection",
    "ObjectDetection",
    "VisionConfig",
    "VisionDetector",
    "build_flag_distance_map",
]

GOALS = ("yellow", "blue")
"""Goal colours; the yellow goal is at -x, the blue one at +x (``FieldGeometry``)."""
ObjectKind = Literal["ball", "robot_cyan", "robot_magenta", "obstacle"]
OBJECT_KINDS: tuple[ObjectKind, ...] = ("ball", "robot_cyan", "robot_magenta", "obstacle")

_FIELD = ColourClass.CARPET.bit | ColourClass.LINE.bit
_BODY = ColourClass.DARK.bit | ColourClass.CYAN.bit | ColourClass.MAGENTA.bit
_YELLOW, _BLUE, _BALL, _CYAN, _MAGENTA = (ColourClass[c].bit for c in (
    "YELLOW", "BLUE", "BALL", "CYAN", "MAGENTA"))
"""Class bits as plain ints (an enum member's ``bit`` costs an attribute look-up and a call)."""
_MAX_BODY = math.radians(150.0)
"""Widest bearing interval of a robot or obstacle (one touching the robot spans 60 deg)."""
_BAND_NAMES = {1: "yellow", 2: "blue"}
_ENDS: dict[tuple[str, ...], str] = {("blue", "yellow", "blue"): "blue",
                                     ("yellow", "blue", "yellow"): "yellow"}
_SIDES = {("blue", True): "FRONT_LEFT", ("blue", False): "FRONT_RIGHT",
          ("yellow", True): "BACK_RIGHT", ("yellow", False): "BACK_LEFT"}
"""(end, counter-clockwise of its goal / of the other flag) -> corner name."""


# ---- results -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class GoalDetection:
    """One goal in one image (bearings in base_link, rad, in [-pi, pi))."""

    goal: str
    """``yellow`` or ``blue``."""
    left_bearing: float
    """Bearing of the left post's centre (the larger bearing)."""
    right_bearing: float
    """Bearing of the right post's centre."""
    centre_bearing: float
    """Bearing of the middle of the goal mouth."""
    distance: float | None
    """Ground distance to the middle of the goal mouth, m; None when not estimated."""
    occluded: bool
    """Part of the goal is hidden: its posts are not to be trusted (7.1)."""
    confidence: float
    """In [0, 1]."""
    left_edge: float
    """Left boundary of the goal colour (the left post's outer tangent), rad."""
    right_edge: float
    """Right boundary of the goal colour, rad."""
    size: float
    """Area of the goal colour, image px."""
    reasons: tuple[str, ...] = ()
    """Why it is occluded: ``gap``, ``robot``, ``flag``, ``edge``, ``foot``, ``top``."""


@dataclass(frozen=True)
class FlagDetection:
    """One corner flag in one image."""

    name: str | None
    """FRONT_LEFT, FRONT_RIGHT, BACK_LEFT, BACK_RIGHT, or None when the corner is not known."""
    end: str | None
    """The end its bands give: ``blue`` (+x, FRONT_*), ``yellow`` (-x, BACK_*), or None."""
    bands: tuple[str, ...]
    """Band colours seen, bottom to top."""
    bearing: float
    """Bearing of the flag (its base), rad."""
    base_radius: float | None
    """Image radius of the flag's base, px (the distance map's feature); None when hidden."""
    distance: float | None
    """Ground distance to the flag's base, m; None when not estimated."""
    size: float
    """Area of the flag, image px."""
    confidence: float
    """In [0, 1]."""


@dataclass(frozen=True)
class ObjectDetection:
    """A ball, robot or obstacle in one image."""

    kind: ObjectKind
    bearing: float
    """Bearing of the object (middle of its bearing interval), rad."""
    distance: float | None
    """Ball: ground distance of its contact point; others: of the nearest ground point, m."""
    size: float
    """Area, image px."""
    confidence: float
    """In [0, 1]."""


@dataclass(frozen=True)
class Detections:
    """Everything extracted from one image."""

    goals: tuple[GoalDetection, ...] = ()
    flags: tuple[FlagDetection, ...] = ()
    objects: tuple[ObjectDetection, ...] = ()

    def goal(self, name: str) -> GoalDetection | None:
        """The detection of goal ``name``, if any."""
        return next((g for g in self.goals if g.goal == name), None)

    @property
    def balls(self) -> tuple[ObjectDetection, ...]:
        return tuple(o for o in self.objects if o.kind == "ball")


# ---- the flag distance map ---------------------------------------------------------------------
@dataclass(frozen=True)
class FlagDistanceMap:
    """Distance to a flag's base as a function of the image radius of that base (5.3).

    The inverse distance is a polynomial of the normalised radius,
    ``1 / d = sum_i c_i x^i`` with ``x = (r - centre) / half`` over the calibrated radii
    ``[lo, hi]`` (``centre``, ``half`` their middle and half width): smooth, without the pole
    ``d`` has at the horizon, and nearly the ``tan`` of a linear function for a mirror whose
    radius is linear in elevation, so a cubic fits it. :func:`build_flag_distance_map` fits it
    from calibration images. Up to ``extrapolate`` px beyond ``[lo, hi]`` the polynomial is
    used as it is; farther out the map gives None. Refused (ValueError): non-finite values, more
    than six coefficients, an empty range, a map that is not positive and decreasing in 1/d
    over its range.
    """

    coefficients: tuple[float, ...]
    """``c_0 .. c_n`` of ``1 / d`` (1/m) in the normalised radius, n <= 5."""
    radius_range: tuple[float, float]
    """The calibrated base radii ``(lo, hi)``, px."""
    extrapolate: float = 1.0
    """Px beyond the range still mapped, >= 0."""

    def __post_init__(self) -> None:
        try:
            c = tuple(float(v) for v in self.coefficients)
            lo, hi = (float(v) for v in self.radius_range)
        except (TypeError, ValueError):
            raise ValueError(f"FlagDistanceMap: coefficients {self.coefficients!r} and "
                             f"radius_range {self.radius_range!r}: numbers are needed") from None
        if not 1 <= len(c) <= 6 or not all(math.isfinite(v) for v in c):
            raise ValueError(f"FlagDistanceMap.coefficients = {c}: 1 to 6 finite numbers")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"FlagDistanceMap.radius_range = {(lo, hi)}: finite, low < high px")
        if not (math.isfinite(self.extrapolate) and self.extrapolate >= 0.0):
            raise ValueError(f"FlagDistanceMap.extrapolate = {self.extrapolate!r}: >= 0 px")
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "radius_range", (lo, hi))
        object.__setattr__(self, "extrapolate", float(self.extrapolate))
        r = np.linspace(lo - self.extrapolate, hi + self.extrapolate, 64)
        inv = self._inverse(r)
        if not (inv > 0.0).all() or not (np.diff(inv) < 0.0).all():
            raise ValueError(f"FlagDistanceMap: 1/d = {c} is not positive and decreasing over "
                             f"the radii [{lo:.1f}, {hi:.1f}] px (+- {self.extrapolate:g}): the "
                             "distance must grow with the base radius")

    def _inverse(self, radius: np.ndarray | float) -> np.ndarray:
        lo, hi = self.radius_range
        x = (np.asarray(radius, dtype=float) - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
        out: np.ndarray = np.polynomial.polynomial.polyval(x, self.coefficients)
        return out

    def __call__(self, base_radius: float) -> float | None:
        """The distance for a base radius, m; None outside the range (plus ``extrapolate``)."""
        lo, hi = self.radius_range
        x = float(base_radius)
        if not math.isfinite(x) or x < lo - self.extrapolate or x > hi + self.extrapolate:
            return None
        return 1.0 / float(self._inverse(x))

    def to_params(self) -> dict[str, list[float]]:
        """The node parameters ``flag_map.coefficients`` / ``flag_map.radius_range``."""
        return {"flag_map.coefficients": list(self.coefficients),
                "flag_map.radius_range": list(self.radius_range)}


CalibrationSample = tuple[np.ndarray, float] | tuple[np.ndarray, float, float]
"""``(image, distance)`` or ``(image, distance, bearing)``: an image taken at a known distance
(m) from a flag's base, and optionally the flag's known bearing in base_link (rad)."""


# ---- configuration -----------------------------------------------------------------------------
@dataclass(frozen=True)
class VisionConfig:
    """Thresholds and sizes of :class:`VisionDetector`. Invalid values raise ValueError."""

    thresholds: ColourThresholds = field(default_factory=ColourThresholds)
    """The colour classes' HSV boxes."""
    field: FieldGeometry = field(default_factory=FieldGeometry)
    """Post, flag and ball radii, goal height."""
    bearing_samples: int = 720
    """Rows of the polar grid (0.5 deg each by default: the image's resolution near the rim)."""
    min_goal_samples: int = 2
    """Goal-coloured samples a row needs to count as goal."""
    min_goal_area: int = 12
    """Samples the seed run of a goal needs."""
    max_goal_gap: float = math.radians(30.0)
    """Widest gap an occluder may cut into a goal, rad."""
    occlusion_margin: float = math.radians(1.5)
    """A robot this close to a goal's post edge (or over it) occludes the goal, rad."""
    top_jump: float = 3.0
    """A jump of the goal's top profile between rows by more than this is an occlusion, px."""
    min_ball_area: int = 2
    """Samples an orange region needs."""
    max_balls: int = 1
    """Balls reported, most confident first."""
    min_robot_area: int = 12
    """Samples a dark region needs."""
    min_marker_samples: int = 2
    """Marker-coloured samples that make a dark region a robot of that team."""
    side_margin: float = math.radians(3.0)
    """A flag must lie this far outside its goal's interval to be told left or right, rad."""
    max_regions: int = 32
    """At most this many flags and regions per class are examined (garbage images)."""

    def __post_init__(self) -> None:
        if not isinstance(self.thresholds, ColourThresholds):
            raise ValueError(f"VisionConfig.thresholds = {self.thresholds!r}: ColourThresholds")
        if not isinstance(self.field, FieldGeometry):
            raise ValueError(f"VisionConfig.field = {self.field!r}: FieldGeometry")
        ints = {"bearing_samples": (36, 8192), "min_goal_samples": (1, 10_000),
                "min_goal_area": (1, 1_000_000), "min_ball_area": (1, 1_000_000),
                "max_balls": (0, 100), "min_robot_area": (1, 1_000_000),
                "min_marker_samples": (1, 1_000_000), "max_regions": (1, 10_000)}
        for name, (lo, hi) in ints.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ValueError(f"VisionConfig.{name} = {v!r}: an integer in [{lo}, {hi}]")
        floats = {"max_goal_gap": (0.0, math.pi), "occlusion_margin": (0.0, 0.5),
                  "top_jump": (0.5, 1000.0), "side_margin": (0.0, 0.5)}
        for name, (flo, fhi) in floats.items():
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                    or not flo <= x <= fhi:
                raise ValueError(f"VisionConfig.{name} = {x!r}: a number in [{flo:g}, {fhi:g}]")
            object.__setattr__(self, name, float(x))


def _ring_rows(grid: np.ndarray, first: int, n: int) -> np.ndarray:
    """Rows ``first .. first + n - 1`` of a grid, modulo its rows, to read: a view (a slice,
    no copy) when they do not wrap, else a copy."""
    total = grid.shape[0]
    if first >= 0 and first + n <= total:
        return grid[first:first + n]
    out: np.ndarray = grid[(first + np.arange(n)) % total]
    return out


def _median(values: list[int]) -> float:
    """``np.median`` of a few integers (exact: the mean of two integers below 2^52), without
    numpy's overhead for a handful of values."""
    v = sorted(values)
    m = len(v) // 2
    return float(v[m]) if len(v) % 2 else (v[m - 1] + v[m]) / 2.0


# ---- the detector ------------------------------------------------------------------------------
@dataclass
class _Frame:
    """The classified polar grid of one image and its per-row profiles."""

    bits: np.ndarray
    yellow: np.ndarray
    blue: np.ndarray
    n_yellow: np.ndarray
    n_blue: np.ndarray
    flag_rows: np.ndarray


class VisionDetector:
    """Goals, flags, ball and robots of omni-camera images (module doc). Not thread-safe."""

    def __init__(self, mirror: MirrorModel, config: VisionConfig | None = None,
                 flag_map: FlagDistanceMap | None = None) -> None:
        self.mirror = mirror
        self.config = config if config is not None else VisionConfig()
        self.flag_map = flag_map
        self.sampler = PolarSampler(mirror, self.config.bearing_samples)
        self.table = ColourTable(self.config.thresholds)
        s = self.sampler
        # image area one sample of each column stands for, px^2
        self._sample_area = s.radii * s.db * s.dr

    # ---- public ------------------------------------------------------------------------------
    def detect(self, image: np.ndarray, order: PixelOrder = "rgb") -> Detections:
        """Detections of one ``(height, width, 3)`` uint8 image of the mirror's size."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"VisionDetector.detect: a (H, W, 3) uint8 image is needed, got "
                             f"{image.shape} {image.dtype}")
        # classified, then unwarped: nearest-neighbour sampling of the class bits is the class
        # of the sampled pixel, and the image has fewer pixels (57600) than the grid samples
        # (70560) and one channel to sample instead of three (0.48 -> 0.31 ms a frame)
        bits = self.sampler.unwarp(self.table.classify(image, order))
        yellow = np.bitwise_and(bits, _YELLOW) != 0
        blue = np.bitwise_and(bits, _BLUE) != 0
        frame = _Frame(bits, yellow, blue, self._row_counts(yellow), self._row_counts(blue),
                       np.zeros(self.sampler.rows, bool))
        flags = self._flags(frame)
        bodies = self._bodies(frame)
        balls = self._balls(frame)
        spans = [self._span(*self._interval_bearings(b.row0, b.nrows)) for b, _ in bodies]
        goals = []
        for name in GOALS:
            g = self._goal(frame, name, spans)
            if g is not None:
                goals.append(g)
        named = self._name_flags(flags, goals)
        objects = [o for _, o in balls] + [o for _, o in bodies]
        return Detections(tuple(goals), tuple(named), tuple(objects))

    def flag_distance(self, base_radius: float) -> float | None:
        """Distance to a flag's base from its base radius: the map, else the mirror model.

        The mirror model's distance is given only where one pixel of radius changes it by less
        than 15 %: near the horizon a pixel spans metres, and such a distance would place the
        flag anywhere (localization would refuse it as impossible)."""
        if self.flag_map is not None:
            return self.flag_map(base_radius)
        d = self._ground(base_radius)
        if d is None:
            return None
        d_next = self._ground(base_radius + 1.0)
        if d_next is None or d_next - d > 0.15 * d:
            return None
        return d + self.config.field.flag_radius

    # ---- helpers -----------------------------------------------------------------------------
    @staticmethod
    def _row_counts(mask: np.ndarray) -> np.ndarray:
        """True samples per row of a boolean grid (``cv2.reduce``: 15x numpy's count)."""
        out: np.ndarray = cv2.reduce(mask.view(np.uint8), 1, cv2.REDUCE_SUM,
                                     dtype=cv2.CV_32S)[:, 0]
        return out

    def _ground(self, radius: float) -> float | None:
        """Ground distance imaged at ``radius`` px (the mirror model), None at/above the
        horizon or at the centre."""
        m = self.mirror
        d = m.pixel_to_ground_distance(m.u0 + radius, m.v0)
        return d if math.isfinite(d) and d > 0.0 else None

    def _area(self, mask_rows: np.ndarray) -> float:
        """Image area (px) of the True samples of rows of the grid (the column counts as
        ``sum``, np.count_nonzero's value and type: count_nonzero along an axis converts and
        sums in Python)."""
        return float(mask_rows.sum(axis=0) @ self._sample_area)

    def _blob_area(self, blob: Blob) -> float:
        mid = 0.5 * (blob.col0 + blob.col1)
        return float(blob.area * self.sampler.radius(mid) * self.sampler.db * self.sampler.dr)

    @staticmethod
    def _field_below(bits: np.ndarray, rows: Iterable[int], col: int) -> bool:
        """True when carpet or line is seen in the two samples below (nearer the centre)
        ``col`` in any of ``rows``: the ground in front of an object's foot (two samples and
        several rows, as a partial row at an object's side may show the ground behind it).
        Read sample by sample (``item``, a Python int): a few samples, where a slice and a
        reduction cost several numpy calls."""
        if col < 1:
            return False
        return any(bits.item(j, col - 1) & _FIELD or (col >= 2 and bits.item(j, col - 2) & _FIELD)
                   for j in rows)

    @staticmethod
    def _field_below_each(bits: np.ndarray, rows: Sequence[int], cols: Sequence[int]
                          ) -> list[bool]:
        """:meth:`_field_below` of each row ``rows[i]`` alone at column ``cols[i]``."""
        item = bits.item
        return [bool((k >= 1 and item(j, k - 1) & _FIELD) or (k >= 2 and item(j, k - 2) & _FIELD))
                for j, k in zip(rows, cols, strict=True)]

    @staticmethod
    def _span(b0: float, b1: float) -> tuple[float, float]:
        """The middle and the half width of the bearing interval [b0, b1] (counter-clockwise
        from ``b0``), rad."""
        half = 0.5 * (wrap_angle(b1 - b0) % (2.0 * math.pi))
        return b0 + half, half

    @staticmethod
    def _near(bearing: float, span: tuple[float, float], margin: float) -> bool:
        """Whether a bearing lies in a :meth:`_span` or within ``margin`` of it."""
        middle, half = span
        return abs(wrap_angle(bearing - middle)) <= half + margin

    def _interval_bearings(self, row0: int, nrows: int) -> tuple[float, float]:
        s = self.sampler
        return s.bearing(row0), s.bearing(row0 + nrows)

    # ---- flags -------------------------------------------------------------------------------
    def _flags(self, f: _Frame) -> list[FlagDetection]:
        s, nb = self.sampler, self.sampler.rows
        both_rows = (f.n_yellow > 0) & (f.n_blue > 0)
        runs = circular_runs(both_rows)
        if len(runs) > self.config.max_regions:
            runs = sorted(runs, key=lambda r: -r[1])[:self.config.max_regions]
        out: list[FlagDetection] = []
        if not runs:
            return out
        ny, nbl = f.n_yellow.item, f.n_blue.item

        def one_colour(i: int) -> bool:
            """Row ``i`` (modulo the rows) holds one goal colour, not both: a flag's side."""
            return (ny(i % nb) > 0) != (nbl(i % nb) > 0)

        for start, length in runs:
            lo = 0
            while lo < 2 and one_colour(start - 1 - lo):
                lo += 1
            hi = 0
            while hi < 2 and one_colour(start + length + hi):
                hi += 1
            first, n = start - lo, length + lo + hi
            if first >= 0 and first + n <= nb:  # a slice (a view) where the rows do not wrap
                rows: slice | np.ndarray = slice(first, first + n)
            else:
                rows = (first + np.arange(n)) % nb
            f.flag_rows[rows] = True
            y, b = f.yellow[rows], f.blue[rows]
            union = y | b
            counts = union.sum(axis=1)
            weights = counts.tolist()  # samples per row (ints: the sums below are exact)
            total = sum(weights)
            if total < 3:
                continue
            # the rows the flag fills (the partial rows at its sides left out)
            end, bands = self._bands(y, b, counts >= 0.8 * max(weights))
            # the base: the first flag sample of each core row (both colours present)
            firsts = union[lo:lo + length].argmax(axis=1).tolist()
            core_rows = [(start + i) % nb for i in range(length)]
            visible = self._field_below_each(f.bits, core_rows, firsts)
            base_radius: float | None = None
            distance: float | None = None
            if sum(visible) * 2 > len(visible):
                # rows whose bottom band is cut by the pixel grid start higher: leave them out
                med = _median(firsts)
                good = [k for k in firsts if abs(k - med) <= 1.0]
                base = sum(good) / len(good) if good else med  # np.mean's value: exact sum
                base_radius = s.radius(base) - 0.5 * s.dr
                distance = self.flag_distance(base_radius)
            # weighted mean row: integer weights times half-integers, sums exact in any order
            centre = sum(w * (i + 0.5) for i, w in enumerate(weights)) / total
            conf = 1.0 if end is not None else 0.4
            if distance is None:
                conf *= 0.7
            out.append(FlagDetection(None, end, tuple(bands), s.bearing(first + centre),
                                     base_radius, distance, self._area(union), conf))
        return out

    @staticmethod
    def _bands(y: np.ndarray, b: np.ndarray, dense: np.ndarray
               ) -> tuple[str | None, tuple[str, ...]]:
        """The end and the band colours (bottom to top) of a flag's rows: a majority vote per
        column over the ``dense`` rows (those the flag fills), then runs of one column dropped
        while more than three bands remain (the pixel grid makes the band boundaries
        ragged)."""
        vote = y[dense].sum(axis=0) - b[dense].sum(axis=0)  # > 0: yellow, < 0: blue
        runs: list[list[int]] = []  # [label, columns]
        for v in vote.tolist():
            if not v:
                continue
            label = 1 if v > 0 else 2
            if runs and runs[-1][0] == label:
                runs[-1][1] += 1
            else:
                runs.append([label, 1])
        while len(runs) > 3:
            thin = [i for i, r in enumerate(runs) if r[1] == 1]
            if not thin:
                break
            del runs[thin[0]]
            merged: list[list[int]] = []
            for r in runs:
                if merged and merged[-1][0] == r[0]:
                    merged[-1][1] += r[1]
                else:
                    merged.append(r)
            runs = merged
        bands = tuple(_BAND_NAMES[r[0]] for r in runs)
        return _ENDS.get(bands), bands

    def _name_flags(self, flags: list[FlagDetection], goals: list[GoalDetection]
                    ) -> list[FlagDetection]:
        """Left or right of each flag from its end's goal, else from the other flag (module
        doc)."""
        out = []
        for fl in flags:
            name: str | None = None
            if fl.end is not None:
                goal = next((g for g in goals if g.goal == fl.end), None)
                same = [o for o in flags if o.end == fl.end and o is not fl]
                if goal is not None:
                    half = 0.5 * (wrap_angle(goal.left_edge - goal.right_edge) % (2 * math.pi))
                    mid = goal.right_edge + half
                    delta = wrap_angle(fl.bearing - mid)
                    if abs(delta) > half + self.config.side_margin:
                        name = _SIDES[(fl.end, delta > 0.0)]
                if name is None and len(same) == 1:
                    delta = wrap_angle(fl.bearing - same[0].bearing)
                    if abs(delta) > self.config.side_margin:
                        name = _SIDES[(fl.end, delta > 0.0)]
            conf = fl.confidence if name is not None else min(fl.confidence, 0.5)
            out.append(FlagDetection(name, fl.end, fl.bands, fl.bearing, fl.base_radius,
                                     fl.distance, fl.size, conf))
        return out

    # ---- goals -------------------------------------------------------------------------------
    def _goal(self, f: _Frame, name: str, bodies: Sequence[tuple[float, float]]
              ) -> GoalDetection | None:
        """The goal ``name`` (module doc); ``bodies`` are the :meth:`_span` of each robot and
        dark obstacle."""
        cfg, s, nb = self.config, self.sampler, self.sampler.rows
        mask = f.yellow if name == "yellow" else f.blue
        counts = f.n_yellow if name == "yellow" else f.n_blue
        ok = (counts >= cfg.min_goal_samples) & ~f.flag_rows
        runs = circular_runs(ok)
        if not runs:
            return None
        areas = [int(_ring_rows(counts, st, ln).sum()) for st, ln in runs]
        seed = areas.index(max(areas))  # the first largest, as np.argmax
        if areas[seed] < cfg.min_goal_area:
            return None
        reasons: list[str] = []
        start, length = runs[seed]
        # region growing across gaps an occluder explains, both ways
        others = [r for i, r in enumerate(runs) if i != seed]
        max_gap = int(cfg.max_goal_gap / s.db)
        grown = True
        while grown and others:
            grown = False
            for r in list(others):
                gap_after = (r[0] - (start + length)) % nb  # r follows the region
                gap_before = (start - (r[0] + r[1])) % nb  # r precedes it
                if gap_after <= max_gap and self._gap_is_occluder(
                        f, mask, (start + length - 1) % nb, start + length, gap_after):
                    length = (r[0] - start) % nb + r[1]
                elif gap_before <= max_gap and self._gap_is_occluder(
                        f, mask, start, r[0] + r[1], gap_before):
                    length += (start - r[0]) % nb
                    start = r[0]
                else:
                    continue
                others.remove(r)
                reasons.append("gap")
                grown = True
        if length * s.db > math.radians(200.0) or length < 2:
            return None
        sub = _ring_rows(mask, start, length)
        # sub-row edges: the area the goal colour covers across each boundary
        a = 2 if length >= 5 else (length - 1) // 2
        left_pos = (start + length - 1 - a) + self._edge_area(
            f, mask, [(start + length - 1 - a + i) % nb for i in range(a + 3)])
        right_pos = (start + a + 1) - self._edge_area(
            f, mask, [(start + a - i) % nb for i in range(a + 3)])
        left_edge, right_edge = s.bearing(left_pos), s.bearing(right_pos)
        # the posts' distances from their feet (or tops)
        d_left, why_l = self._post_distance(f, mask, [(start + length - 1 - i) % nb
                                                      for i in range(min(3, length))],
                                            outward=+1)
        d_right, why_r = self._post_distance(f, mask, [(start + i) % nb
                                                       for i in range(min(3, length))],
                                             outward=-1)
        reasons += why_l + why_r
        d_left = d_left if d_left is not None else d_right
        d_right = d_right if d_right is not None else d_left
        r_post = cfg.field.post_radius
        left = left_edge if d_left is None else wrap_angle(
            left_edge - math.asin(min(1.0, r_post / d_left)))
        right = right_edge if d_right is None else wrap_angle(
            right_edge + math.asin(min(1.0, r_post / d_right)))
        # occluders: robots and dark obstacles at either post edge, flags beside the goal. A robot
        # is lower than the mirror's focus, so it can hide only the lower part of a goal; one
        # standing inside the interval, clear of both edges, leaves the posts measurable (the
        # centre comes from the posts), so only a robot at an edge makes the goal untrusted.
        for span in bodies:
            if self._near(left_edge, span, cfg.occlusion_margin) \
                    or self._near(right_edge, span, cfg.occlusion_margin):
                reasons.append("robot")
                break
        if _ring_rows(f.flag_rows, start - 1, length + 2).any():
            reasons.append("flag")
        # the top profile: a jump inside the interval means something hides the goal's top
        if length > 6:
            inner = sub[2:-2]
            has = inner.any(axis=1)
            tops = (s.cols - 1 - inner[:, ::-1].argmax(axis=1))[has]
            if tops.size > 1 and np.abs(tops[1:] - tops[:-1]).max() > cfg.top_jump / s.dr:
                reasons.append("top")
        occluded = bool(reasons)
        # centre: the midpoint of the posts at their distances
        distance: float | None = None
        if d_left is not None and d_right is not None:
            x = 0.5 * (d_left * math.cos(left) + d_right * math.cos(right))
            y = 0.5 * (d_left * math.sin(left) + d_right * math.sin(right))
            centre = wrap_angle(math.atan2(y, x))
            distance = math.hypot(x, y)
        else:
            centre = wrap_angle(right + 0.5 * (wrap_angle(left - right) % (2 * math.pi)))
        conf = 1.0
        if occluded:
            conf *= 0.25
        if d_left is None:
            conf *= 0.8
        conf *= min(1.0, length / 6.0)
        return GoalDetection(name, left, right, centre, distance, occluded, conf, left_edge,
                             right_edge, self._area(sub), tuple(dict.fromkeys(reasons)))

    def _gap_is_occluder(self, f: _Frame, mask: np.ndarray, edge_row: int, gap_start: int,
                         gap: int) -> bool:
        """Whether the ``gap`` rows from ``gap_start`` hide the goal: no carpet or line where
        the goal's foot (at the edge row next to the gap) would be."""
        if gap <= 0:
            return True
        row = mask[edge_row]
        k = int(row.argmax())  # the first goal sample (argmax: the first True)
        if not row[k]:
            return False
        rows = (gap_start + np.arange(gap)) % self.sampler.rows
        region = f.bits[rows, max(0, k - 2):k + 1]
        return not bool((np.bitwise_and(region, _FIELD) != 0).any())

    def _edge_area(self, f: _Frame, mask: np.ndarray, seq: list[int]) -> float:
        """Rows' worth of goal colour along ``seq`` (from a row inside the goal outwards),
        measured within the radial span of the first row: the edge's sub-row position."""
        row = mask[seq[0]]
        k0 = int(row.argmax())  # the first and the last goal sample of the row
        if not row[k0]:
            return 0.0
        k1 = row.size - int(row[::-1].argmax())
        total = 0.0
        for j in seq:
            if j != seq[0] and f.flag_rows.item(j):
                continue
            total += float(np.count_nonzero(mask[j, k0:k1])) / (k1 - k0)
        return total

    def _post_distance(self, f: _Frame, mask: np.ndarray, rows: list[int], outward: int
                       ) -> tuple[float | None, list[str]]:
        """Distance of the post at the edge rows ``rows`` (outermost first) from its foot, else
        its top; and the occlusion reasons found there (``foot``, ``edge``)."""
        s, cfg, nb = self.sampler, self.config, self.sampler.rows
        firsts, lasts = [], []  # per row its first and last goal sample (cols, -1: none)
        for r in rows:
            row = mask[r]
            k = int(row.argmax())
            found = bool(row[k])
            firsts.append(k if found else s.cols)
            lasts.append(s.cols - 1 - int(row[::-1].argmax()) if found else -1)
        k = min(firsts)
        if k == s.cols:
            return None, []
        j = rows[len(firsts) - 1 - firsts[::-1].index(k)]  # the innermost row at the foot
        reasons: list[str] = []
        if self._field_below(f.bits, rows, k):
            d = self._ground(s.radius(k) - 0.5 * s.dr)
            # beside the post at its foot the field must be seen (else something hides it)
            beside = [(rows[0] + outward * (m + 1)) % nb for m in range(2)]
            if k >= 1 and not any(f.bits.item(r, c) & _FIELD for r in beside
                                  for c in range(max(0, k - 3), k)):
                reasons.append("edge")
            if d is not None:
                return d + cfg.field.post_radius, reasons
        elif k >= 1 and not (f.bits.item(j, k - 1) & _BALL):
            reasons.append("foot")
        # the top: the goal's known height
        kt = max(lasts)
        if 0 <= kt < s.cols - 1:
            e = s.elevation(kt + 0.5)
            dh = cfg.field.goal_height - self.mirror.focus_height
            if dh * e > 0.0 and abs(e) > 1e-3:
                d = dh / math.tan(e)
                if math.isfinite(d) and d > 0.0:
                    return d + cfg.field.post_radius, reasons
        return None, reasons

    # ---- ball and robots ---------------------------------------------------------------------
    def _balls(self, f: _Frame) -> list[tuple[Blob, ObjectDetection]]:
        cfg, s = self.config, self.sampler
        if cfg.max_balls == 0:
            return []
        found, box = blobs_in_box(np.bitwise_and(f.bits, _BALL),
                                  cfg.min_ball_area, cfg.max_regions)
        R, h = cfg.field.ball_radius, self.mirror.focus_height
        out: list[tuple[Blob, ObjectDetection]] = []
        for blob in found:
            bearing = s.bearing(blob.row0 + 0.5 * blob.nrows)
            j = self._row_at_col(box, blob, blob.col0)
            distance: float | None = None
            if self._field_below(f.bits, (j,), blob.col0):
                e_low = s.elevation(blob.col0 - 0.5)
                e_mid = 0.5 * (e_low + s.elevation(blob.col1 + 0.5))
                if e_low < 0.0 and e_mid < 0.0:
                    d_low = (R + (h - R) * math.cos(e_low)) / -math.sin(e_low)
                    d_mid = (h - R) / math.tan(-e_mid)
                    distance = 0.5 * (d_low + d_mid)
            conf = 0.5
            if distance is not None and distance > 0.0:
                # the region's bearing width against the ball's at that distance
                expect = 2.0 * math.asin(min(1.0, R / math.hypot(distance, h - R)))
                seen = blob.nrows * s.db
                ratio = min(seen, expect) / max(seen, expect)
                conf = min(1.0, 0.3 + ratio)
            else:
                distance = None
            out.append((blob, ObjectDetection("ball", bearing, distance,
                                              self._blob_area(blob), conf)))
        out.sort(key=lambda bo: -bo[1].confidence)
        return out[:cfg.max_balls]

    def _bodies(self, f: _Frame) -> list[tuple[Blob, ObjectDetection]]:
        cfg, s = self.config, self.sampler
        found, box = blobs_in_box(np.bitwise_and(f.bits, _BODY), cfg.min_robot_area,
                                  cfg.max_regions)
        if not found:
            return []
        n = max(max(b.labels) for b in found) + 1  # labels.max() of the blobs, not the grid
        # marker samples per label; the markers are body classes, so all lie in the box
        window = box.window(f.bits)
        cyan = np.bincount(box.labels[np.bitwise_and(window, _CYAN) != 0], minlength=n).tolist()
        magenta = np.bincount(box.labels[np.bitwise_and(window, _MAGENTA) != 0],
                              minlength=n).tolist()
        out: list[tuple[Blob, ObjectDetection]] = []
        for blob in found:
            if blob.nrows * s.db > _MAX_BODY:
                continue  # a dark frame or a covered lens, not a body
            nc, nm = sum(cyan[i] for i in blob.labels), sum(magenta[i] for i in blob.labels)
            kind: ObjectKind = "obstacle"
            if max(nc, nm) >= cfg.min_marker_samples:
                kind = "robot_cyan" if nc >= nm else "robot_magenta"
            j = self._row_at_col(box, blob, blob.col0)
            distance = None
            if self._field_below(f.bits, (j,), blob.col0):
                distance = self._ground(s.radius(blob.col0) - 0.5 * s.dr)
            conf = 0.9 if kind != "obstacle" else 0.6
            if distance is None:
                conf *= 0.6
            out.append((blob, ObjectDetection(kind, s.bearing(blob.row0 + 0.5 * blob.nrows),
                                              distance, self._blob_area(blob), conf)))
        return out

    def _row_at_col(self, box: LabelBox, blob: Blob, col: int) -> int:
        """The middle one of the blob's rows that reach column ``col``."""
        total = self.sampler.rows
        r0, c = blob.row0 - box.y0, col - box.x0
        if r0 + blob.nrows <= box.labels.shape[0]:
            at = box.labels[r0:r0 + blob.nrows, c].tolist()
        else:  # across the seam: the box then holds every row (y0 = 0)
            at = box.labels[blob.rows(total) - box.y0, c].tolist()
        want = blob.labels
        idx = [i for i, v in enumerate(at) if v in want]
        return (blob.row0 + (idx[len(idx) // 2] if idx else blob.nrows // 2)) % total


# ---- calibration -------------------------------------------------------------------------------
def build_flag_distance_map(detector: VisionDetector, samples: Iterable[CalibrationSample], *,
                            order: PixelOrder = "rgb", degree: int = 3,
                            max_bearing_error: float = 0.1) -> FlagDistanceMap:
    """The flag distance map of calibration images (5.3: "a non-linear map constructed
    experimentally"). Needs only images and known distances, so it runs on a real robot's
    images as on rendered ones.

    Procedure: stand the robot at known distances from a flag's base (a few images per
    distance, any heading, from several directions, over the distances where the flag is to be
    used), and give each image with its distance (and, when other flags are in view, the flag's
    bearing in base_link). In each image the flag is found (the one nearest the given bearing,
    within ``max_bearing_error`` rad; else the nearest flag: the smallest base radius) and its
    base radius measured. ``1 / d`` is fitted by weighted least squares (weights ``d``, so the
    residuals are relative errors of the distance) as a polynomial of ``degree`` (at most the
    number of distances less one) in the normalised radius. Raises ValueError with what was
    missing when fewer than two distances have a flag's base, or when the fit does not grow
    with the radius (too few or inconsistent images).
    """
    if isinstance(degree, bool) or not isinstance(degree, int) or not 1 <= degree <= 5:
        raise ValueError(f"build_flag_distance_map: degree {degree!r}: an integer in [1, 5]")
    radii: list[float] = []
    distances: list[float] = []
    for sample in samples:
        image, distance = sample[0], float(sample[1])
        bearing = float(sample[2]) if len(sample) > 2 else None
        if not (math.isfinite(distance) and distance > 0.0):
            raise ValueError(f"build_flag_distance_map: distance {distance!r} m is not > 0")
        flags = [fl for fl in detector.detect(image, order).flags if fl.base_radius is not None]
        if bearing is not None:
            flags = [fl for fl in flags
                     if abs(wrap_angle(fl.bearing - bearing)) <= max_bearing_error]
            flags.sort(key=lambda fl: abs(wrap_angle(fl.bearing - bearing)))
        else:
            flags.sort(key=lambda fl: fl.base_radius or 0.0)
        if flags and flags[0].base_radius is not None:
            radii.append(flags[0].base_radius)
            distances.append(distance)
    n_distances = len({round(d, 4) for d in distances})
    if n_distances < 2:
        raise ValueError(f"build_flag_distance_map: a flag's base was found in {len(radii)} "
                         f"images at {n_distances} distances; images at two or more distances "
                         "with the flag's base in view are needed")
    r, d = np.array(radii), np.array(distances)
    lo, hi = float(r.min()), float(r.max())
    if hi - lo < 1.0:
        raise ValueError(f"build_flag_distance_map: the base radii span only [{lo:.2f}, "
                         f"{hi:.2f}] px; images over a wider range of distances are needed")
    x = (r - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
    coef = np.polynomial.polynomial.polyfit(x, 1.0 / d, min(degree, n_distances - 1), w=d)
    return FlagDistanceMap(tuple(float(c) for c in coef), (lo, hi))
