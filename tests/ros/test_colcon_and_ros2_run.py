"""`colcon build` of ros_ws, and each executable found and started the way `ros2 run` does it."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from acorn.launcher.config import NODES
from acorn.launcher.processes import NodeProcess
from ros_support import PACKAGE, READY_TIMEOUT_S, ros2_run_environment

pytestmark = pytest.mark.ros


def test_colcon_build_installs_the_executables_config_and_launch_files(install_space: Path) -> None:
    share = install_space / PACKAGE / "share" / PACKAGE
    assert (share / "package.xml").is_file()
    assert (share / "launch" / "acorn.launch.py").is_file()
    for node in NODES:
        assert (install_space / PACKAGE / "lib" / PACKAGE / node).is_file(), node
        assert (share / "config" / f"{node}.yaml").is_file(), node


@pytest.mark.slow
def test_every_executable_located_like_ros2_run_starts_and_stops_cleanly(
    install_space: Path, ros_env: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ament_index_python.packages import get_package_prefix

    env = ros2_run_environment(install_space, ros_env)
    monkeypatch.setenv("AMENT_PREFIX_PATH", env["AMENT_PREFIX_PATH"])
    prefix = Path(get_package_prefix(PACKAGE))  # what `ros2 run` asks the ament index
    assert prefix == install_space / PACKAGE
    processes = []
    for node in NODES:
        executable = prefix / "lib" / PACKAGE / node
        assert os.access(executable, os.X_OK), executable
        command = [str(executable), "--ros-args"]
        if node in ("sim_bridge_node", "acorn_policy_node"):  # the others refuse a parameter they lack
            command += ["-p", "image_height:=48", "-p", "image_width:=64"]
        if node == "safety_monitor_node":
            command += ["-p", f"bag_dir:={tmp_path / 'bags'}"]
        processes.append(NodeProcess.start(node, command, env=env, log_path=tmp_path / f"{node}.log"))
    try:
        for process in processes:
            assert process.wait_for_output("ready", READY_TIMEOUT_S), f"{process.name}:\n{process.log_tail()}"
        for process in processes:
            process.signal_group(signal.SIGINT)
        for process in processes:
            assert process.popen.wait(15) == 0, f"{process.name}:\n{process.log_tail()}"
            assert "Traceback" not in process.log_text(), process.name
    finally:
        for process in processes:
            process.stop()
