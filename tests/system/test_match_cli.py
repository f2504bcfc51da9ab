"""``omni-match`` as a user runs it: a short seeded 4v4 match of both teams' whole stacks, the
JSON summary on stdout, the PNG report and the MCAP recording on disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from omni_runtime.testing import domain_for_test

pytestmark = pytest.mark.dds

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = [f"{team}/r{i}" for team in ("cyan", "magenta") for i in range(1, 5)]


def omni_match(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("omni-match")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "omni_bringup.match"]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=timeout,
                          env=env, cwd=ROOT)


@pytest.mark.timeout(620)  # ~35 s on a quiet 2-core machine; a loaded one is 10x slower
def test_a_short_match_prints_its_json_summary_and_writes_the_report(tmp_path):
    proc = omni_match("--duration", "4", "--seed", "3", "--magenta", "baseline", "--json",
                      "--out", str(tmp_path), "--domain-id", str(domain_for_test()),
                      "--timeout", "560")
    assert proc.returncode == 0, proc.stderr[-3000:]
    game = json.loads(proc.stdout)  # nothing but the JSON on stdout
    assert not game["timed_out"]
    assert game["sim_seconds"] >= 4.0
    assert set(game["score"]) == {"cyan", "magenta"}
    assert all(isinstance(v, int) and v >= 0 for v in game["score"].values())
    assert (game["cyan"], game["opponent"], game["seed"]) == ("full", "baseline", 3)
    # the kick-off: the taker is on the ball, so someone holds it while it is in play
    assert game["in_play_seconds"] > 0.0
    assert sum(game["possession"].values()) == pytest.approx(1.0, abs=1e-3)
    assert set(game["distance_m"]) == set(ROBOTS)
    moved = [r for r, d in game["distance_m"].items() if d > 0.05]
    assert len(moved) >= 4, game["distance_m"]  # the field players run to their roles
    assert set(game["rotations_per_minute"]) == set(ROBOTS)
    for key in ("shots", "passes", "kicks"):
        assert set(game[key]) == {"cyan", "magenta"}
    assert game["role_seconds"], "no role_status arrived"
    for robot, roles in game["role_seconds"].items():
        assert robot in ROBOTS
        assert 0.0 < sum(roles.values()) <= game["sim_seconds"] + 1e-6
    assert game["referee"][0][1] == "STOP"  # the kick-off's stoppage opens the match
    assert game["real_time_factor"] > 0.0
    image = cv2.imread(game["report"])
    assert image is not None, f"{game['report']} is not a readable image"
    assert image.shape == (800, 1600, 3)
    assert image.std() > 10.0  # a drawing, not a blank page
    assert Path(game["report"]) == tmp_path / "match-3.png"
