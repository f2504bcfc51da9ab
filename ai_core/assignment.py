"""Role assignment of the AI Core (chapter 7.2.1 and 7.3): each role to the robot that does it best.

"Assigning each necessary role for each GameState to the robot which can execute the role better",
"roles are changed in a manner in which a continuity exists between current and previous assigned
roles [...] (for example the role defense never changes to attack in the next cycle)", and the
per-robot queue of 7.3 (:mod:`ai_core.role_queue`). One decision, :meth:`RoleAssigner.step`:

1. **Rows and columns.** Rows are the active robots (an inactive robot gets no role, and its queue
   and role are forgotten); columns the first ``n`` entries of the state's table row (priority
   order, GoalKeeper first), ``n`` the number of active robots.
2. **Cost** ``C[i, j]`` (metres), a cost object that sees the previous assignment, as RoboJackets'
   ``stp/role/cost.py``: the distance from robot ``i`` to entry ``j``'s target point
   (:meth:`~ai_core.roles.RoleSpec.target`: home blended towards the ball), plus ``switch_price``
   if ``j``'s role is not the robot's current role (plus ``busy_price`` more while its Role Engine
   reports a RUNNING behaviour: roles should not flip mid-behaviour), or half the ``switch_price``
   for another entry of the same role with a different home (the other Defender), plus
   ``CONTINUITY_PRICE`` for a step the continuity rule forbids, plus ``KEEPER_PRICE`` for breaking
   the keeper rule.
3. **Keeper rule** (the keeper stickiness): the keeper stays keeper while it is active; nobody
   else may take GoalKeeper then. Without an active keeper the preferred keeper (``keeper``, r1 as
   the referee places it) takes the role if it is active, else the assignment picks one; the change
   is immediate (the goal must not stay empty) and exempt from the continuity rule.
4. **Optimal assignment**: ``scipy.optimize.linear_sum_assignment`` on ``C`` (consai's
   ``by_cost.py``), or, for a table with ``method: greedy``, the entries in priority order, each to
   its cheapest free robot.
5. **Continuity rule**: an open-play role may move only to a role of its own or a neighbouring
   line (:data:`~ai_core.roles.LINE`: CenterDefence, Defender | CenterFieldSupporter, Supporter |
   Attacker), so defence never becomes attack in one step. The large price keeps the optimum away
   from forbidden steps whenever an allowed assignment exists; a robot that still gets one is given
   the *bridge* role instead, one line towards the wanted role (the row's role of that line, else
   Supporter on the way up and CenterFieldSupporter on the way down, with the table's defaults).
   A referee break (entering or leaving SET_PIECE or STOPPED: ``discontinuity``) lifts the rule
   for that step, and set-piece roles and Park have no line.
6. **Queue**: each robot's proposal goes through its :class:`~ai_core.role_queue.RoleQueue`; the
   queue's winner is the robot's role (and it still must be a continuity step from the current
   role). On a referee break the queues are refilled with the new proposals so set-piece roles
   apply at once; the keeper skips the queue.
7. **Parameters**: the robot's new entry if the queue let its proposal through; its previous ones
   if it keeps its role; else the row's entry of that role or the table's defaults. ``pass_to``
   becomes the robot that holds that role.

Pure Python (numpy, scipy), no ROS. Deterministic: the same inputs give the same assignment.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from ai_core.role_queue import RoleQueue
from ai_core.roles import LINE, Role, RoleSpec, RoleTable, field_point
from omni_runtime.config import check_range

__all__ = [
    "CONTINUITY_PRICE",
    "KEEPER_PRICE",
    "Assigned",
    "AssignmentConfig",
    "RobotView",
    "RoleAssigner",
    "bridge_role",
    "continuous",
    "greedy_assignment",
    "optimal_assignment",
]

#: Price of a step the continuity rule forbids (m): larger than any sum of distances.
CONTINUITY_PRICE = 1e6
#: Price of breaking the keeper rule (m): larger than any number of forbidden steps.
KEEPER_PRICE = 1e9

Point = tuple[float, float]


@dataclass(frozen=True)
class AssignmentConfig:
    """Prices and filters of the assignment. Invalid values raise ValueError."""

    switch_price: float = 1.0
    """Added cost of giving a robot another role than its current one, m."""
    busy_price: float = 0.5
    """Further cost while the robot's Role Engine reports a RUNNING behaviour, m."""
    queue_length: int = 5
    """Length of each robot's role queue (chapter 7.3), decisions."""
    keeper: str = "r1"
    """Preferred keeper when the team has no active one."""

    def __post_init__(self) -> None:
        check_range("AssignmentConfig", "switch_price", self.switch_price)
        check_range("AssignmentConfig", "busy_price", self.busy_price)
        if isinstance(self.queue_length, bool) or not isinstance(self.queue_length, int) \
                or self.queue_length < 1:
            raise ValueError(f"AssignmentConfig.queue_length = {self.queue_length!r} is "
                             f"invalid: an int >= 1")


