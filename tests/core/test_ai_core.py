"""AI Core without ROS: Table 1, GameState memory, referee override, role tables, assignment,
continuity rule, keeper rule and the role queue of chapter 7.3."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from ai_core.assignment import (
    AssignmentConfig,
    RobotView,
    RoleAssigner,
    bridge_role,
    continuous,
    greedy_assignment,
    optimal_assignment,
)
from ai_core.game_state import (
    CommandType,
    GameStateEstimator,
    GameStateMemory,
    Phase,
    Possession,
    Stage,
    State,
    Team,
    ball_region,
    referee_phase,
    table_1,
)
from ai_core.role_queue import RoleQueue
from ai_core.roles import (
    LINE,
    ROW_NAMES,
    TABLE_FILES,
    Role,
    RoleTable,
    RoleTableError,
    field_point,
    load_role_table,
    packaged_table,
    parse_role_table,
)

L, W = 12.0, 8.0
OWN, OPP = Possession.OWN, Possession.OPPONENT

# Table 1 of the chapter, written out here independently of ai_core.game_state.TABLE_1.
CHAPTER_TABLE_1 = {
    OWN: ["MED_DEFENCE", "LOW_DEFENCE", "MED_ATTACK", "HIGH_ATTACK"],
    OPP: ["HIGH_DEFENCE", "LOW_DEFENCE", "LOW_ATTACK", "MED_ATTACK"],
}


def _ball_x(region: int, own_negative: bool, where: float = 0.5) -> float:
    """x of a ball ``where`` (0..1) into ``region`` counted from the own goal."""
    depth = (region - 1 + where) * L / 4.0
    return depth - L / 2.0 if own_negative else L / 2.0 - depth


# -- Table 1 ------------------------------------------------------------------------------------

@pytest.mark.parametrize("own_negative", [True, False], ids=["defends-x", "defends+x"])
@pytest.mark.parametrize("possession", [OWN, OPP], ids=["own", "opponent"])
@pytest.mark.parametrize("region", [1, 2, 3, 4])
def test_table_1_every_cell_on_both_sides(region: int, possession: Possession,
                                          own_negative: bool) -> None:
    want = State[CHAPTER_TABLE_1[possession][region - 1]]
    for where in (0.05, 0.5, 0.95):
        x = _ball_x(region, own_negative, where)
        assert ball_region(x, L, own_negative) == region
        assert table_1(region, possession) is want
        est = GameStateEstimator(memory=0.0, field_length=L)
        r = est.update(0.0, x, possession, Phase.PLAY, own_negative)
        assert (r.state, r.instant_state, r.ball_region) == (want, want, region)
    # the same ball seen by the team on the other side is in the mirrored region
    assert ball_region(_ball_x(region, own_negative), L, not own_negative) == 5 - region


def test_ball_region_edges() -> None:
    assert ball_region(-6.0, L, True) == 1 and ball_region(-7.0, L, True) == 1  # behind the line
    assert ball_region(-3.0 - 1e-9, L, True) == 1 and ball_region(-3.0, L, True) == 2
    assert ball_region(-1e-9, L, True) == 2 and ball_region(0.0, L, True) == 3
    assert ball_region(6.0, L, True) == 4 and ball_region(9.0, L, True) == 4
    assert ball_region(5.9, L, False) == 1 and ball_region(-5.9, L, False) == 4
    with pytest.raises(ValueError):
        ball_region(math.nan, L, True)
    with pytest.raises(ValueError, match="no cell"):
        table_1(2, Possession.CONTESTED)
    with pytest.raises(ValueError, match="no cell"):
        table_1(5, OWN)


def test_loose_or_contested_ball_keeps_the_last_possession_and_unknown_ball_keeps_the_state(
) -> None:
    est = GameStateEstimator(memory=0.0, field_length=L)
    # before any known possession: the defensive reading (opponent)
    r = est.update(0.0, _ball_x(1, True), Possession.NONE, Phase.PLAY, True)
    assert r.state is State.HIGH_DEFENCE and r.possession is Possession.NONE
    est.update(0.1, _ball_x(3, True), OWN, Phase.PLAY, True)
    r = est.update(0.2, _ball_x(1, True), Possession.CONTESTED, Phase.PLAY, True)
    assert r.state is State.MED_DEFENCE  # region 1 with the last possession (own)
    r = est.update(0.3, _ball_x(4, True), Possession.NONE, Phase.PLAY, True)
    assert r.state is State.HIGH_ATTACK
    r = est.update(0.4, None, OPP, Phase.PLAY, True)  # ball unknown: nothing changes
    assert (r.state, r.instant_state, r.ball_region) == (State.HIGH_ATTACK, State.HIGH_ATTACK, 0)
    r = est.update(0.5, _ball_x(4, True), Possession.NONE, Phase.PLAY, True)
    assert r.state is State.MED_ATTACK  # the opponent possession seen at 0.4 is the last one


# -- memory -------------------------------------------------------------------------------------

def test_memory_suppresses_a_one_frame_flip_and_follows_a_lasting_change() -> None:
    dt, memory = 0.1, 2.0
    est = GameStateEstimator(memory=memory, field_length=L)
    x_own3, x_own4 = _ball_x(3, True), _ball_x(4, True)
    t = 0.0
    for _ in range(30):
        r = est.update(t, x_own3, OWN, Phase.PLAY, True)
        t += dt
    assert r.state is State.MED_ATTACK and r.dominance == 1.0
    flip = est.update(t, x_own4, OWN, Phase.PLAY, True)  # one frame of HighAttack
    t += dt
    assert flip.instant_state is State.HIGH_ATTACK and flip.state is State.MED_ATTACK
    assert flip.dominance < 1.0
    for _ in range(30):
        r = est.update(t, x_own3, OWN, Phase.PLAY, True)
        t += dt
        assert r.state is State.MED_ATTACK
    # a lasting change: not after a few frames, but by the memory time
    t_change = t
    states = []
    while t < t_change + memory + dt / 2:
        states.append((t - t_change, est.update(t, x_own4, OWN, Phase.PLAY, True).state))
        t += dt
    assert all(s is State.MED_ATTACK for dt_, s in states if dt_ < 0.5)
    assert states[-1][1] is State.HIGH_ATTACK
    first = next(dt_ for dt_, s in states if s is State.HIGH_ATTACK)
    assert 0.5 <= first <= memory  # the majority of the 2 s window, about 1 s
    # and once changed it stays
    assert all(s is State.HIGH_ATTACK for dt_, s in states if dt_ >= first)


def test_memory_tie_keeps_the_current_state_and_old_samples_age_out() -> None:
    m = GameStateMemory(1.0)
    assert m.push(0.0, State.LOW_DEFENCE) is State.LOW_DEFENCE
    assert m.push(0.1, State.LOW_ATTACK) is State.LOW_DEFENCE  # 1:1 keeps the current
    assert m.push(0.2, State.LOW_ATTACK) is State.LOW_ATTACK   # 2:1
    assert m.push(0.3, State.LOW_DEFENCE) is State.LOW_ATTACK  # 2:2 keeps the current
    assert math.isclose(m.dominance, 0.5)
    # 1.25 s later only the new sample is in the window
    assert m.push(1.55, State.HIGH_DEFENCE) is State.HIGH_DEFENCE and len(m) == 1
    with pytest.raises(ValueError):
        GameStateMemory(math.nan)


# -- referee ------------------------------------------------------------------------------------

def test_referee_override() -> None:
    playing = int(Stage.FIRST_HALF)
    for cmd in (CommandType.STOP, CommandType.HALT, CommandType.PARK, CommandType.GOAL,
                CommandType.END_HALF, CommandType.END_GAME):
        assert referee_phase(playing, cmd, Team.NONE, "cyan") is Phase.STOPPED, cmd.name
    for cmd in (CommandType.KICKOFF, CommandType.FREEKICK, CommandType.GOALKICK,
                CommandType.THROWIN, CommandType.CORNER, CommandType.PENALTY):
        assert referee_phase(playing, cmd, Team.CYAN, "cyan") is Phase.SET_PIECE_OWN
        assert referee_phase(playing, cmd, Team.MAGENTA, "cyan") is Phase.SET_PIECE_OPPONENT
        assert referee_phase(playing, cmd, Team.CYAN, "magenta") is Phase.SET_PIECE_OPPONENT
        assert referee_phase(playing, cmd, Team.MAGENTA, "magenta") is Phase.SET_PIECE_OWN
    assert referee_phase(playing, CommandType.DROPPED_BALL, Team.NONE, "magenta") \
        is Phase.SET_PIECE_OWN
    assert referee_phase(int(Stage.SECOND_HALF), CommandType.START, Team.NONE, "cyan") \
        is Phase.PLAY
    for stage in (Stage.PRE_GAME, Stage.HALF_TIME, Stage.ENDED):  # before, between, after
        assert referee_phase(stage, CommandType.START, Team.NONE, "cyan") is Phase.STOPPED
    with pytest.raises(ValueError):
        referee_phase(playing, 99, Team.NONE, "cyan")

    est = GameStateEstimator(memory=2.0, field_length=L)
    x = _ball_x(3, True)
    for k in range(20):
        est.update(0.1 * k, x, OWN, Phase.PLAY, True)
    r = est.update(2.0, x, OWN, Phase.STOPPED, True)
    assert r.state is State.STOPPED and r.instant_state is State.MED_ATTACK
    r = est.update(2.1, x, OWN, Phase.SET_PIECE_OPPONENT, True)
    assert r.state is State.SET_PIECE
    # back in play the memory starts afresh: the first instant state wins at once
    r = est.update(2.2, _ball_x(1, True), OPP, Phase.PLAY, True)
    assert r.state is State.HIGH_DEFENCE and r.dominance == 1.0
    # back in play with the ball unknown: an open-play state, not STOPPED
    est.update(2.3, None, OPP, Phase.STOPPED, True)
    r = est.update(2.4, None, OPP, Phase.PLAY, True)
    assert r.state is State.HIGH_DEFENCE


# -- role queue ---------------------------------------------------------------------------------

@pytest.mark.parametrize("length", [2, 3, 4, 5, 6, 7])
def test_role_queue_suppresses_bouncing_and_a_steady_proposal_wins(length: int) -> None:
    q = RoleQueue(length)
    assert q.push(Role.DEFENDER) is Role.DEFENDER  # no role yet: at once
    for _ in range(length):
        q.push(Role.DEFENDER)
    for k in range(40):  # alternating proposals never change the role
        assert q.push(Role.SUPPORTER if k % 2 == 0 else Role.DEFENDER) is Role.DEFENDER
    q.reset(Role.DEFENDER)
    need = math.ceil(length / 2) + 1
    got = [q.push(Role.SUPPORTER) for _ in range(need)]
    assert got == [Role.DEFENDER] * (need - 1) + [Role.SUPPORTER]
    assert 2 * need > length  # it is a majority of the queue
    # three-way noise does not win either
    for k in range(30):
        assert q.push([Role.ATTACKER, Role.CENTER_FIELD_SUPPORTER, Role.SUPPORTER][k % 3]) \
            is Role.SUPPORTER


def test_role_queue_of_length_one_does_not_filter() -> None:
    q = RoleQueue(1)
    q.reset(Role.DEFENDER)
    assert q.push(Role.SUPPORTER) is Role.SUPPORTER
    with pytest.raises(ValueError):
        RoleQueue(0)


# -- assignment ---------------------------------------------------------------------------------

def _brute_force(cost: np.ndarray) -> float:
    n, m = cost.shape
    return min(sum(cost[i, p[i]] for i in range(n)) for p in itertools.permutations(range(m), n))


def test_optimal_assignment_matches_brute_force() -> None:
    hand = np.array([[4.0, 1.0, 3.0, 9.0],
                     [2.0, 0.0, 5.0, 8.0],
                     [3.0, 2.0, 2.0, 7.0],
                     [6.0, 5.0, 1.0, 1.0]])
    cols = optimal_assignment(hand)
    assert sorted(cols) == [0, 1, 2, 3]
    assert cols == [1, 0, 2, 3]  # 1 + 2 + 2 + 1 = 6, the unique optimum
    assert sum(hand[i, c] for i, c in enumerate(cols)) == _brute_force(hand) == 6.0
    greedy = greedy_assignment(hand)  # columns in order to the cheapest free row
    assert greedy == [1, 0, 2, 3] or sum(hand[i, c] for i, c in enumerate(greedy)) >= 6.0
    rng = np.random.default_rng(7)
    for n, m in [(1, 1), (2, 2), (3, 3), (3, 4), (4, 4), (5, 5)]:
        for _ in range(20):
            cost = rng.uniform(0.0, 10.0, (n, m)).round(1)
            cols = optimal_assignment(cost)
            assert len(set(cols)) == n
            assert math.isclose(sum(cost[i, c] for i, c in enumerate(cols)), _brute_force(cost))
    with pytest.raises(ValueError):
        optimal_assignment(np.array([[1.0, math.inf]]))
    with pytest.raises(ValueError):
        optimal_assignment(np.zeros((3, 2)))


def _table(rows: dict[str, list[Any]], method: str = "optimal") -> RoleTable:
    """A table with ``rows`` and every other state filled from the packaged one."""
    base = yaml.safe_load((Path(packaged_table("full").source)).read_text())
    base["states"].update(rows)
    base["method"] = method
    return parse_role_table(base, "test-table")


def _robots(*xy: tuple[float, float]) -> list[RobotView]:
    return [RobotView(f"r{k}", x, y) for k, (x, y) in enumerate(xy, 1)]


def _roles(out: list[Any]) -> dict[str, Role]:
    return {a.robot: a.role for a in out}


def test_assignment_gives_each_role_to_the_nearest_and_inactive_robots_none() -> None:
    table = packaged_table("full")
    a = RoleAssigner(AssignmentConfig(), L, W)
    row = table.row(State.MED_ATTACK, Phase.PLAY)  # GK, Attacker, CenterDefence, Supporter
    ball = (3.0, 0.0)
    robots = _robots((-5.5, 0.0), (-2.4, 0.0), (3.6, -1.5), (2.8, 0.2))
    got = _roles(a.step(robots, table, row, ball, True, True))
    assert got == {"r1": Role.GOAL_KEEPER, "r2": Role.CENTER_DEFENCE, "r3": Role.SUPPORTER,
                   "r4": Role.ATTACKER}
    # the other side: the same picture mirrored gives the same roles
    b = RoleAssigner(AssignmentConfig(), L, W)
    mirrored = [RobotView(r.name, -r.x, -r.y) for r in robots]
    assert _roles(b.step(mirrored, table, row, (-3.0, 0.0), False, True)) == got
    # r3 inactive: it gets nothing, and the last entry of the row (Supporter) goes unfilled
    out = a.step([robots[0], robots[1], robots[3]], table, row, ball, True, False)
    assert [x.robot for x in out] == ["r1", "r2", "r4"]
    assert _roles(out) == {"r1": Role.GOAL_KEEPER, "r2": Role.CENTER_DEFENCE,
                           "r4": Role.ATTACKER}
    assert a.step([], table, row, ball, True, False) == []


def test_switch_price_keeps_roles_that_are_nearly_as_good() -> None:
    table = _table({"LowDefence": ["GoalKeeper",
                                   {"role": "CenterDefence", "home": [0.25, 0.0]},
                                   {"role": "CenterFieldSupporter", "home": [0.45, 0.0]},
                                   {"role": "Attacker", "home": [0.6, 0.0], "ball_weight": 0.0}]})
    row = table.row(State.LOW_DEFENCE, Phase.PLAY)
    a = RoleAssigner(AssignmentConfig(switch_price=1.0, queue_length=1), L, W)
    # CenterDefence home x = -3.0, CFS x = -0.6, Attacker x = 1.2
    start = _robots((-5.5, 0.0), (-3.0, 0.0), (-0.6, 0.0), (1.2, 0.0))
    assert _roles(a.step(start, table, row, None, True, True))["r2"] is Role.CENTER_DEFENCE
    # r2 and r3 drift towards each other's home: swapping would gain 0.8 m, less than 2 x 1 m
    drift = _robots((-5.5, 0.0), (-1.6, 0.0), (-2.0, 0.0), (1.2, 0.0))
    got = _roles(a.step(drift, table, row, None, True, False))
    assert (got["r2"], got["r3"]) == (Role.CENTER_DEFENCE, Role.CENTER_FIELD_SUPPORTER)
    # without a price they swap at once
    b = RoleAssigner(AssignmentConfig(switch_price=0.0, queue_length=1), L, W)
    b.step(start, table, row, None, True, True)
    got = _roles(b.step(drift, table, row, None, True, False))
    assert (got["r2"], got["r3"]) == (Role.CENTER_FIELD_SUPPORTER, Role.CENTER_DEFENCE)


def test_a_busy_robot_costs_more_to_switch() -> None:
    table = _table({"LowDefence": ["GoalKeeper",
                                   {"role": "CenterDefence", "home": [0.25, 0.0]},
                                   {"role": "CenterFieldSupporter", "home": [0.45, 0.0]},
                                   {"role": "Attacker", "home": [0.6, 0.0], "ball_weight": 0.0}]})
    row = table.row(State.LOW_DEFENCE, Phase.PLAY)
    start = _robots((-5.5, 0.0), (-3.0, 0.0), (-0.6, 0.0), (1.2, 0.0))
    # swapping r2 and r3 gains 2.4 m: more than 2 x 1 m, less than 2 x 1 m + 0.5 m
    swap = _robots((-5.5, 0.0), (-1.2, 0.0), (-2.4, 0.0), (1.2, 0.0))
    got = {}
    for busy in (False, True):
        a = RoleAssigner(AssignmentConfig(switch_price=1.0, busy_price=0.5, queue_length=1),
                         L, W)
        a.step(start, table, row, None, True, True)
        robots = [RobotView(r.name, r.x, r.y, busy=busy and r.name == "r3") for r in swap]
        got[busy] = _roles(a.step(robots, table, row, None, True, False))["r2"]
    assert got == {False: Role.CENTER_FIELD_SUPPORTER, True: Role.CENTER_DEFENCE}


def test_continuity_rule_defence_never_becomes_attack_in_one_step() -> None:
    assert not continuous(Role.DEFENDER, Role.ATTACKER)
    assert not continuous(Role.ATTACKER, Role.CENTER_DEFENCE)
    assert continuous(Role.DEFENDER, Role.SUPPORTER) and continuous(Role.SUPPORTER, Role.ATTACKER)
    assert continuous(Role.NONE, Role.ATTACKER) and continuous(Role.KICKER, Role.DEFENDER)
    all_defence = ["GoalKeeper", "CenterDefence", {"role": "Defender", "home": [0.2, 0.5]},
                   {"role": "Defender", "home": [0.2, -0.5]}]
    all_attack = ["GoalKeeper", "Attacker", {"role": "Attacker", "home": [0.8, 0.5]},
                  {"role": "Attacker", "home": [0.8, -0.5]}]
    table = _table({"HighDefence": all_defence, "HighAttack": all_attack})
    assert bridge_role(Role.DEFENDER, Role.ATTACKER, table.row(State.HIGH_ATTACK, Phase.PLAY)) \
        is Role.SUPPORTER
    assert bridge_role(Role.ATTACKER, Role.DEFENDER, table.row(State.HIGH_ATTACK, Phase.PLAY)) \
        is Role.CENTER_FIELD_SUPPORTER
    a = RoleAssigner(AssignmentConfig(queue_length=3), L, W)
    robots = _robots((-5.5, 0.0), (-4.0, 0.0), (-4.0, 2.0), (-4.0, -2.0))
    history = [_roles(a.step(robots, table, table.row(State.HIGH_DEFENCE, Phase.PLAY),
                             (-4.5, 0.0), True, True))]
    for _ in range(12):
        history.append(_roles(a.step(robots, table, table.row(State.HIGH_ATTACK, Phase.PLAY),
                                     (4.0, 0.0), True, False)))
    for before, after in itertools.pairwise(history):
        for robot in before:
            if before[robot] in LINE and after[robot] in LINE:
                assert abs(LINE[before[robot]] - LINE[after[robot]]) <= 1, (before, after)
    assert all(r is Role.ATTACKER for n, r in history[-1].items() if n != "r1")
    assert any(Role.SUPPORTER in h.values() for h in history)  # through the midfield line
    # a referee break lifts the rule: straight from defence to attack
    b = RoleAssigner(AssignmentConfig(queue_length=3), L, W)
    b.step(robots, table, table.row(State.HIGH_DEFENCE, Phase.PLAY), (-4.5, 0.0), True, True)
    got = _roles(b.step(robots, table, table.row(State.HIGH_ATTACK, Phase.PLAY), (4.0, 0.0),
                        True, True))
    assert sorted(got.values()) == [Role.GOAL_KEEPER] + [Role.ATTACKER] * 3


def test_continuity_and_keeper_rule_hold_in_random_play() -> None:
    rng = np.random.default_rng(3)
    for name in TABLE_FILES:
        table = packaged_table(name)
        a = RoleAssigner(AssignmentConfig(queue_length=int(rng.integers(1, 6))), L, W)
        open_states = [State(s) for s in range(6)]
        prev: dict[str, Role] = {}
        keeper: str | None = None
        for step in range(400):
            state = open_states[int(rng.integers(0, 6))] if step % 7 == 0 else \
                open_states[(step // 7) % 6]
            active = [n for n in ("r1", "r2", "r3", "r4") if rng.random() > 0.05]
            robots = [RobotView(n, float(rng.uniform(-6, 6)), float(rng.uniform(-4, 4)))
                      for n in active]
            ball = (float(rng.uniform(-6, 6)), float(rng.uniform(-4, 4)))
            out = _roles(a.step(robots, table, table.row(state, Phase.PLAY), ball, True,
                                step == 0))
            assert set(out) == set(active)
            keepers = [n for n, r in out.items() if r is Role.GOAL_KEEPER]
            if active:
                assert len(keepers) == 1
            if keeper in active and step > 0:
                assert keepers == [keeper], "the keeper changed while active"
            keeper = keepers[0] if keepers else None
            for n, r in out.items():
                if step > 0 and n in prev:
                    assert continuous(prev[n], r), (name, step, n, prev[n], r)
            prev = out


def test_keeper_stays_keeper_until_inactive_then_is_replaced_at_once() -> None:
    table = packaged_table("full")
    row = table.row(State.LOW_ATTACK, Phase.PLAY)
    a = RoleAssigner(AssignmentConfig(keeper="r2"), L, W)
    # r2 is the preferred keeper although r1 stands in the goal
    robots = _robots((-5.7, 0.0), (3.0, 3.0), (0.0, 0.0), (1.0, -1.0))
    assert _roles(a.step(robots, table, row, (2.0, 0.0), True, True))["r2"] is Role.GOAL_KEEPER
    for _ in range(10):
        assert _roles(a.step(robots, table, row, (2.0, 0.0), True, False))["r2"] \
            is Role.GOAL_KEEPER
    # r2 inactive: the robot nearest the goal (r1) keeps the goal from the same decision
    got = _roles(a.step([robots[0], robots[2], robots[3]], table, row, (2.0, 0.0), True, False))
    assert got["r1"] is Role.GOAL_KEEPER and "r2" not in got
    # r2 back: r1 stays keeper
    got = _roles(a.step(robots, table, row, (2.0, 0.0), True, False))
    assert got["r1"] is Role.GOAL_KEEPER and got["r2"] is not Role.GOAL_KEEPER


def test_parameters_go_with_the_role() -> None:
    table = packaged_table("full")
    a = RoleAssigner(AssignmentConfig(), L, W)
    robots = _robots((-5.7, 0.0), (-3.0, 0.0), (1.0, 2.0), (-0.3, 0.1))
    out = {x.robot: x for x in a.step(robots, table, table.row(State.SET_PIECE,
                                                                Phase.SET_PIECE_OWN),
                                       (0.0, 0.0), True, True)}
    kicker = next(x for x in out.values() if x.role is Role.KICKER)
    receiver = next(x for x in out.values() if x.role is Role.RECEIVER)
    assert kicker.robot == "r4" and kicker.pass_target == receiver.robot
    assert kicker.spec.shooting_distance == 3.0
    assert out["r1"].home == pytest.approx((-6.0 + 0.03 * L, 0.0))
    # cyan's home on the other side is the point mirror
    assert field_point((0.25, 0.5), L, W, True) == (-3.0, 2.0)
    assert field_point((0.25, 0.5), L, W, False) == (3.0, -2.0)


def test_baseline_table_lets_the_nearest_field_player_chase_the_ball() -> None:
    table = packaged_table("baseline")
    assert table.method == "greedy"
    a = RoleAssigner(AssignmentConfig(switch_price=0.0, queue_length=1), L, W)
    robots = _robots((-5.7, 0.0), (-2.0, 2.0), (-2.0, -2.0), (3.0, 0.0))
    for state in (State.HIGH_DEFENCE, State.HIGH_ATTACK):
        row = table.row(state, Phase.PLAY)
        for ball, chaser in (((-1.0, 2.5), "r2"), ((-1.0, -2.5), "r3"), ((3.5, 0.0), "r4")):
            got = _roles(a.step(robots, table, row, ball, True, False))
            attackers = [n for n, r in got.items() if r is Role.ATTACKER]
            assert attackers == [chaser], (ball, got)
            assert got["r1"] is Role.GOAL_KEEPER


# -- role tables --------------------------------------------------------------------------------

def test_packaged_tables_load() -> None:
    for name in TABLE_FILES:
        table = packaged_table(name)
        assert set(table.rows) == set(ROW_NAMES)
        for state, row in table.rows.items():
            assert len(row) == 4 and row[0].role is Role.GOAL_KEEPER, (name, state)
    full, cons = packaged_table("full"), packaged_table("conservative")
    med = [s.role for s in full.row(State.MED_ATTACK, Phase.PLAY)]
    assert med == [Role.GOAL_KEEPER, Role.ATTACKER, Role.CENTER_DEFENCE, Role.SUPPORTER]
    assert [s.role for s in cons.row(State.MED_ATTACK, Phase.PLAY)] == \
        [Role.GOAL_KEEPER, Role.ATTACKER, Role.CENTER_DEFENCE, Role.CENTER_FIELD_SUPPORTER]
    assert all(s.role is not Role.SUPPORTER for row in cons.rows.values() for s in row)
    assert [s.role for s in full.row(State.SET_PIECE, Phase.SET_PIECE_OPPONENT)][1] is Role.WALL
    assert {s.role for s in full.row(State.STOPPED, Phase.STOPPED)} == {Role.GOAL_KEEPER,
                                                                         Role.PARK}
    with pytest.raises(RoleTableError, match="unknown role table 'nope'"):
        packaged_table("nope")


def _bad(tmp_path: Path, mutate: Any) -> str:
    data = yaml.safe_load(Path(packaged_table("full").source).read_text())
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(RoleTableError) as err:
        load_role_table(path)
    msg = str(err.value)
    assert str(path) in msg
    return msg


def _set(state: str, k: int, value: Any) -> Any:
    def f(d: dict[str, Any]) -> None:
        d["states"][state][k] = value
    return f


@pytest.mark.parametrize("mutate, words", [
    (_set("MedAttack", 2, "Striker"), ["state MedAttack, entry 3", "unknown role 'Striker'",
                                       "CenterFieldSupporter"]),
    (lambda d: d["states"]["LowDefence"].pop(), ["state LowDefence has 3 entries",
                                                  "exactly 4"]),
    (lambda d: d["states"]["HighAttack"].append("Defender"), ["state HighAttack has 5"]),
    (_set("MedAttack", 1, {"role": "Attacker", "shooting_distance": float("nan")}),
     ["state MedAttack, entry 2 (Attacker)", "shooting_distance = nan", "[0, 20]"]),
    (_set("MedAttack", 1, {"role": "Attacker", "max_speed": -1}),
     ["entry 2 (Attacker)", "max_speed = -1"]),
    (_set("LowAttack", 1, {"role": "CenterDefence", "home": [1.5, 0.0]}),
     ["state LowAttack, entry 2 (CenterDefence)", "home[0] (fx) = 1.5", "[0, 1]"]),
    (_set("LowAttack", 1, {"role": "CenterDefence", "home": "middle"}),
     ["entry 2 (CenterDefence)", "home = 'middle'"]),
    (_set("LowAttack", 1, {"role": "CenterDefence", "ball_weight": "half"}),
     ["ball_weight = 'half'"]),
    (_set("LowAttack", 1, {"role": "CenterDefence", "speed": 1.0}),
     ["entry 2 (CenterDefence)", "unknown keys ['speed']", "shooting_distance"]),
    (_set("LowAttack", 1, {"home": [0.2, 0.0]}), ["entry 2", "no 'role' key"]),
    (_set("HighDefence", 0, "Defender"), ["state HighDefence has GoalKeeper at entries []"]),
    (_set("HighDefence", 2, "GoalKeeper"), ["GoalKeeper at entries [1, 3]"]),
    (_set("MedDefence", 3, "Kicker"), ["state MedDefence, entry 4 (Kicker)", "set-piece role"]),
    (_set("MedDefence", 3, "Park"), ["entry 4 (Park)", "Park is allowed only"]),
    (_set("SetPieceOwn", 1, {"role": "Kicker", "pass_to": "Attacker"}),
     ["state SetPieceOwn, entry 2 (Kicker)", "pass_to Attacker", "Receiver"]),
    (lambda d: d["states"].pop("Stopped"), ["missing states ['Stopped']"]),
    (lambda d: d["states"].update(Frenzy=d["states"]["MedAttack"]),
     ["unknown states ['Frenzy']", "HighDefence"]),
    (lambda d: d.update(method="random"), ["method = 'random'", "optimal, greedy"]),
    (lambda d: d.update(colour="red"), ["unknown keys ['colour']"]),
    (lambda d: d["defaults"].update(Goalie={"home": [0.0, 0.0]}),
     ["defaults, Goalie", "unknown role 'Goalie'"]),
    (lambda d: d["defaults"]["Attacker"].update(ball_weight=2.0),
     ["defaults, Attacker", "ball_weight = 2.0"]),
])
def test_bad_tables_are_refused_with_a_clear_message(tmp_path: Path, mutate: Any,
                                                     words: list[str]) -> None:
    msg = _bad(tmp_path, mutate)
    for w in words:
        assert w in msg, f"{w!r} not in: {msg}"


def test_unreadable_or_malformed_files_are_refused(tmp_path: Path) -> None:
    missing = tmp_path / "none.yaml"
    with pytest.raises(RoleTableError, match=r"none\.yaml: cannot read"):
        load_role_table(missing)
    broken = tmp_path / "broken.yaml"
    broken.write_text("states: [unclosed\n")
    with pytest.raises(RoleTableError, match=r"broken\.yaml: not valid YAML"):
        load_role_table(broken)
    listy = tmp_path / "list.yaml"
    listy.write_text("- GoalKeeper\n")
    with pytest.raises(RoleTableError, match=r"list\.yaml: the file holds list"):
        load_role_table(listy)
