"""Parameters: YAML in ros__parameters form, bad values refused with name, value and range."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from omni_kinematics.node import OdometryNode
from omni_runtime.params import ParameterError
from omni_runtime.testing import RosHarness

ROOT = Path(__file__).resolve().parents[2]


def _yaml(tmp_path: Path, params: dict[str, object]) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return path


def test_yaml_value_out_of_range_is_refused_by_omni_node(ros: RosHarness, tmp_path: Path) -> None:
    path = _yaml(tmp_path, {"robot": {"m": 500.0, "L": 0.2}})
    proc = subprocess.run(
        [sys.executable, "-m", "omni_bringup.node_main", "odometry", "--namespace", "/cyan/r1",
         "--ros-args", "--params-file", str(path)],
        env=ros.env(), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "robot.m" in proc.stderr and "500" in proc.stderr and "[1, 80]" in proc.stderr, \
        proc.stderr
    assert "Traceback" not in proc.stderr


def test_yaml_values_are_loaded_and_ints_accepted_for_floats(ros: RosHarness,
                                                            tmp_path: Path) -> None:
    path = _yaml(tmp_path, {"robot": {"m": 30, "odo_r": 0.03}, "publish_tf": False})
    node = ros.add_node(OdometryNode, "odometry", namespace="/cyan/r1",
                        cli_args=["--ros-args", "--params-file", str(path)])
    assert node.params["robot.m"] == 30.0
    assert node.params["robot.odo_r"] == 0.03
    assert node.params["publish_tf"] is False


@pytest.mark.parametrize(("name", "value", "words"), [
    ("robot.L", -0.2, "[0.05, 0.5]"),
    ("robot.alpha", math.nan, "finite"),
    ("variance_per_metre", "big", "type str"),
])
def test_bad_override_names_parameter_value_and_range(ros: RosHarness, name: str,
                                                      value: object, words: str) -> None:
    with pytest.raises(ParameterError) as err:
        ros.add_node(OdometryNode, "odometry", parameter_overrides={name: value})
    text = str(err.value)
    assert name in text and repr(value) in text and words in text, text


def test_run_time_change_out_of_range_or_wrong_type_is_refused(ros: RosHarness) -> None:
    node = ros.add_node(OdometryNode, "odometry")
    [bad] = node.set_parameters([Parameter("robot.m", value=-1.0)])
    # rclpy's own range check answers first; it names parameter, value and both bounds
    assert not bad.successful, bad.reason
    assert all(w in bad.reason for w in ("robot.m", "-1.0", "1.0", "80.0")), bad.reason
    [wrong] = node.set_parameters([Parameter("publish_tf", value="yes")])
    assert not wrong.successful
    assert node.params["robot.m"] == 20.0 and node.params["publish_tf"] is True
    [good] = node.set_parameters([Parameter("robot.m", value=25)])
    assert good.successful and node.params["robot.m"] == 25.0


def test_launcher_does_not_restart_a_process_that_refused_its_configuration(
        ros: RosHarness, tmp_path: Path) -> None:
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump({"nodes": [
        {"cls": "odometry", "name": "odometry", "namespace": "/cyan/r1",
         "parameters": {"robot.m": 0.0}}]}))
    proc = subprocess.run([sys.executable, "-m", "omni_bringup.launcher", str(plan)],
                          env=ros.env(), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "refused its configuration" in proc.stdout
    assert proc.stdout.count("started") == 1, proc.stdout
    assert "robot.m" in proc.stderr