@dataclass(frozen=True)
class RobotView:
    """An active robot as the assignment sees it: position (field frame, m) and whether busy."""

    name: str
    x: float
    y: float
    busy: bool = False


@dataclass(frozen=True)
class Assigned:
    """One robot's role after a decision."""

    robot: str
    role: Role
    spec: RoleSpec
    home: Point
    """The spec's home in the field frame, m."""
    pass_target: str = ""


def optimal_assignment(cost: NDArray[np.float64]) -> list[int]:
    """Column for each row minimising the total cost (rows <= columns), Hungarian method."""
    cost = np.asarray(cost, dtype=float)
    if cost.ndim != 2 or cost.shape[0] > cost.shape[1]:
        raise ValueError(f"cost matrix of shape {cost.shape}: needs rows <= columns")
    if not np.all(np.isfinite(cost)):
        raise ValueError("cost matrix has a non-finite entry")
    rows, cols = linear_sum_assignment(cost)
    out = [-1] * cost.shape[0]
    for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
        out[r] = c
    return out


def greedy_assignment(cost: NDArray[np.float64]) -> list[int]:
    """Columns in order, each to its cheapest free row (ties: the first row); -1 for none."""
    cost = np.asarray(cost, dtype=float)
    out = [-1] * cost.shape[0]
    free = list(range(cost.shape[0]))
    for col in range(cost.shape[1]):
        if not free:
            break
        row = min(free, key=lambda r: (cost[r, col], r))
        out[row] = col
        free.remove(row)
    return out


def continuous(current: Role, new: Role) -> bool:
    """True when a robot may go from ``current`` to ``new`` in one step (see the module doc)."""
    if current is Role.NONE or current == new or current not in LINE or new not in LINE:
        return True
    return abs(LINE[current] - LINE[new]) <= 1


def bridge_role(current: Role, wanted: Role, row: Sequence[RoleSpec]) -> Role:
    """The role one line from ``current`` towards ``wanted`` (the row's, else a fixed one)."""
    step = 1 if LINE[wanted] > LINE[current] else -1
    line = LINE[current] + step
    for spec in row:
        if LINE.get(spec.role) == line:
            return spec.role
    fixed = {1: Role.DEFENDER, 3: Role.ATTACKER}
    return fixed.get(line, Role.SUPPORTER if step > 0 else Role.CENTER_FIELD_SUPPORTER)


