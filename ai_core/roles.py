"""Roles of the chapter (7.2) and the role tables that give four of them to every GameState.

Chapter 7.2.1: "Four roles are assigned for each GameState manually based on the evaluation of the
opponent team strategy. For example, MedAttack might be associated with the following roles: Goal
Keeper, CenterDefence, Supporter and Attacker. In a more conservative situation Supporter might be
substituted with a CenterFieldSupporter." A role goes out with parameters (7.3: "i.e. shooting
distance"). Pure Python, no ROS.

Roles
-----
:class:`Role` has the names and values of ``omni_msgs/Role``. The open-play roles are ordered in
*lines* from defence to attack (:data:`LINE`), which the continuity rule of
:mod:`ai_core.assignment` uses ("the role defense never changes to attack in the next cycle")::

    line 1 (defence)   CenterDefence, Defender
    line 2 (midfield)  CenterFieldSupporter, Supporter
    line 3 (attack)    Attacker

GoalKeeper stands apart (the keeper rule governs it); the set-piece roles Kicker, Receiver, Wall and
Park have no line (a referee command is a break in the play, so no continuity is asked across it).

Role table files
----------------
A YAML mapping with the keys::

    name: full                   # optional, a label for logs
    method: optimal              # optimal (Hungarian, default) or greedy (entries in order, each
                                 # to its cheapest free robot: "the nearest robot chases the ball")
    defaults:                    # optional: a role's parameters where an entry does not set them
      Supporter: {home: [0.55, 0.3], ball_weight: 0.3}
    states:                      # all nine, by the chapter's names
      MedAttack:
        - GoalKeeper
        - {role: CenterDefence, home: [0.3, 0.0]}
        - Supporter
        - {role: Attacker, shooting_distance: 2.5}
      ...

``states`` holds the six GameStates of Table 1 (HighDefence, MedDefence, LowDefence, LowAttack,
MedAttack, HighAttack) and SetPieceOwn, SetPieceOpponent (a referee set piece for us or for the
opponents) and Stopped (STOP, HALT, before the match). Each has exactly four entries in priority
order: with fewer active robots the last entries stay unfilled. The first entry is the GoalKeeper,
and only the first. An entry is a role name or a mapping with ``role`` and any of
:class:`RoleSpec`'s parameters:

- ``home``: ``[fx, fy]``, the role's home position as a fraction of the field, seen from the own
  goal: ``fx`` in [0, 1] from the own goal line (0) to the opponent's (1), ``fy`` in [-1, 1] of the
  half width, positive to the left when facing the opponent goal. :func:`field_point` turns it
  into the field frame for the side the team defends.
- ``ball_weight`` in [0, 1]: the role's target point for the assignment cost is
  ``home + ball_weight * (ball - home)`` (1: the ball itself, 0: the home).
- ``shooting_distance`` [m, 0..20], ``max_speed`` [m/s, 0..10; 0 = robot default]: sent on.
- ``pass_to``: the name of another role of the same state; the robot holding it is sent as
  ``pass_target``.

Kicker, Receiver and Wall may appear only in SetPieceOwn / SetPieceOpponent, Park only there and in
Stopped. A table that breaks any of this is refused with a :class:`RoleTableError` that names the
file, the state, the entry and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from enum import IntEnum
from pathlib import Path
from typing import Any

import yaml

from ai_core.game_state import Phase, State

__all__ = [
    "CONFIG_DIR",
    "LINE",
    "OPEN_PLAY_ROLES",
    "ROW_NAMES",
    "SET_PIECE_ROLES",
    "TABLE_FILES",
    "Role",
    "RoleSpec",
    "RoleTable",
    "RoleTableError",
    "field_point",
    "load_role_table",
    "packaged_table",
    "parse_role_table",
    "row_name",
]

#: Folder of the packaged role tables.
CONFIG_DIR = Path(__file__).resolve().parent / "config"

#: ``table`` parameter value -> packaged file.
TABLE_FILES: dict[str, str] = {
    "full": "roles.yaml",
    "conservative": "roles_conservative.yaml",
    "baseline": "baseline.yaml",
}


class Role(IntEnum):
    """``omni_msgs/Role`` constants (same names, same values)."""

    NONE = 0
    GOAL_KEEPER = 1
    CENTER_DEFENCE = 2
    DEFENDER = 3
    SUPPORTER = 4
    CENTER_FIELD_SUPPORTER = 5
    ATTACKER = 6
    KICKER = 7
    RECEIVER = 8
    WALL = 9
    PARK = 10

    @property
    def chapter_name(self) -> str:
        """The chapter's spelling: ``Role.CENTER_DEFENCE`` -> ``"CenterDefence"``."""
        return _NAME_OF[self]

    @classmethod
    def from_name(cls, name: str) -> Role:
        """``"CenterDefence"`` -> ``Role.CENTER_DEFENCE``; ValueError naming the known ones."""
        try:
            return _BY_NAME[name]
        except (KeyError, TypeError):
            raise ValueError(f"unknown role {name!r}; known roles: {', '.join(_BY_NAME)}") \
                from None


