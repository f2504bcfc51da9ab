"""Field geometry shared by the simulator, vision, localization and the AI (pure, no ROS).

Default: the Middle Size League field of the chapter's era, 12 m x 8 m, a yellow and a blue goal
2 m wide, a flag post at each corner. Field frame (REP-103, ``field``): origin at the centre spot,
+x towards the BLUE goal, +y to the left of +x, z up; the YELLOW goal is at -x.
Corner flags are striped: yellow-blue-yellow at the yellow goal's end, blue-yellow-blue at the
blue goal's end (bands bottom to top), so vision can tell the two ends apart.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from omni_runtime.config import check_fields, from_mapping

__all__ = ["FieldGeometry", "Flag"]


@dataclass(frozen=True)
class Flag:
    """One corner flag post: position (field frame, m) and colour bands bottom to top."""

    name: str  # FRONT_LEFT, FRONT_RIGHT, BACK_LEFT, BACK_RIGHT (omni_msgs/FlagObservation)
    x: float
    y: float
    bands: tuple[str, str, str]


@dataclass(frozen=True)
class FieldGeometry:
    """Dimensions of the field, goals, flags and ball (SI units). Invalid values raise."""

    length: float = 12.0
    """Touch-line length, goal line to goal line, m."""
    width: float = 8.0
    """Goal-line length, m."""
    goal_width: float = 2.0
    """Inner distance between the goal posts, m."""
    goal_depth: float = 0.5
    """Depth of the goal behind the goal line, m."""
    goal_height: float = 1.0
    """Height of the goal, m."""
    post_radius: float = 0.05
    """Radius of a goal post, m."""
    flag_offset: float = 0.25
    """Distance of each corner flag outside the corner, along both lines, m."""
    flag_radius: float = 0.06
    """Radius of a corner flag post, m."""
    flag_height: float = 1.0
    """Height of a corner flag post, m (three equal colour bands)."""
    margin: float = 1.0
    """Carpet beyond the lines up to the boundary, m."""
    line_width: float = 0.12
    """Width of the white lines, m."""
    centre_circle_radius: float = 1.0
    """Radius of the centre circle, m."""
    penalty_area_depth: float = 1.0
    """Depth of the penalty area in front of each goal, m."""
    penalty_area_width: float = 5.0
    """Width of the penalty area, m."""
    ball_radius: float = 0.11
    """Radius of the size-5 ball, m."""
    ball_mass: float = 0.43
    """Mass of the ball, kg."""

    def __post_init__(self) -> None:
        check_fields(self, lo_open=True)
        if self.goal_width >= self.width:
            raise ValueError(f"FieldGeometry: goal_width {self.goal_width} m must be less than "
                             f"the width {self.width} m")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> FieldGeometry:
        """From a YAML mapping; unknown keys are refused with the list of known ones."""
        return from_mapping(cls, data)

    @property
    def half_length(self) -> float:
        return self.length / 2.0

    @property
    def half_width(self) -> float:
        return self.width / 2.0

    def goal_centre(self, goal: str) -> tuple[float, float]:
        """Centre of the goal mouth on the goal line: ``yellow`` at -x, ``blue`` at +x."""
        if goal not in ("yellow", "blue"):
            raise ValueError(f"goal {goal!r} is not 'yellow' or 'blue'")
        return (-self.half_length if goal == "yellow" else self.half_length, 0.0)

    def goal_posts(self, goal: str) -> tuple[tuple[float, float], tuple[float, float]]:
        """The two post centres of ``goal`` as ((x, +y), (x, -y)), on the goal line."""
        x, _ = self.goal_centre(goal)
        half = self.goal_width / 2.0 + self.post_radius
        return ((x, half), (x, -half))

    def flags(self) -> tuple[Flag, ...]:
        """The four corner flags (omni_msgs/FlagObservation order)."""
        fx = self.half_length + self.flag_offset
        fy = self.half_width + self.flag_offset
        blue = ("blue", "yellow", "blue")
        yellow = ("yellow", "blue", "yellow")
        return (
            Flag("FRONT_LEFT", fx, fy, blue),
            Flag("FRONT_RIGHT", fx, -fy, blue),
            Flag("BACK_LEFT", -fx, fy, yellow),
            Flag("BACK_RIGHT", -fx, -fy, yellow),
        )

    def inside(self, x: float, y: float, margin: float = 0.0) -> bool:
        """True when (x, y) lies within the lines grown by ``margin``."""
        return abs(x) <= self.half_length + margin and abs(y) <= self.half_width + margin
