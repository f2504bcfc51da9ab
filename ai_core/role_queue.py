"""The per-robot role queue of chapter 7.3, which low-pass filters the roles a robot gets.

Chapter 7.3: "In order to avoid unwanted bouncing between roles of a single robot, there exists a
First In Last Out (FILO) queue for each robot in the AI Core. [...] it fetches the roles assigned
by the AI Core to each single robot and then from the previous values of its memory, determines if
the new role has enough credibility to be assigned to the robot or if the current role is still the
winner of the queue (having the majority of positions in the queue)."

How this reads the chapter: the queue holds the last ``length`` roles the assignment proposed for
the robot; a new proposal pushes out the oldest one (so the oldest entry is the first to leave,
whatever the chapter's "FILO" meant; what matters is the window and the vote). The robot keeps its
current role unless another role holds the majority of the positions, where the current role holds
one standing vote of its own (an incumbent's vote): a newcomer needs more than ``(n + 1) / 2`` of
the ``n`` positions. Without that vote an odd queue would let strictly alternating proposals win
every other step (3 of 5); with it, alternating proposals never change the role, and a steady new
proposal wins after ``ceil(length / 2) + 1`` decisions (4 for the default 5). A queue of length 1
does not filter (the proposal wins at once). A robot without a role (just started, or back from
being inactive) takes the first proposal at once.
Pure Python, no ROS.
"""

from __future__ import annotations

from collections import Counter, deque

from ai_core.roles import Role

__all__ = ["RoleQueue"]


class RoleQueue:
    """Majority vote over the last ``length`` proposed roles of one robot."""

    def __init__(self, length: int) -> None:
        if isinstance(length, bool) or not isinstance(length, int) or length < 1:
            raise ValueError(f"RoleQueue.length = {length!r}: an int >= 1")
        self.length = length
        self._queue: deque[Role] = deque(maxlen=length)
        self.current: Role = Role.NONE

    @property
    def entries(self) -> tuple[Role, ...]:
        """The proposals in the queue, oldest first."""
        return tuple(self._queue)

    def reset(self, role: Role = Role.NONE) -> None:
        """Forget the proposals; ``role`` becomes current and fills the queue (NONE: empty)."""
        self._queue.clear()
        self.current = role
        if role is not Role.NONE:
            self._queue.extend([role] * self.length)

    def winner(self) -> Role:
        """The role the queue gives now (the current one unless a newcomer has the majority)."""
        if self.current is Role.NONE or self.length == 1:
            return self._queue[-1] if self._queue else self.current
        counts = Counter(self._queue)
        votes = len(self._queue) + 1  # the current role's standing vote
        for role, n in counts.most_common():
            if role is not self.current and 2 * n > votes:
                return role
        return self.current

    def push(self, proposal: Role) -> Role:
        """Add the assignment's ``proposal``; return the role that wins (it becomes current)."""
        self._queue.append(Role(proposal))
        self.current = self.winner()
        return self.current