class RoleAssigner:
    """Cost, keeper rule, optimal assignment, continuity and queues (see the module docstring)."""

    def __init__(self, config: AssignmentConfig, field_length: float, field_width: float) -> None:
        self.config = config
        self.field_length = check_range("RoleAssigner", "field_length", field_length,
                                        lo_open=True)
        self.field_width = check_range("RoleAssigner", "field_width", field_width, lo_open=True)
        self.keeper: str | None = None
        self._queues: dict[str, RoleQueue] = {}
        self._assigned: dict[str, Assigned] = {}

    def configure(self, config: AssignmentConfig) -> None:
        """New prices; a new queue length restarts the queues from the current roles."""
        if config.queue_length != self.config.queue_length:
            for name, q in list(self._queues.items()):
                fresh = RoleQueue(config.queue_length)
                fresh.reset(q.current)
                self._queues[name] = fresh
        self.config = config

    def current(self, robot: str) -> Role:
        """The robot's role now (NONE if it has none)."""
        a = self._assigned.get(robot)
        return a.role if a is not None else Role.NONE

    def queue(self, robot: str) -> RoleQueue:
        if robot not in self._queues:
            self._queues[robot] = RoleQueue(self.config.queue_length)
        return self._queues[robot]

    # -- one decision ------------------------------------------------------------------------
    def step(self, robots: Sequence[RobotView], table: RoleTable, row: Sequence[RoleSpec],
             ball: Point | None, own_goal_negative_x: bool,
             discontinuity: bool = False) -> list[Assigned]:
        """The roles of the active ``robots`` for the table ``row`` (see the module docstring)."""
        names = [r.name for r in robots]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate robot names in {names}")
        for gone in [n for n in self._assigned if n not in names]:
            del self._assigned[gone]
        for gone in [n for n in self._queues if n not in names]:
            del self._queues[gone]
        if self.keeper not in names:
            self.keeper = None
        if not robots:
            return []
        entries = list(row[: len(robots)])
        homes = [field_point(s.home, self.field_length, self.field_width, own_goal_negative_x)
                 for s in entries]
        targets = [s.target(h, ball) for s, h in zip(entries, homes, strict=True)]
        keeper = self.keeper
        if keeper is None and self.config.keeper in names:
            keeper = self.config.keeper
        cost = self._cost(robots, entries, targets, keeper, discontinuity)
        solve = greedy_assignment if table.method == "greedy" else optimal_assignment
        cols = solve(cost)

        keeper_col = next((j for j, s in enumerate(entries) if s.role is Role.GOAL_KEEPER), None)
        proposals: dict[str, RoleSpec] = {}
        for robot, col in zip(robots, cols, strict=True):
            spec = entries[col]
            current = self.current(robot.name)
            if col == keeper_col:
                self.keeper = robot.name
            elif not discontinuity and not continuous(current, spec.role):
                role = bridge_role(current, spec.role, row)
                spec = next((s for s in row if s.role is role), table.default(role))
            proposals[robot.name] = spec

        final: dict[str, tuple[Role, RoleSpec]] = {}
        for robot in robots:
            name, spec = robot.name, proposals[robot.name]
            previous = self._assigned.get(name)
            current = previous.role if previous is not None else Role.NONE
            q = self.queue(name)
            if discontinuity or name == self.keeper or current is Role.NONE:
                q.reset(spec.role)
                role = spec.role
            else:
                role = q.push(spec.role)
                if role is Role.GOAL_KEEPER or not continuous(current, role):
                    role = current  # guards; the queue holds proposals of earlier steps
                q.current = role
            if role == spec.role:
                chosen = spec
            elif previous is not None and previous.role == role:
                chosen = previous.spec
            else:
                chosen = next((s for s in row if s.role is role), table.default(role))
            final[name] = (role, chosen)

        out: list[Assigned] = []
        for robot in robots:
            role, spec = final[robot.name]
            target = ""
            if spec.pass_to is not None:
                target = next((n for n, (r, _) in final.items()
                               if r is spec.pass_to and n != robot.name), "")
            home = field_point(spec.home, self.field_length, self.field_width,
                               own_goal_negative_x)
            a = Assigned(robot=robot.name, role=role, spec=spec, home=home, pass_target=target)
            self._assigned[robot.name] = a
            out.append(a)
        return out

    def _cost(self, robots: Sequence[RobotView], entries: Sequence[RoleSpec],
              targets: Sequence[Point], keeper: str | None,
              discontinuity: bool) -> NDArray[np.float64]:
        cfg = self.config
        cost = np.zeros((len(robots), len(entries)))
        for i, robot in enumerate(robots):
            previous = self._assigned.get(robot.name)
            current = previous.role if previous is not None else Role.NONE
            for j, (spec, (tx, ty)) in enumerate(zip(entries, targets, strict=True)):
                c = math.hypot(tx - robot.x, ty - robot.y)
                if previous is not None and current is not Role.NONE:
                    if spec.role != current:
                        c += cfg.switch_price + (cfg.busy_price if robot.busy else 0.0)
                    elif spec.home != previous.spec.home:
                        c += cfg.switch_price / 2.0
                is_keeper_entry = spec.role is Role.GOAL_KEEPER
                if keeper is not None and is_keeper_entry != (robot.name == keeper):
                    c += KEEPER_PRICE
                elif not is_keeper_entry and not discontinuity \
                        and not continuous(current, spec.role):
                    c += CONTINUITY_PRICE
                cost[i, j] = c
        return cost
