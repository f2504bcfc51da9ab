"""Automatic referee: goals, outs, set-piece distance, halves, counters, bad input, determinism.

Hand-made ball trajectories and robot positions, no physics: a tiny stand-in simulator applies the
referee's teleports, as sim_bridge does.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_runtime.field import FieldGeometry
from sim_bridge.referee import (
    Command,
    CommandType,
    Referee,
    RefereeConfig,
    RefereeOutput,
    RefereeState,
    Stage,
    Team,
)

FIELD = FieldGeometry()
R = FIELD.ball_radius
HL = FIELD.half_length
HW = FIELD.half_width
KEYS = [f"{team}/r{i}" for team in ("cyan", "magenta") for i in range(1, 5)]
C = CommandType


def config(**kw: object) -> RefereeConfig:
    base: dict[str, object] = dict(half_length=60.0, half_time_break=5.0, min_stop=0.5,
                                   distance_timeout=3.0, take_timeout=10.0, stuck_time=15.0,
                                   place_robots=True)
    base.update(kw)
    return RefereeConfig(**base)  # type: ignore[arg-type]


class Sim:
    """Holds the ball, robots and last touch; applies the referee's teleports like the bridge."""

    def __init__(self, cfg: RefereeConfig | None = None) -> None:
        self.ref = Referee(FIELD, cfg if cfg is not None else config())
        self.t = 0.0
        self.ball: tuple[float, float, float] = (0.0, 0.0, R)
        self.robots: dict[str, tuple[float, float]] = {
            k: ((-3.0 if k.startswith("cyan") else 3.0), -3.0 + 2.0 * int(k[-1]) - 1.0)
            for k in KEYS}
        self.touch: tuple[str, str] | None = None
        self.log: list[Command] = []
        self.outputs: list[RefereeOutput] = []

    def tick(self, dt: float = 0.1, ball: Sequence[float] | None = None,
             touch: tuple[str, str] | str | None = "keep",
             move: dict[str, tuple[float, float]] | None = None) -> RefereeOutput:
        self.t += dt
        if ball is not None:
            self.ball = (float(ball[0]), float(ball[1]), float(ball[2]))
        if touch != "keep":
            self.touch = touch  # type: ignore[assignment]
        if move:
            self.robots.update(move)
        out = self.ref.update(self.t, self.ball, dict(self.robots), self.touch)
        if out.ball_placement is not None:
            self.ball = (*out.ball_placement, R)
        for key, (x, y, _) in out.robot_placements.items():
            self.robots[key] = (x, y)
        self.log.extend(out.commands)
        self.outputs.append(out)
        return out

    def until(self, command: CommandType, limit: float = 60.0, **kw: object) -> Command:
        """Tick (with nothing else changing) until ``command`` is issued."""
        stop = self.t + limit
        while self.t < stop:
            out = self.tick(**kw)  # type: ignore[arg-type]
            for c in out.commands:
                if c.command is command:
                    return c
        raise AssertionError(f"no {command.name} within {limit} s; log {names(self.log)}")

    def roll(self, points: Sequence[Sequence[float]], dt: float = 0.1) -> list[Command]:
        """Feed the ball positions until the referee issues something (then it teleports)."""
        for p in points:
            issued = self.tick(dt, ball=p).commands
            if issued:
                return issued
        return []

    def kickoff_and_play(self, taker: tuple[str, str]) -> None:
        """From a pending kick-off: wait for KICKOFF, the taker touches, START."""
        ko = self.until(C.KICKOFF)
        assert ko.team is Team.of(taker[0])
        out = self.tick(touch=taker)
        assert [c.command for c in out.commands] == [C.START]


def names(commands: Sequence[Command]) -> list[str]:
    return [f"{c.name}:{c.team.name}" for c in commands]


def started(cfg: RefereeConfig | None = None) -> Sim:
    sim = Sim(cfg)
    sim.tick()  # before start: nothing happens
    assert sim.log == [] and sim.ref.state.stage is Stage.PRE_GAME
    sim.ref.start()
    return sim


def in_play(cfg: RefereeConfig | None = None) -> Sim:
    sim = started(cfg)
    sim.kickoff_and_play(("cyan", "r2"))
    return sim


def line(a: Sequence[float], b: Sequence[float], n: int) -> list[tuple[float, float, float]]:
    return [tuple(a[i] + (b[i] - a[i]) * k / n for i in range(3)) for k in range(1, n + 1)]  # type: ignore[misc]


