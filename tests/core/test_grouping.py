"""The launcher's groupings of a 2v2 match's nodes into processes (DESIGN.md "Processes")."""

from __future__ import annotations

import pytest

from omni_bringup.launcher import GROUPINGS, PlanError, group_nodes
from omni_bringup.stack import robot_stack, sim_spec, team_stack


def _specs() -> list:
    specs = [sim_spec(["/cyan/r1", "/magenta/r1"], [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)], seed=1)]
    for team in ("cyan", "magenta"):
        specs += robot_stack(f"/{team}/r1", (0.0, 0.0, 0.0), play=True)
        specs += robot_stack(f"/{team}/r2", (1.0, 0.0, 0.0), play=True)
        specs += team_stack(team, ["r1", "r2"])
    return specs


def _names(groups: dict) -> dict[str, set[str]]:
    return {k: {f"{s.namespace}/{s.name}" for s in v} for k, v in groups.items()}


def test_each_grouping_keeps_every_node_once() -> None:
    specs = _specs()
    for grouping in GROUPINGS:
        placed = [s for group in group_nodes(specs, grouping).values() for s in group]
        assert sorted(id(s) for s in placed) == sorted(id(s) for s in specs), grouping


def test_groupings_split_as_documented() -> None:
    specs = _specs()
    per_robot = _names(group_nodes(specs, "per-robot"))
    assert set(per_robot) == {"sim", "/cyan/r1", "/cyan/r2", "/magenta/r1", "/magenta/r2",
                              "cyan/central", "magenta/central"}
    per_team = _names(group_nodes(specs, "per-team"))
    assert set(per_team) == {"sim", "cyan", "magenta"}
    assert per_team["cyan"] == per_robot["/cyan/r1"] | per_robot["/cyan/r2"] | per_robot[
        "cyan/central"]
    assert not any(n.startswith("/magenta") for n in per_team["cyan"])
    assert len(group_nodes(specs, "per-node")) == len(specs)
    assert list(group_nodes(specs, "single")) == ["all"]
    with pytest.raises(PlanError, match="per-team"):
        group_nodes(specs, "per-host")
