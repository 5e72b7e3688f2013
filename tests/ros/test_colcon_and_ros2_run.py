"""`colcon build` of ros_ws, and each executable found and started the way `ros2 run` does it."""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from acorn.launcher.config import NODES
from acorn.launcher.processes import NodeProcess
from ros_support import READY_TIMEOUT_S

pytestmark = pytest.mark.ros
ROS_WS = Path(__file__).resolve().parents[2] / "ros_ws"
PACKAGE = "acorn_ros"


@pytest.fixture(scope="module")
def install_space(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A colcon build of ros_ws into a temp folder (nothing is written into the source tree)."""
    base = tmp_path_factory.mktemp("colcon")
    result = subprocess.run(
        [
            sys.executable, "-m", "colcon", "--log-base", str(base / "log"), "build",
            "--base-paths", str(ROS_WS / "src"), "--build-base", str(base / "build"),
            "--install-base", str(base / "install"),
        ],
        cwd=base, capture_output=True, text=True, timeout=120, check=False,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return base / "install"


def ros2_run_environment(install: Path, base: dict[str, str]) -> dict[str, str]:
    """What sourcing the install space sets for an ament_python package (isolated layout)."""
    prefix = install / PACKAGE
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    env = dict(base)
    env["AMENT_PREFIX_PATH"] = str(prefix)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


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


def test_launch_file_starts_the_launchers_nodes_with_the_package_yaml() -> None:
    source = (ROS_WS / "src" / PACKAGE / "launch" / "acorn.launch.py").read_text()
    tree = ast.parse(source)  # launch_ros is not installed here; check what it would start
    nodes = next(
        node.value for node in ast.walk(tree)
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "NODES" for t in node.targets)
    )
    assert tuple(ast.literal_eval(nodes)) == NODES
    assert 'f"{node}.yaml"' in source