_NAME_OF: dict[Role, str] = {
    Role.NONE: "None",
    Role.GOAL_KEEPER: "GoalKeeper",
    Role.CENTER_DEFENCE: "CenterDefence",
    Role.DEFENDER: "Defender",
    Role.SUPPORTER: "Supporter",
    Role.CENTER_FIELD_SUPPORTER: "CenterFieldSupporter",
    Role.ATTACKER: "Attacker",
    Role.KICKER: "Kicker",
    Role.RECEIVER: "Receiver",
    Role.WALL: "Wall",
    Role.PARK: "Park",
}
_BY_NAME: dict[str, Role] = {n: r for r, n in _NAME_OF.items() if r is not Role.NONE}

#: Open-play roles by line, defence (1) to attack (3); see the module docstring.
LINE: dict[Role, int] = {
    Role.CENTER_DEFENCE: 1,
    Role.DEFENDER: 1,
    Role.CENTER_FIELD_SUPPORTER: 2,
    Role.SUPPORTER: 2,
    Role.ATTACKER: 3,
}
OPEN_PLAY_ROLES = frozenset({Role.GOAL_KEEPER, *LINE})
SET_PIECE_ROLES = frozenset({Role.KICKER, Role.RECEIVER, Role.WALL})

#: Table rows: the chapter's names of the six GameStates, then the referee's three situations.
ROW_NAMES: tuple[str, ...] = (
    "HighDefence", "MedDefence", "LowDefence", "LowAttack", "MedAttack", "HighAttack",
    "SetPieceOwn", "SetPieceOpponent", "Stopped",
)
_ROW_OF_STATE: dict[State, str] = dict(zip(
    (State.HIGH_DEFENCE, State.MED_DEFENCE, State.LOW_DEFENCE, State.LOW_ATTACK,
     State.MED_ATTACK, State.HIGH_ATTACK), ROW_NAMES[:6], strict=True))
_SET_PIECE_ROWS = frozenset({"SetPieceOwn", "SetPieceOpponent"})
ROLES_PER_STATE = 4


class RoleTableError(ValueError):
    """A role table that is refused; the message names file, state, entry and what is allowed."""


@dataclass(frozen=True)
class RoleSpec:
    """One entry of a role table: the role and the parameters that go with it."""

    role: Role
    home: tuple[float, float] = (0.5, 0.0)
    """Home as a fraction of the field from the own goal: (fx in [0, 1], fy in [-1, 1])."""
    ball_weight: float = 0.0
    """Share of the way from home to the ball of the cost's target point, [0, 1]."""
    shooting_distance: float = 0.0
    """Distance to the opponent goal from which to shoot, m."""
    max_speed: float = 0.0
    """Speed limit of the role, m/s; 0 = the robot's default."""
    pass_to: Role | None = None
    """Role whose robot is the pass target, or None."""

    def target(self, home_xy: tuple[float, float],
               ball: tuple[float, float] | None) -> tuple[float, float]:
        """The cost's target point (field frame) from the home point and the ball (None: home)."""
        if ball is None:
            return home_xy
        w = self.ball_weight
        return (home_xy[0] + w * (ball[0] - home_xy[0]), home_xy[1] + w * (ball[1] - home_xy[1]))


def field_point(home: tuple[float, float], field_length: float, field_width: float,
                own_goal_negative_x: bool) -> tuple[float, float]:
    """``(fx, fy)`` seen from the own goal -> the field frame (the other side is the point mirror).

    The field frame has +x towards the blue goal; a team defending -x attacks along +x, and its
    left (+fy) is +y; for the team defending +x both axes turn round.
    """
    fx, fy = home
    x = fx * field_length - field_length / 2.0
    y = fy * field_width / 2.0
    return (x, y) if own_goal_negative_x else (-x, -y)


