"""The referee's codes, as the omni_msgs RefereeCommand and RefereeState constants (pure).

One copy for the simulator's referee and the AI Core, which must not depend on the simulator
package on a real team; a test checks every value against the messages.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["CommandType", "Stage", "Team"]


class CommandType(IntEnum):
    """``omni_msgs/RefereeCommand`` command constants (same names, same values)."""

    STOP = 0
    START = 1
    KICKOFF = 2
    FREEKICK = 3
    GOALKICK = 4
    THROWIN = 5
    CORNER = 6
    PENALTY = 7
    GOAL = 8
    DROPPED_BALL = 9
    END_HALF = 10
    HALT = 11
    PARK = 12
    END_GAME = 13


class Team(IntEnum):
    """``omni_msgs/RefereeCommand`` TEAM_* constants."""

    NONE = 0
    CYAN = 1
    MAGENTA = 2

    @classmethod
    def of(cls, name: str) -> Team:
        """``"cyan"`` -> ``Team.CYAN``."""
        return cls[name.upper()]

    @property
    def label(self) -> str:
        """``Team.CYAN`` -> ``"cyan"``."""
        return self.name.lower()

    def other(self) -> Team:
        if self is Team.CYAN:
            return Team.MAGENTA
        if self is Team.MAGENTA:
            return Team.CYAN
        return Team.NONE


class Stage(IntEnum):
    """``omni_msgs/RefereeState`` STAGE_* constants."""

    PRE_GAME = 0
    FIRST_HALF = 1
    HALF_TIME = 2
    SECOND_HALF = 3
    ENDED = 4
