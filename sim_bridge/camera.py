"""Omni-camera renderer of the simulator: the known scene projected through the mirror model
(``omni_vision.mirror``, eq. 31-32), in numpy/OpenCV, no pybullet and no ROS.

Why not pybullet: its TinyRenderer costs 3.3 ms for one small pinhole view and ``rayTestBatch``
40 ms for 14,400 rays (shared/ENVIRONMENT.md), while a match needs 8 cameras x 30 Hz = 240 images
per simulated second. The scene here is the field (``FieldGeometry``) plus the bodies' poses.

How (polar rendering; ``python bench/bench_camera.py`` measures it):

1. A polar buffer has one row per bearing (``bearing_samples``, 0.5 deg by default) and one column
   per image radius (``radial_samples``, about 1 px), i.e. per elevation of the linear mirror
   map, so each column below the horizon has one fixed ground distance.
2. Carpet: a top-down texture of the carpet and its white lines is rasterised once
   (``texture_resolution``, 2 cm). Each frame one ``cv2.transform`` moves the precomputed ground
   points of all polar samples (base_link) into texture coordinates for the pose, rounded to
   fixed point by ``cv2.convertMaps``, and one ``cv2.remap`` looks the carpet up straight into
   the polar buffer; beyond the texture is the floor outside the boundary. Above the horizon is
   ``background``, copied from a prepared block. (Remap's own rounding of a float map cost
   twice that conversion; a copy of the carpet and a broadcast of the background colour 9 and
   35 us: same images.)
3. Vertical objects: for every object, over the bearing rows its angular extent can reach (a
   window from its silhouette's bearings, so a flag costs a few rows, not 720), the 2-D ray of a
   row meets the object at one horizontal distance t, and the object covers the samples of the
   row whose ray height ``focus_height + t tan(elevation)`` lies on it, unless a nearer object
   has taken the sample (a depth buffer per polar sample): exact occlusion, since in one row
   every object is a single surface at one distance. (An earlier version painted all objects
   over all rows in painter's order: the same images, measured pixel for pixel, at a third more
   CPU.) The rows of all objects are computed in one pass of numpy calls and the samples they
   cover resolved together: one object at a time, numpy's call overhead made the objects 1.13 ms
   of a 1.75 ms image, together 0.52 of 1.06 ms (CPU, bench_camera's match states, one OpenCV
   thread), the same images pixel for pixel (1,500 scenes compared). What a row of an object
   covers is a run of radius columns per colour band, written far to near (``_fill``). Goals
   are boxes:
   a back wall and two side walls (goal colour inside, ``goal_outside`` outside; no roof: it is
   above the viewpoint), two posts (cylinders) and a crossbar, all in the goal colour; corner
   flags are cylinders with three equal bands (``FieldGeometry.flags()``, bottom to top); robots
   (``RobotDisc``) are dark cylinders with the team marker band near the top and a dark top face
   (seen since the top is below the viewpoint); the ball is a sphere (exact silhouette).
4. One ``cv2.remap`` with a precomputed fixed-point map turns the polar buffer into the omni
   image; outside ``[r_min, r_max]`` it shows ``mask``: the disc in the centre is the robot's own
   body and camera seen in the mirror (the rendering robot is not otherwise drawn), the corners are
   outside the mirror.
5. Optional pixel noise: additive zero-mean Gaussian, ``noise_std`` grey levels, rounded to
   integers, from ``numpy.random.default_rng(seed)``: a pool of two images' worth of samples is
   drawn once, and each image takes the window of it at a fresh random offset (a new normal draw
   per image would cost 1.7 ms, more than the rendering). Within an image the noise is
   independent per pixel and channel; across images a pixel gets a different sample unless two
   offsets coincide. The default palette stays within grey levels 16..240, so the clipping at
   0 and 255 leaves the mean unchanged for small noise. Same seed, same images.

Limits: the carpet is point-sampled, so near the horizon, where one sample spans a metre of
ground, lines alias; shadows, lighting and lens blur are not modelled (``interpolation="linear"``
smooths edges by one sample).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

import cv2
import numpy as np

from omni_runtime.field import FieldGeometry
from omni_vision.mirror import MirrorModel

__all__ = ["MARKER_GAP", "MARKER_HEIGHT", "OmniCameraRenderer", "Palette", "RobotDisc"]

RGB = tuple[int, int, int]

MARKER_HEIGHT = 0.10
"""Height of a robot's team marker band, m."""
MARKER_GAP = 0.03
"""Gap from the band's top to the robot's top, m."""


