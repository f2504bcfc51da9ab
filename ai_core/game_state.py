"""GameState of the AI Core (chapter 7.2.1, Table 1), memory based, with the referee on top.

Table 1 derives the GameState from the ball's region and the team possessing it::

    ball region        1            2            3            4
    own team           MedDefence   LowDefence   MedAttack    HighAttack
    opponent team      HighDefence  LowDefence   LowAttack    MedAttack

Regions are the four equal quarters of the field length, counted from the team's *own* goal line
(:func:`ball_region`; a ball beyond a goal line counts in the end region). Which goal is the own
one comes from ``RefereeState.cyan_defends_negative_x``, so the table reads the same for both teams
and both halves.

Choices where the chapter is silent:

- possession NONE (loose ball) or CONTESTED: the last possession that was OWN or OPPONENT is used
  with the ball's current region (the ball's region still matters, and a loose ball is most often
  the one just lost or won); before any possession was known, OPPONENT (the defensive reading).
- ball unknown: no new sample enters the memory and the state stays; ``instant_state`` repeats the
  last instant state (LowDefence, the row-independent middle of the table, if there is none).

Memory ("the current GameState is selected as the most dominant GameState in a pool of GameStates
from the last few seconds"): :class:`GameStateMemory` keeps the instant states of the last
``memory`` seconds; the most frequent one wins, a tie keeps the current state, so a one-frame flip
never changes the state and a lasting change wins once it fills the larger part of the window
(at the latest after ``memory`` seconds).

Referee (:func:`referee_phase`): STOP, HALT, PARK, GOAL, END_HALF, END_GAME and the stages before
the match, at half time and after it give STOPPED; KICKOFF, FREEKICK, GOALKICK, THROWIN, CORNER,
PENALTY and DROPPED_BALL give SET_PIECE, for us when the command's team is ours, for the opponents
when it is theirs (a dropped ball, team NONE, may be played by both: for us); START gives free
play and Table 1. The override is immediate, not filtered; the memory is cleared while play is
stopped, so free play starts from the first instant state after START.

Pure Python, no ROS; times are the world models' stamps (sim time).
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass
from enum import Enum, IntEnum

from omni_runtime.referee_codes import CommandType, Stage, Team

__all__ = [
    "TABLE_1",
    "CommandType",
    "GameStateEstimator",
    "GameStateMemory",
    "Phase",
    "Possession",
    "Reading",
    "Stage",
    "State",
    "Team",
    "ball_region",
    "referee_phase",
    "table_1",
]


class State(IntEnum):
    """``omni_msgs/GameState`` constants (same names, same values)."""

    HIGH_DEFENCE = 0
    MED_DEFENCE = 1
    LOW_DEFENCE = 2
    LOW_ATTACK = 3
    MED_ATTACK = 4
    HIGH_ATTACK = 5
    SET_PIECE = 6
    STOPPED = 7


class Possession(IntEnum):
    """``omni_msgs/TeamWorldModel`` POSSESSION_* constants."""

    NONE = 0
    OWN = 1
    OPPONENT = 2
    CONTESTED = 3


class Phase(Enum):
    """What the referee lets the team do."""

    PLAY = "play"
    STOPPED = "stopped"
    SET_PIECE_OWN = "set_piece_own"
    SET_PIECE_OPPONENT = "set_piece_opponent"


#: Table 1 of the chapter: (ball region 1..4 from the own goal, possession) -> GameState.
TABLE_1: dict[tuple[int, Possession], State] = {
    (1, Possession.OWN): State.MED_DEFENCE,
    (2, Possession.OWN): State.LOW_DEFENCE,
    (3, Possession.OWN): State.MED_ATTACK,
    (4, Possession.OWN): State.HIGH_ATTACK,
    (1, Possession.OPPONENT): State.HIGH_DEFENCE,
    (2, Possession.OPPONENT): State.LOW_DEFENCE,
    (3, Possession.OPPONENT): State.LOW_ATTACK,
    (4, Possession.OPPONENT): State.MED_ATTACK,
}

_SET_PIECES = frozenset({CommandType.KICKOFF, CommandType.FREEKICK, CommandType.GOALKICK,
                         CommandType.THROWIN, CommandType.CORNER, CommandType.PENALTY,
                         CommandType.DROPPED_BALL})
_PLAYING_STAGES = frozenset({Stage.FIRST_HALF, Stage.SECOND_HALF})
_NO_INSTANT = State.LOW_DEFENCE


def ball_region(ball_x: float, field_length: float, own_goal_negative_x: bool) -> int:
    """Region 1..4 of Table 1 of the ball at ``ball_x`` (field frame), from the own goal line."""
    if not math.isfinite(ball_x):
        raise ValueError(f"ball x {ball_x!r} is not a finite number")
    half = field_length / 2.0
    depth = ball_x + half if own_goal_negative_x else half - ball_x  # from the own goal line
    return min(4, max(1, math.floor(depth / (field_length / 4.0)) + 1))


def table_1(region: int, possession: Possession) -> State:
    """Table 1; ``possession`` must be OWN or OPPONENT and ``region`` 1..4."""
    try:
        return TABLE_1[(region, Possession(possession))]
    except (KeyError, ValueError):
        raise ValueError(f"Table 1 has no cell for region {region!r}, possession "
                         f"{possession!r}; regions 1..4, possession OWN or OPPONENT") from None


def referee_phase(stage: int, command: int, command_team: int, own_team: str) -> Phase:
    """The phase the referee's ``stage`` and command in force put ``own_team`` in (see above)."""
    if Stage(stage) not in _PLAYING_STAGES:
        return Phase.STOPPED
    cmd = CommandType(command)
    if cmd is CommandType.START:
        return Phase.PLAY
    if cmd in _SET_PIECES:
        team = Team(command_team)
        if team is Team.NONE or team is Team[own_team.upper()]:
            return Phase.SET_PIECE_OWN
        return Phase.SET_PIECE_OPPONENT
    return Phase.STOPPED