# ---------------------------------------------------------------- kick-off and goals

def check_kickoff_placement(out: RefereeOutput, kick_team: str, cyan_neg: bool,
                            cfg: RefereeConfig) -> None:
    assert out.ball_placement == (0.0, 0.0)
    assert set(out.robot_placements) == set(KEYS)
    for key, (x, y, theta) in out.robot_placements.items():
        team, robot = key.split("/")
        own = -1.0 if (team == "cyan") == cyan_neg else 1.0
        assert FIELD.inside(x, y)
        assert x * own > 0.0, f"{key} at {x, y} is not in its own half"
        d = math.hypot(x, y)
        if robot == "r1":
            assert abs(x) > HL - 0.5 and abs(y) < FIELD.goal_width / 2, f"keeper {key} not in goal"
        elif team == kick_team and robot == "r2":
            assert d < 0.5, "the kick-off taker stands next to the ball"
        elif team == kick_team:
            assert d > FIELD.centre_circle_radius
        else:
            assert d >= cfg.set_piece_distance
        # everyone faces the ball
        assert math.isclose(math.cos(theta) * -x + math.sin(theta) * -y, d, rel_tol=1e-9)


def test_first_kickoff_sequence_placements_then_kickoff_then_start_on_touch() -> None:
    cfg = config()
    sim = started(cfg)
    out = sim.tick()
    assert [c.command for c in out.commands] == [C.STOP]
    check_kickoff_placement(out, "cyan", True, cfg)
    st0 = sim.ref.state
    assert st0.stage is Stage.FIRST_HALF and st0.cyan_defends_negative_x
    # min_stop: no KICKOFF before 0.5 s
    assert sim.tick(0.2).commands == []
    ko = sim.until(C.KICKOFF)
    assert ko.team is Team.CYAN and ko.ball_placement == (0.0, 0.0)
    assert sim.t - 0.1 >= cfg.min_stop - 1e-9
    # an opponent's touch is not the taker's; nothing moves: no START
    assert sim.tick(touch=("magenta", "r3")).commands == []
    assert sim.tick(touch=("cyan", "r2")).commands[0].command is C.START
    assert sim.ref.state.command is C.START


def test_goal_in_blue_goal_scores_for_team_attacking_plus_x_and_kickoff_follows() -> None:
    cfg = config()
    sim = in_play(cfg)
    issued = sim.roll(line((0.0, 0.0, R), (HL + 0.4, 0.3, R), 30))
    assert names(issued) == ["STOP:NONE", "GOAL:CYAN"]
    st1 = sim.ref.state
    assert (st1.score_cyan, st1.score_magenta) == (1, 0)
    goal_out = next(o for o in sim.outputs if any(c.command is C.GOAL for c in o.commands))
    check_kickoff_placement(goal_out, "magenta", True, cfg)
    assert sim.ball[:2] == (0.0, 0.0)
    ko = sim.until(C.KICKOFF)
    assert ko.team is Team.MAGENTA and ko.ball_placement == (0.0, 0.0)
    # the clock stood still from the goal to START
    elapsed = sim.ref.state.half_time_elapsed
    sim.tick(2.0)
    assert sim.ref.state.half_time_elapsed == elapsed
    out = sim.tick(touch=("magenta", "r2"))
    assert [c.command for c in out.commands] == [C.START]


def test_goal_in_yellow_goal_scores_for_magenta_and_own_goal_counts_for_opponent() -> None:
    sim = in_play()
    # cyan (defending -x) puts it in its own goal
    sim.tick(touch=("cyan", "r3"))
    issued = sim.roll(line(sim.ball, (-HL - 0.3, -0.5, 0.3), 20))
    assert names(issued) == ["STOP:NONE", "GOAL:MAGENTA"]
    assert (sim.ref.state.score_cyan, sim.ref.state.score_magenta) == (0, 1)
    assert sim.until(C.KICKOFF).team is Team.CYAN


def test_ball_on_the_line_is_not_out_until_fully_over_it() -> None:
    sim = in_play()
    assert sim.roll([(HL + R - 0.01, 0.0, R), (0.0, HW + R - 0.01, R)]) == []
    assert sim.ref.state.command is C.START


