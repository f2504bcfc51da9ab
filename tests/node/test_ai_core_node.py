"""AI Core node through the harness: world model and referee in, GameState and roles out."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pytest
from omni_msgs.msg import (
    GameState,
    RefereeCommand,
    RefereeState,
    RobotState,
    Role,
    RoleAssignment,
    RoleStatus,
    TeamWorldModel,
)

from ai_core import game_state, roles
from ai_core.node import AiCoreNode
from omni_runtime import qos
from omni_runtime.node import sec_to_stamp
from omni_runtime.params import ParameterError
from omni_runtime.testing import RosHarness

# cyan defends -x: r1 in its goal, r2 back, r3 and r4 up the field
CYAN = (("r1", -5.6, 0.0), ("r2", -2.5, 0.3), ("r3", 2.5, -1.8), ("r4", 2.2, 0.1))


def _model(t: float, ball: tuple[float, float] | None = (2.0, 0.0),
           possession: int = TeamWorldModel.POSSESSION_OWN,
           robots: Sequence[tuple[str, float, float]] = CYAN, team: str = "cyan",
           inactive: Sequence[str] = ()) -> TeamWorldModel:
    msg = TeamWorldModel(team=team, possession=possession, ball_known=ball is not None)
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "field"
    if ball is not None:
        msg.ball.position.x, msg.ball.position.y = ball
    msg.robots = [RobotState(name=n, x=x, y=y, active=n not in inactive, confidence=1.0)
                  for n, x, y in robots]
    return msg


def _referee(command: int, counter: int, team: int = RefereeCommand.TEAM_NONE,
             stage: int = RefereeState.STAGE_FIRST_HALF,
             cyan_negative: bool = True) -> RefereeState:
    msg = RefereeState(stage=stage, cyan_defends_negative_x=cyan_negative)
    msg.command.command, msg.command.team, msg.command.counter = command, team, counter
    return msg


class Rig:
    """One AI Core node with publishers for its inputs and inboxes for its outputs."""

    def __init__(self, ros: RosHarness, team: str = "cyan", **params: Any) -> None:
        self.ros, self.team = ros, team
        self.node = self.start(**params)
        self.model = ros.publisher(TeamWorldModel, f"/{team}/team_world_model", qos.STATE)
        self.state = ros.publisher(RefereeState, "/referee/state", qos.LATCHED)
        self.command = ros.publisher(RefereeCommand, "/referee/command", qos.STREAM)
        self.status = ros.publisher(RoleStatus, f"/{team}/r2/role_status", qos.STATE)
        self.game_state = ros.subscribe(GameState, f"/{team}/game_state", qos.LATCHED)
        self.roles = ros.subscribe(RoleAssignment, f"/{team}/role_assignment", qos.LATCHED)
        for pub in (self.model, self.state, self.command, self.status):
            ros.wait_for_subscribers(pub)

    def start(self, **params: Any) -> AiCoreNode:
        return self.ros.add_node(AiCoreNode, "ai_core", namespace=f"/{self.team}",
                                 parameter_overrides=params)

    def _changed(self, publish: Any, msg: Any, what: str) -> None:
        node = self.node
        before = (node.models, sum(node.rejections.values()), node._counter, len(node._status))
        publish(msg)
        self.ros.spin_until(lambda: (node.models, sum(node.rejections.values()), node._counter,
                                     len(node._status)) != before, what=what,
                            status=lambda: str(dict(node.rejections)))

    def feed(self, msg: TeamWorldModel) -> None:
        """Publish a world model and wait until the node took or refused it."""
        self._changed(self.model.publish, msg, "the world model taken or refused")

    def referee(self, msg: RefereeState | RefereeCommand) -> None:
        pub = self.state if isinstance(msg, RefereeState) else self.command
        self._changed(pub.publish, msg, "the referee message taken or refused")


def _roles(msg: RoleAssignment) -> dict[str, int]:
    return {e.robot: e.role.id for e in msg.assignments}


def test_world_model_in_game_state_and_roles_out_latched_for_late_subscribers(
        ros: RosHarness) -> None:
    rig = Rig(ros)
    rig.referee(_referee(RefereeCommand.START, 3))
    for k in range(3):  # ball in cyan's region 3, cyan has it: MedAttack
        rig.feed(_model(1.0 + k / 30.0))
    gs = rig.game_state.wait(lambda m: m.state == GameState.MED_ATTACK, what="MedAttack")
    assert (gs.team, gs.instant_state, gs.ball_region, gs.possession) == \
        ("cyan", GameState.MED_ATTACK, 3, TeamWorldModel.POSSESSION_OWN)
    assert gs.referee_command == RefereeCommand.START and gs.dominance == 1.0
    ra = rig.roles.wait(lambda m: m.game_state == GameState.MED_ATTACK)
    assert ra.team == "cyan" and ra.header.frame_id == "field" and ra.sequence > 0
    # the chapter's MedAttack: GoalKeeper, CenterDefence, Supporter, Attacker, to the best robots
    assert _roles(ra) == {"r1": Role.GOAL_KEEPER, "r2": Role.CENTER_DEFENCE,
                          "r3": Role.SUPPORTER, "r4": Role.ATTACKER}
    attacker = next(e for e in ra.assignments if e.role.id == Role.ATTACKER)
    assert attacker.parameters.shooting_distance == 4.0  # roles.yaml: MedAttack's Attacker
    keeper = next(e for e in ra.assignments if e.role.id == Role.GOAL_KEEPER)
    assert math.isclose(keeper.parameters.home_x, -6.0 + 0.03 * 12.0)
    assert rig.node.decisions == 1  # models 1, 4, 7, ... decide
    # nothing changed: nothing new is published
    for k in range(3, 7):
        rig.feed(_model(1.0 + k / 30.0))
    assert rig.node.decisions == 3
    ros.spin_for(0.2)
    assert len(rig.roles.messages) == 1 and len(rig.game_state.messages) == 1
    # late subscribers get the latched state at once
    late_gs = ros.subscribe(GameState, "/cyan/game_state", qos.LATCHED)
    late_ra = ros.subscribe(RoleAssignment, "/cyan/role_assignment", qos.LATCHED)
    assert late_gs.wait().state == GameState.MED_ATTACK
    assert late_ra.wait().sequence == ra.sequence


def test_magenta_reads_table_1_from_its_own_goal(ros: RosHarness) -> None:
    rig = Rig(ros, team="magenta")
    rig.referee(_referee(RefereeCommand.START, 3, cyan_negative=True))  # magenta defends +x
    magenta = [(n, -x, -y) for n, x, y in CYAN]
    rig.feed(_model(1.0, ball=(2.0, 0.0), possession=TeamWorldModel.POSSESSION_OPPONENT,
                    robots=magenta, team="magenta"))
    gs = rig.game_state.wait()
    assert (gs.ball_region, gs.state) == (2, GameState.LOW_DEFENCE)
    rig.feed(_model(1.1, ball=(5.0, 0.0), possession=TeamWorldModel.POSSESSION_OPPONENT,
                    robots=magenta, team="magenta"))  # k = 3: not a decision
    rig.feed(_model(1.2, ball=(5.0, 0.0), possession=TeamWorldModel.POSSESSION_OPPONENT,
                    robots=magenta, team="magenta"))
    rig.feed(_model(1.3, ball=(5.0, 0.0), possession=TeamWorldModel.POSSESSION_OPPONENT,
                    robots=magenta, team="magenta"))
    gs = rig.game_state.wait(lambda m: m.ball_region == 1)
    assert gs.instant_state == GameState.HIGH_DEFENCE
    ra = rig.roles.wait()
    keeper = next(e for e in ra.assignments if e.role.id == Role.GOAL_KEEPER)
    assert keeper.robot == "r1" and keeper.parameters.home_x > 5.0  # the goal at +x


def test_referee_stop_gives_stopped_and_set_pieces_their_roles(ros: RosHarness) -> None:
    rig = Rig(ros, decision_rate=30.0)  # every model decides
    rig.feed(_model(0.5))  # no referee yet: STOPPED
    rig.game_state.wait(lambda m: m.state == GameState.STOPPED, what="STOPPED before the match")
    rig.referee(_referee(RefereeCommand.START, 3))
    rig.feed(_model(1.0))
    rig.game_state.wait(lambda m: m.state == GameState.MED_ATTACK)
    stop = RefereeCommand(command=RefereeCommand.STOP, counter=4)
    rig.referee(stop)
    rig.feed(_model(1.1))
    gs = rig.game_state.wait(lambda m: m.state == GameState.STOPPED, what="STOPPED after STOP")
    assert gs.referee_command == RefereeCommand.STOP
    ra = rig.roles.wait(lambda m: m.game_state == GameState.STOPPED)
    assert sorted(_roles(ra).values()) == [Role.GOAL_KEEPER] + [Role.PARK] * 3
    # their throw-in: SET_PIECE with a Wall, from the same decision
    rig.referee(RefereeCommand(command=RefereeCommand.THROWIN, counter=5,
                               team=RefereeCommand.TEAM_MAGENTA))
    rig.feed(_model(1.2))
    rig.game_state.wait(lambda m: m.state == GameState.SET_PIECE)
    ra = rig.roles.wait(lambda m: m.game_state == GameState.SET_PIECE)
    assert Role.WALL in _roles(ra).values() and Role.KICKER not in _roles(ra).values()
    # a stale command (lower counter) is ignored; START gives Table 1 again
    rig.command.publish(RefereeCommand(command=RefereeCommand.STOP, counter=2))
    rig.referee(RefereeCommand(command=RefereeCommand.START, counter=6))
    assert rig.node._counter == 6
    rig.feed(_model(1.3, ball=(-5.0, 0.0), possession=TeamWorldModel.POSSESSION_OPPONENT))
    gs = rig.game_state.wait(lambda m: m.header.stamp == sec_to_stamp(1.3))
    assert gs.state == GameState.HIGH_DEFENCE
    # a latched referee state alone (the node's view after a restart) also stops the team
    rig.referee(_referee(RefereeCommand.HALT, 7))
    rig.feed(_model(1.4))
    rig.game_state.wait(lambda m: m.state == GameState.STOPPED
                        and m.referee_command == RefereeCommand.HALT)


def test_restarted_node_republishes_its_latched_state_from_the_next_model(
        ros: RosHarness) -> None:
    rig = Rig(ros)
    rig.referee(_referee(RefereeCommand.START, 3))
    rig.feed(_model(1.0))
    first = rig.roles.wait()
    rig.game_state.wait()
    ros.remove_node(rig.node)
    rig.node = rig.start()
    for pub in (rig.model, rig.status):
        ros.wait_for_subscribers(pub)
    ros.spin_until(lambda: rig.node._counter == 3, what="the latched referee state")
    rig.feed(_model(1.2))
    rig.roles.wait_count(2)
    late_gs = ros.subscribe(GameState, "/cyan/game_state", qos.LATCHED)
    late_ra = ros.subscribe(RoleAssignment, "/cyan/role_assignment", qos.LATCHED)
    again = late_ra.wait(what="the restarted node's latched role assignment")
    assert late_gs.wait().state == GameState.MED_ATTACK
    assert _roles(again) == _roles(first)
    # the sequence goes on increasing: it starts from the stamp (100 a second) ...
    assert (first.sequence, again.sequence) == (101, 121)
    # ... and above what the robots report
    status = RoleStatus(robot="r2", assignment_sequence=5000, behaviour="CatchBall",
                        behaviour_result=RoleStatus.RUNNING)
    status.role.id = Role.CENTER_DEFENCE
    rig._changed(rig.status.publish, status, "the role status taken")
    for k in range(3):  # r4 stops reporting: a new assignment at the next decision
        rig.feed(_model(1.3 + k / 30.0, inactive=["r4"]))
    newer = late_ra.wait(lambda m: m.sequence != again.sequence)
    assert newer.sequence == 5001 and "r4" not in _roles(newer)


def test_garbage_is_refused_and_counted(ros: RosHarness) -> None:
    rig = Rig(ros, decision_rate=30.0)
    rig.referee(_referee(RefereeCommand.START, 3))
    rig.feed(_model(1.0))
    good = rig.roles.wait()
    node = rig.node
    nan_robot = [("r1", math.nan, 0.0), *CYAN[1:]]
    bad_models = [
        (_model(1.1, ball=(math.nan, 0.0)), "non-finite ball"),
        (_model(1.2, robots=nan_robot), "non-finite pose of r1"),
        (_model(1.3, team="magenta"), "team 'magenta'"),
        (_model(1.4, possession=7), "unknown possession 7"),
        (_model(1.0), "not newer"),
        (_model(1.5, robots=[*CYAN, ("r2", 0.0, 0.0)]), "duplicate robots"),
    ]
    for msg, reason in bad_models:
        rig.feed(msg)
        assert any(reason in k for k in node.rejections), (reason, dict(node.rejections))
    assert node.models == 1 and node.decisions == 1
    before = sum(node.rejections.values())
    rig.referee(RefereeCommand(command=42, counter=9))
    rig.referee(_referee(RefereeCommand.STOP, 10, stage=17))
    bad_status = RoleStatus(robot="r3")  # on r2's topic
    rig._changed(rig.status.publish, bad_status, "the bad role status refused")
    unknown_role = RoleStatus(robot="r2", behaviour_result=RoleStatus.SUCCESS)
    unknown_role.role.id = 99
    rig._changed(rig.status.publish, unknown_role, "the bad role status refused")
    assert sum(node.rejections.values()) == before + 4
    assert node._counter == 3 and not node._status
    # a NaN pose of an inactive robot does not matter, nor a robot the team does not have
    rig.feed(_model(1.6, robots=[*nan_robot, ("r7", 0.0, 0.0)], inactive=["r1"]))
    assert any("r7" in k for k in node.rejections)
    ra = rig.roles.wait(lambda m: m.sequence > good.sequence)
    assert sorted(_roles(ra)) == ["r2", "r3", "r4"]  # inactive r1 gets no role
    assert _roles(ra)["r2"] == Role.GOAL_KEEPER  # and r2, nearest the goal, keeps it at once
    assert rig.game_state.messages[-1].state == GameState.MED_ATTACK


@pytest.mark.parametrize("overrides, words", [
    ({"table_file": "/nonexistent/roles.yaml"}, ["'table_file'", "/nonexistent/roles.yaml",
                                                 "cannot read"]),
    ({"team": "magenta"}, ["'team'", "differs from the namespace '/cyan'"]),
    ({"robots": ["r1", "r1"]}, ["'robots'"]),
    ({"memory": -1.0}, ["'memory'"]),
    ({"robots": ["r2", "r3"]}, ["'keeper'", "'r1' is not one of robots"]),
])
def test_bad_parameters_are_refused(ros: RosHarness, overrides: dict[str, Any],
                                    words: list[str]) -> None:
    with pytest.raises(ParameterError) as err:
        AiCoreNode("ai_core", namespace="/cyan", context=ros.context,
                   parameter_overrides=overrides)
    for w in words:
        assert w in str(err.value), str(err.value)


def test_table_parameter_chooses_the_table(ros: RosHarness) -> None:
    node = ros.add_node(AiCoreNode, "ai_core", namespace="/magenta",
                        parameter_overrides={"table": "baseline"})
    assert node.team == "magenta" and node.table.name == "baseline"


def test_parameters_change_at_run_time_and_read_only_ones_are_refused(ros: RosHarness) -> None:
    from rclpy.parameter import Parameter

    rig = Rig(ros)
    rig.referee(_referee(RefereeCommand.START, 3))
    results = rig.node.set_parameters([Parameter("decision_rate", value=30.0),
                                       Parameter("switch_price", value=2.5)])
    assert all(r.successful for r in results)
    assert rig.node._assigner.config.switch_price == 2.5
    for k in range(4):
        rig.feed(_model(1.0 + k / 30.0))
    assert rig.node.decisions == 4  # every model now
    [bad] = rig.node.set_parameters([Parameter("table", value="baseline")])
    assert not bad.successful and rig.node.table.name == "full"
    [bad] = rig.node.set_parameters([Parameter("queue_length", value=0)])
    assert not bad.successful


@pytest.mark.parametrize("mirror, msg, prefix", [
    (game_state.State, GameState, ""),
    (game_state.Possession, TeamWorldModel, "POSSESSION_"),
    (game_state.CommandType, RefereeCommand, ""),
    (game_state.Team, RefereeCommand, "TEAM_"),
    (game_state.Stage, RefereeState, "STAGE_"),
    (roles.Role, Role, ""),
])
def test_core_enums_mirror_the_messages(mirror: Any, msg: Any, prefix: str) -> None:
    consts = {k[len(prefix):]: getattr(msg, k) for k in dir(msg)
              if k.startswith(prefix) and k.isupper() and isinstance(getattr(msg, k), int)}
    if mirror is game_state.CommandType:
        consts = {k: v for k, v in consts.items() if not k.startswith("TEAM_")}
    assert {m.name: m.value for m in mirror} == consts