class GameStateMemory:
    """The most frequent state of the last ``memory`` seconds (ties keep the current state)."""

    def __init__(self, memory: float) -> None:
        if not (math.isfinite(memory) and memory >= 0.0):
            raise ValueError(f"GameStateMemory.memory = {memory!r}: a finite number >= 0 s")
        self.memory = memory
        self._samples: deque[tuple[float, State]] = deque()
        self.state: State | None = None

    def __len__(self) -> int:
        return len(self._samples)

    def clear(self) -> None:
        """Forget the samples (the state stays until the next push)."""
        self._samples.clear()

    def age(self, t: float) -> None:
        """Drop the samples older than ``t - memory`` (the window is (t - memory, t])."""
        if self._samples and t < self._samples[-1][0]:
            self._samples.clear()  # time went back: a restarted clock, start afresh
        while self._samples and self._samples[0][0] <= t - self.memory \
                and len(self._samples) > 1:
            self._samples.popleft()

    def push(self, t: float, state: State) -> State:
        """Add the instant ``state`` at time ``t``; return the state of the window."""
        self.age(t)
        self._samples.append((t, state))
        self.age(t)
        counts = Counter(s for _, s in self._samples)
        best = max(counts.values())
        tied = [s for s, n in counts.items() if n == best]
        if self.state in tied:
            return self.state
        # a tie among newcomers: the one seen last (deterministic)
        last_seen = {s: i for i, (_, s) in enumerate(self._samples)}
        self.state = max(tied, key=lambda s: last_seen[s])
        return self.state

    @property
    def dominance(self) -> float:
        """Share of the window held by the state, in [0, 1]."""
        if not self._samples or self.state is None:
            return 0.0
        return sum(1 for _, s in self._samples if s is self.state) / len(self._samples)


@dataclass(frozen=True)
class Reading:
    """One decision's GameState (the fields of ``omni_msgs/GameState``)."""

    state: State
    instant_state: State
    ball_region: int  # 0: ball unknown
    possession: Possession
    dominance: float
    phase: Phase


class GameStateEstimator:
    """Table 1 + memory + referee override, fed once per decision (see the module docstring)."""

    def __init__(self, memory: float, field_length: float) -> None:
        if not (math.isfinite(field_length) and field_length > 0.0):
            raise ValueError(f"field length {field_length!r}: a finite number > 0 m")
        self.memory = GameStateMemory(memory)
        self.field_length = field_length
        self._last_possession: Possession = Possession.OPPONENT
        self._last_instant: State | None = None

    def update(self, t: float, ball_x: float | None, possession: Possession, phase: Phase,
               own_goal_negative_x: bool) -> Reading:
        """The GameState at ``t``; ``ball_x`` None when the ball is unknown."""
        possession = Possession(possession)
        if possession in (Possession.OWN, Possession.OPPONENT):
            self._last_possession = possession
        region = 0
        if ball_x is not None:
            region = ball_region(ball_x, self.field_length, own_goal_negative_x)
            self._last_instant = table_1(region, self._last_possession)
        instant = self._last_instant if self._last_instant is not None else _NO_INSTANT
        if phase is not Phase.PLAY:
            self.memory.clear()
            self.memory.state = State.STOPPED if phase is Phase.STOPPED else State.SET_PIECE
            return Reading(self.memory.state, instant, region, possession, 1.0, phase)
        if ball_x is not None or len(self.memory) == 0 \
                or self.memory.state in (None, State.STOPPED, State.SET_PIECE):
            state = self.memory.push(t, instant)
        else:
            self.memory.age(t)
            state = self.memory.state
            assert state is not None
        return Reading(state, instant, region, possession, self.memory.dominance, phase)