def test_fast_ball_crossing_between_ticks_is_interpolated() -> None:
    # one tick from the field to far behind the goal, crossing between the posts
    sim = in_play()
    sim.roll([(5.0, 0.1, R)])
    assert names(sim.roll([(7.0, 0.3, R)])) == ["STOP:NONE", "GOAL:CYAN"]
    # one tick jumping past the post line far outside: crossing at y = 2.1 > 1 is no goal
    sim = in_play()
    sim.tick(touch=("cyan", "r4"))
    sim.roll([(5.5, 1.6, R)])
    assert names(sim.roll([(7.5, 3.6, R)])) == ["STOP:NONE"]
    assert sim.until(C.GOALKICK).team is Team.MAGENTA


def test_ball_over_goal_line_above_crossbar_is_not_a_goal() -> None:
    sim = in_play()
    sim.tick(touch=("cyan", "r2"))  # cyan attacks +x
    issued = sim.roll(line((4.0, 0.0, 1.3), (HL + 0.5, 0.0, 1.3), 10))
    assert names(issued) == ["STOP:NONE"]
    assert sim.until(C.GOALKICK).team is Team.MAGENTA
    assert sim.ref.state.score_cyan == 0
    # just under the bar is a goal
    sim = in_play()
    issued = sim.roll(line((4.0, 0.0, 0.95), (HL + 0.5, 0.0, 0.95), 10))
    assert names(issued) == ["STOP:NONE", "GOAL:CYAN"]


# ---------------------------------------------------------------- outs

def test_ball_over_touch_line_gives_throwin_to_other_team_on_the_line() -> None:
    cfg = config()
    sim = in_play(cfg)
    sim.tick(touch=("cyan", "r3"))
    issued = sim.roll(line((1.0, 3.0, R), (2.0, HW + 0.5, R), 10))
    assert names(issued) == ["STOP:NONE"]
    spot = sim.outputs[-1].ball_placement
    assert spot is not None
    # crossing at y = HW + R: x = 1 + (HW + R - 3) / (HW + 0.5 - 3)
    x_cross = 1.0 + (HW + R - 3.0) / (HW + 0.5 - 3.0)
    assert spot[0] == pytest.approx(x_cross)
    assert spot[1] == pytest.approx(HW - cfg.line_inset)
    th = sim.until(C.THROWIN)
    assert th.team is Team.MAGENTA and th.ball_placement == spot
    assert sim.tick(touch=("magenta", "r4")).commands[0].command is C.START


def test_throwin_spot_is_kept_off_the_goal_line_and_last_touch_decides() -> None:
    cfg = config()
    sim = in_play(cfg)
    sim.tick(touch=("magenta", "r3"))
    sim.roll([(HL - 0.05, -HW + 0.2, R)])
    sim.roll([(HL - 0.02, -HW - 0.4, R)])  # touch line first (y crossed sooner)
    th = sim.until(C.THROWIN)
    assert th.team is Team.CYAN
    assert th.ball_placement == pytest.approx((HL - cfg.line_inset, -(HW - cfg.line_inset)))


@pytest.mark.parametrize(("toucher", "expected", "team"), [
    (("cyan", "r2"), C.GOALKICK, Team.MAGENTA),   # attackers (cyan attacks +x) touched last
    (("magenta", "r1"), C.CORNER, Team.CYAN),     # defenders touched last
])
def test_goal_line_out_wide_of_posts_goalkick_or_corner(
        toucher: tuple[str, str], expected: CommandType, team: Team) -> None:
    cfg = config()
    sim = in_play(cfg)
    sim.tick(touch=toucher)
    issued = sim.roll(line((4.0, 1.5, R), (HL + 0.4, 2.0, R), 10))
    assert names(issued) == ["STOP:NONE"]
    placed = sim.outputs[-1].ball_placement
    cmd = sim.until(expected)
    assert cmd.team is team and cmd.ball_placement == placed
    spot = cmd.ball_placement
    assert spot is not None
    if expected is C.CORNER:
        assert spot == pytest.approx((HL - cfg.line_inset, HW - cfg.line_inset))
    else:
        assert spot == pytest.approx((HL - FIELD.penalty_area_depth,
                                      FIELD.penalty_area_width / 2))


def test_goal_line_out_at_minus_x_side_and_negative_y() -> None:
    cfg = config()
    sim = in_play(cfg)
    sim.tick(touch=("cyan", "r1"))  # cyan defends -x and touched last -> corner for magenta
    sim.roll(line((-4.0, -1.5, R), (-HL - 0.4, -2.5, R), 10))
    cmd = sim.until(C.CORNER)
    assert cmd.team is Team.MAGENTA
    assert cmd.ball_placement == pytest.approx((-(HL - cfg.line_inset), -(HW - cfg.line_inset)))


