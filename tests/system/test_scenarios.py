"""Scenario tests (DESIGN.md testing layer 3): short seeded lockstep simulations of the whole
robot stack — simulator with omni-cameras, vision, localization, odometry, control, kicker, Role
Engine, team world model — placed by the test, roles given by the test, outcomes asserted."""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np
from omni_msgs.msg import (
    GroundTruth,
    Placement,
    RefereeCommand,
    Role,
    RoleAssignment,
    RoleAssignmentEntry,
    RoleParameters,
)

from omni_bringup.stack import robot_stack, sim_spec, team_stack
from omni_runtime import qos
from omni_runtime.process import load_class
from omni_runtime.testing import RosHarness

FIELD_HALF = 6.0


def _start(ros: RosHarness, robots: dict[str, tuple[float, float, float]],
           ball: tuple[float, float], seed: int = 1) -> Any:
    specs = [sim_spec(list(robots), list(robots.values()), seed, referee=True,
                      referee_start="play", ball=list(ball), markers_rate=0.0,
                      lockstep_timeout=2.0, start_settle=0.5)]
    for ns, pose in robots.items():
        specs += robot_stack(ns, pose, play=True)
    teams = sorted({ns.split("/")[1] for ns in robots})
    for team in teams:
        specs += team_stack(team, [ns.split("/")[2] for ns in robots
                                   if ns.startswith(f"/{team}/")], ai=False)
    nodes = {}
    for spec in specs:
        nodes[f"{spec.namespace}/{spec.name}"] = ros.add_node(
            load_class(spec.cls), spec.name, namespace=spec.namespace,
            parameter_overrides=spec.parameters)
    return nodes["/sim"]


def _assign(ros: RosHarness, team: str, roles: dict[str, tuple[int, RoleParameters]]) -> None:
    pub = ros.publisher(RoleAssignment, f"/{team}/role_assignment", qos.LATCHED)
    pub.publish(RoleAssignment(team=team, sequence=1, assignments=[
        RoleAssignmentEntry(robot=r, role=Role(id=role), parameters=p)
        for r, (role, p) in roles.items()]))


def _sim_time(sim: Any) -> float:
    return float(sim.lockstep.time)


def test_lone_attacker_with_the_ball_in_region_3_scores_within_20_s(ros: RosHarness) -> None:
    sim = _start(ros, {"/cyan/r1": (0.5, -1.0, 0.0)}, ball=(1.6, 0.4))
    commands = ros.subscribe(RefereeCommand, "/referee/command", qos.STREAM)
    _assign(ros, "cyan", {"r1": (Role.ATTACKER, RoleParameters(shooting_distance=3.0))})
    ros.spin_until(lambda: any(m.command == RefereeCommand.GOAL for m in commands.messages)
                   or _sim_time(sim) > 20.0, timeout=240.0, what="a goal or 20 s of sim time",
                   status=lambda: f"sim {_sim_time(sim):.1f} s, ball "
                                  f"{sim.world.ball_state()[:2]}")
    goals = [m for m in commands.messages if m.command == RefereeCommand.GOAL]
    assert goals, f"no goal in 20 s (ball at {sim.world.ball_state()[:2]})"
    assert goals[0].team == RefereeCommand.TEAM_CYAN
    assert sim.referee.state.score_cyan == 1


def _shot(ros: RosHarness, sim: Any, keeper: bool) -> list[Any]:
    """A straight shot at the cyan goal (-x) from 3 m, 0.6 m off the centre line."""
    commands = ros.subscribe(RefereeCommand, "/referee/command", qos.STREAM)
    place = ros.publisher(Placement, "/sim/place")
    ros.wait_for_subscribers(place)
    if keeper:
        _assign(ros, "cyan", {"r1": (Role.GOAL_KEEPER, RoleParameters())})
    ros.spin_until(lambda: _sim_time(sim) > 1.5, timeout=60.0, what="1.5 s to settle")
    place.publish(Placement(object="ball", x=-3.0, y=0.6, vx=-2.5, vy=0.0))
    t0 = _sim_time(sim)
    ros.spin_until(lambda: _sim_time(sim) > t0 + 3.0, timeout=120.0, what="3 s after the shot")
    return [m for m in commands.messages if m.command == RefereeCommand.GOAL]


