"""Vision self-localization accuracy over the field (chapter 5.2-5.3), pure core, no simulator.

Run from the repository root: ``python bench/bench_localization.py [--json] [--draws 30]``.

1. The sensitivity map of Fig. 12 (eq. 35-37): the position error of the arc method per radian
   of noise on each of alpha, beta, gamma (numerical partial derivatives through the method,
   averaging of the consistent set included), over the whole field on a 0.1 m grid, and the
   largest relative sensitivity |S| of eq. 37. Written as ``out/localization_sensitivity.png``
   (matplotlib Agg), with the goals, the flags, the flag rings and the "danger circles" on which
   the three arc landmarks and the robot are concyclic.
2. Vision-only error maps under angular noise: every bearing and every flag elevation (which
   gives the flag distance through the mirror map) with Gaussian noise of 0.5 deg and of 1 deg
   (the chapter gives no figure; 0.5 deg is this project's assumption), ``--draws`` random
   headings per point, arcs only and arcs with the flags inside the ring of Fig. 13. The grid
   is of Chebyshev points (24 x 16), densest at the lines and so at the corners. Printed as a
   table of RMS errors (corner: within 1.5 m of a field corner; mid-field: |x| <= 3 m and
   |y| <= 2 m), and drawn as ``out/localization_error_maps.png``.
3. Fusion on a synthetic run (no simulator, no ROS): a 40 s loop near the lines through all four
   corner regions at up to 2 m/s while turning, odometry with a 2 % / -1 % / 1 % scale error on
   its increments, vision every third 100 Hz tick with the 0.5 deg noise; eq. 41 and the EKF,
   each with and without the flags. RMS and largest error of the fused pose, fixes gated.

Seeded; prints figures, asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from omni_kinematics.geometry import wrap_angle
from omni_localization.fusion import make_fusion, odometry_increment
from omni_localization.localizer import LocalizerConfig, VisionLocalizer, vision_error
from omni_localization.noise import AngularNoise
from omni_localization.sensitivity import SensitivityMap, sensitivity_map
from omni_localization.sightings import Fix, Pose, sightings_at
from omni_runtime.field import FieldGeometry

OUT = Path(__file__).resolve().parents[1] / "out"
CORNER_RADIUS = 1.5  # m from a field corner
MID = (3.0, 2.0)  # |x|, |y| bounds of mid-field, m


def chebyshev(n: int, half: float) -> np.ndarray:
    """n Chebyshev points in (-half, half): densest at the ends."""
    return half * np.cos(np.pi * (np.arange(n) + 0.5) / n)[::-1]


def regions(geometry: FieldGeometry, xs: np.ndarray, ys: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """Masks (len(ys), len(xs)) of the corner and the mid-field points."""
    X, Y = np.meshgrid(xs, ys)
    corner = np.hypot(geometry.half_length - np.abs(X),
                      geometry.half_width - np.abs(Y)) <= CORNER_RADIUS
    mid = (np.abs(X) <= MID[0]) & (np.abs(Y) <= MID[1])
    return corner, mid


def _rms(values: np.ndarray) -> float:
    v = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(v * v))) if v.size else math.nan


def _draw_field(ax: Any, geometry: FieldGeometry, config: LocalizerConfig | None = None) -> None:
    from matplotlib.patches import Circle, Rectangle

    g = geometry
    ax.add_patch(Rectangle((-g.half_length, -g.half_width), g.length, g.width, fill=False,
                           color="grey", lw=1.0, zorder=3))
    ax.plot([0.0, 0.0], [-g.half_width, g.half_width], color="grey", lw=0.6, zorder=3)
    for name, colour in (("yellow", "gold"), ("blue", "royalblue")):
        (x1, y1), (x2, y2) = g.goal_posts(name)
        ax.plot([x1, x2], [y1, y2], color=colour, lw=4.0, solid_capstyle="butt")
    for f in g.flags():
        ax.plot(f.x, f.y, "o", color="orange", ms=4)
        if config is not None and config.use_flags:
            for r, ls in ((config.flag_inner, "-"), (config.flag_outer, "--")):
                ax.add_patch(Circle((f.x, f.y), r, fill=False, color="orange", lw=0.8, ls=ls))
    # danger circles: the near posts and the far centre are concyclic with the robot there
    half = g.goal_width / 2 + g.post_radius
    for sign in (1.0, -1.0):
        cx = sign * half * half / (4 * g.half_length)
        r = math.hypot(g.half_length - abs(cx), half)
        ax.add_patch(Circle((cx, 0.0), r, fill=False, color="cyan", lw=0.8, ls=":", zorder=3))
    ax.set_xlim(-g.half_length - g.margin, g.half_length + g.margin)
    ax.set_ylim(-g.half_width - g.margin, g.half_width + g.margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (blue goal at +x)")
    ax.set_ylabel("y [m]")


def draw_sensitivity(smap: SensitivityMap, geometry: FieldGeometry, path: Path) -> None:
    """Fig. 12: error per degree of angle noise, and the relative sensitivity of eq. 37."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, 2, figsize=(15, 5.2), constrained_layout=True)
    per_degree = smap.error * math.pi / 180.0
    im = axes[0].pcolormesh(smap.xs, smap.ys, per_degree, shading="nearest", cmap="magma",
                            norm=LogNorm(vmin=0.005, vmax=5.0))
    fig.colorbar(im, ax=axes[0], label="position error per degree of angle noise [m]")
    axes[0].set_title("Arc method: sensitivity to angle noise (eq. 35-36), cf. Fig. 12")
    _draw_field(axes[0], geometry)
    rel = smap.max_relative()
    im = axes[1].pcolormesh(smap.xs, smap.ys, rel, shading="nearest", cmap="viridis",
                            norm=LogNorm(vmin=0.1, vmax=1e3))
    fig.colorbar(im, ax=axes[1], label="max |S| over x, y and alpha, beta, gamma (eq. 37)")
    axes[1].set_title("Relative sensitivity S = (a/p) dp/da (undefined on the axes)")
    _draw_field(axes[1], geometry)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_errors(maps: dict[str, np.ndarray], xs: np.ndarray, ys: np.ndarray,
                geometry: FieldGeometry, configs: dict[str, LocalizerConfig], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, len(maps), figsize=(7.5 * len(maps), 5.2),
                             constrained_layout=True, squeeze=False)
    for ax, (name, err) in zip(axes[0], maps.items(), strict=True):
        im = ax.pcolormesh(xs, ys, err, shading="nearest", cmap="magma",
                           norm=LogNorm(vmin=0.005, vmax=5.0))
        fig.colorbar(im, ax=ax, label="RMS position error [m]")
        ax.set_title(name)
        _draw_field(ax, geometry, configs[name])
        ax.plot(*np.meshgrid(xs, ys), ",", color="cyan", alpha=0.4)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def loop_pose(t: float, period: float = 20.0) -> Pose:
    """A rounded-rectangle loop near the lines (a superellipse), turning at 0.5 rad/s."""
    a = 2.0 * math.pi * t / period
    c, s = math.cos(a), math.sin(a)
    return (5.5 * math.copysign(abs(c) ** 0.35, c), 3.5 * math.copysign(abs(s) ** 0.35, s),
            wrap_angle(0.5 * t))