def test_out_with_nobody_having_touched_the_ball() -> None:
    sim = started()
    sim.until(C.KICKOFF)
    sim.until(C.START)  # take timeout, no touch at all
    sim.roll(line((0.0, 0.0, R), (0.0, -HW - 0.5, R), 10))
    assert sim.until(C.DROPPED_BALL).team is Team.NONE


# ---------------------------------------------------------------- distance rule

def throwin_pending(cfg: RefereeConfig) -> tuple[Sim, tuple[float, float]]:
    sim = in_play(cfg)
    sim.tick(touch=("cyan", "r3"))
    sim.roll(line((0.0, 3.0, R), (0.0, HW + 0.5, R), 5))
    assert sim.log[-1].command is C.STOP
    spot = sim.outputs[-1].ball_placement
    assert spot is not None
    return sim, spot


def test_set_piece_command_waits_for_opponent_to_leave_the_distance() -> None:
    cfg = config(distance_timeout=30.0)
    sim, spot = throwin_pending(cfg)
    near = (spot[0] + 1.0, spot[1] - 0.5)  # cyan is the opponent of magenta's throw-in
    waited = sim.log[-1].counter
    for _ in range(50):
        out = sim.tick(move={"cyan/r3": near})
        assert out.commands == [] and out.robot_placements == {}
    assert sim.ref.state.command is C.STOP and sim.log[-1].counter == waited
    # a magenta robot near the ball does not matter; cyan leaving does
    out = sim.tick(move={"magenta/r2": (spot[0], spot[1] - 0.5),
                         "cyan/r3": (spot[0] + 2.1, spot[1] - 0.5)})
    assert names(out.commands) == ["THROWIN:MAGENTA"]
    assert out.robot_placements == {}


def test_offender_relocated_after_timeout_then_command() -> None:
    cfg = config(distance_timeout=3.0)
    sim, spot = throwin_pending(cfg)
    t_stop = sim.log[-1].stamp
    near = {"cyan/r3": (spot[0] + 0.3, spot[1] - 0.3), "cyan/r4": (spot[0], spot[1] - 1.0)}
    out = sim.tick(move=near)
    while not out.commands:
        assert sim.t - t_stop < cfg.distance_timeout + 0.15
        sim.robots.update(near)  # they refuse to move
        out = sim.tick()
    assert sim.t - t_stop >= cfg.distance_timeout - 1e-9
    assert names(out.commands) == ["THROWIN:MAGENTA"]
    assert set(out.robot_placements) == {"cyan/r3", "cyan/r4"}
    placed = list(out.robot_placements.values())
    for x, y, theta in placed:
        assert math.hypot(x - spot[0], y - spot[1]) >= cfg.set_piece_distance
        assert FIELD.inside(x, y)
        assert math.isclose(math.atan2(spot[1] - y, spot[0] - x), theta)
    assert math.hypot(placed[0][0] - placed[1][0], placed[0][1] - placed[1][1]) \
        >= cfg.robot_clearance
    for key, p in sim.robots.items():
        if key.startswith("cyan"):
            assert math.hypot(p[0] - spot[0], p[1] - spot[1]) >= cfg.set_piece_distance


def test_set_piece_starts_after_take_timeout_without_touch() -> None:
    cfg = config(take_timeout=10.0)
    sim, _ = throwin_pending(cfg)
    th = sim.until(C.THROWIN)
    start = sim.until(C.START)
    assert start.stamp - th.stamp == pytest.approx(cfg.take_timeout, abs=0.11)


def test_set_piece_starts_when_ball_moves() -> None:
    sim, spot = throwin_pending(config())
    sim.until(C.THROWIN)
    out = sim.tick(ball=(spot[0] + 0.3, spot[1] - 0.2, R))
    assert [c.command for c in out.commands] == [C.START]


def test_strayed_ball_placed_again_when_command_issued() -> None:
    sim, spot = throwin_pending(config())
    sim.tick(ball=(spot[0] + 1.0, spot[1] - 1.0, R))
    out = sim.tick()
    while not out.commands:
        out = sim.tick()
    assert out.commands[0].command is C.THROWIN and out.ball_placement == spot


