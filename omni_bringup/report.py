"""The PNG report of a match (matplotlib, Agg backend; no ROS).

Left: the field with every robot's ground-truth trajectory (team colour, one shade per robot),
the ball's, the shots (an arrow from where the ball was kicked to where it would cross the goal
line) and the goals. Right: the score over sim time, and below it possession, shots, passes and
distance per team.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: no display on CI or over ssh

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patches

from omni_bringup.match_stats import TEAMS, MatchStats, Track, steps
from omni_runtime.field import FieldGeometry

__all__ = ["write_report"]

COLOURS = {"cyan": ("#00a0b4", "#007080", "#40c8d8", "#005060"),
           "magenta": ("#c8009a", "#8a006a", "#e050c0", "#600048")}
_CARPET, _LINE = "#2e7d32", "white"


def _draw_field(ax: Any, f: FieldGeometry) -> None:
    hl, hw = f.half_length, f.half_width
    ax.add_patch(patches.Rectangle((-hl - f.margin, -hw - f.margin), f.length + 2 * f.margin,
                                   f.width + 2 * f.margin, color=_CARPET, zorder=0))
    line: dict[str, Any] = {"fill": False, "edgecolor": _LINE, "linewidth": 1.5, "zorder": 1}
    ax.add_patch(patches.Rectangle((-hl, -hw), f.length, f.width, **line))
    ax.plot([0, 0], [-hw, hw], color=_LINE, lw=1.5, zorder=1)
    ax.add_patch(patches.Circle((0, 0), f.centre_circle_radius, **line))
    for side in (-1, 1):
        x_line = side * hl
        ax.add_patch(patches.Rectangle((min(x_line, x_line - side * f.penalty_area_depth),
                                        -f.penalty_area_width / 2), f.penalty_area_depth,
                                       f.penalty_area_width, **line))
        ax.add_patch(patches.Rectangle((min(x_line, x_line + side * f.goal_depth),
                                        -f.goal_width / 2), f.goal_depth, f.goal_width,
                                       facecolor="#dddddd", edgecolor="black", zorder=1))
    ax.set_xlim(-hl - f.margin, hl + f.margin)
    ax.set_ylim(-hw - f.margin, hw + f.margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x, m (field frame)")
    ax.set_ylabel("y, m")


def _colour(robot: str) -> str:
    team, name = robot.split("/", 1)
    shades = COLOURS.get(team, ("grey",))
    index = int(name[1:]) - 1 if name[1:].isdigit() else 0
    return shades[index % len(shades)]


def _broken(xy: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A path (N, 2) with a gap (NaN) where the referee placed the robot or ball."""
    if len(xy) < 2:
        return xy
    _, moved = steps(xy[:, None, :], t)
    out = [xy[:1]]
    for k in range(1, len(xy)):
        if not moved[k - 1, 0]:
            out.append(np.full((1, 2), np.nan))
        out.append(xy[k:k + 1])
    return np.concatenate(out)


def write_report(path: str | Path, track: Track, stats: MatchStats, score: Mapping[str, int],
                 title: str, field_: FieldGeometry | None = None, step: float = 0.1) -> Path:
    """Draw the report of one match into ``path`` (PNG, 1600 x 800 px); returns the path.

    ``step``: the trajectories are drawn at one point per ``step`` s of sim time."""
    f = field_ or FieldGeometry()
    fig = plt.figure(figsize=(16, 8), dpi=100)
    grid = fig.add_gridspec(2, 2, width_ratios=(2.2, 1), height_ratios=(1, 1))
    ax = fig.add_subplot(grid[:, 0])
    _draw_field(ax, f)
    if len(track.t):
        every = max(1, round(step / max(track.duration / max(len(track.t) - 1, 1), 1e-9)))
        t = track.t[::every]
        paths = np.concatenate([track.ball[::every, None, :], track.poses[::every, :, :2]], 1)
        for j, who in enumerate(("ball", *track.robots)):
            xy = _broken(paths[:, j], t)
            if who == "ball":
                ax.plot(xy[:, 0], xy[:, 1], color="orange", lw=1.4, alpha=0.9, zorder=2,
                        label="ball")
                continue
            ax.plot(xy[:, 0], xy[:, 1], color=_colour(who), lw=1.0, alpha=0.85, zorder=3,
                    label=who)
            ax.plot(*paths[-1, j], "o", color=_colour(who), ms=7, mec="black", zorder=4)
    for s in stats.shots:
        team = s.robot.split("/", 1)[0]
        ax.annotate("", xy=(s.goal_x, s.goal_y), xytext=(s.x, s.y), zorder=5,
                    arrowprops={"arrowstyle": "->", "color": COLOURS[team][0], "lw": 2.0})
        ax.plot(s.x, s.y, "x", color="yellow", ms=8, mew=2, zorder=5)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), fontsize=8, ncol=9,
              frameon=False)  # below the field: over it, it hid the corner play
    ax.set_title(title)

    tl = fig.add_subplot(grid[0, 1])
    end = stats.sim_seconds + (float(track.t[0]) if len(track.t) else 0.0)
    for team, style, width in zip(TEAMS, ("-", "--"), (3.0, 2.0), strict=True):
        times = [g.t for g in stats.goals if g.team == team]  # dashed over solid: a tie shows
        tl.step([0.0, *times, end], [*range(len(times) + 1), len(times)], where="post",
                color=COLOURS[team][0], lw=width, ls=style, label=f"{team} {score.get(team, 0)}")
    tl.set_xlim(0.0, max(end, 1.0))
    tl.set_ylim(-0.2, max(1, *(score.get(t, 0) for t in TEAMS)) + 0.5)
    tl.set_xlabel("sim time, s")
    tl.set_ylabel("goals")
    tl.set_title("score")
    tl.legend(loc="upper left")
    tl.grid(alpha=0.3)

    table = fig.add_subplot(grid[1, 1])
    table.axis("off")
    dist = {team: sum(v for k, v in stats.distance.items() if k.startswith(team + "/"))
            for team in TEAMS}
    rows = [["possession", *(f"{stats.possession.get(t, 0.0) * 100:.0f} %" for t in TEAMS)],
            ["kicks", *(str(stats.per_team[t]["kicks"]) for t in TEAMS)],
            ["shots", *(str(stats.per_team[t]["shots"]) for t in TEAMS)],
            ["passes", *(str(stats.per_team[t]["passes"]) for t in TEAMS)],
            ["distance", *(f"{dist[t]:.0f} m" for t in TEAMS)]]
    tab = table.table(cellText=rows, colLabels=["", *TEAMS], loc="center", cellLoc="center")
    tab.scale(1.0, 1.8)
    table.set_title(f"{stats.sim_seconds:.0f} s of sim time, {stats.in_play_seconds:.0f} s "
                    "in play")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png")
    plt.close(fig)
    return out