def fusion_run(geometry: FieldGeometry, method: str, use_flags: bool, seed: int,
               duration: float = 40.0, dt: float = 0.01) -> dict[str, Any]:
    """Fused-pose error of ``method`` on the loop (see module docstring, part 3)."""
    rng = np.random.default_rng(seed)
    noise = AngularNoise()
    loc = VisionLocalizer(geometry, LocalizerConfig(use_flags=use_flags))
    prev = loop_pose(0.0)
    fusion = make_fusion(method, prev)
    errors, fixes = [], 0
    for k in range(1, round(duration / dt) + 1):
        pose = loop_pose(k * dt)
        inc = odometry_increment(prev, pose)
        prev = pose
        fusion.predict((inc[0] * 1.02, inc[1] * 0.99, inc[2] * 1.01), dt)
        if k % 3 == 0:
            seen, _ = loc.screen(noise.apply(sightings_at(pose, geometry), rng), fusion.pose)
            fix = loc.fix(seen, fusion.pose)
            if isinstance(fix, Fix):
                fixes += 1
                fusion.update(fix)
        errors.append(math.dist(fusion.pose[:2], pose[:2]))
    e = np.array(errors)
    return {"method": method, "flags": use_flags, "rms": float(np.sqrt(np.mean(e * e))),
            "max": float(e.max()), "fixes": fixes, "gated": fusion.rejected,
            "restarts": fusion.resets}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=30, help="noise draws per grid point")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG files")
    args = ap.parse_args()
    geometry = FieldGeometry()
    OUT.mkdir(exist_ok=True)
    result: dict[str, Any] = {}

    # 1. sensitivity map (Fig. 12)
    t0 = time.perf_counter()
    gx = np.arange(-geometry.half_length + 0.05, geometry.half_length, 0.1)
    gy = np.arange(-geometry.half_width + 0.05, geometry.half_width, 0.1)
    smap = sensitivity_map(geometry, gx, gy)
    corner, mid = regions(geometry, gx, gy)
    per_deg = smap.error * math.pi / 180.0
    result["sensitivity"] = {
        "grid": [len(gx), len(gy)], "seconds": time.perf_counter() - t0,
        "median_m_per_deg": {"corner": float(np.nanmedian(per_deg[corner])),
                             "mid": float(np.nanmedian(per_deg[mid])),
                             "field": float(np.nanmedian(per_deg))},
        "no_fix_share": float(np.mean(np.isnan(smap.error))),
    }
    if not args.no_plots:
        draw_sensitivity(smap, geometry, OUT / "localization_sensitivity.png")

    # 2. error maps under angular noise, with and without flags
    xs, ys = chebyshev(24, geometry.half_length), chebyshev(16, geometry.half_width)
    points = [(float(x), float(y)) for y in ys for x in xs]
    corner, mid = regions(geometry, xs, ys)
    rest = ~corner & ~mid
    configs = {"arcs only": LocalizerConfig(use_flags=False),
               "arcs + flags": LocalizerConfig(use_flags=True)}
    rows: list[dict[str, Any]] = []
    maps: dict[str, np.ndarray] = {}
    for deg in (0.5, 1.0):
        noise = AngularNoise(math.radians(deg), math.radians(deg))
        for name, config in configs.items():
            t0 = time.perf_counter()
            stats = vision_error(geometry, points, noise, config, draws=args.draws,
                                 rng=np.random.default_rng(args.seed))
            err = stats.rms.reshape(len(ys), len(xs))
            nofix = stats.no_fix.reshape(len(ys), len(xs))
            flag = stats.flag_share.reshape(len(ys), len(xs))
            if deg == 0.5:
                maps[f"{name}, {deg} deg"] = err
            rows.append({
                "noise_deg": deg, "method": name,
                "rms_corner": _rms(err[corner]), "rms_mid": _rms(err[mid]),
                "rms_rest": _rms(err[rest]), "rms_field": _rms(err),
                "median_field": float(np.nanmedian(err)),
                "no_fix_corner": float(nofix[corner].mean()),
                "no_fix_field": float(nofix.mean()),
                "flag_share_corner": float(flag[corner].mean()),
                "seconds": time.perf_counter() - t0,
            })
    result["error_maps"] = {"grid": [len(xs), len(ys)], "draws": args.draws,
                            "corner_points": int(corner.sum()), "mid_points": int(mid.sum()),
                            "rows": rows}
    if not args.no_plots:
        draw_errors(maps, xs, ys, geometry, {f"{n}, 0.5 deg": c for n, c in configs.items()},
                    OUT / "localization_error_maps.png")

    # 3. fusion on a synthetic run
    result["fusion"] = [fusion_run(geometry, m, f, args.seed)
                        for m in ("eq41", "ekf") for f in (False, True)]

    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    s = result["sensitivity"]
    print(f"sensitivity map (eq. 35-37), {s['grid'][0]} x {s['grid'][1]} points, "
          f"{s['seconds']:.1f} s; median position error per degree of angle noise: "
          f"corner {s['median_m_per_deg']['corner']:.3f} m, "
          f"mid-field {s['median_m_per_deg']['mid']:.3f} m, field "
          f"{s['median_m_per_deg']['field']:.3f} m; no fix at {100 * s['no_fix_share']:.1f} %")
    e = result["error_maps"]
    print(f"\nvision-only error, {e['grid'][0]} x {e['grid'][1]} Chebyshev points "
          f"({e['corner_points']} corner, {e['mid_points']} mid-field), {e['draws']} draws each")
    print(f"{'noise':>6} {'method':<13} {'RMS corner':>10} {'mid-field':>9} {'rest':>7} "
          f"{'field':>7} {'median':>7} {'no fix corner':>13} {'no fix':>7} {'flag share':>10}")
    for r in rows:
        print(f"{r['noise_deg']:>4.1f}° {r['method']:<13} {r['rms_corner']:>9.3f}m "
              f"{r['rms_mid']:>8.3f}m {r['rms_rest']:>6.3f}m {r['rms_field']:>6.3f}m "
              f"{r['median_field']:>6.3f}m {100 * r['no_fix_corner']:>12.1f}% "
              f"{100 * r['no_fix_field']:>6.1f}% {100 * r['flag_share_corner']:>9.1f}%")
    print("\nfused pose on a 40 s loop through the corner regions (odometry scale errors, "
          "0.5 deg vision noise)")
    print(f"{'fusion':<7} {'flags':<6} {'RMS':>7} {'max':>7} {'fixes':>6} {'gated':>6} "
          f"{'restarts':>8}")
    for r in result["fusion"]:
        print(f"{r['method']:<7} {'yes' if r['flags'] else 'no':<6} {r['rms']:>6.3f}m "
              f"{r['max']:>6.3f}m {r['fixes']:>6d} {r['gated']:>6d} {r['restarts']:>8d}")
    if not args.no_plots:
        print(f"\nwrote {OUT / 'localization_sensitivity.png'} and "
              f"{OUT / 'localization_error_maps.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