def test_stuck_ball_gives_dropped_ball_with_all_robots_at_distance() -> None:
    cfg = config(stuck_time=15.0)
    sim = in_play(cfg)
    sim.roll([(2.0, 1.0, R)])
    t0 = sim.t
    wobble = [(2.0 + 0.05 * (k % 2), 1.0, R) for k in range(200)]
    issued: list[Command] = []
    for p in wobble:
        issued = sim.tick(ball=p).commands
        if issued:
            break
    assert names(issued) == ["STOP:NONE"]
    assert sim.t - t0 == pytest.approx(cfg.stuck_time, abs=0.11)
    db = sim.until(C.DROPPED_BALL)
    assert db.team is Team.NONE and db.ball_placement == pytest.approx((2.0, 1.0), abs=0.06)
    # anyone's touch starts play
    assert sim.tick(touch=("magenta", "r4")).commands[0].command is C.START


def test_dropped_ball_waits_for_both_teams() -> None:
    cfg = config(stuck_time=5.0, distance_timeout=100.0)
    sim = in_play(cfg)
    sim.roll([(2.0, 1.0, R)])
    sim.until(C.STOP)
    for key in ("cyan/r3", "magenta/r3"):
        sim.robots[key] = (2.5, 1.0)
    for _ in range(20):
        assert sim.tick().commands == []
    sim.tick(move={"cyan/r3": (-1.0, 1.0)})
    assert sim.outputs[-1].commands == []
    assert names(sim.tick(move={"magenta/r3": (4.0, 1.0)}).commands) == ["DROPPED_BALL:NONE"]


# ---------------------------------------------------------------- halves

def test_halves_clock_sides_swap_and_end_game() -> None:
    cfg = config(half_length=5.0, half_time_break=3.0)
    sim = in_play(cfg)
    t_start = sim.t
    out = sim.tick(0.1)
    # the clock runs in free play only
    assert sim.ref.state.half_time_elapsed == pytest.approx(0.1)
    while not out.commands:
        out = sim.tick(0.1, ball=(1.0, 0.5 * math.sin(sim.t), R))
    assert names(out.commands) == ["STOP:NONE", "END_HALF:NONE"]
    assert sim.t - t_start == pytest.approx(5.0, abs=1e-6)
    s = sim.ref.state
    assert s.stage is Stage.HALF_TIME and s.half_time_elapsed == 5.0 and s.half_time_left == 0.0
    # half-time break
    out = sim.tick(2.8)
    assert out.commands == []
    out = sim.tick(0.3)
    assert names(out.commands) == ["STOP:NONE"]
    s = sim.ref.state
    assert s.stage is Stage.SECOND_HALF and not s.cyan_defends_negative_x
    assert s.half_time_elapsed == 0.0 and s.half_time_left == 5.0
    check_kickoff_placement(out, "magenta", False, cfg)
    sim.kickoff_and_play(("magenta", "r2"))
    # in the second half magenta attacks +x, the blue goal
    issued = sim.roll(line((0.0, 0.0, R), (HL + 0.5, 0.0, R), 10))
    assert names(issued) == ["STOP:NONE", "GOAL:MAGENTA"]
    sim.kickoff_and_play(("cyan", "r2"))
    out = sim.tick(0.1)
    while not out.commands:
        out = sim.tick(0.1)
    assert names(out.commands) == ["STOP:NONE", "END_HALF:NONE", "END_GAME:NONE"]
    s = sim.ref.state
    assert s.stage is Stage.ENDED and s.command is C.END_GAME and s.score_magenta == 1
    n = len(sim.log)
    for _ in range(20):
        sim.tick(1.0, ball=(HL + 1.0, 0.0, R))
    assert len(sim.log) == n


def test_goal_on_the_last_tick_counts_but_half_ends() -> None:
    cfg = config(half_length=1.0)
    sim = in_play(cfg)
    issued = sim.roll([(3.0, 0.0, R)] * 9 + [(HL + 0.5, 0.0, R)])
    assert names(issued) == ["STOP:NONE", "GOAL:CYAN", "END_HALF:NONE"]
    assert sim.outputs[-1].ball_placement is None and sim.outputs[-1].robot_placements == {}
    assert sim.ref.state.score_cyan == 1 and sim.ref.state.stage is Stage.HALF_TIME


