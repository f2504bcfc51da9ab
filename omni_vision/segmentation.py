"""Colour segmentation of the omni-camera image in the polar domain (chapter 5.2, pure, no ROS).

The chapter tells goals apart "by their position in RGB color space" and grows regions from
them. Here every colour class is a box in HSV (hue in degrees, saturation and value in [0, 1];
a hue box with ``lo > hi`` wraps through red), because a box in HSV follows the colour under a
change of brightness better than one in RGB, and because boxes are *separable*: a pixel lies in a
box when each of its three channels lies in that channel's interval. So the whole colour table is
three 256-entry look-up tables of class bits, and classifying an image is one ``cvtColor`` and,
per channel, an ``extractChannel`` and a ``cv2.LUT`` ANDed into the result (:class:`ColourTable`;
bit ``c`` of the result is set when the pixel lies in the box of :class:`ColourClass` ``c``;
overlapping boxes set several bits).

Why the polar domain (:class:`PolarSampler`): angles are what the mirror preserves (5.1.2), so
the image is unwarped once per frame with a precomputed ``cv2.remap`` (nearest neighbour: no
mixed colours at the boundaries, where yellow and magenta would average to orange) into a
(bearing x radius) grid: row ``j`` is the bearing interval ``[-pi + j db, -pi + (j + 1) db)``,
column ``k`` the image radius ``radii[k]`` (1 px steps by default), i.e. a fixed elevation and,
below the horizon, a fixed ground distance. A goal is then an interval of rows, a post edge a
boundary between rows, an object's lowest pixel its smallest column; the masked centre and the
corners are never looked at. The detector classifies the image and unwarps the class bits (the
same grid as classifying the unwarped image, since the sampling is nearest-neighbour, and
cheaper: the image has fewer pixels than the grid samples). The grid rows wrap at the bearing
-pi = pi: :func:`circular_runs` and :func:`blobs_in_box` join across it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from enum import IntEnum
from typing import Any, Literal

import cv2
import numpy as np

from omni_kinematics.geometry import wrap_angle
from omni_vision.mirror import MirrorModel

__all__ = [
    "Blob",
    "ColourClass",
    "ColourTable",
    "ColourThresholds",
    "HsvBox",
    "LabelBox",
    "PixelOrder",
    "PolarSampler",
    "blobs_in_box",
    "circular_runs",
]

PixelOrder = Literal["rgb", "bgr"]
"""Channel order of an input image."""


class ColourClass(IntEnum):
    """The colour classes; the value is the class's bit index in a :class:`ColourTable` mask."""

    CARPET = 0
    LINE = 1
    YELLOW = 2
    BLUE = 3
    BALL = 4
    CYAN = 5
    MAGENTA = 6
    DARK = 7

    @property
    def bit(self) -> int:
        return 1 << int(self)


def _interval(owner: str, name: str, value: Any, lo: float, hi: float) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}.{name} = {value!r}: two numbers [low, high] in [{lo:g}, "
                         f"{hi:g}] are needed") from None
    if not (lo <= a <= hi and lo <= b <= hi):
        raise ValueError(f"{owner}.{name} = {value!r}: both ends must lie in [{lo:g}, {hi:g}]")
    return a, b


