"""``omni-match`` as a user runs it: a short seeded 4v4 match of both teams' whole stacks, the
JSON summary on stdout, the PNG report and the MCAP recording on disk; --matches with its wins,
draws and losses; Ctrl-C."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import pytest
from mcap.reader import make_reader

from omni_runtime.testing import domain_for_test

pytestmark = pytest.mark.dds

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = [f"{team}/r{i}" for team in ("cyan", "magenta") for i in range(1, 5)]


def command(*args: str) -> list[str]:
    exe = Path(sys.executable).with_name("omni-match")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "omni_bringup.match"]
    return [*cmd, *args]


ENV = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def omni_match(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command(*args), capture_output=True, text=True, timeout=timeout,
                          env=ENV, cwd=ROOT)


@pytest.mark.timeout(620)  # ~35 s on a quiet 2-core machine; a loaded one is 10x slower
def test_a_short_match_prints_its_json_summary_and_writes_the_report(tmp_path):
    # 6 s: the kick-off comes at 1.0-1.5 s (the referee waits while a defender is still in the
    # centre circle, which depends on when the first role assignment arrives), and the taker
    # must reach the ball in play; with 4 s it had not in 2 of 8 runs
    proc = omni_match("--duration", "6", "--seed", "3", "--magenta", "baseline", "--json",
                      "--out", str(tmp_path), "--domain-id", str(domain_for_test()),
                      "--timeout", "560")
    assert proc.returncode == 0, proc.stderr[-3000:]
    game = json.loads(proc.stdout)  # nothing but the JSON on stdout
    assert not game["timed_out"]
    assert game["sim_seconds"] >= 6.0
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
    # the recording: the referee's and the ground truth's channels, no raw images by default
    assert Path(game["record"]) == tmp_path / "match-3.mcap"
    with open(game["record"], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.id: c.topic for c in summary.channels.values()}
        counts = {topics[i]: n for i, n in summary.statistics.channel_message_counts.items()}
        metadata = {k: v for m in reader.iter_metadata() for k, v in m.metadata.items()}
    assert {"/sim/ground_truth", "/referee/state", "/referee/command"} <= set(counts)
    assert counts["/sim/ground_truth"] >= 100 * 3  # 100 Hz ticks for 4 s, a few lost at start
    assert counts["/referee/command"] == len(game["referee"])
    assert not [t for t in counts if t.endswith("/image")]
    assert {"/cyan/r1/joint_states", "/magenta/role_assignment"} <= set(counts)
    assert metadata.get("seed") == "3" and metadata.get("magenta") == "baseline"


@pytest.mark.timeout(620)
def test_two_matches_in_parallel_report_cyans_wins_draws_and_losses(tmp_path):
    domains = [domain_for_test(), domain_for_test()]
    assert domains[0] != domains[1]
    proc = omni_match("--matches", "2", "--jobs", "2", "--duration", "2", "--seed", "5",
                      "--grouping", "single", "--no-record", "--json", "--out", str(tmp_path),
                      "--domain-id", ",".join(map(str, domains)), "--timeout", "560")
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)  # nothing but the JSON on stdout
    assert result["failed"] == []
    assert result["matches"] == 2
    assert [g["seed"] for g in result["games"]] == [5, 6]
    diffs = [g["cyan"] - g["magenta"] for g in result["games"]]
    assert result["cyan_wins"] == sum(d > 0 for d in diffs)
    assert result["draws"] == sum(d == 0 for d in diffs)
    assert result["cyan_wins"] + result["draws"] + result["cyan_losses"] == 2
    low, high = result["cyan_win_rate_ci95"]
    assert 0.0 <= low <= result["cyan_win_rate"] <= high <= 1.0
    assert result["mean_goal_difference"] == pytest.approx(sum(diffs) / 2)
    # each match wrote its own report, and no recording
    for seed in (5, 6):
        assert cv2.imread(str(tmp_path / f"match-{seed}.png")) is not None
        assert not (tmp_path / f"match-{seed}.mcap").exists()


@pytest.mark.timeout(620)
def test_ctrl_c_ends_a_match_with_the_summary_of_what_was_played(tmp_path):
    # its own session, as a terminal's foreground job: Ctrl-C reaches the runner and its nodes.
    # Started with SIGINT ignored, as a shell's background job starts it (and as a fresh
    # clone's test run once did): the runner must take SIGINT all the same.
    proc = subprocess.Popen(command("--duration", "600", "--seed", "4", "--json", "--out",
                                    str(tmp_path), "--domain-id", str(domain_for_test()),
                                    "--timeout", "560"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        assert proc.stderr is not None
        seen = []
        for line in proc.stderr:  # the progress line: one every 10 s into a pipe
            seen.append(line)
            m = re.search(r"\]\s+([\d.]+)/600 s \|", line)
            if m and float(m.group(1)) >= 1.0:
                break
        else:
            pytest.fail("the match ended before 1 s of sim time: " + "".join(seen[-20:]))
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err[-3000:]
    assert "interrupted at" in err
    game = json.loads(out)
    assert game["interrupted"] and not game["timed_out"]
    # the line shows one decimal: 0.95 s reads "1.0"
    assert float(m.group(1)) - 0.05 <= game["sim_seconds"] < 600.0, (game["sim_seconds"], line)
    assert set(game["distance_m"]) == set(ROBOTS)
    assert cv2.imread(game["report"]) is not None
    with open(game["record"], "rb") as f:  # the recorder finished its file on the signal
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 0


@pytest.mark.timeout(620)
def test_a_single_process_lockstep_match_repeats_message_for_message(tmp_path):
    """Same seed, one process: the two recordings hold the same messages, topic by topic
    (omni-replay diff pairs them by stamp and compares every field)."""
    files = []
    for run in ("a", "b"):
        path = tmp_path / f"{run}.mcap"
        proc = omni_match("--grouping", "single", "--duration", "5", "--seed", "2",
                          "--record", str(path), "--out", str(tmp_path / run),
                          "--domain-id", str(domain_for_test()), "--timeout", "560")
        assert proc.returncode == 0, proc.stderr[-3000:]
        files.append(str(path))
    diff = subprocess.run([sys.executable, "-m", "omni_bringup.replay", "diff", *files,
                           "--json"], capture_output=True, text=True, timeout=300, env=ENV,
                          cwd=ROOT)
    assert diff.returncode == 0, diff.stdout[-3000:] + diff.stderr[-2000:]
    report = json.loads(diff.stdout)
    topics = {t["topic"]: t for t in report["topics"]}
    # the whole stack is in it: the robots' chains, the role layer, the referee
    for topic in ("/cyan/r2/motor_voltages", "/magenta/r3/motion_goal", "/cyan/team_world_model",
                  "/magenta/role_assignment", "/referee/state", "/sim/ground_truth"):
        assert topics[topic]["compared"] > 0, topic
    assert report["same"] and report["first"] is None
    parted = [t for t in topics.values() if t["max_diff"] != 0.0 or t["first_divergence"]
              or t["recorded"] != t["rerun"]]
    assert not parted, parted