def test_start_twice_refused() -> None:
    ref = Referee(FIELD, config())
    ref.start()
    with pytest.raises(RuntimeError):
        ref.start()


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        RefereeConfig(half_length=0.0)
    with pytest.raises(ValueError):
        RefereeConfig(set_piece_distance=math.nan)
    with pytest.raises(ValueError):
        RefereeConfig(first_kickoff="yellow")
    with pytest.raises(ValueError):
        RefereeConfig(keeper="r2", kickoff_taker="r2")
    with pytest.raises(ValueError):
        RefereeConfig.from_mapping({"half_lenght": 5.0})
    assert RefereeConfig.from_mapping({"half_length": 5}).half_length == 5.0
    assert RefereeConfig().half_length == 600.0


def test_enums_match_the_message_constants() -> None:
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "msgs" / "msg"
    consts: dict[str, int] = {}
    for name in ("RefereeCommand.msg", "RefereeState.msg"):
        for row in (root / name).read_text().splitlines():
            parts = row.split()
            if len(parts) == 4 and parts[0] == "uint8" and parts[2] == "=":
                consts[parts[1]] = int(parts[3])
    for c in CommandType:
        assert consts[c.name] == c.value
    for team in Team:
        assert consts[f"TEAM_{team.name}"] == team.value
    for stage in Stage:
        assert consts[f"STAGE_{stage.name}"] == stage.value
    assert {k for k in consts if not k.startswith(("TEAM_", "STAGE_"))} \
        == {c.name for c in CommandType}


# ---------------------------------------------------------------- bad input, determinism

def test_bad_input_is_rejected_and_counted() -> None:
    sim = in_play()
    ref = sim.ref
    n = len(sim.log)
    before = sum(ref.rejected.values())
    # a NaN ball "outside the goal" must not score
    out = ref.update(sim.t + 0.1, (math.nan, 0.0, R), sim.robots, None)
    assert out.commands == []
    out = ref.update(sim.t + 0.2, (HL + 1.0, math.inf, R), sim.robots, None)
    assert out.commands == []
    out = ref.update(sim.t + 0.3, (1.0, 2.0), sim.robots, None)
    assert ref.rejected["non-finite or malformed ball position"] == 3
    ref.update(sim.t + 0.4, None, {"cyan/r9": (0.0, 0.0), "yellow/r1": (1.0, 1.0),
                                   "cyan/r1": (math.nan, 0.0)}, ("blue", "r1"))
    assert ref.rejected["unknown robot key"] == 2
    assert ref.rejected["non-finite or malformed robot position"] == 1
    assert ref.rejected["unknown last_touch"] == 1
    assert ref.rejected["no ball position"] == 1
    # time going backwards: the whole tick is ignored
    out = ref.update(sim.t, (HL + 1.0, 0.0, R), sim.robots, None)
    assert out == RefereeOutput() and ref.rejected["time went backwards"] == 1
    out = ref.update(math.nan, (HL + 1.0, 0.0, R), sim.robots, None)
    assert out == RefereeOutput() and ref.rejected["non-finite time"] == 1
    assert sum(ref.rejected.values()) - before == 10
    assert len(sim.log) == n and ref.state.score_cyan == 0
    # the clock still ran through the NaN ticks
    assert ref.state.half_time_elapsed == pytest.approx(0.4)


