"""Team play: the full team against the baseline opponent, and one kicker head against three.

Run from the repository root:
``python bench/bench_team.py [--matches 10] [--duration 120] [--json]``.

1. ``--matches`` seeded 4v4 games (cyan: the full team and role table; magenta: the baseline,
   the nearest robot chasing the ball and one keeper), both teams' whole stacks on the simulator
   in lockstep: goals for and against per match, mean difference.
2. The same game with the Role Engine and kicker limited to one head (the front) against three:
   complete rotations per minute per robot, from the ground truth (the chapter, Fig. 14b: 5 with
   one head, 2 with three: 60 % fewer).

Each game runs at about 0.25x real time on 2 cores (8 omni-cameras, 8 robot stacks), so the
defaults take long; no assertion on any figure.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from bench.machine import DOMAIN_ID
from omni_bringup.match import play


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--matches", type=int, default=10)
    ap.add_argument("--duration", type=float, default=120.0, help="sim s per game")
    ap.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--timeout", type=float, default=None,
                    help="wall s per game at most (default 8 x the game + 120 s)")
    a = ap.parse_args(argv)
    timeout = a.timeout or a.duration * 8.0 + 120.0

    def game(seed: int, heads: int = 3) -> dict[str, Any]:
        g = play("per-robot", seed, a.domain_id, a.duration, timeout, "baseline", heads=heads)
        # each game as it ends (on stderr, so --json stays clean): a cut run keeps its figures
        print(f"[bench_team] seed {seed} heads {heads}: cyan {g['score']['cyan']} : "
              f"{g['score']['magenta']} magenta, cyan rpm {mean_rpm(g, 'cyan'):.2f}, "
              f"{g['real_time_factor']:.2f}x real time", file=sys.stderr, flush=True)
        return g

    def mean_rpm(game: dict[str, Any], team: str) -> float:
        values = [v for k, v in game["rotations_per_minute"].items() if k.startswith(team)]
        return statistics.fmean(values) if values else float("nan")

    # seed 1 with three heads and with one first: the head comparison is in after two games
    three = game(1)
    one = game(1, heads=1)
    games = [three] + [game(seed) for seed in range(2, a.matches + 1)]
    diffs = [g["score"]["cyan"] - g["score"]["magenta"] for g in games]

    figures: dict[str, Any] = {
        "games": [{"seed": i + 1, **g["score"]} for i, g in enumerate(games)],
        "mean_goal_difference": statistics.fmean(diffs),
        "rpm_three_heads": mean_rpm(three, "cyan"), "rpm_one_head": mean_rpm(one, "cyan"),
        "real_time_factor": statistics.fmean(g["real_time_factor"] for g in games),
    }
    if a.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f"{a.matches} games of {a.duration:.0f} s, full team (cyan) vs baseline (magenta):")
    for g in figures["games"]:
        print(f"  seed {g['seed']:2d}: {g['cyan']} : {g['magenta']}")
    print(f"  mean goal difference {figures['mean_goal_difference']:+.2f} per game "
          "(target >= +3)")
    r3, r1 = figures["rpm_three_heads"], figures["rpm_one_head"]
    print(f"rotations per minute (cyan robots): three heads {r3:.2f}, one head {r1:.2f}: "
          f"{100 * (1 - r3 / r1):.0f} % fewer (chapter: 5 vs 2, 60 %)")
    print(f"real-time factor {figures['real_time_factor']:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