@dataclass(frozen=True)
class HsvBox:
    """One colour class as a box in HSV. Invalid values raise ValueError naming the field."""

    hue: tuple[float, float] = (0.0, 360.0)
    """Hue interval, degrees in [0, 360]; ``lo > hi`` wraps through 0 (red)."""
    saturation: tuple[float, float] = (0.0, 1.0)
    """Saturation interval ``(max - min) / max``, in [0, 1]; ``lo <= hi``."""
    value: tuple[float, float] = (0.0, 1.0)
    """Value interval (the largest channel / 255), in [0, 1]; ``lo <= hi``."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "hue", _interval("HsvBox", "hue", self.hue, 0.0, 360.0))
        for name in ("saturation", "value"):
            a, b = _interval("HsvBox", name, getattr(self, name), 0.0, 1.0)
            if a > b:
                raise ValueError(f"HsvBox.{name} = {(a, b)!r}: low must not exceed high")
            object.__setattr__(self, name, (a, b))

    def channel_masks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Which of the 256 levels of OpenCV's ``HSV_FULL`` channels (hue 0..255 for 0..360 deg)
        lie in the box: three boolean arrays of 256."""
        levels = np.arange(256, dtype=float)
        hue = levels * (360.0 / 256.0)
        lo, hi = self.hue
        h = (hue >= lo) & (hue <= hi) if lo <= hi else (hue >= lo) | (hue <= hi)
        if (lo, hi) == (0.0, 360.0):
            h[:] = True
        frac = levels / 255.0
        s = (frac >= self.saturation[0] - 1e-9) & (frac <= self.saturation[1] + 1e-9)
        v = (frac >= self.value[0] - 1e-9) & (frac <= self.value[1] + 1e-9)
        return h, s, v


@dataclass(frozen=True)
class ColourThresholds:
    """The HSV box of every :class:`ColourClass`. The defaults separate the simulator's palette
    (``sim_bridge.camera.Palette``) with margins of several noise standard deviations; a real
    team sets them from its own images (node parameters ``colour.<class>.hue`` etc.)."""

    carpet: HsvBox = HsvBox((90.0, 160.0), (0.35, 1.0), (0.2, 1.0))
    """Green carpet."""
    line: HsvBox = HsvBox((0.0, 360.0), (0.0, 0.25), (0.75, 1.0))
    """White lines."""
    yellow: HsvBox = HsvBox((40.0, 70.0), (0.5, 1.0), (0.4, 1.0))
    """Yellow goal and flag bands."""
    blue: HsvBox = HsvBox((205.0, 250.0), (0.5, 1.0), (0.3, 1.0))
    """Blue goal and flag bands."""
    ball: HsvBox = HsvBox((8.0, 38.0), (0.5, 1.0), (0.4, 1.0))
    """Orange ball."""
    cyan: HsvBox = HsvBox((170.0, 200.0), (0.5, 1.0), (0.4, 1.0))
    """Cyan team marker."""
    magenta: HsvBox = HsvBox((290.0, 340.0), (0.5, 1.0), (0.3, 1.0))
    """Magenta team marker."""
    dark: HsvBox = HsvBox((0.0, 360.0), (0.0, 1.0), (0.0, 0.185))
    """Dark robot bodies and other dark obstacles."""

    def __post_init__(self) -> None:
        for f in fields(self):
            if not isinstance(getattr(self, f.name), HsvBox):
                raise ValueError(f"ColourThresholds.{f.name} = {getattr(self, f.name)!r}: an "
                                 "HsvBox is needed")

    def box(self, c: ColourClass) -> HsvBox:
        """The box of class ``c``."""
        box: HsvBox = getattr(self, c.name.lower())
        return box

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> ColourThresholds:
        """From ``{"yellow.hue": [40, 70], "yellow.saturation": [...], ...}`` (the node's
        ``colour.*`` parameters without the prefix); missing keys keep their defaults, unknown
        ones are refused with the list of known ones."""
        known = {f"{f.name}.{part}" for f in fields(cls) for part in ("hue", "saturation",
                                                                      "value")}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"ColourThresholds: unknown keys {unknown}; known keys: "
                             f"{', '.join(sorted(known))}")
        boxes: dict[str, HsvBox] = {}
        default = cls()
        for f in fields(cls):
            base: HsvBox = getattr(default, f.name)
            parts = {p: data.get(f"{f.name}.{p}", getattr(base, p))
                     for p in ("hue", "saturation", "value")}
            try:
                boxes[f.name] = HsvBox(**parts)
            except ValueError as e:
                raise ValueError(f"ColourThresholds.{f.name}: {e}") from None
        return cls(**boxes)

    def to_mapping(self) -> dict[str, list[float]]:
        """The inverse of :meth:`from_mapping`."""
        out: dict[str, list[float]] = {}
        for f in fields(self):
            box: HsvBox = getattr(self, f.name)
            for part in ("hue", "saturation", "value"):
                out[f"{f.name}.{part}"] = [float(v) for v in getattr(box, part)]
        return out


