"""The one place that sets the environment: defaults applied, user values kept."""

import subprocess
import sys

from acorn.environment import DEFAULTS, apply_defaults, export_lines


def test_defaults_fill_only_unset_variables() -> None:
    environ = {"MUJOCO_GL": "osmesa"}
    apply_defaults(environ)
    assert environ["MUJOCO_GL"] == "osmesa"
    assert environ["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_export_lines_evaluate_in_a_shell_without_overriding() -> None:
    script = export_lines() + "\necho $MUJOCO_GL $RMW_IMPLEMENTATION"
    result = subprocess.run(
        ["bash", "-c", script],
        env={"MUJOCO_GL": "osmesa", "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.split() == ["osmesa", DEFAULTS["RMW_IMPLEMENTATION"]]


def test_module_prints_export_lines() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "acorn.environment"], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == export_lines()
