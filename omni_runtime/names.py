"""Team and robot names, namespaces and frame ids (REP-103/105).

Per robot everything lives under ``/<team>/<robot>/``; frames are ``field`` (the map),
``<team>/<robot>/odom`` and ``<team>/<robot>/base_link``.
"""

from __future__ import annotations

import re

__all__ = [
    "FIELD_FRAME",
    "ROBOTS",
    "TEAMS",
    "base_frame",
    "base_frame_of",
    "odom_frame",
    "parse_robot_namespace",
    "robot_namespace",
    "team_namespace",
]

TEAMS = ("cyan", "magenta")
ROBOTS = ("r1", "r2", "r3", "r4")
FIELD_FRAME = "field"
_ROBOT = re.compile(r"^r[1-9][0-9]?$")


def _check(team: str, robot: str | None = None) -> None:
    if team not in TEAMS:
        raise ValueError(f"team {team!r} is not one of {', '.join(TEAMS)}")
    if robot is not None and not _ROBOT.match(robot):
        raise ValueError(f"robot {robot!r} is not a robot name like r1 .. r4")


def team_namespace(team: str) -> str:
    """``/cyan``."""
    _check(team)
    return f"/{team}"


def robot_namespace(team: str, robot: str) -> str:
    """``/cyan/r1``."""
    _check(team, robot)
    return f"/{team}/{robot}"


def parse_robot_namespace(namespace: str) -> tuple[str, str]:
    """``/cyan/r1`` -> ``("cyan", "r1")``; ValueError for anything else."""
    parts = [p for p in namespace.split("/") if p]
    if len(parts) != 2:
        raise ValueError(f"namespace {namespace!r} is not of the form /<team>/<robot>")
    _check(parts[0], parts[1])
    return parts[0], parts[1]


def odom_frame(team: str, robot: str) -> str:
    _check(team, robot)
    return f"{team}/{robot}/odom"


def base_frame(team: str, robot: str) -> str:
    _check(team, robot)
    return f"{team}/{robot}/base_link"


def base_frame_of(namespace: str) -> str:
    """``/cyan/r1`` -> ``cyan/r1/base_link``; plain ``base_link`` outside a robot namespace."""
    try:
        return base_frame(*parse_robot_namespace(namespace))
    except ValueError:
        return "base_link"