class ColourTable:
    """The colour table of :class:`ColourThresholds`: per HSV channel a 256-entry table of class
    bits; :meth:`classify` ANDs the three (module doc). Immutable after construction."""

    def __init__(self, thresholds: ColourThresholds | None = None) -> None:
        self.thresholds = thresholds if thresholds is not None else ColourThresholds()
        lut = np.zeros((3, 1, 256), np.uint8)
        for c in ColourClass:
            for ch, mask in enumerate(self.thresholds.box(c).channel_masks()):
                lut[ch, 0, mask] |= np.uint8(c.bit)
        self._luts = tuple(np.ascontiguousarray(t) for t in lut)  # per channel: H, S, V

    def classify(self, pixels: np.ndarray, order: PixelOrder = "rgb") -> np.ndarray:
        """Class bits (uint8, shape ``pixels.shape[:2]``) of an ``(H, W, 3)`` uint8 image."""
        code = cv2.COLOR_RGB2HSV_FULL if order == "rgb" else cv2.COLOR_BGR2HSV_FULL
        # each channel extracted, looked up and ANDed into one buffer in place: a fifth faster
        # than a split (three new images) and two ANDs into new images, which in turn was a
        # fifth faster than the three-channel LUT of the interleaved image and a split of it
        hsv = cv2.cvtColor(pixels, code)
        lh, ls, lv = self._luts
        out: np.ndarray = cv2.LUT(cv2.extractChannel(hsv, 0), lh)
        cv2.bitwise_and(out, cv2.LUT(cv2.extractChannel(hsv, 1), ls), out)
        cv2.bitwise_and(out, cv2.LUT(cv2.extractChannel(hsv, 2), lv), out)
        return out

    def classify_colour(self, rgb: tuple[int, int, int]) -> set[ColourClass]:
        """The classes of one RGB colour (for checking thresholds against a palette)."""
        px = np.array([[rgb]], np.uint8)
        bits = int(self.classify(px)[0, 0])
        return {c for c in ColourClass if bits & c.bit}