@dataclass(frozen=True)
class Palette:
    """RGB colours of the rendered scene (0..255 each). Invalid values raise ValueError."""

    carpet: RGB = (40, 140, 50)
    """Green carpet, inside the boundary (field plus margin)."""
    line: RGB = (235, 235, 235)
    """White lines: touch and goal lines, centre line and circle, penalty areas."""
    yellow: RGB = (230, 200, 30)
    """Yellow goal (at -x) and the yellow flag bands."""
    blue: RGB = (30, 70, 200)
    """Blue goal (at +x) and the blue flag bands."""
    ball: RGB = (240, 120, 20)
    """Orange ball."""
    cyan: RGB = (30, 200, 220)
    """Team marker of the cyan team."""
    magenta: RGB = (210, 40, 170)
    """Team marker of the magenta team."""
    robot: RGB = (30, 30, 30)
    """Dark robot bodies."""
    goal_outside: RGB = (170, 170, 170)
    """Outer faces of the goals' back and side walls."""
    outside: RGB = (70, 70, 70)
    """Floor beyond the carpet's boundary."""
    background: RGB = (50, 50, 60)
    """Everything above the horizon that is not a modelled object."""
    mask: RGB = (16, 16, 16)
    """The robot's own body in the image centre, and the image outside the mirror."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, (tuple, list)) and len(value) == 3 and all(
                isinstance(c, (int, np.integer)) and not isinstance(c, bool) and 0 <= c <= 255
                for c in value)
            if not ok:
                raise ValueError(f"Palette.{f.name} = {value!r}: three integers 0..255 (R, G, B) "
                                 "are needed")
            object.__setattr__(self, f.name, tuple(int(c) for c in value))


@dataclass(frozen=True)
class RobotDisc:
    """A robot as the camera sees it: a cylinder at (x, y) in the field frame, m."""

    x: float
    y: float
    radius: float = 0.25
    height: float = 0.6
    team: Literal["cyan", "magenta"] = "cyan"

    def __post_init__(self) -> None:
        for name in ("x", "y", "radius", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError(f"RobotDisc.{name} = {value!r}: a finite number is needed")
            object.__setattr__(self, name, float(value))
        if self.radius <= 0.0:
            raise ValueError(f"RobotDisc.radius = {self.radius!r}: a radius > 0 m is needed")
        if self.height <= MARKER_HEIGHT + MARKER_GAP:
            raise ValueError(f"RobotDisc.height = {self.height!r}: more than "
                             f"{MARKER_HEIGHT + MARKER_GAP} m (the marker band) is needed")
        if self.team not in ("cyan", "magenta"):
            raise ValueError(f"RobotDisc.team = {self.team!r}: 'cyan' or 'magenta' is needed")


def _finite_tuple(name: str, value: Sequence[float], n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"render: {name} = {value!r}: {n} finite numbers are needed") from None
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ValueError(f"render: {name} = {value!r}: {n} finite numbers are needed")
    return out


class OmniCameraRenderer:
    """Renders the omni-camera image of a robot at a pose (module doc: how, and the limits).

    ``render`` returns a ``(mirror.height, mirror.width, 3)`` uint8 RGB image following the
    conventions of ``omni_vision.mirror``. Not thread-safe: it reuses its buffers.
    """

    def __init__(self, field: FieldGeometry, mirror: MirrorModel,
                 colours: Palette | None = None, noise_std: float = 0.0, seed: int = 0, *,
                 bearing_samples: int = 720, radial_samples: int | None = None,
                 texture_resolution: float = 0.02,
                 interpolation: Literal["nearest", "linear"] = "nearest") -> None:
        if isinstance(noise_std, bool) or not isinstance(noise_std, (int, float)) \
                or not math.isfinite(noise_std) or not 0.0 <= noise_std <= 64.0:
            raise ValueError(f"OmniCameraRenderer.noise_std = {noise_std!r}: grey levels in "
                             "[0, 64] are needed")
        if isinstance(bearing_samples, bool) or not isinstance(bearing_samples, int) \
                or not 36 <= bearing_samples <= 8192:
            raise ValueError(f"OmniCameraRenderer.bearing_samples = {bearing_samples!r}: an "
                             "integer in [36, 8192] is needed")
        if radial_samples is None:
            radial_samples = max(8, math.ceil(mirror.rho_max - mirror.rho_min))
        if isinstance(radial_samples, bool) or not isinstance(radial_samples, int) \
                or not 8 <= radial_samples <= 8192:
            raise ValueError(f"OmniCameraRenderer.radial_samples = {radial_samples!r}: an "
                             "integer in [8, 8192] is needed")
        if isinstance(texture_resolution, bool) \
                or not isinstance(texture_resolution, (int, float)) \
                or not 0.002 <= texture_resolution <= 0.2:
            raise ValueError(f"OmniCameraRenderer.texture_resolution = {texture_resolution!r}: "
                             "a texel size in [0.002, 0.2] m is needed")
        if interpolation not in ("nearest", "linear"):
            raise ValueError(f"OmniCameraRenderer.interpolation = {interpolation!r}: 'nearest' "
                             "or 'linear' is needed")
        self.field = field
        self.mirror = mirror
        self.colours = colours if colours is not None else Palette()
        self.noise_std = float(noise_std)
        self._rng = np.random.default_rng(seed)
        self._nb = bearing_samples
        self._nr = radial_samples
        self._db = 2.0 * math.pi / bearing_samples
        self._res = float(texture_resolution)
        pal = self.colours

        # polar samples: row j is bearing -pi + j db, column k radius r_min + (k + 1/2) dr
        m = mirror
        self._dr = (m.rho_max - m.rho_min) / self._nr
        radii = m.rho_min + (np.arange(self._nr) + 0.5) * self._dr
        self._elev = m.radius_to_elevation_array(radii)
        self._tan = np.tan(self._elev)
        self._nground = int(np.count_nonzero(self._elev < 0.0))
        bearings = -math.pi + np.arange(self._nb) * self._db
        self._cb = np.cos(bearings)
        self._sb = np.sin(bearings)
        dist = m.focus_height / np.tan(-self._elev[:self._nground])
        self._ground = np.dstack([np.outer(self._cb, dist),
                                  np.outer(self._sb, dist)]).astype(np.float32)

        # polar buffer: column 0 and nr + 1 are the mask, row nb repeats row 0 (wrap)
        self._polar = np.empty((self._nb + 1, self._nr + 2, 3), np.uint8)
        self._polar[:, 0] = pal.mask
        self._polar[:, -1] = pal.mask
        self._scene = self._polar[:self._nb, 1:self._nr + 1]
        self._polar_items = self._polar.view("V3").reshape(-1)  # a view: one item per sample
        self._outside = tuple(float(c) for c in pal.outside)
        self._texture, self._x0, self._y0 = self._rasterise(field, pal, self._res)

        # final map: image pixel -> (radius column, bearing row) of the polar buffer
        vv, uu = np.mgrid[0:m.height, 0:m.width].astype(np.float64)
        r = np.hypot(uu - m.u0, vv - m.v0)
        b = np.arctan2(m.v0 - vv, uu - m.u0)
        col = (r - m.rho_min) / self._dr + 0.5
        col = np.where(r < m.rho_min, 0.0, np.where(r > m.rho_max, self._nr + 1.0, col))
        row = (b + math.pi) / self._db
        nearest = interpolation == "nearest"
        self._map1, self._map2 = cv2.convertMaps(col.astype(np.float32), row.astype(np.float32),
                                                 cv2.CV_16SC2, nninterpolation=nearest)
        self._interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR

        self._build_static(field, pal)
        # the render's buffers: carpet lookup, the polar buffer's carpet and sky
        self._maps = np.empty(self._ground.shape, np.float32)
        self._imaps = np.empty(self._ground.shape, np.int16)
        self._no_map = np.empty(0, np.float32)  # (maps in one 2-channel array)
        self._carpet = self._scene[:, :self._nground]
        self._sky = self._scene[:, self._nground:]
        self._sky_template = np.empty(self._sky.shape, np.uint8)
        self._sky_template[:] = pal.background
        self._tan_padded = np.concatenate(([-math.inf], self._tan, [math.inf]))
        self._wx = np.empty(self._nb)
        self._wy = np.empty(self._nb)

        self._npix = m.height * m.width * 3
        self._noise: tuple[np.ndarray, np.ndarray] | None = None
        if self.noise_std > 0.0:
            pool = self._rng.standard_normal(2 * self._npix, dtype=np.float32)
            noise = np.rint(pool * self.noise_std)
            # as a positive and a negative part: two saturating uint8 operations add it with
            # the clipping at 0 and 255 (a quarter of the cost of an int16 addition)
            self._noise = (np.clip(noise, 0, 255).astype(np.uint8),
                           np.clip(-noise, 0, 255).astype(np.uint8))

    # ---- set-up --------------------------------------------------------------------------
    @staticmethod
    def _rasterise(f: FieldGeometry, pal: Palette,
                   res: float) -> tuple[np.ndarray, float, float]:
        """Top-down texture of the carpet (field plus margin) with its lines; row = y."""
        ex, ey = f.half_length + f.margin, f.half_width + f.margin
        nx, ny = math.ceil(2.0 * ex / res), math.ceil(2.0 * ey / res)
        x0, y0 = -nx * res / 2.0, -ny * res / 2.0
        X = x0 + (np.arange(nx) + 0.5) * res
        Y = y0 + (np.arange(ny) + 0.5) * res
        ax, ay = np.abs(X)[None, :], np.abs(Y)[:, None]
        hl, hw, w = f.half_length, f.half_width, f.line_width / 2.0
        px, pw = f.half_length - f.penalty_area_depth, f.penalty_area_width / 2.0

        def near(a: np.ndarray, at: float) -> np.ndarray:
            return np.abs(a - at) <= w

        # lines are centred on their nominal positions
        line = (near(ay, hw) & (ax <= hl + w)) | (near(ax, hl) & (ay <= hw + w))
        line |= (ax <= w) & (ay <= hw)
        line |= near(np.hypot(X[None, :], Y[:, None]), f.centre_circle_radius)
        line |= near(ax, px) & (ay <= pw + w)
        line |= near(ay, pw) & (ax >= px - w) & (ax <= hl)
        tex = np.empty((ny, nx, 3), np.uint8)
        tex[:] = pal.carpet
        tex[line] = pal.line
        return tex, x0, y0

    def _build_static(self, f: FieldGeometry, pal: Palette) -> None:
        """Flags and goal posts as cylinders, goal walls and crossbars as vertical rectangles;
        the colour table of all objects (a banded object has four entries, bottom to top)."""
        table: list[RGB] = []

        def colours(*rgb: RGB) -> int:
            table.extend(rgb)
            return len(table) - len(rgb)

        inf = math.inf
        Edges = tuple[float, float, float]
        cyl: list[tuple[float, float, float, float, Edges, int]] = []
        for flag in f.flags():
            band = f.flag_height / 3.0
            bands = [getattr(pal, c) for c in flag.bands]
            cyl.append((flag.x, flag.y, f.flag_radius, f.flag_height,
                        (band, 2.0 * band, inf), colours(*bands, bands[-1])))
        walls: list[tuple[Any, ...]] = []
        outside = colours(pal.goal_outside)
        for goal in ("yellow", "blue"):
            colour = colours(getattr(pal, goal))
            gx, _ = f.goal_centre(goal)
            back = gx + math.copysign(f.goal_depth, gx)
            hw, h = f.goal_width / 2.0, f.goal_height
            ix = (gx + back) / 2.0
            # start, extent, height range, a point inside the goal, colours inside / outside
            for ax, ay, bx, by in ((back, -hw, back, hw), (gx, hw, back, hw),
                                   (gx, -hw, back, -hw)):
                walls.append((ax, ay, bx - ax, by - ay, 0.0, h, ix, 0.0, colour, outside))
            (p1x, p1y), (p2x, p2y) = f.goal_posts(goal)
            walls.append((p1x, p1y, p2x - p1x, p2y - p1y, h - 2.0 * f.post_radius, h, ix, 0.0,
                          colour, colour))  # the crossbar: goal colour from both sides
            for x, y in ((p1x, p1y), (p2x, p2y)):
                cyl.append((x, y, f.post_radius, h, (inf, inf, inf), colour))
        self._static_cyl = cyl
        self._walls = walls
        self._robot_colour = {team: colours(pal.robot, getattr(pal, team), pal.robot, pal.robot)
                              for team in ("cyan", "magenta")}
        self._ball_colour = colours(pal.ball)
        colours(pal.mask, pal.mask, pal.mask)  # the empty bands 1-3 of the last object
        self._colour_items = np.array(table, np.uint8).view("V3").reshape(-1)

    # ---- rendering -----------------------------------------------------------------------
    def render(self, pose: Sequence[float], robots: Sequence[RobotDisc] = (),
               ball: Sequence[float] | None = None) -> np.ndarray:
        """Omni image of the camera of a robot at ``pose`` = (x, y, theta) (field frame, m and
        rad), with the other ``robots`` and the ``ball`` = (x, y, z of its centre, m) or None.
        A robot disc that contains the camera (the rendering robot itself) is skipped."""
        px, py, th = _finite_tuple("pose", pose, 3)
        bxyz = None if ball is None else _finite_tuple("ball", ball, 3)
        for rb in robots:
            if not isinstance(rb, RobotDisc):
                raise ValueError(f"render: robots must be RobotDisc, got {rb!r}")
        c, s = math.cos(th), math.sin(th)
        res = self._res
        affine = np.array([[c / res, -s / res, (px - self._x0) / res - 0.5],
                           [s / res, c / res, (py - self._y0) / res - 0.5]])
        # the carpet: texture coordinates of the ground samples, rounded to fixed point by
        # convertMaps (as remap rounds a float map for INTER_NEAREST: the same texels, at half
        # the cost of remap's own conversion), looked up straight into the polar buffer
        cv2.transform(self._ground, affine, dst=self._maps)
        cv2.convertMaps(self._maps, self._no_map, cv2.CV_16SC2, dstmap1=self._imaps,
                        nninterpolation=True)
        cv2.remap(self._texture, self._imaps, None, cv2.INTER_NEAREST, dst=self._carpet,
                  borderMode=cv2.BORDER_CONSTANT, borderValue=self._outside)
        np.copyto(self._sky, self._sky_template)
        # world directions of the bearing rows
        np.subtract(c * self._cb, s * self._sb, out=self._wx)
        np.add(s * self._cb, c * self._sb, out=self._wy)
        self._objects(px, py, th, robots, bxyz)
        self._polar[self._nb] = self._polar[0]
        img = cv2.remap(self._polar, self._map1, self._map2, self._interp)
        if self._noise is not None:
            up, down = self._noise
            off = int(self._rng.integers(0, up.size - self._npix + 1))
            cv2.add(img, up[off:off + self._npix].reshape(img.shape), dst=img)
            cv2.subtract(img, down[off:off + self._npix].reshape(img.shape), dst=img)
        return img

    def _span(self, lo: float, hi: float) -> tuple[int, int]:
        """First bearing row and number of rows whose rays lie in ``[lo, hi]`` (robot frame,
        rad, any turn), with one row of margin each side (the hit tests decide exactly within
        it), wrapping through the bearing -pi = pi: all rows from row 0 for a wider span."""
        j0 = math.floor((lo + math.pi) / self._db) - 1
        n = math.ceil((hi + math.pi) / self._db) + 2 - j0
        return (0, self._nb) if n >= self._nb else (j0 % self._nb, n)

    def _objects(self, px: float, py: float, th: float, robots: Sequence[RobotDisc],
                 ball: tuple[float, ...] | None) -> None:
        """Every object into the scene, each only over the bearing rows it can cover: per row
        the distance t where the ray meets it, its depth (the ray's first contact) and the
        height range [z0, z1] it covers at t, and whether the ray meets it at all (see
        :meth:`_fill`).

        The rows of all objects are computed together, one numpy call per step for all the
        cylinders, one for all the walls, one for the ball (per object, as before, numpy's call
        overhead cost more than the arithmetic: module docstring); per object only its span of
        rows, its band edges and first colour are found in Python."""
        h_f = self.mirror.focus_height
        inf = math.inf
        spans: list[tuple[int, int]] = []
        # per object: three band edges and its first colour in the colour table
        bands: list[tuple[float, float, float, int]] = []
        # cylinders (flags, posts, robots): x, y, r^2, height, h_f - height
        cyl: list[tuple[float, float, float, float, float]] = []
        robot_cyl = ((r.x, r.y, r.radius, r.height,
                      (r.height - MARKER_GAP - MARKER_HEIGHT, r.height - MARKER_GAP, r.height),
                      self._robot_colour[r.team]) for r in robots)
        for cx, cy, radius, height, edges, colour in (*self._static_cyl, *robot_cyl):
            ox, oy = cx - px, cy - py
            dist = math.hypot(ox, oy)
            if dist <= radius:  # the camera's own robot
                continue
            b, half = math.atan2(oy, ox) - th, math.asin(radius / dist)
            spans.append(self._span(b - half, b + half))
            cyl.append((ox, oy, radius * radius, height, h_f - height))
            bands.append((*edges, colour))
        # goal walls and crossbars: start, extent, the camera's side, height range
        walls: list[tuple[float, ...]] = []
        for ax, ay, ex, ey, z0, z1, ix, iy, colour_in, colour_out in self._walls:
            ax, ay, ix, iy = ax - px, ay - py, ix - px, iy - py
            a = math.atan2(ay, ax) - th
            turn = math.remainder(math.atan2(ay + ey, ax + ex) - th - a, 2.0 * math.pi)
            spans.append(self._span(a + min(0.0, turn), a + max(0.0, turn)))
            cam_side = ax * ey - ay * ex
            inside = (ex * (iy - ay) - ey * (ix - ax)) * cam_side > 0.0
            walls.append((ax, ay, ex, ey, cam_side, z0, z1))
            bands.append((inf, inf, inf, colour_in if inside else colour_out))
        R = self.field.ball_radius
        if ball is not None:  # a sphere: exact silhouette
            bx, by, dz = ball[0] - px, ball[1] - py, ball[2] - h_f
            dist = math.hypot(bx, by)
            if dist > R:
                b, half = math.atan2(by, bx) - th, math.asin(R / dist)
                spans.append(self._span(b - half, b + half))
                bands.append((inf, inf, inf, self._ball_colour))
            else:
                ball = None
        nc, nw = len(cyl), len(walls)
        first, lens = np.array(spans).T
        ends = lens.cumsum()
        idx = (first - ends + lens).repeat(lens) + np.arange(ends[-1])
        idx %= self._nb
        wx, wy = self._wx[idx], self._wy[idx]
        nci, ncw = int(ends[nc - 1]) if nc else 0, int(ends[nc + nw - 1])
        t, depth, z0, z1 = np.empty((4, len(idx)))
        hit = np.empty(len(idx), bool)
        with np.errstate(all="ignore"):  # misses: their depth is inf, the rest is not used
            cx, cy, r2, height, h_down = np.repeat(np.array(cyl).reshape(-1, 5).T, lens[:nc],
                                                   axis=1)
            cwx, cwy = wx[:nci], wy[:nci]
            proj = cx * cwx + cy * cwy
            perp = cx * cwy - cy * cwx
            disc = r2 - perp * perp
            chord = np.sqrt(np.maximum(disc, 0.0))
            t_c = np.subtract(proj, chord, out=t[:nci])
            np.logical_and(disc >= 0.0, t_c > 0.0, out=hit[:nci])
            z0[:nci] = 0.0
            # a top below the viewpoint is seen as a cap up to where the ray leaves it
            z1[:nci] = np.where(height >= h_f, height, h_f - t_c * h_down / (proj + chord))
            ax, ay, ex, ey, cam_side, z0[nci:ncw], z1[nci:ncw] = np.repeat(
                np.array(walls).reshape(-1, 7).T, lens[nc:nc + nw], axis=1)
            wwx, wwy = wx[nci:ncw], wy[nci:ncw]
            den = wwx * ey - wwy * ex
            t_w = np.divide(cam_side, den, out=t[nci:ncw])
            along = (ax * wwy - ay * wwx) / den
            np.logical_and(t_w > 0.0, (along >= 0.0) & (along <= 1.0), out=hit[nci:ncw])
            depth[:ncw] = t[:ncw]
            if ball is not None:
                bwx, bwy = wx[ncw:], wy[ncw:]
                t0 = np.add(bx * bwx, by * bwy, out=t[ncw:])
                perp = bx * bwy - by * bwx
                rho = np.sqrt(np.maximum(R * R - perp * perp, 0.0))
                np.logical_and(rho > 0.0, t0 > 0.0, out=hit[ncw:])
                np.subtract(t0, rho, out=depth[ncw:])
                # the section of the sphere in a row's vertical plane is a circle of radius
                # rho at (t0, dz): the elevations within asin(rho / |centre|) of its centre's
                centre = np.arctan2(dz, t0)
                half_e = np.arcsin(np.minimum(rho / np.hypot(t0, dz), 1.0))
                lim = math.pi / 2.0 - 1e-6
                z0[ncw:] = h_f + t0 * np.tan(np.clip(centre - half_e, -lim, lim))
                z1[ncw:] = h_f + t0 * np.tan(np.clip(centre + half_e, -lim, lim))
        self._fill(idx, t, depth, z0, z1, hit, lens, np.array(bands))

    def _fill(self, row: np.ndarray, t: np.ndarray, depth: np.ndarray, z0: np.ndarray,
              z1: np.ndarray, hit: np.ndarray, lens: np.ndarray, bands: np.ndarray) -> None:
        """Objects into the scene from their rows: per row its bearing row index, t, depth,
        the height range [z0, z1] and whether the ray meets the object; per object its number
        of rows (the rows of an object are consecutive) and its three band edges (ascending;
        inf: one colour) and first colour in the colour table.

        A sample of a row is covered by an object if its ray height ``focus_height + t
        tan(elevation)`` lies in [z0, z1] and its elevation within the object's range over the
        rows it meets; of the objects covering it, the nearest (least depth; on a tie the first)
        paints it: exact occlusion, since in one row every object is a single surface at one
        distance. A band edge splits the colours: above the i-th edge is colour i + 1.

        How, with few numpy calls and none per sample but the last three: the ray height
        rises with the radius column k (``tan`` ascends), so what a row of an object covers is
        a run of columns per colour band, cut where the height passes z0, the band edges and z1
        (:meth:`_first_above`, exactly the comparisons of the rule above); the runs are written
        as one ``np.put``, the rows ordered by depth from far to near (on a tie the later
        object first), so the nearest object is written last and stays (an earlier version
        compared every candidate sample with a depth buffer by ``np.minimum.at``: the same
        images pixel for pixel, at some 15 % more CPU for this step)."""
        sel = np.flatnonzero(hit)
        if not len(sel):
            return
        h_f = self.mirror.focus_height
        # each object's elevation range over the rows it meets: its radius columns [k0, k1)
        per_obj = np.add.reduceat(hit, lens.cumsum() - lens, dtype=np.intp)
        met = per_obj > 0
        runs = per_obj[met]
        starts = runs.cumsum() - runs
        th, z0h, z1h = t[sel], z0[sel], z1[sel]
        lo = np.minimum.reduceat(np.arctan2(z0h - h_f, th), starts)
        hi = np.maximum.reduceat(np.arctan2(z1h - h_f, th), starts)
        k0 = self._elev.searchsorted(lo, "left").repeat(runs)
        k1 = self._elev.searchsorted(hi, "right").repeat(runs)
        edges = bands[met].repeat(runs, axis=0)
        # far to near, a tie later object first (stable sort, reversed)
        order = depth[sel].argsort(kind="stable")[::-1]
        sel, th, k0, k1, edges = sel[order], th[order], k0[order], k1[order], edges[order]
        # per row the first column above z0 (z >= z0: z > the float below z0), above each band
        # edge and above z1
        bounds = np.empty((len(sel), 5))
        bounds[:, 0] = np.nextafter(z0h[order], -math.inf)
        bounds[:, 1:4] = edges[:, :3]
        bounds[:, 4] = z1h[order]
        k = self._first_above(th, bounds)
        # band i covers [max(k_z0, k_edge i-1, k0), min(k_z1, k_edge i, k1)), i = 0..3
        lower = np.maximum(np.maximum(k[:, :4], k[:, :1]), k0[:, None])
        upper = np.minimum(np.minimum(k[:, 1:], k[:, 4:]), k1[:, None])
        n = np.maximum(upper - lower, 0).ravel()
        # into the polar buffer as one 3-byte item per sample (a third of the cost of a 2-D
        # index of the RGB scene)
        base = (row[sel] * (self._nr + 2) + 1)[:, None] + lower
        colour = edges[:, 3].astype(np.intp)[:, None] + np.arange(4)
        ends = n.cumsum()
        at = (base.ravel() - ends + n).repeat(n) + np.arange(ends[-1])
        np.put(self._polar_items, at, self._colour_items[colour.ravel()].repeat(n))

    def _first_above(self, t: np.ndarray, bounds: np.ndarray) -> np.ndarray:
        """Per row i and bound v = ``bounds[i, j]``, the first radius column k whose ray height
        ``focus_height + t[i] tan(elevation_k)`` (as :meth:`_fill` computes it) is above v;
        ``radial_samples`` if none is.

        The height is monotonic in k (t > 0, rounding keeps the order), so the column is the
        first where that comparison turns true. ``searchsorted`` of ``(v - focus_height) / t``
        among the tangents finds it but for rounding; the comparisons themselves then move each
        guess a column down while the one below is above v and a column up while its own is
        not, until no guess moves (one round that checks them all, in practice)."""
        h_f, nr = self.mirror.focus_height, self._nr
        tan = self._tan_padded  # -inf, the tangents, +inf: the column below 0 is never above
        t = t[:, None]
        k = self._tan.searchsorted((bounds - h_f) / t, "right")
        while True:
            down = h_f + t * tan[k] > bounds
            up = (k < nr) & (h_f + t * tan[k + 1] <= bounds)
            if not (down.any() or up.any()):
                return k
            k += up
            k -= down