def test_the_keeper_stops_a_straight_shot(ros: RosHarness) -> None:
    sim = _start(ros, {"/cyan/r1": (-5.55, -0.2, 0.0)}, ball=(2.0, 2.0))
    goals = _shot(ros, sim, keeper=True)
    # the keeper may clear the ball the length of the field into the other goal (seen): only a
    # goal against cyan is a failure
    conceded = [g for g in goals if g.team == RefereeCommand.TEAM_MAGENTA]
    assert conceded == [], "the shot went in past the keeper"
    assert sim.world.ball_state()[0] > -FIELD_HALF, sim.world.ball_state()


def test_the_same_shot_scores_without_a_keeper(ros: RosHarness) -> None:
    sim = _start(ros, {"/cyan/r1": (-3.0, -3.0, 0.0)}, ball=(2.0, 2.0))
    goals = _shot(ros, sim, keeper=False)
    assert goals and goals[0].team == RefereeCommand.TEAM_MAGENTA


def test_a_pass_between_two_robots_is_received(ros: RosHarness) -> None:
    sim = _start(ros, {"/cyan/r1": (-1.2, 0.0, 0.0), "/cyan/r2": (1.5, 1.5, 0.0)},
                 ball=(-0.7, 0.1))
    _assign(ros, "cyan", {
        "r1": (Role.KICKER, RoleParameters(pass_target="r2")),
        "r2": (Role.RECEIVER, RoleParameters(home_x=1.5, home_y=1.5))})
    received = lambda: sim.world.kicker_state("cyan/r2").ball_head != 255  # noqa: E731
    ros.spin_until(lambda: received() or _sim_time(sim) > 15.0, timeout=240.0,
                   what="r2 holding the ball or 15 s",
                   status=lambda: f"sim {_sim_time(sim):.1f} s")
    assert received(), (f"r2 did not receive: ball {sim.world.ball_state()[:2]}, "
                        f"r1 kicks {sim.world.kicker_state('cyan/r1').kicks}")
    assert sim.world.kicker_state("cyan/r1").kicks >= 1


def _attacker_run(ros: RosHarness) -> tuple[str, int]:
    """4 s of the lone attacker scenario; a hash of the ground truth and its tick count."""
    before = {id(n) for n in ros.nodes}
    sim = _start(ros, {"/cyan/r1": (0.5, -1.0, 0.0)}, ball=(1.6, 0.4))
    truth = ros.subscribe(GroundTruth, "/sim/ground_truth", qos.STREAM)
    _assign(ros, "cyan", {"r1": (Role.ATTACKER, RoleParameters(shooting_distance=3.0))})
    ros.spin_until(lambda: _sim_time(sim) > 4.0, timeout=120.0, what="4 s of sim time")
    ros.spin_until(lambda: any(m.tick == 400 for m in truth.messages), timeout=30.0,
                   what="the ground truth of tick 400")
    digest = hashlib.sha256()
    ticks = [m for m in truth.messages if m.tick <= 400]
    for m in ticks:
        r = m.robots[0]
        digest.update(np.array([m.tick, r.x, r.y, r.theta, m.ball_position.x,
                                m.ball_position.y]).tobytes())
    for node in [n for n in ros.nodes if id(n) not in before]:
        ros.remove_node(node)
    return digest.hexdigest(), len(ticks)


def test_the_whole_stack_repeats_a_run_exactly(ros: RosHarness) -> None:
    """Lockstep (DESIGN.md "Time"): the same seed and configuration give the same run, here
    through vision, localization, control, kicker, Role Engine and world model."""
    first = _attacker_run(ros)
    assert first[1] == 401, "ticks were lost"
    assert _attacker_run(ros) == first