class PolarSampler:
    """The precomputed unwarping of the omni image into the (bearing x radius) grid (module doc).

    ``bearing_samples`` rows of ``2 pi / bearing_samples`` each; columns from ``margin`` px
    outside ``r_min`` to ``margin`` px inside ``r_max`` in steps of ``radial_step`` px, so that no
    sample falls on a pixel of the masked centre or outside the mirror.
    """

    def __init__(self, mirror: MirrorModel, bearing_samples: int = 720,
                 radial_step: float = 1.0, margin: float = 1.0) -> None:
        if isinstance(bearing_samples, bool) or not isinstance(bearing_samples, int) \
                or not 36 <= bearing_samples <= 8192:
            raise ValueError(f"PolarSampler.bearing_samples = {bearing_samples!r}: an integer "
                             "in [36, 8192] is needed")
        if not (isinstance(radial_step, (int, float)) and 0.1 <= radial_step <= 8.0):
            raise ValueError(f"PolarSampler.radial_step = {radial_step!r}: a step in [0.1, 8] "
                             "px is needed")
        if not (isinstance(margin, (int, float)) and 0.0 <= margin <= 8.0):
            raise ValueError(f"PolarSampler.margin = {margin!r}: a margin in [0, 8] px is needed")
        r0, r1 = mirror.rho_min + margin, mirror.rho_max - margin
        n = math.floor((r1 - r0) / radial_step) + 1
        if n < 8:
            raise ValueError(f"PolarSampler: the mirror's annulus [{mirror.rho_min:.1f}, "
                             f"{mirror.rho_max:.1f}] px leaves {n} radial samples; 8 are needed")
        self.mirror = mirror
        self.rows = bearing_samples
        self.cols = n
        self.db = 2.0 * math.pi / bearing_samples
        """Bearing step of a row, rad."""
        self.dr = float(radial_step)
        """Radius step of a column, px."""
        self.bearings = -math.pi + (np.arange(self.rows) + 0.5) * self.db
        """Bearing of each row's centre, rad."""
        self.radii = r0 + np.arange(n) * self.dr
        """Image radius of each column, px."""
        self.elevations = mirror.radius_to_elevation_array(self.radii)
        """Elevation of each column, rad."""
        b = self.bearings[:, None]
        mx = (mirror.u0 + self.radii[None, :] * np.cos(b)).astype(np.float32)
        my = (mirror.v0 - self.radii[None, :] * np.sin(b)).astype(np.float32)
        self._map1, self._map2 = cv2.convertMaps(mx, my, cv2.CV_16SC2, nninterpolation=True)
        self.shape = (mirror.height, mirror.width)

    def unwarp(self, image: np.ndarray) -> np.ndarray:
        """The ``(rows, cols, channels)`` polar grid of an image of the mirror's size."""
        if image.shape[:2] != self.shape:
            raise ValueError(f"PolarSampler.unwarp: image of {image.shape[1]} x {image.shape[0]}"
                             f" px, the mirror model has {self.shape[1]} x {self.shape[0]}")
        out: np.ndarray = cv2.remap(image, self._map1, self._map2, cv2.INTER_NEAREST)
        return out

    def bearing(self, row: float) -> float:
        """Bearing of a fractional row position (0 = the lower boundary of row 0), wrapped."""
        return wrap_angle(-math.pi + row * self.db)

    def radius(self, col: float) -> float:
        """Image radius of a fractional column position (column k's centre at k), px."""
        return float(self.radii[0] + col * self.dr)

    def elevation(self, col: float) -> float:
        """Elevation of a fractional column position, rad."""
        return self.mirror.radius_to_elevation(self.radius(col))


