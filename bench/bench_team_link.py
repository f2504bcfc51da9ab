"""Team link (issue 9): HMAC cost per message, its share of a match, play over a lossy radio.

    python bench/bench_team_link.py [--hmac-only] [--seconds 15] [--rtf 0.3] [--json]

1. HMAC cost: :class:`team_link.core.Signer` ``seal`` and :class:`~team_link.core.Verifier`
   ``verify`` (0.5 s replay window, a sender at 30 Hz) of real CDR payloads (a local world
   with the ball and six obstacles, a team world model of four robots, the ball and six
   opponents, a role assignment of four), mean wall time per message after a warm-up.
2. Share of a match: the envelopes a 4v4 match would send per sim second (DESIGN rates: every
   robot's local world and the team world model at 30 Hz, role status and assignment, game and
   referee state on change and repeated once a second; each downlink envelope verified by four
   robots), times the costs of 1., over the CPU a match spends per sim second on 2 cores at
   ``--rtf`` (README: about 0.3x real time). A derived figure: the match itself runs without
   links (one host).
3. Play over the radio (needs root, network namespaces): the venue of
   :mod:`omni_bringup.venue` (ground station and two robots chasing a scripted ball) for
   ``--seconds`` per setting of the links' ``impair.loss`` and ``impair.delay`` (no netem
   here). Per setting: the share of the ground's team world models with both robots active,
   the age of the team world model as the robots receive it (median and 95th percentile, by
   its stamp), the robots' own-view models, the chaser's mean distance to the ball, and the
   CPU of the link processes with their radio halves (share of a core per host, and per
   envelope sent or accepted).

Prints figures; asserts nothing about them.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from bench.bench_runtime import cpu_seconds
from team_link.core import Signer, Verifier, generate_key, write_key

ROBOTS = ("r1", "r2")
SETTINGS = ((0.0, 0.0), (0.2, 0.0), (0.5, 0.0), (0.0, 0.2), (0.2, 0.2))  # (loss, delay s)


def _payloads() -> dict[str, tuple[str, str, bytes]]:
    """Typical radio messages: name -> (topic, type, CDR payload)."""
    from omni_msgs.msg import (
        LocalWorld,
        RobotState,
        Role,
        RoleAssignment,
        RoleAssignmentEntry,
        TeamWorldModel,
        WorldObject,
    )
    from rclpy.serialization import serialize_message

    def obj(kind: int, i: int) -> WorldObject:
        o = WorldObject(kind=kind, id=i, covariance=[0.01, 0.0, 0.0, 0.01], confidence=0.8)
        o.position.x, o.position.y = 0.5 * i, -0.3 * i
        return o

    world = LocalWorld(team="cyan", robot="r1", pose_confidence=0.9, ball_visible=True,
                       ball=obj(WorldObject.BALL, 0),
                       obstacles=[obj(WorldObject.OPPONENT, i) for i in range(6)])
    world.header.frame_id = "field"
    model = TeamWorldModel(team="cyan", ball=obj(WorldObject.BALL, 0), ball_known=True,
                           robots=[RobotState(name=f"r{i}", active=True) for i in range(1, 5)],
                           opponents=[obj(WorldObject.OPPONENT, i) for i in range(6)])
    model.header.frame_id = "field"
    roles = RoleAssignment(team="cyan", sequence=7, assignments=[
        RoleAssignmentEntry(robot=f"r{i}", role=Role(id=i)) for i in range(1, 5)])
    return {"local_world": ("/cyan/r1/local_world", "omni_msgs/msg/LocalWorld",
                            serialize_message(world)),
            "team_world_model": ("/cyan/team_world_model", "omni_msgs/msg/TeamWorldModel",
                                 serialize_message(model)),
            "role_assignment": ("/cyan/role_assignment", "omni_msgs/msg/RoleAssignment",
                                serialize_message(roles))}


def hmac_cost(n: int) -> dict[str, dict[str, float]]:
    """Mean µs of seal and of verify per message kind (``n`` messages each)."""
    key = generate_key()
    out: dict[str, dict[str, float]] = {}
    for name, (topic, type_name, payload) in _payloads().items():
        ticks = itertools.count(1_800_000_000_000_000, 33_333)  # µs: a sender at 30 Hz
        signer = Signer(key, "cyan/r1", ticks.__next__)
        verifier = Verifier(key, first_contact_max_age=0.0)  # 0: any first sequence
        for _ in range(200):  # warm-up
            verifier.verify(signer.seal(topic, type_name, payload))
        t0 = time.perf_counter()
        envs = [signer.seal(topic, type_name, payload) for _ in range(n)]
        t1 = time.perf_counter()
        bad = [verifier.verify(e) for e in envs]
        t2 = time.perf_counter()
        assert not any(bad), bad  # a benchmark of rejections would measure something else
        out[name] = {"bytes": len(payload), "seal_us": (t1 - t0) / n * 1e6,
                     "verify_us": (t2 - t1) / n * 1e6}
    return out


def match_share(cost: dict[str, dict[str, float]], rtf: float, cores: int = 2,
                robots: int = 4, teams: int = 2) -> dict[str, float]:
    """HMAC CPU seconds per sim second of a match over the CPU the match spends then."""
    lw, twm, ra = cost["local_world"], cost["team_world_model"], cost["role_assignment"]
    up = 30.0 * (lw["seal_us"] + lw["verify_us"])  # per robot: local world -> ground
    up += 2.0 * (ra["seal_us"] + ra["verify_us"])  # role status: a change and a repeat
    down = 30.0 * (twm["seal_us"] + robots * twm["verify_us"])  # team world model
    down += 4.0 * (ra["seal_us"] + robots * ra["verify_us"])  # assignment, game, referee
    per_sim_s = teams * (robots * up + down) * 1e-6
    match_cpu = cores / rtf  # core-seconds a match spends per sim second
    return {"hmac_cpu_ms_per_sim_s": per_sim_s * 1e3,
            "share_of_match_cpu": per_sim_s / match_cpu,
            "rtf_with_auth": rtf / (1.0 + per_sim_s / match_cpu)}


# -- play over an impaired radio (network namespaces) -------------------------------------
def _percentile(values: list[float], q: float) -> float:
    if not values:
        return math.nan
    s = sorted(values)
    return s[min(len(s) - 1, round(q * (len(s) - 1)))]


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def venue_run(loss: float, delay: float, seconds: float, local: int, radio: int,
              out: Path) -> dict[str, Any]:
    from omni_bringup.venue import Venue, scripted_ball

    key = out / "cyan.key"
    write_key(key, generate_key())
    env = {**os.environ, "ROS_DOMAIN_ID": str(local)}
    with Venue(out, f"lb{os.getpid() % 100000}", env) as venue:
        venue.start_team("cyan", ROBOTS, key, radio, {"impair.loss": loss,
                                                      "impair.delay": delay})
        venue.wait(lambda: any(m["active"] == list(ROBOTS)
                               for m in venue.records("ground", "model")), 180,
                   "both robots in the team world model")
        t0 = time.time()
        # each link process and its radio half (its child)
        links = [pid for n, p in venue.procs.items() if n.startswith("link-")
                 for pid in (p.pid, *_children(p.pid))]
        cpu0 = {pid: cpu_seconds(pid) for pid in links}
        time.sleep(seconds)
        t1 = time.time()
        cpu = sum(cpu_seconds(pid) - cpu0[pid] for pid in links)
        ground = [m for m in venue.records("ground", "model") if t0 <= m["t"] <= t1]
        ages, own, dist = [], 0, []
        for robot in ROBOTS:
            rec = [r for r in venue.records(robot) if t0 <= r["t"] <= t1]
            models = [r for r in rec if r["kind"] == "model"]
            ages += [r["t"] - r["stamp"] for r in models if r["active"] != [robot]]
            own += sum(r["active"] == [robot] for r in models)
            poses = [r for r in rec if r["kind"] == "pose"]
            d = [math.dist((r["x"], r["y"]), scripted_ball(r["t"])[:2]) for r in poses]
            if d:
                dist.append(statistics.fmean(d))
        handled = 0
        for name in ("ground", *ROBOTS):
            diag = [r["values"] for r in venue.records(name, "link")
                    if r["name"].endswith("/team_link") and r["t"] <= t1]
            if diag:
                v = diag[-1]
                handled += int(v["sent"]) + int(v["accepted"])
    return {"loss": loss, "delay_s": delay,
            "both_active_share": (sum(m["active"] == list(ROBOTS) for m in ground)
                                  / max(1, len(ground))),
            "model_age_median_s": _percentile(ages, 0.5),
            "model_age_p95_s": _percentile(ages, 0.95),
            "own_view_models": own,
            "chaser_mean_ball_distance_m": min(dist) if dist else math.nan,
            "link_cpu_share_of_core": cpu / (t1 - t0) / (1 + len(ROBOTS)),
            "link_cpu_us_per_envelope_handled": cpu / max(1, handled) * 1e6}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=20000, help="per kind, HMAC timing")
    ap.add_argument("--rtf", type=float, default=0.3, help="the match's real-time factor")
    ap.add_argument("--seconds", type=float, default=15.0, help="per venue setting")
    ap.add_argument("--hmac-only", action="store_true", help="skip the venue runs")
    ap.add_argument("--domains", default="98-99", help="local-radio ROS domain ids")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cost = hmac_cost(args.messages)
    share = match_share(cost, args.rtf)
    result: dict[str, Any] = {"hmac": cost, "match": share, "venue": []}
    if not args.json:
        print(f"{'message':18s} {'bytes':>6s} {'seal µs':>8s} {'verify µs':>10s}")
        for name, c in cost.items():
            print(f"{name:18s} {c['bytes']:6d} {c['seal_us']:8.1f} {c['verify_us']:10.1f}")
        print(f"4v4 match: {share['hmac_cpu_ms_per_sim_s']:.1f} ms of HMAC per sim second = "
              f"{share['share_of_match_cpu'] * 100:.2f} % of the match's CPU at "
              f"{args.rtf:.2f}x real time on 2 cores (real-time factor {args.rtf:.3f} -> "
              f"{share['rtf_with_auth']:.3f})", flush=True)
    if not args.hmac_only:
        from omni_bringup.venue import venue_problem

        problem = venue_problem()
        if problem:
            print(f"venue runs skipped: {problem}")
        else:
            local, radio = (int(v) for v in args.domains.split("-"))
            for loss, delay in SETTINGS:
                with tempfile.TemporaryDirectory(prefix="bench-link-") as tmp:
                    row = venue_run(loss, delay, args.seconds, local, radio, Path(tmp))
                result["venue"].append(row)
                if not args.json:
                    print(f"loss {loss:.0%} delay {delay * 1e3:3.0f} ms: both active "
                          f"{row['both_active_share']:.0%} of models | model age at the "
                          f"robots median {row['model_age_median_s'] * 1e3:.0f} ms, p95 "
                          f"{row['model_age_p95_s'] * 1e3:.0f} ms | own-view models "
                          f"{row['own_view_models']} | chaser to ball "
                          f"{row['chaser_mean_ball_distance_m']:.2f} m | link CPU "
                          f"{row['link_cpu_share_of_core']:.1%} of a core, "
                          f"{row['link_cpu_us_per_envelope_handled']:.0f} µs/envelope",
                          flush=True)
    if args.json:
        print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