def scripted_match(seed_shift: float = 0.0) -> list[tuple[RefereeOutput, RefereeState]]:
    cfg = config(half_length=20.0, half_time_break=2.0, stuck_time=6.0, distance_timeout=2.0)
    sim = Sim(cfg)
    sim.ref.start()
    record: list[tuple[RefereeOutput, RefereeState]] = []
    for k in range(1200):
        ph = 0.013 * k + seed_shift
        ball = (6.8 * math.sin(ph * 1.7), 4.6 * math.sin(ph * 2.3), R + 0.8 * (k % 37 == 0))
        touch = (("cyan", "magenta")[(k // 23) % 2], f"r{1 + (k // 7) % 4}")
        move = {KEYS[k % 8]: (5.0 * math.cos(ph * 3.1), 3.5 * math.sin(ph * 1.9))}
        out = sim.tick(0.1, ball=ball, touch=touch, move=move)
        record.append((out, sim.ref.state))
    return record


def test_same_input_sequence_gives_same_output() -> None:
    a = scripted_match()
    b = scripted_match()
    assert a == b
    cmds = [c for out, _ in a for c in out.commands]
    kinds = {c.command for c in cmds}
    assert {C.KICKOFF, C.START, C.END_HALF} <= kinds
    assert len(kinds) >= 6  # the trajectory produces a variety of events
    counters = [c.counter for c in cmds]
    assert counters == list(range(1, len(counters) + 1))


point = st.tuples(st.floats(-8.0, 8.0), st.floats(-6.0, 6.0), st.floats(0.0, 1.5))
tick_input = st.tuples(
    st.floats(0.0, 3.0),  # dt
    st.one_of(point, st.just((math.nan, 0.0, 0.0))),
    st.one_of(st.none(), st.tuples(st.sampled_from(["cyan", "magenta"]),
                                   st.sampled_from(["r1", "r2", "r3", "r4"]))),
    st.dictionaries(st.sampled_from(KEYS), st.tuples(st.floats(-7.0, 7.0), st.floats(-5.0, 5.0)),
                    max_size=3),
)


@settings(max_examples=60, deadline=None)
@given(st.lists(tick_input, min_size=1, max_size=150))
def test_properties_counters_score_placements(ticks: list[tuple[Any, ...]]) -> None:
    cfg = config(half_length=8.0, half_time_break=1.0, stuck_time=3.0, distance_timeout=1.5,
                 take_timeout=2.0, min_stop=0.2)
    ref = Referee(FIELD, cfg)
    ref.start()
    t = 0.0
    robots: dict[str, tuple[float, float]] = {}
    cmds: list[Command] = []
    for dt, ball, touch, move in ticks:
        t += dt
        robots.update(move)
        out = ref.update(t, ball, robots, touch)
        cmds.extend(out.commands)
        for x, y, _ in out.robot_placements.values():
            assert FIELD.inside(x, y)
        if out.ball_placement is not None:
            assert FIELD.inside(*out.ball_placement)
        s = ref.state
        assert 0.0 <= s.half_time_elapsed <= cfg.half_length
        assert s.half_time_left == pytest.approx(cfg.half_length - s.half_time_elapsed)
        if cmds:
            assert s.counter == cmds[-1].counter and s.command is cmds[-1].command
    assert [c.counter for c in cmds] == list(range(1, len(cmds) + 1))
    goals = [c.team for c in cmds if c.command is C.GOAL]
    assert ref.state.score_cyan == goals.count(Team.CYAN)
    assert ref.state.score_magenta == goals.count(Team.MAGENTA)
    # START only ever follows a set-piece command
    for prev, cur in itertools.pairwise(cmds):
        if cur.command is C.START:
            assert prev.command in (C.KICKOFF, C.THROWIN, C.GOALKICK, C.CORNER,
                                    C.DROPPED_BALL)


def test_start_in_play_opens_the_half_without_kickoff_placements() -> None:
    ref = Referee(FIELD, config())
    ref.start(kickoff=False)
    out = ref.update(0.0, (1.0, 1.0, R), {k: (0.0, 3.0) for k in KEYS[:1]}, None)
    assert [c.command for c in out.commands] == [C.START]
    assert out.robot_placements == {} and out.ball_placement is None
    assert ref.state.stage is Stage.FIRST_HALF
    # in play: the clock runs, and a goal counts as in a match
    ref.update(0.5, (HL - 0.2, 0.0, R), {}, ("cyan", "r1"))
    out = ref.update(0.6, (HL + 2 * R, 0.0, R), {}, ("cyan", "r1"))
    assert C.GOAL in [c.command for c in out.commands]
    assert ref.state.score_cyan == 1 and ref.state.half_time_elapsed > 0.4


def test_by_default_robots_walk_to_the_kickoff_and_only_offenders_are_moved() -> None:
    """MSL rules (place_robots False): the kick-off places the ball, not the robots; an
    opponent still within set_piece_distance of the ball at distance_timeout is moved away."""
    sim = started(config(place_robots=False))
    sim.robots["magenta/r3"] = (0.5, 0.3)  # an offender next to the centre spot
    out = sim.tick()
    assert out.robot_placements == {} and out.ball_placement == (0.0, 0.0)
    moved: dict[str, tuple[float, float, float]] = {}
    while not sim.log or sim.log[-1].command is not C.KICKOFF:
        assert sim.t < 10.0, names(sim.log)
        moved.update(sim.tick().robot_placements)
    assert sim.log[-1].team is Team.CYAN and sim.t >= 3.0  # distance_timeout 3 s
    assert set(moved) == {"magenta/r3"}
    x, y, _ = moved["magenta/r3"]
    assert math.hypot(x, y) >= 2.0
