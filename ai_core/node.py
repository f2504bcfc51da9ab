"""AI Core node, one per team (namespace ``/<team>``): world model in, GameState and roles out.

Subscribes ``/<team>/team_world_model`` (``omni_msgs/TeamWorldModel``), ``/referee/state``
(latched), ``/referee/command`` and ``/<team>/<robot>/role_status`` for every robot; publishes
``/<team>/game_state`` (``omni_msgs/GameState``) and ``/<team>/role_assignment``
(``omni_msgs/RoleAssignment``), both latched and only when they change.

Decisions are taken on world-model arrivals, not on a timer (DESIGN.md "Time"): every k-th
accepted model, ``k = round(world_model_rate / decision_rate)`` (3 for 30 Hz and 10 Hz), the first
model after start included, so a restarted node publishes its latched state again from the next
world model and a lockstep match decides on the same models every run. A decision runs
:class:`~ai_core.game_state.GameStateEstimator` (Table 1, memory, referee override) and
:class:`~ai_core.assignment.RoleAssigner` (cost, keeper rule, Hungarian assignment, continuity,
role queues) on the role table (``table``: full, conservative, baseline, or ``table_file``).

The own goal is the one ``RefereeState.cyan_defends_negative_x`` gives (the parameter of that name
until a referee state arrives). Before any referee message the team is STOPPED, unless
``play_without_referee`` (scenario tests without a referee). GameState is republished when its
state, instant state, ball region, possession or referee command changes (not for the dominance
alone); RoleAssignment when the game state or any robot's role or parameters change, with a
sequence that increases by one each time. A fresh node starts the sequence at
``floor(100 * stamp) + 1`` (stamp: the world model's, in s; 1 if that does not fit) and above any
``assignment_sequence`` a robot reported, so a restarted node's sequence goes on increasing
(best effort: it assumes fewer than 100 new assignments a second).

Garbage is refused and counted on ``/diagnostics``: world models of another team, with an unknown
possession, a non-finite ball or active robot, duplicate robots or a stamp not newer than the last
(robots not in ``robots`` are ignored and counted); referee messages with an unknown stage,
command or team; role statuses whose robot, role or result is unknown.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import IntEnum
from typing import Any

from omni_msgs.msg import (
    GameState,
    RefereeCommand,
    RefereeState,
    Role,
    RoleAssignment,
    RoleAssignmentEntry,
    RoleParameters,
    RoleStatus,
    TeamWorldModel,
)

from ai_core.assignment import Assigned, AssignmentConfig, RobotView, RoleAssigner
from ai_core.game_state import (
    CommandType,
    GameStateEstimator,
    Phase,
    Possession,
    Reading,
    Stage,
    Team,
    referee_phase,
)
from ai_core.roles import TABLE_FILES, RoleTable, RoleTableError, load_role_table, packaged_table
from ai_core.roles import Role as CoreRole
from omni_runtime import qos
from omni_runtime.names import FIELD_FRAME, ROBOTS, TEAMS
from omni_runtime.node import OmniNode, StampOrder, all_finite, stamp_to_sec
from omni_runtime.params import Param, ParameterError

__all__ = ["AiCoreNode"]

_RESULTS = (RoleStatus.RUNNING, RoleStatus.SUCCESS, RoleStatus.FAILURE)
_MAX_SEQUENCE = 2**32 - 1


def _known(enum: type[IntEnum], value: int) -> bool:
    """True when ``value`` is one of ``enum``'s values."""
    return any(value == m.value for m in enum)