def row_name(state: State, phase: Phase) -> str:
    """The table row for a GameState (SET_PIECE by the phase: for us or for them)."""
    if state is State.STOPPED:
        return "Stopped"
    if state is State.SET_PIECE:
        return "SetPieceOpponent" if phase is Phase.SET_PIECE_OPPONENT else "SetPieceOwn"
    return _ROW_OF_STATE[state]


@dataclass(frozen=True)
class RoleTable:
    """The rows of a role table file (see the module docstring)."""

    name: str
    source: str
    method: str
    rows: Mapping[str, tuple[RoleSpec, ...]]
    defaults: Mapping[Role, RoleSpec] = field(default_factory=dict)

    def row(self, state: State, phase: Phase) -> tuple[RoleSpec, ...]:
        return self.rows[row_name(state, phase)]

    def default(self, role: Role) -> RoleSpec:
        """The table's default parameters of ``role`` (built-in ones if it has none)."""
        return self.defaults.get(role, RoleSpec(role))


# -- loading -----------------------------------------------------------------------------------

_METHODS = ("optimal", "greedy")
_TOP_KEYS = ("name", "method", "defaults", "states")
_PARAM_KEYS = tuple(f.name for f in fields(RoleSpec) if f.name != "role")


def _number(where: str, key: str, value: Any, lo: float, hi: float) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)) or not lo <= float(value) <= hi:
        raise RoleTableError(f"{where}: {key} = {value!r} is invalid: allowed a finite number "
                             f"in [{lo:g}, {hi:g}]")
    return float(value)


def _spec(where: str, role: Role, data: Mapping[str, Any], base: RoleSpec) -> RoleSpec:
    """``base`` with the parameters of ``data`` (already without ``role``), checked."""
    unknown = sorted(str(k) for k in data if k not in _PARAM_KEYS)
    if unknown:
        raise RoleTableError(f"{where}: unknown keys {unknown}; allowed keys: role, "
                             f"{', '.join(_PARAM_KEYS)}")
    changes: dict[str, Any] = {}
    if "home" in data:
        home = data["home"]
        if not isinstance(home, (list, tuple)) or len(home) != 2:
            raise RoleTableError(f"{where}: home = {home!r} is invalid: allowed [fx, fy] with fx "
                                 f"in [0, 1] (own goal line to the opponent's) and fy in [-1, 1]")
        changes["home"] = (_number(where, "home[0] (fx)", home[0], 0.0, 1.0),
                           _number(where, "home[1] (fy)", home[1], -1.0, 1.0))
    for key, lo, hi in (("ball_weight", 0.0, 1.0), ("shooting_distance", 0.0, 20.0),
                        ("max_speed", 0.0, 10.0)):
        if key in data:
            changes[key] = _number(where, key, data[key], lo, hi)
    if "pass_to" in data:
        target = data["pass_to"]
        if target in (None, ""):
            changes["pass_to"] = None
        else:
            try:
                changes["pass_to"] = Role.from_name(target)
            except ValueError as err:
                raise RoleTableError(f"{where}: pass_to: {err}") from None
    return replace(base, role=role, **changes)


def _entry(where: str, raw: Any, defaults: Mapping[Role, RoleSpec]) -> RoleSpec:
    if isinstance(raw, str):
        name, data = raw, {}
    elif isinstance(raw, Mapping):
        if "role" not in raw:
            raise RoleTableError(f"{where}: no 'role' key in {dict(raw)!r}; an entry is a role "
                                 f"name or a mapping with 'role' and parameters")
        data = {k: v for k, v in raw.items() if k != "role"}
        name = raw["role"]
    else:
        raise RoleTableError(f"{where}: {raw!r} is not a role name or a mapping with 'role'")
    try:
        role = Role.from_name(name)
    except ValueError as err:
        raise RoleTableError(f"{where}: {err}") from None
    return _spec(f"{where} ({role.chapter_name})", role, data, defaults.get(role, RoleSpec(role)))


