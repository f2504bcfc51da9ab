"""Localization against ground truth in the simulator: rendered images -> vision -> localization.

Run from the repository root: ``python bench/bench_localization_sim.py [--json] [--quick]``.

1. Vision-only grid. Poses over the whole field, densest at the corners (Chebyshev spacing), a
   seeded random heading each; the omni-camera image is rendered (sim_bridge.camera, pixel noise
   2 grey levels, a few other robots about), omni_vision finds goals and flags, the observations
   go through the same message conversion as the nodes, and omni_localization's VisionLocalizer
   computes a fix with the arcs only and with the flags near the corners (the flag distance map
   is built first from calibration images, as the chapter does). Error = fix - truth. The
   chapter: flags make localization "more than 80 % better" near the corners.
2. Fused error along play-like motion. One robot in the pybullet world (sim_bridge.world: motor
   model, slip, quantised passive encoders) drives a loop through two corners and the centre,
   steered on its true pose so both methods see the same motion; odometry from its encoders
   (eq. 39) and vision fixes at 30 Hz are fused by eq. 41 and by the EKF.

Prints tables and saves the error maps to ``out/localization_sim_errors.png``. No assertion on any
figure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from omni_control.controller import ControlGains, OmniController
from omni_control.goals import Heading, Limits, PathGoal
from omni_kinematics.geometry import RobotParams, wrap_angle
from omni_kinematics.odometry import PassiveOdometry
from omni_localization.fusion import make_fusion, odometry_increment
from omni_localization.localizer import LocalizerConfig, VisionLocalizer
from omni_localization.node import sightings_from_msg
from omni_localization.sightings import Fix
from omni_runtime.field import FieldGeometry
from omni_runtime.schedule import frame_due
from omni_vision.detect import VisionDetector, build_flag_distance_map
from omni_vision.mirror import MirrorModel
from omni_vision.node import observations_msg
from sim_bridge.camera import OmniCameraRenderer, RobotDisc
from sim_bridge.world import RobotSpec, World

ROOT = Path(__file__).resolve().parents[1]
FIELD = FieldGeometry()
CORNER = 1.5  # m: "near a corner" = within this of a field corner


def _near_corner(x: float, y: float) -> bool:
    return min(math.hypot(x - cx, y - cy) for cx in (-6.0, 6.0) for cy in (-4.0, 4.0)) <= CORNER


def _mid(x: float, y: float) -> bool:
    return abs(x) <= 3.0 and abs(y) <= 2.0


def calibrated_detector(renderer: OmniCameraRenderer, mirror: MirrorModel) -> VisionDetector:
    """A detector with the flag distance map of calibration images at known distances."""
    detector = VisionDetector(mirror)
    flag = FIELD.flags()[0]
    samples = []
    for d in np.linspace(0.6, 4.5, 14):
        for ang in (math.radians(200), math.radians(235)):  # stand on the field side of it
            x, y = flag.x + d * math.cos(ang), flag.y + d * math.sin(ang)
            heading = 0.3
            img = renderer.render((x, y, heading), [], None)
            bearing = wrap_angle(math.atan2(flag.y - y, flag.x - x) - heading)
            samples.append((img, float(d), bearing))
    return VisionDetector(mirror, flag_map=build_flag_distance_map(detector, samples))


def grid(n: int) -> list[tuple[float, float]]:
    """Chebyshev points inside the field (2 m^2 per point in mid-field, dense at the edges)."""
    def cheb(k: int, half: float) -> np.ndarray:
        return half * np.cos((2 * np.arange(k) + 1) * math.pi / (2 * k))
    xs, ys = cheb(n, FIELD.half_length - 0.3), cheb(max(2, n * 2 // 3), FIELD.half_width - 0.3)
    return [(float(x), float(y)) for x in xs for y in ys]


def vision_grid(n: int, seed: int) -> dict[str, Any]:
    mirror = MirrorModel()
    renderer = OmniCameraRenderer(FIELD, mirror, noise_std=2.0, seed=seed)
    detector = calibrated_detector(renderer, mirror)
    rng = np.random.default_rng(seed)
    rows = []
    for x, y in grid(n):
        theta = float(rng.uniform(-math.pi, math.pi))
        others = [RobotDisc(float(rng.uniform(-5, 5)), float(rng.uniform(-3.5, 3.5)),
                            team="magenta" if k % 2 else "cyan") for k in range(3)]
        others = [o for o in others if math.hypot(o.x - x, o.y - y) > 0.8]
        det = detector.detect(renderer.render((x, y, theta), others, None))
        sightings, _ = sightings_from_msg(observations_msg(det))
        memory = (x + float(rng.normal(0, 0.2)), y + float(rng.normal(0, 0.2)), theta)
        row: dict[str, Any] = {"x": x, "y": y}
        for label, flags in (("arcs", False), ("flags", True)):
            loc = VisionLocalizer(FIELD, LocalizerConfig(use_flags=flags))
            screened, _ = loc.screen(sightings, memory)
            fix = loc.fix(screened, memory)
            if isinstance(fix, Fix):
                row[label] = math.hypot(fix.x - x, fix.y - y)
                row[label + "_heading"] = abs(wrap_angle(fix.theta - theta))
            else:
                row[label] = None
        rows.append(row)
    return {"rows": rows}


def _rms(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else math.nan


def grid_table(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    regions = {"corners": _near_corner, "mid-field": _mid, "whole field": lambda x, y: True}
    for region, inside in regions.items():
        sel = [r for r in rows if inside(r["x"], r["y"])]
        for label in ("arcs", "flags"):
            got = [r[label] for r in sel if r[label] is not None]
            heading = [r[label + "_heading"] for r in sel if r[label] is not None]
            out[f"{region} {label}"] = {
                "points": float(len(sel)), "rms_m": _rms(got),
                "median_m": float(np.median(got)) if got else math.nan,
                "rms_heading_deg": math.degrees(_rms(heading)),
                "no_fix_percent": 100.0 * (len(sel) - len(got)) / max(1, len(sel))}
    return out


def play_motion(method: str, seconds: float, seed: int) -> dict[str, float]:
    """Drive a loop through two corners; fuse encoder odometry and vision by ``method``."""
    params = RobotParams()
    mirror = MirrorModel()
    renderer = OmniCameraRenderer(FIELD, mirror, noise_std=2.0, seed=seed)
    detector = calibrated_detector(renderer, mirror)
    loop = ((-4.5, -2.5), (4.8, -3.0), (5.0, 3.0), (0.0, 0.0), (-4.8, 3.0), (-4.5, -2.5))
    start = (*loop[0], 0.0)
    world = World(FIELD, [RobotSpec("cyan", "r1", start, params)], seed=seed, ball=(0.0, -1.0))
    controller = OmniController(params, ControlGains.tuned(params))
    controller.set_goal(PathGoal(waypoints=loop, limits=Limits(v_max=1.5, a_max=1.5),
                                 heading=Heading.constant_rate(0.8)))
    odo = PassiveOdometry(params)
    fusion = make_fusion(method, start)
    odo.update(world.encoder_angles("cyan/r1"))
    last_odo = (odo.x, odo.y, odo.theta)
    errors, corner_errors, heading_errors = [], [], []
    dt = 0.01
    for k in range(round(seconds / dt)):
        t = k * dt
        x, y, th = world.robot_state("cyan/r1")[:3]
        world.set_voltages("cyan/r1", controller.step((x, y, th), t).u)
        world.step(dt)
        now = odo.update(world.encoder_angles("cyan/r1"))
        fusion.predict(odometry_increment(last_odo, now), dt)
        last_odo = now
        tx, ty, tth = world.robot_state("cyan/r1")[:3]
        if frame_due(t + dt, t, 1 / 30):
            det = detector.detect(renderer.render((tx, ty, tth), [], None))
            sightings, _ = sightings_from_msg(observations_msg(det))
            loc = _localizers.setdefault(method, VisionLocalizer(FIELD))
            screened, _ = loc.screen(sightings, fusion.pose)
            fix = loc.fix(screened, fusion.pose)
            if isinstance(fix, Fix):
                fusion.update(fix)
        fx, fy, fth = fusion.pose
        err = math.hypot(fx - tx, fy - ty)
        errors.append(err)
        heading_errors.append(abs(wrap_angle(fth - tth)))
        if _near_corner(tx, ty):
            corner_errors.append(err)
    world.close()
    return {"rms_m": _rms(errors), "max_m": max(errors), "corner_rms_m": _rms(corner_errors),
            "rms_heading_deg": math.degrees(_rms(heading_errors))}


_localizers: dict[str, VisionLocalizer] = {}


def error_map(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, label in zip(axes, ("arcs", "flags"), strict=True):
        xs = [r["x"] for r in rows]
        ys = [r["y"] for r in rows]
        err = [min(r[label], 1.0) if r[label] is not None else 1.0 for r in rows]
        sc = ax.scatter(xs, ys, c=err, cmap="viridis", vmin=0.0, vmax=0.5, s=18)
        ax.set_title(f"vision-only position error, {label} (rendered images)")
        ax.set_xlim(-6.5, 6.5)
        ax.set_ylim(-4.5, 4.5)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        fig.colorbar(sc, ax=ax, label="error [m] (no fix: 1 m)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", type=int, default=18, help="points along x (Chebyshev)")
    ap.add_argument("--seconds", type=float, default=40.0, help="play-like motion, sim s")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows = vision_grid(a.grid, a.seed)["rows"]
    table = grid_table(rows)
    motion = {m: play_motion(m, a.seconds, a.seed) for m in ("eq41", "ekf")}
    error_map(rows, ROOT / "out" / "localization_sim_errors.png")
    if a.json:
        print(json.dumps({"grid": table, "motion": motion}, indent=2))
        return 0
    print(f"vision-only, rendered images, {len(rows)} poses (corners = within {CORNER} m):")
    print(f"  {'region':12s} {'method':6s} {'points':>6s} {'RMS':>8s} {'median':>8s} "
          f"{'heading':>8s} {'no fix':>7s}")
    for key, v in table.items():
        region, method = key.rsplit(" ", 1)
        print(f"  {region:12s} {method:6s} {v['points']:6.0f} {v['rms_m']:7.3f}m "
              f"{v['median_m']:7.3f}m {v['rms_heading_deg']:7.2f}d {v['no_fix_percent']:6.1f}%")
    c_arcs, c_flags = table["corners arcs"]["rms_m"], table["corners flags"]["rms_m"]
    print(f"  flags near the corners: {100 * (1 - c_flags / c_arcs):.0f} % better RMS "
          "(chapter: more than 80 %)")
    print(f"fused along a {a.seconds:.0f} s loop through two corners (pybullet, encoders, "
          "30 Hz vision):")
    for m, v in motion.items():
        print(f"  {m:5s} RMS {v['rms_m']:.3f} m, max {v['max_m']:.3f} m, near corners RMS "
              f"{v['corner_rms_m']:.3f} m, heading RMS {v['rms_heading_deg']:.2f} deg")
    print("error maps: out/localization_sim_errors.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