class AiCoreNode(OmniNode):
    """GameState + role assignment of one team (see the module docstring)."""

    PARAMS = (
        Param("team", "", "team: cyan or magenta; empty: from the namespace /<team>",
              choices=("", *TEAMS), read_only=True),
        Param("robots", list(ROBOTS), "the team's robots, at most four", read_only=True),
        Param("table", "full", "packaged role table (ai_core/config)",
              choices=tuple(TABLE_FILES), read_only=True),
        Param("table_file", "", "role table YAML file; overrides table when set",
              read_only=True),
        Param("memory", 2.0, "GameState memory: the most frequent state of this many seconds "
              "wins, s", min=0.0, max=30.0),
        Param("queue_length", 5, "length of each robot's role queue (chapter 7.3), decisions",
              min=1, max=50),
        Param("switch_price", 1.0, "cost of giving a robot another role, m", min=0.0,
              max=100.0),
        Param("busy_price", 0.5, "further cost while the robot's behaviour is RUNNING, m",
              min=0.0, max=100.0),
        Param("decision_rate", 10.0, "decisions per second (every k-th world model), Hz",
              min=0.1, max=100.0),
        Param("world_model_rate", 30.0, "rate of the team world model, Hz", min=0.1,
              max=1000.0),
        Param("keeper", "r1", "preferred keeper when the team has no active one; empty: none",
              read_only=True),
        Param("play_without_referee", False, "play Table 1 before any referee message "
              "(false: STOPPED)"),
        Param("cyan_defends_negative_x", True, "side until a referee state says"),
        Param("field.length", 12.0, "field length, goal line to goal line, m", min=1.0,
              max=100.0, read_only=True),
        Param("field.width", 8.0, "field width, m", min=1.0, max=100.0, read_only=True),
    )

    def __init__(self, name: str = "ai_core", **kw: Any) -> None:
        super().__init__(name, **kw)
        p = self.params
        self.team = self._resolve_team()
        self.robots: tuple[str, ...] = tuple(p["robots"])
        if not 1 <= len(self.robots) <= 4 or len(set(self.robots)) != len(self.robots) \
                or any(r not in ROBOTS for r in self.robots):
            raise ParameterError(f"{self.get_fully_qualified_name()}: parameter 'robots': "
                                 f"{list(self.robots)!r}; allowed: 1 to 4 distinct names of "
                                 f"{', '.join(ROBOTS)}")
        if p["keeper"] and p["keeper"] not in self.robots:
            raise self._fail("keeper", f"{p['keeper']!r} is not one of robots "
                             f"{list(self.robots)}; allowed: one of them or empty")
        self.table = self._load_table()
        self._estimator = GameStateEstimator(p["memory"], p["field.length"])
        self._assigner = RoleAssigner(self._assignment_config(), p["field.length"],
                                      p["field.width"])
        self._every = self._decide_every()
        # referee view
        self._stage: int | None = None
        self._command = int(RefereeCommand.STOP)
        self._command_team = int(RefereeCommand.TEAM_NONE)
        self._counter = -1
        self._placement: tuple[float, float] | None = None
        self._cyan_neg: bool = p["cyan_defends_negative_x"]
        # decisions
        self.models = 0
        self._order = StampOrder()
        self._last_phase: Phase | None = None
        self._last_gs_key: tuple[Any, ...] | None = None
        self._last_ra_key: tuple[Any, ...] | None = None
        self._sequence = 0
        self._acked = 0
        self._status: dict[str, RoleStatus] = {}
        self.reading: Reading | None = None
        self.assignment: list[Assigned] = []
        self.decisions = 0

        ns = f"/{self.team}"
        self._gs_pub = self.create_publisher(GameState, f"{ns}/game_state", qos.LATCHED)
        self._ra_pub = self.create_publisher(RoleAssignment, f"{ns}/role_assignment",
                                             qos.LATCHED)
        self.create_subscription(TeamWorldModel, f"{ns}/team_world_model", self._on_model,
                                 qos.STATE)
        self.create_subscription(RefereeState, "/referee/state", self._on_referee_state,
                                 qos.LATCHED)
        self.create_subscription(RefereeCommand, "/referee/command", self._on_referee_command,
                                 qos.STREAM)
        for robot in self.robots:
            self.create_subscription(RoleStatus, f"{ns}/{robot}/role_status",
                                     self._status_callback(robot), qos.STATE)

    # -- configuration ----------------------------------------------------------------------
    def _fail(self, name: str, reason: str) -> ParameterError:
        return ParameterError(f"{self.get_fully_qualified_name()}: parameter '{name}': {reason}")

    def _resolve_team(self) -> str:
        given: str = self.params["team"]
        parts = [s for s in self.get_namespace().split("/") if s]
        from_ns = parts[0] if len(parts) == 1 and parts[0] in TEAMS else ""
        if given and from_ns and given != from_ns:
            raise self._fail("team", f"{given!r} differs from the namespace "
                             f"{self.get_namespace()!r}")
        team = given or from_ns
        if not team:
            raise self._fail("team", f"empty and the namespace {self.get_namespace()!r} is not "
                             f"/<team>; allowed: {', '.join(TEAMS)}")
        return team

    def _load_table(self) -> RoleTable:
        path = self.params["table_file"]
        try:
            return load_role_table(path) if path else packaged_table(self.params["table"])
        except RoleTableError as err:
            raise self._fail("table_file" if path else "table", str(err)) from None

    def _assignment_config(self) -> AssignmentConfig:
        p = self.params
        return AssignmentConfig(switch_price=p["switch_price"], busy_price=p["busy_price"],
                                queue_length=p["queue_length"], keeper=p["keeper"])

    def _decide_every(self) -> int:
        return max(1, round(self.params["world_model_rate"] / self.params["decision_rate"]))

    def on_parameters_changed(self, names: list[str]) -> None:
        self._estimator.memory.memory = self.params["memory"]
        self._assigner.configure(self._assignment_config())
        self._every = self._decide_every()

    def diagnostic_values(self) -> dict[str, str]:
        values = {"decisions": str(self.decisions), "decide every k-th model": str(self._every),
                  "table": self.table.name, "sequence": str(self._sequence)}
        if self.reading is not None:
            values["game state"] = self.reading.state.name
        values["roles"] = ", ".join(f"{a.robot}: {a.role.chapter_name}" for a in self.assignment)
        return values

    # -- referee ----------------------------------------------------------------------------
    def _referee_ok(self, stage: int | None, command: int, team: int) -> bool:
        bad = []
        if stage is not None and not _known(Stage, stage):
            bad.append(f"stage {stage}")
        if not _known(CommandType, command):
            bad.append(f"command {command}")
        if not _known(Team, team):
            bad.append(f"team {team}")
        if bad:
            self.reject(f"referee message with unknown {', '.join(bad)}")
        return not bad

    def _take_command(self, cmd: RefereeCommand) -> None:
        self._command, self._command_team, self._counter = cmd.command, cmd.team, cmd.counter
        p = cmd.ball_placement
        self._placement = (p.x, p.y) if all_finite((p.x, p.y)) else None

    def _on_referee_state(self, msg: RefereeState) -> None:
        if not self._referee_ok(msg.stage, msg.command.command, msg.command.team):
            return
        self._stage = msg.stage
        self._cyan_neg = bool(msg.cyan_defends_negative_x)
        if msg.command.counter >= self._counter or msg.stage == RefereeState.STAGE_PRE_GAME:
            self._take_command(msg.command)

    def _on_referee_command(self, msg: RefereeCommand) -> None:
        if not self._referee_ok(None, msg.command, msg.team):
            return
        if msg.counter > self._counter:  # older ones are already in force or superseded
            self._take_command(msg)

    def _phase(self) -> Phase:
        if self._counter < 0:  # no referee heard yet
            return Phase.PLAY if self.params["play_without_referee"] else Phase.STOPPED
        stage = self._stage if self._stage is not None else RefereeState.STAGE_FIRST_HALF
        return referee_phase(stage, self._command, self._command_team, self.team)

    # -- role status ------------------------------------------------------------------------
    def _status_callback(self, robot: str) -> Callable[[RoleStatus], None]:
        return lambda msg: self._on_role_status(robot, msg)

    def _on_role_status(self, robot: str, msg: RoleStatus) -> None:
        if msg.robot != robot:
            self.reject(f"role status for {msg.robot!r} on the topic of {robot}")
            return
        if not _known(CoreRole, msg.role.id) or msg.behaviour_result not in _RESULTS:
            self.reject(f"role status of {robot} with unknown role {msg.role.id} or result "
                        f"{msg.behaviour_result}")
            return
        self._status[robot] = msg
        self._acked = max(self._acked, int(msg.assignment_sequence))

    def _busy(self, robot: str) -> bool:
        s = self._status.get(robot)
        return s is not None and s.behaviour_result == RoleStatus.RUNNING \
            and s.role.id == int(self._assigner.current(robot))

    # -- world model ------------------------------------------------------------------------
    def _model_problem(self, msg: TeamWorldModel, t: float) -> str | None:
        if msg.team != self.team:
            return f"world model of team {msg.team!r}, not {self.team!r}"
        if not _known(Possession, msg.possession):
            return f"world model with unknown possession {msg.possession}"
        if not math.isfinite(t):
            return "world model with a non-finite stamp"
        if self._order.classify(t) == "stale":
            return "world model stamp not newer than the last"
        if msg.ball_known and not all_finite((msg.ball.position.x, msg.ball.position.y)):
            return "world model with a non-finite ball"
        names = [r.name for r in msg.robots]
        if len(set(names)) != len(names):
            return f"world model with duplicate robots {names}"
        for r in msg.robots:
            if r.active and r.name in self.robots and not all_finite((r.x, r.y)):
                return f"world model with a non-finite pose of {r.name}"
        return None

    def _on_model(self, msg: TeamWorldModel) -> None:
        t = stamp_to_sec(msg.header.stamp)
        problem = self._model_problem(msg, t)
        if problem is not None:
            self.reject(problem)
            return
        unknown = [r.name for r in msg.robots if r.name not in self.robots]
        if unknown:
            self.reject(f"world model robots {unknown} are not in robots")
        if self._order.check(t) == "jumped":  # a restarted simulator or replay
            self.reject("world model stamps jumped back in time: game-state memory restarted")
            self._estimator = GameStateEstimator(self.params["memory"],
                                                 self.params["field.length"])
        self.models += 1
        if (self.models - 1) % self._every == 0:
            self._decide(msg, t)

    def _decide(self, msg: TeamWorldModel, t: float) -> None:
        self.decisions += 1
        phase = self._phase()
        own_negative = self._cyan_neg if self.team == "cyan" else not self._cyan_neg
        ball = (msg.ball.position.x, msg.ball.position.y) if msg.ball_known else None
        reading = self._estimator.update(t, None if ball is None else ball[0],
                                         Possession(msg.possession), phase, own_negative)
        self.reading = reading
        discontinuity = phase is not self._last_phase
        self._last_phase = phase
        if ball is None and phase in (Phase.SET_PIECE_OWN, Phase.SET_PIECE_OPPONENT):
            ball = self._placement
        active = [RobotView(r.name, r.x, r.y, self._busy(r.name)) for r in msg.robots
                  if r.active and r.name in self.robots]
        active.sort(key=lambda r: self.robots.index(r.name))
        row = self.table.row(reading.state, phase)
        self.assignment = self._assigner.step(active, self.table, row, ball, own_negative,
                                              discontinuity)
        self._publish_game_state(msg, reading)
        self._publish_assignment(msg, t, reading)

    def _publish_game_state(self, model: TeamWorldModel, r: Reading) -> None:
        command = self._command if self._counter >= 0 else int(RefereeCommand.STOP)
        key = (r.state, r.instant_state, r.ball_region, r.possession, command)
        if key == self._last_gs_key:
            return
        self._last_gs_key = key
        out = GameState(team=self.team, state=int(r.state), instant_state=int(r.instant_state),
                        ball_region=r.ball_region, possession=int(r.possession),
                        dominance=float(r.dominance), referee_command=command)
        out.header.stamp = model.header.stamp
        out.header.frame_id = FIELD_FRAME
        self._gs_pub.publish(out)

    def _next_sequence(self, t: float) -> int:
        if self._sequence == 0:
            start = math.floor(100.0 * t) + 1
            nxt = start if 0 < start < 2**31 else 1
        else:
            nxt = self._sequence + 1
        return min(_MAX_SEQUENCE, max(nxt, self._acked + 1))

    def _publish_assignment(self, model: TeamWorldModel, t: float, r: Reading) -> None:
        entries = [(a.robot, int(a.role), a.spec.shooting_distance, a.home[0], a.home[1],
                    a.pass_target, a.spec.max_speed) for a in self.assignment]
        key = (r.state, tuple(entries))
        if key == self._last_ra_key:
            return
        self._last_ra_key = key
        self._sequence = self._next_sequence(t)
        out = RoleAssignment(team=self.team, sequence=self._sequence, game_state=int(r.state))
        out.header.stamp = model.header.stamp
        out.header.frame_id = FIELD_FRAME
        out.assignments = [
            RoleAssignmentEntry(robot=robot, role=Role(id=role), parameters=RoleParameters(
                shooting_distance=float(shoot), home_x=float(hx), home_y=float(hy),
                pass_target=target, max_speed=float(speed)))
            for robot, role, shoot, hx, hy, target, speed in entries]
        self._ra_pub.publish(out)