def _check_row(where: str, state: str, row: Sequence[RoleSpec]) -> None:
    if len(row) != ROLES_PER_STATE:
        raise RoleTableError(f"{where}: state {state} has {len(row)} entries; allowed exactly "
                             f"{ROLES_PER_STATE} (one per robot, in priority order)")
    keepers = [k for k, s in enumerate(row, 1) if s.role is Role.GOAL_KEEPER]
    if keepers != [1]:
        raise RoleTableError(f"{where}: state {state} has GoalKeeper at entries {keepers}; "
                             f"allowed: GoalKeeper as entry 1 and nowhere else")
    for k, s in enumerate(row, 1):
        at = f"{where}: state {state}, entry {k} ({s.role.chapter_name})"
        if s.role in SET_PIECE_ROLES and state not in _SET_PIECE_ROWS:
            raise RoleTableError(f"{at}: a set-piece role; allowed only in SetPieceOwn and "
                                 f"SetPieceOpponent")
        if s.role is Role.PARK and state not in (*_SET_PIECE_ROWS, "Stopped"):
            raise RoleTableError(f"{at}: Park is allowed only in SetPieceOwn, SetPieceOpponent "
                                 f"and Stopped")
        if s.pass_to is not None:
            others = [o.role for j, o in enumerate(row, 1) if j != k]
            if s.pass_to not in others:
                names = sorted({r.chapter_name for r in others})
                raise RoleTableError(f"{at}: pass_to {s.pass_to.chapter_name} is no other entry "
                                     f"of the state; allowed: {', '.join(names)}")


def parse_role_table(data: Any, source: str = "<table>") -> RoleTable:
    """A :class:`RoleTable` from the parsed YAML ``data``; ``source`` names it in errors."""
    if not isinstance(data, Mapping):
        raise RoleTableError(f"{source}: the file holds {type(data).__name__}, not a mapping "
                             f"with keys {', '.join(_TOP_KEYS)}")
    unknown = sorted(str(k) for k in data if k not in _TOP_KEYS)
    if unknown:
        raise RoleTableError(f"{source}: unknown keys {unknown}; allowed keys: "
                             f"{', '.join(_TOP_KEYS)}")
    method = data.get("method", "optimal")
    if method not in _METHODS:
        raise RoleTableError(f"{source}: method = {method!r} is invalid; allowed: "
                             f"{', '.join(_METHODS)}")
    raw_defaults = data.get("defaults") or {}
    if not isinstance(raw_defaults, Mapping):
        raise RoleTableError(f"{source}: defaults is not a mapping of role name -> parameters")
    defaults: dict[Role, RoleSpec] = {}
    for name, params in raw_defaults.items():
        where = f"{source}: defaults, {name}"
        try:
            role = Role.from_name(name)
        except ValueError as err:
            raise RoleTableError(f"{where}: {err}") from None
        if not isinstance(params, Mapping):
            raise RoleTableError(f"{where}: {params!r} is not a mapping of parameters")
        defaults[role] = _spec(where, role, params, RoleSpec(role))
    states = data.get("states")
    if not isinstance(states, Mapping):
        raise RoleTableError(f"{source}: no 'states' mapping; it needs the states "
                             f"{', '.join(ROW_NAMES)}")
    unknown = sorted(str(k) for k in states if k not in ROW_NAMES)
    if unknown:
        raise RoleTableError(f"{source}: unknown states {unknown}; allowed states: "
                             f"{', '.join(ROW_NAMES)}")
    missing = [s for s in ROW_NAMES if s not in states]
    if missing:
        raise RoleTableError(f"{source}: missing states {missing}; every one of "
                             f"{', '.join(ROW_NAMES)} needs its {ROLES_PER_STATE} roles")
    rows: dict[str, tuple[RoleSpec, ...]] = {}
    for state in ROW_NAMES:
        raw_row = states[state]
        if not isinstance(raw_row, list):
            raise RoleTableError(f"{source}: state {state} is {raw_row!r}, not a list of "
                                 f"{ROLES_PER_STATE} roles")
        row = tuple(_entry(f"{source}: state {state}, entry {k}", raw, defaults)
                    for k, raw in enumerate(raw_row, 1))
        _check_row(source, state, row)
        rows[state] = row
    name = data.get("name", Path(source).stem)
    return RoleTable(name=str(name), source=source, method=str(method), rows=rows,
                     defaults=defaults)


def load_role_table(path: str | Path) -> RoleTable:
    """Read and check the role table file ``path``; :class:`RoleTableError` if it is refused."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise RoleTableError(f"{path}: cannot read the role table: {err.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise RoleTableError(f"{path}: not valid YAML: {err}") from None
    return parse_role_table(data, str(path))


def packaged_table(name: str) -> RoleTable:
    """A packaged table by its ``table`` parameter value: full, conservative or baseline."""
    if name not in TABLE_FILES:
        raise RoleTableError(f"unknown role table {name!r}; packaged tables: "
                             f"{', '.join(TABLE_FILES)}")
    return load_role_table(CONFIG_DIR / TABLE_FILES[name])