def circular_runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True in a circular boolean array: ``(start, length)``, a run may wrap past the
    end (``start + length > len``); the whole array True is one run ``(0, len)``. In the order
    of their starts, except that the run holding element 0 comes last (it is the wrapping run,
    or the one a walk from the first False reaches last).

    The runs of the linear array are read from where its value changes (one numpy pass), the
    run at the start moved to the end and joined there with a run reaching the end."""
    a = np.asarray(flags, dtype=bool)
    n = a.size
    if n == 0:
        return []
    cuts = (np.flatnonzero(a[1:] != a[:-1]) + 1).tolist()
    head = bool(a[0])
    if not cuts:
        return [(0, n)] if head else []
    bounds = [0, *cuts, n]  # segment i is [bounds[i], bounds[i + 1]), True when i % 2 != head
    runs = [(bounds[i], bounds[i + 1] - bounds[i])
            for i in range(0 if head else 1, len(bounds) - 1, 2)]
    if head:
        s0, n0 = runs.pop(0)
        if len(bounds) % 2 == 0:  # an even count of segments: the last one is True too
            s1, n1 = runs.pop()
            runs.append((s1, n1 + n0))
        else:
            runs.append((s0, n0))
    return runs


@dataclass(frozen=True)
class Blob:
    """A connected region of the polar grid (joined across the -pi/pi seam).

    Rows ``row0 .. row0 + nrows - 1`` (modulo the grid's rows), columns ``col0 .. col1``.
    """

    row0: int
    nrows: int
    col0: int
    col1: int
    area: int
    """Number of polar samples."""
    labels: tuple[int, ...]
    """The connected-component labels it is made of."""

    def rows(self, total: int) -> np.ndarray:
        """Its row indices, in order from ``row0``."""
        return (self.row0 + np.arange(self.nrows)) % total


@dataclass(frozen=True)
class LabelBox:
    """The label image of :func:`blobs_in_box`: ``labels`` covers the grid's rows
    ``y0 .. y0 + labels.shape[0] - 1`` and columns ``x0 ..``; every label lies inside it (0
    outside)."""

    labels: np.ndarray
    x0: int
    y0: int

    def at(self, row: int, col: int) -> int:
        """The label of grid sample ``(row, col)``."""
        r, c = row - self.y0, col - self.x0
        h, w = self.labels.shape
        return int(self.labels[r, c]) if 0 <= r < h and 0 <= c < w else 0

    def window(self, grid: np.ndarray) -> np.ndarray:
        """The part of a grid of the mask's shape that the box covers (a view)."""
        h, w = self.labels.shape
        return grid[self.y0:self.y0 + h, self.x0:self.x0 + w]


def blobs_in_box(mask: np.ndarray, min_area: int = 1, max_count: int = 64
                 ) -> tuple[list[Blob], LabelBox]:
    """8-connected regions of a polar mask (nonzero = in), joined across the row seam, with at
    least ``min_area`` samples; at most ``max_count``, the largest first; and the labels
    (``cv2.connectedComponentsWithStats``'s) of the mask's bounding box only (no grid-sized label
    image is filled: the masks are sparse).

    Labelled within the bounding box of the mask, widened to even rows and columns: the
    labelling costs per sample of the box (a ball: 150 us of the whole grid, a few us of its
    box); BBDT works on 2 x 2 blocks, and a box at even coordinates gives the same blocks, so
    the same labels in the same order, as the grid. The statistics are read into Python lists
    once and the seam join, the areas and the blobs computed over them: a region is a handful
    of labels, where numpy's per-call overhead cost more than the work.
    """
    m = mask if mask.dtype == np.uint8 else mask.astype(np.uint8)
    rows = m.shape[0]
    bx, by, bw, bh = cv2.boundingRect(m)
    if bw == 0:  # nothing in the mask
        return [], LabelBox(np.zeros((0, 0), np.int32), 0, 0)
    x0, y0 = bx - bx % 2, by - by % 2
    box = m[y0:by + bh, x0:bx + bw]
    # BBDT (Grana): with statistics several times faster here than OpenCV's default, Spaghetti
    n, sub, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
        box, 8, cv2.CV_32S, cv2.CCL_BBDT)
    out: list[Blob] = []
    if n <= 1:
        return out, LabelBox(sub, x0, y0)
    st = stats.tolist()  # [left, top, width, height, area] of each label, in the box
    root = list(range(n))  # union-find over the labels, in Python ints (numpy scalars: slow)

    def find(i: int) -> int:
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    seam = False
    if y0 == 0 and by + bh == rows:  # the box holds both the first and the last row
        top, bottom = sub[0].tolist(), sub[-1].tolist()
        for k, here in enumerate(top):
            if not here:
                continue
            for other in bottom[max(0, k - 1):k + 2]:
                if other:
                    a, b = find(here), find(other)
                    if a != b:
                        root[max(a, b)] = min(a, b)
                    seam = True
    members: dict[int, list[int]] = {}
    area = [0] * n
    for i in range(1, n):
        g = find(i) if seam else i
        members.setdefault(g, []).append(i)
        area[g] += st[i][4]
    # the largest first, ties in label order (a stable sort of the labels)
    candidates = sorted((g for g in members if area[g] >= max(1, min_area)),
                        key=lambda g: -area[g])[:max_count]
    for g in candidates:
        parts = members[g]
        col0 = min(st[i][0] for i in parts) + x0
        col1 = max(st[i][0] + st[i][2] for i in parts) - 1 + x0
        if len(parts) == 1:
            row0, nrows = st[g][1] + y0, st[g][3]
        elif any(st[i][3] >= rows for i in parts):
            row0, nrows = 0, rows
        else:
            # parts touching the last row start the run, parts touching row 0 end it (the
            # box starts at row 0 here, so box rows are grid rows)
            row0 = min(st[i][1] for i in parts if st[i][1] + st[i][3] >= rows)
            end = max(st[i][1] + st[i][3] for i in parts if st[i][1] == 0)
            nrows = min(rows, rows - row0 + end)
        out.append(Blob(row0, nrows, col0, col1, area[g], tuple(parts)))
    return out, LabelBox(sub, x0, y0)
