"""omni_bringup.match_stats on hand-made matches: touches, possession, shots, passes, distance,
time per role, and the confidence intervals of --matches."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from omni_bringup.match_stats import (
    Command,
    Kick,
    RoleChange,
    Track,
    aggregate,
    mean_interval,
    rotations_per_minute,
    summarize,
    touches,
    wilson_interval,
)

ROBOTS = ("cyan/r1", "cyan/r2", "magenta/r1")
FAR = {"cyan/r1": (-5.0, 3.0), "cyan/r2": (-5.0, -3.0), "magenta/r1": (5.0, 3.0)}
REACH = 0.25 + 0.11 + 0.05


def track(n: int, dt: float, ball: Callable[[float], tuple[float, float, float, float]],
          robots: Callable[[float], dict[str, tuple[float, float]]]) -> Track:
    """``n`` samples ``dt`` apart; ``ball(t)`` -> x, y, vx, vy; ``robots(t)`` -> positions
    of the robots that are not at their far spot."""
    rows = []
    for i in range(n):
        t = i * dt
        where = {**FAR, **robots(t)}
        rows.append([t, *ball(t), *(v for r in ROBOTS for v in (*where[r], 0.0))])
    return Track.from_rows(ROBOTS, rows)


def still_ball(_t: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, 0.0, 0.0)


def test_a_touch_is_the_sample_where_the_ball_comes_within_reach_and_holding_is_one_touch():
    # cyan/r2 walks in from x = -1 to 0 (1 m/s), stays on the ball, walks out, and comes back
    def r2(t: float) -> dict[str, tuple[float, float]]:
        x = -1.0 + t if t < 1.0 else (0.0 if t < 2.0 else (-(t - 2.0) if t < 3.0 else -1.0))
        return {"cyan/r2": (x, 0.0)} if t < 4.0 else {"cyan/r2": (-1.0 + (t - 4.0), 0.0)}

    tr = track(600, 0.01, still_ball, r2)
    got = touches(tr, REACH)
    assert [e.robot for e in got] == ["cyan/r2", "cyan/r2"]
    assert got[0].t == pytest.approx(1.0 - REACH, abs=0.011)
    assert got[1].t == pytest.approx(5.0 - REACH, abs=0.011)


def test_possession_goes_to_the_last_toucher_while_in_play_and_sums_to_one():
    # cyan/r1 touches at 1 s, magenta/r1 at 3 s; play from 0 to 5 s (end of the track)
    def on_ball(t: float) -> dict[str, tuple[float, float]]:
        if 1.0 <= t < 1.5:
            return {"cyan/r1": (-0.3, 0.0)}
        if 3.0 <= t < 3.5:
            return {"magenta/r1": (0.3, 0.0)}
        return {}

    tr = track(501, 0.01, still_ball, on_ball)
    stats = summarize(tr, commands=[Command(0.0, "START")])
    assert stats.possession["cyan"] == pytest.approx(0.5, abs=0.01)
    assert stats.possession["magenta"] == pytest.approx(0.5, abs=0.01)
    assert stats.in_play_seconds == pytest.approx(5.0)
    # a stoppage at 4 s ends magenta's spell; the restart at 4.5 s starts with nobody on the ball
    stats = summarize(tr, commands=[Command(0.0, "START"), Command(4.0, "STOP"),
                                    Command(4.5, "THROWIN", "cyan")])
    assert stats.possession["cyan"] == pytest.approx(2.0 / 3.0, abs=0.01)
    assert sum(stats.possession.values()) == pytest.approx(1.0)
    # nothing is in play before the first command: no possession at all
    stats = summarize(tr)
    assert stats.possession == {"cyan": 0.0, "magenta": 0.0}
    assert stats.in_play_seconds == 0.0


def kicked_ball(x0: float, y0: float, vx: float, vy: float,
                t_kick: float) -> Callable[[float], tuple[float, float, float, float]]:
    def ball(t: float) -> tuple[float, float, float, float]:
        if t < t_kick:
            return (x0, y0, 0.0, 0.0)
        s = t - t_kick
        return (x0 + vx * s, y0 + vy * s, vx, vy)
    return ball


@pytest.mark.parametrize(("vx", "vy", "cyan_neg", "is_shot"), [
    (5.0, 0.2, True, True),      # cyan attacks +x: from (4, 0.5) it crosses at y = 0.58
    (5.0, 0.2, False, False),    # the second half: cyan attacks -x, the ball goes away
    (-5.0, 0.2, False, True),    # ... and a kick towards -x from (4, 0.5) crosses at y = 0.9
    (5.0, 3.0, True, False),     # wide: crosses x = 6 at y = 1.7 > 1
    (0.3, 0.0, True, False),     # too slow to count
])
def test_a_shot_is_a_kick_heading_into_the_goal_mouth_the_kicker_attacks(vx, vy, cyan_neg,
                                                                          is_shot):
    tr = track(200, 0.01, kicked_ball(4.0, 0.5, vx, vy, 1.0), lambda t: {})
    stats = summarize(tr, commands=[Command(0.0, "START")], kicks=[Kick(1.0, "cyan/r2")],
                      sides=[(0.0, cyan_neg)])
    assert len(stats.shots) == int(is_shot)
    assert stats.per_team["cyan"]["kicks"] == 1
    if is_shot:
        shot = stats.shots[0]
        assert shot.goal_x == (6.0 if vx > 0 else -6.0)
        assert shot.goal_y == pytest.approx(0.5 + (shot.goal_x - 4.0) / vx * vy)
        assert stats.to_dict()["shots"] == {"cyan": 1, "magenta": 0}


def pass_track(receiver: str) -> Track:
    """cyan/r2 kicks from (0, 0) at 1 s along +y at 2 m/s; ``receiver`` waits at (0, 2)."""
    return track(300, 0.01, kicked_ball(0.0, 0.0, 0.0, 2.0, 1.0),
                 lambda t: {"cyan/r2": (-0.4, 0.0), receiver: (0.0, 2.0)})


def test_a_pass_is_a_kick_whose_next_toucher_is_a_team_mate_before_any_stoppage():
    kick = [Kick(1.0, "cyan/r2")]
    play = [Command(0.0, "START")]
    stats = summarize(pass_track("cyan/r1"), commands=play, kicks=kick)
    assert [(p.robot, p.receiver) for p in stats.passes] == [("cyan/r2", "cyan/r1")]
    assert stats.passes[0].received_t == pytest.approx(1.0 + (2.0 - REACH) / 2.0, abs=0.011)
    assert stats.to_dict()["passes"] == {"cyan": 1, "magenta": 0}
    # an opponent gets there first: intercepted, no pass
    assert summarize(pass_track("magenta/r1"), commands=play, kicks=kick).passes == []
    # the ball goes out before anyone touches it: no pass either
    stopped = [*play, Command(1.2, "STOP"), Command(1.5, "THROWIN", "magenta")]
    assert summarize(pass_track("cyan/r1"), commands=stopped, kicks=kick).passes == []


def test_the_kicker_touching_its_own_kick_first_is_no_pass():
    def r2(t: float) -> dict[str, tuple[float, float]]:  # kicks, then runs after the ball
        return {"cyan/r2": (-0.4, 0.0) if t < 1.3 else (0.0, 2.0 * (t - 1.0) + 0.1),
                "cyan/r1": (0.0, 2.6)}

    tr = track(300, 0.01, kicked_ball(0.0, 0.0, 0.0, 2.0, 1.0), r2)
    stats = summarize(tr, commands=[Command(0.0, "START")], kicks=[Kick(1.0, "cyan/r2")])
    assert stats.passes == []


def test_distance_is_the_path_length_without_the_referees_teleports():
    def r1(t: float) -> dict[str, tuple[float, float]]:
        x = -3.0 + t if t <= 1.0 else 2.0 + 0.5 * (t - 1.0)  # 1 m, a 4 m jump, 0.5 m
        return {"cyan/r1": (x, 1.0)}

    stats = summarize(track(201, 0.01, still_ball, r1))
    # the jump's sample step (to 2.005) is dropped whole: 1 m + 0.495 m
    assert stats.distance["cyan/r1"] == pytest.approx(1.495, abs=1e-6)
    assert stats.distance["magenta/r1"] == 0.0
    assert set(stats.distance) == set(ROBOTS)


def test_time_per_role_runs_from_each_status_to_the_next_or_the_end():
    roles = [RoleChange(0.5, "cyan/r2", "ATTACKER"), RoleChange(2.0, "cyan/r2", "SUPPORTER"),
             RoleChange(3.0, "cyan/r2", "ATTACKER"), RoleChange(0.0, "cyan/r1", "GOAL_KEEPER")]
    stats = summarize(track(401, 0.01, still_ball, lambda t: {}), roles=roles)
    assert stats.role_time["cyan/r2"] == pytest.approx({"ATTACKER": 2.5, "SUPPORTER": 1.0})
    assert stats.role_time["cyan/r1"] == pytest.approx({"GOAL_KEEPER": 4.0})


def test_goals_come_from_the_referees_goal_commands():
    cmds = [Command(0.0, "KICKOFF", "cyan"), Command(0.1, "START"), Command(2.0, "STOP"),
            Command(2.0, "GOAL", "magenta"), Command(3.0, "KICKOFF", "cyan")]
    stats = summarize(track(401, 0.01, still_ball, lambda t: {}), commands=cmds)
    assert [(g.t, g.team) for g in stats.goals] == [(2.0, "magenta")]
    assert stats.per_team["magenta"]["goals"] == 1
    assert stats.in_play_seconds == pytest.approx(2.0 + 1.0)


def test_a_track_with_disagreeing_shapes_or_time_going_back_is_refused():
    with pytest.raises(ValueError, match="shapes"):
        Track(np.zeros(3), np.zeros((3, 2)), np.zeros((2, 2)), ("cyan/r1",), np.zeros((3, 1, 3)))
    with pytest.raises(ValueError, match="decrease"):
        Track(np.array([0.0, 1.0, 0.5]), np.zeros((3, 2)), np.zeros((3, 2)), ("cyan/r1",),
              np.zeros((3, 1, 3)))


def test_wilson_interval_matches_the_closed_form_values():
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_mean_interval_is_students_t():
    mean, low, high = mean_interval([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert high - mean == pytest.approx(4.302653 / math.sqrt(3.0), rel=1e-6)  # t(0.975, 2)
    assert mean - low == pytest.approx(high - mean)
    assert mean_interval([4.0])[1:] == (-math.inf, math.inf)


def test_aggregate_counts_cyans_wins_draws_losses_with_intervals():
    out = aggregate([{"cyan": 2, "magenta": 1}, {"cyan": 0, "magenta": 0},
                     {"cyan": 1, "magenta": 3}, {"cyan": 4, "magenta": 0}])
    assert (out["cyan_wins"], out["draws"], out["cyan_losses"]) == (2, 1, 1)
    assert out["cyan_win_rate"] == 0.5
    assert out["cyan_win_rate_ci95"] == pytest.approx(list(wilson_interval(2, 4)))
    assert out["mean_goal_difference"] == pytest.approx(0.75)
    low, high = out["mean_goal_difference_ci95"]
    assert low < 0.75 < high
    assert aggregate([{"cyan": 1, "magenta": 0}])["mean_goal_difference_ci95"] == [None, None]


def test_rotations_per_minute_is_the_headings_total_variation_across_the_wrap():
    rows = []
    for i in range(601):  # 6 s: cyan/r1 turns at 2 pi / 3 rad/s (one turn in 3 s), others still
        t = i * 0.01
        th = math.remainder(2.0 * math.pi / 3.0 * t, 2.0 * math.pi)
        rows.append([t, 0.0, 0.0, 0.0, 0.0, -5.0, 3.0, th, -5.0, -3.0, 0.0, 5.0, 3.0, 0.0])
    rpm = rotations_per_minute(Track.from_rows(ROBOTS, rows))
    assert rpm["cyan/r1"] == pytest.approx(20.0, rel=1e-6)
    assert rpm["cyan/r2"] == 0.0


def test_the_robot_on_the_ball_at_a_restart_holds_it_from_the_restart():
    # magenta/r1 is placed on the ball during the stoppage (its touch is before the kick-off)
    tr = track(301, 0.01, still_ball, lambda t: {"magenta/r1": (0.35, 0.0)} if t >= 0.5 else {})
    stats = summarize(tr, commands=[Command(0.0, "STOP"), Command(1.0, "KICKOFF", "magenta")])
    assert stats.possession == {"cyan": 0.0, "magenta": 1.0}
    assert stats.touches == 1
