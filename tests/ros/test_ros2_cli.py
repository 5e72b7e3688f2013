"""The stack driven with the real ROS 2 command-line tools, as a ROS user drives it.

``ros2 run``, ``ros2 launch``, ``ros2 service call``, ``ros2 topic echo``, ``ros2 param`` and
``ros2 pkg`` are the upstream Jazzy sources installed into the venv by ``make ros2-cli`` (from
``../shared/ros2-python-tools``); the package is a real colcon build of ros_ws.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from acorn.launcher.processes import NodeProcess
from ros_support import PACKAGE, READY_TIMEOUT_S, ros2_run_environment

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROS2 = Path(sys.executable).parent / "ros2"
REPO = Path(__file__).resolve().parents[2]
REFERENCES = REPO / "checkpoints" / "references.safetensors"
SMALL = {"image_height": "48", "image_width": "64"}
#: The daemon (started by the first verb that wants it) may not have discovered a new node yet;
#: without it a verb discovers for itself, for up to the spin time.
NO_DAEMON = ("--no-daemon", "--spin-time", "5")

if not ROS2.exists():
    pytest.skip(
        f"the ROS 2 CLI is not installed in this venv ({ROS2} missing): run `make ros2-cli`, which needs "
        "the tools' sources in ../shared/ros2-python-tools",
        allow_module_level=True,
    )


@pytest.fixture
def cli_env(install_space: Path, ros_env: dict[str, str]) -> Iterator[dict[str, str]]:
    env = ros2_run_environment(install_space, ros_env)
    yield env
    # Some verbs start the ROS 2 daemon (one per domain), which outlives them.
    subprocess.run([str(ROS2), "daemon", "stop"], env=env, capture_output=True, timeout=30, check=False)


def ros2(env: dict[str, str], *words: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(ROS2), *words], env=env, capture_output=True, text=True, timeout=timeout, check=False)


def ros2_ok(env: dict[str, str], *words: str, timeout: float = 60.0) -> str:
    result = ros2(env, *words, timeout=timeout)
    assert result.returncode == 0, f"ros2 {' '.join(words)} exited {result.returncode}:\n{result.stdout}\n{result.stderr}"
    return result.stdout


def shm_summary() -> str:
    """What a failed discovery's message shows of Fast DDS's shared memory (a diagnosis aid)."""
    try:
        names = os.listdir("/dev/shm")
    except OSError as error:
        return str(error)
    return f"{len(names)} files, {sum(name.startswith('fastrtps_port') for name in names)} port files"


def test_ros2_pkg_lists_the_four_executables(cli_env: dict[str, str]) -> None:
    listed = ros2_ok(cli_env, "pkg", "executables", PACKAGE).split()
    assert listed == [word for node in sorted(
        ["sim_bridge_node", "acorn_policy_node", "noise_injector_node", "safety_monitor_node"]) for word in (PACKAGE, node)]


def test_ros2_interface_lists_and_shows_the_stacks_own_messages(cli_env: dict[str, str]) -> None:
    from acorn.ros_build import INTERFACES

    listed = ros2_ok(cli_env, "interface", "list").split()
    sources = sorted([*INTERFACES.glob("msg/*.msg"), *INTERFACES.glob("srv/*.srv")])
    assert sources and all(f"acorn_interfaces/{path.parent.name}/{path.stem}" in listed for path in sources), listed
    shown = ros2_ok(cli_env, "interface", "show", "acorn_interfaces/msg/SafetyTerms")
    assert "float64 am_j_step" in shown and "uint8 WARN = 1" in shown, shown


def test_ros2_run_sim_then_param_set_service_call_topic_echo_and_ctrl_c(cli_env: dict[str, str], tmp_path: Path) -> None:
    command = [str(ROS2), "run", PACKAGE, "sim_bridge_node", "--ros-args",
               *[arg for name, value in SMALL.items() for arg in ("-p", f"{name}:={value}")]]
    sim = NodeProcess.start("sim_bridge_node", command, env=cli_env, log_path=tmp_path / "sim.log")
    try:
        assert sim.wait_for_output("ready", READY_TIMEOUT_S), sim.log_tail()
        # discovery within one `node list` takes a variable time on a loaded machine: ask again
        # (a CI run once saw nothing in 5 lists of 2 s each; we guess stale shared memory of killed
        # participants in a reused domain, which leasing a domain now removes: acorn_ros.launcher.shm)
        listed: list[list[str]] = []
        while len(listed) < 5 and "/acorn/sim_bridge_node" not in (listed[-1] if listed else []):
            listed.append(ros2_ok(cli_env, "node", "list", *NO_DAEMON).split())
        assert "/acorn/sim_bridge_node" in listed[-1], f"{listed}\n{sim.log_tail()}\n/dev/shm: {shm_summary()}"
        assert "Set parameter successful" in ros2_ok(cli_env, "param", "set", *NO_DAEMON, "/acorn/sim_bridge_node", "seed", "42")
        refused = ros2(cli_env, "param", "set", *NO_DAEMON, "/acorn/sim_bridge_node", "max_steps", "5")
        assert "Set parameter successful" not in refused.stdout and "read-only" in refused.stdout + refused.stderr
        # a bare call takes the parameter; a call that names a seed runs that one
        bare = ros2_ok(cli_env, "service", "call", "/acorn/sim/reset", "acorn_interfaces/srv/Reset")
        assert re.search(r"success=True.*episode_id=0, seed=42\)", bare), bare
        named = ros2_ok(cli_env, "service", "call", "/acorn/sim/reset", "acorn_interfaces/srv/Reset", "{seed: 7}")
        assert re.search(r"success=True.*episode_id=1, seed=7\)", named), named
        # The episode event is transient-local: a late `echo --once` still gets the last start.
        event = ros2_ok(cli_env, "topic", "echo", *NO_DAEMON, "--once", "--qos-durability", "transient_local",
                        "--qos-reliability", "reliable", "/acorn/sim/episode", "acorn_interfaces/msg/EpisodeEvent")
        assert re.search(r"^seed: 7$", event, re.MULTILINE) and re.search(r"^event: 0$", event, re.MULTILINE), event
        sim.signal_group(signal.SIGINT)  # Ctrl-C
        assert sim.popen.wait(15) == 0, sim.log_tail()
        assert "Traceback" not in sim.log_text()
    finally:
        sim.stop()


def test_ros2_launch_runs_an_episode_into_a_bag_that_acorn_score_reads(cli_env: dict[str, str], tmp_path: Path) -> None:
    # in a namespace of its own (the default one, /acorn, is what the ros2 run test drives)
    bags = tmp_path / "bags"
    arguments = {"policy": "expert", "noise": "light", "seed": "3", "references": str(REFERENCES),
                 "bag_dir": str(bags), "max_steps": "300", "namespace": "robot1", **SMALL}
    command = [str(ROS2), "launch", PACKAGE, "acorn.launch.py", *[f"{k}:={v}" for k, v in arguments.items()]]
    launch = NodeProcess.start("ros2_launch", command, env=cli_env, log_path=tmp_path / "launch.log")
    try:
        deadline = time.monotonic() + 3 * READY_TIMEOUT_S
        while launch.log_text().count("ready") < 4 and time.monotonic() < deadline and launch.returncode() is None:
            time.sleep(0.2)
        assert launch.log_text().count("ready") >= 4, launch.log_tail(60)
        # the monitor's readers must match before the first step or the bag would miss it
        assert launch.wait_for_output("recording ready", READY_TIMEOUT_S), launch.log_tail(60)
        # every topic of the stack is typed: DiagnosticArray only on /diagnostics, its standard use
        listed: dict[str, str] = {}
        for _ in range(5):
            listed = dict(re.findall(r"^(\S+) \[(\S+)\]$", ros2_ok(cli_env, "topic", "list", "-t", *NO_DAEMON), re.MULTILINE))
            if {"/robot1/sim/step", "/robot1/safety", "/diagnostics"} <= set(listed):
                break
        assert listed.get("/robot1/sim/step") == "acorn_interfaces/msg/SimStep", listed
        assert listed.get("/robot1/sim/episode") == "acorn_interfaces/msg/EpisodeEvent", listed
        diagnostic = sorted(name for name, kind in listed.items() if kind == "diagnostic_msgs/msg/DiagnosticArray")
        assert diagnostic == ["/diagnostics"], listed
        assert "success=True" in ros2_ok(cli_env, "service", "call", "/robot1/sim/reset", "acorn_interfaces/srv/Reset",
                                         "{seed: 3}")
        assert launch.wait_for_output("bag finalised", 120), launch.log_tail(60)
        # the safety topic is latched (transient local, which echo adopts from the publisher): a bare
        # echo gets the last state at once, its terms as named numeric fields (acorn_interfaces/msg/SafetyTerms)
        safety = ros2_ok(cli_env, "topic", "echo", *NO_DAEMON, "--once", "/robot1/safety")
        am_j = re.search(r"^am_j_step: (\S+)$", safety, re.MULTILINE)
        assert am_j and float(am_j.group(1)) >= 0.0, safety  # a number, not NaN: the references were passed on
        assert re.search(r"^tdl_high_priority: \d+$", safety, re.MULTILINE), safety
        launch.signal_group(signal.SIGINT)  # Ctrl-C stops every node
        assert launch.popen.wait(30) == 0, launch.log_tail(60)
    finally:
        launch.stop()
    assert "Traceback" not in launch.log_text()
    (metadata,) = bags.rglob("metadata.yaml")
    recorded = re.findall(r"name: (/\S+)", metadata.read_text())
    assert recorded and all(name.startswith("/robot1/") for name in recorded), recorded
    scored = subprocess.run([str(Path(sys.executable).parent / "acorn"), "score", str(bags)],
                            env={**os.environ, **cli_env}, capture_output=True, text=True, timeout=120, check=False)
    assert scored.returncode == 0, scored.stdout + scored.stderr
    assert re.search(r"Episodes \(failed/invalid\)\s+Light\s+1 \(\d/0\)", scored.stdout), scored.stdout  # 1 valid episode


def test_ros2_launch_refuses_a_bad_argument_with_the_reason(cli_env: dict[str, str]) -> None:
    result = ros2(cli_env, "launch", PACKAGE, "acorn.launch.py", "noise:=loud", timeout=60)
    assert result.returncode != 0
    assert "unknown noise preset 'loud'" in result.stdout + result.stderr
