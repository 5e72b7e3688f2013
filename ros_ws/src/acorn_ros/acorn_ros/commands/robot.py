"""``acorn robot``: the policy, noise and safety monitor nodes in robot mode, pointed at a robot.

Starts acorn_policy_node, noise_injector_node and safety_monitor_node with ``interface:=robot``
and one joint map: the robot's joint states and camera in, the policy's plans through the noise
node to the robot's JointTrajectory controller, a bag per run. With ``--sim`` the simulated
ALOHA joins as a ros2_control robot (``sim_bridge_node interface:=ros2_control``) to try it
without one. With ``--runs N`` it operates N runs itself (seeds ``--seed`` on: each started with
the policy's ``~/start_run``, tried again while the arms settle at the start pose, and awaited
to its end), then scores the bags (SR and ACR "unknown" on a robot: only the sim knows success);
without, it prints how to start a run and keeps the nodes up until Ctrl-C. The ROS domain is the
environment's (ROS_DOMAIN_ID): the robot's.

Exit codes: 0 done (after Ctrl-C / SIGTERM when waiting for runs by hand); 1 a node did not come
up or exited, a run did not start or end in time or was stopped by a stale stream, or a bag is
missing; 2 bad arguments.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from acorn import exit_codes, topics
from acorn.deploy.parameters import default_of
from acorn.deploy.policy_stage import PARAMETERS as POLICY_PARAMETERS
from acorn.errors import ConfigError
from acorn.robot.parameters import PLAN_TOPIC

#: The policy node's own staleness limit (acorn_policy_node max_observation_age).
MAX_OBSERVATION_AGE_S: float = default_of(POLICY_PARAMETERS, "max_observation_age")
#: How long a node may take to log ``ready`` [s].
READY_S = 90.0
#: Beyond a run's step limit, how long its end may take to come [s].
END_MARGIN_S = 30.0


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser("robot", help="the policy, noise and monitor nodes in robot mode, on a robot",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="expert", help="checkpoint folder or 'expert' (default expert)")
    parser.add_argument("--joint-map", default="interbotix_aloha",
                        help="the robot's joint naming: a shipped map's name or a YAML file (default interbotix_aloha)")
    parser.add_argument("--controller-topic", default="/arm_controller/joint_trajectory",
                        help="the robot's JointTrajectory controller topic (default /arm_controller/joint_trajectory)")
    parser.add_argument("--joint-state-topic", default="/joint_states", help="the robot's JointState topic")
    parser.add_argument("--image-topic", default="/camera/top/image_raw", help="the robot's camera (sensor_msgs/Image)")
    parser.add_argument("--noise", default="none", help="noise preset the noise node adds to every plan (default none)")
    parser.add_argument("--references", type=Path, default=None, help="training references for AM-J, AM-E and TDL")
    parser.add_argument("--bag-dir", type=Path, default=Path("bags/robot"), help="where the monitor writes a bag per run")
    parser.add_argument("--no-record", action="store_true", help="leave the safety monitor out")
    parser.add_argument("--run-max-steps", type=int, default=400, help="a run's time limit in 20 ms steps (default 400)")
    parser.add_argument("--max-observation-age", type=float, default=MAX_OBSERVATION_AGE_S, metavar="S",
                        help="a run stops (arms held) when the newest joint state or camera frame is older than "
                             f"this [s] (default {MAX_OBSERVATION_AGE_S:g}, the policy node's)")
    parser.add_argument("--sim", action="store_true", help="also start the simulated ALOHA as a ros2_control robot")
    parser.add_argument("--runs", type=int, default=0, metavar="N",
                        help="operate N runs, then score them and stop (default 0: wait for runs started by hand)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first run (--runs; default 0)")
    parser.add_argument("--logs", type=Path, default=None, help="folder for the nodes' logs (default: a temporary one)")
    parser.set_defaults(func=run)


def node_commands(args: argparse.Namespace) -> dict[str, list[str]]:
    """The command line of each node this run starts, in start order."""
    from acorn.launcher.config import policy_label
    from acorn_ros.launcher.nodes import command_with_parameters

    robot = {"interface": "robot", "joint_map": args.joint_map}
    topics_in = {"robot_joint_state_topic": args.joint_state_topic, "robot_image_topic": args.image_topic}
    commands: dict[str, list[str]] = {}
    if args.sim:
        commands["sim_bridge_node"] = command_with_parameters("sim_bridge_node", {
            "interface": "ros2_control", "joint_map": args.joint_map, "controller_topic": args.controller_topic,
            "max_steps": args.run_max_steps + 200})
    commands["noise_injector_node"] = command_with_parameters("noise_injector_node", {
        **robot, "preset": args.noise, "plan_topic": PLAN_TOPIC, "controller_topic": args.controller_topic})
    if not args.no_record:
        monitor: dict[str, Any] = {**robot, **topics_in, "plan_topic": PLAN_TOPIC, "controller_topic": args.controller_topic,
                                   "bag_dir": str(args.bag_dir.resolve()), "noise_preset": args.noise,
                                   "policy_name": policy_label(args.policy)}
        if args.references is not None:
            monitor["references"] = str(args.references.resolve())
        commands["safety_monitor_node"] = command_with_parameters("safety_monitor_node", monitor)
    commands["acorn_policy_node"] = command_with_parameters("acorn_policy_node", {
        **robot, **topics_in, "policy": policy_label(args.policy),
        "controller_topic": PLAN_TOPIC, "run_max_steps": args.run_max_steps,
        "max_observation_age": args.max_observation_age})
    return commands


def _check(args: argparse.Namespace) -> None:
    from acorn.noise import NoiseSpec
    from acorn.robot import load_joint_map

    if args.runs < 0:
        raise ConfigError(f"--runs must be >= 0, got {args.runs}")
    if not args.max_observation_age > 0:
        raise ConfigError(f"--max-observation-age must be > 0 seconds, got {args.max_observation_age}")
    if args.run_max_steps < 1:
        raise ConfigError(f"--run-max-steps must be >= 1, got {args.run_max_steps}")
    if args.policy != "expert" and not Path(args.policy).exists():
        raise ConfigError(f"policy checkpoint {args.policy!r} does not exist; give a checkpoint folder or 'expert'")
    if args.references is not None and not args.references.is_file():
        raise ConfigError(f"references file {args.references} does not exist (make one with `acorn references`)")
    if args.runs and args.policy == "expert" and not args.sim:
        raise ConfigError("the scripted expert plans from the simulator's object poses: use it with --sim")
    NoiseSpec.from_text(args.noise)
    load_joint_map(args.joint_map)  # a wrong name or a bad file stops here, with the reason


def run(args: argparse.Namespace) -> int:
    from acorn.launcher.config import node_process_env
    from acorn.launcher.processes import NodeProcess

    _check(args)
    logs = args.logs or Path(tempfile.mkdtemp(prefix="acorn-robot-"))
    logs.mkdir(parents=True, exist_ok=True)
    env = node_process_env(dict(os.environ))  # the robot's domain: the environment's ROS_DOMAIN_ID
    started: list[NodeProcess] = []
    try:
        for name, command in node_commands(args).items():
            process = NodeProcess.start(name, command, env=env, log_path=logs / f"{name}.log")
            started.append(process)
            if not process.wait_for_output("ready", READY_S):
                print(f"error: {name} did not become ready in {READY_S:g} s (log {logs / (name + '.log')}):\n"
                      f"{process.log_tail(15)}", file=sys.stderr)
                return exit_codes.INVALID
        print(f"ready: {', '.join(p.name for p in started)} (logs in {logs}); robot joint states "
              f"{args.joint_state_topic}, camera {args.image_topic}, controller {args.controller_topic}", flush=True)
        if not args.runs:
            service = f"{topics.NAMESPACE}/acorn_policy_node/start_run"
            print(f"start a run: ros2 service call {service} acorn_interfaces/srv/Reset \"{{seed: 0}}\"; "
                  f"stop it: ros2 service call {topics.NAMESPACE}/acorn_policy_node/stop_run std_srvs/srv/Trigger; "
                  "Ctrl-C stops the nodes", flush=True)
            return _wait_for_interrupt(started)
        return _operate(args, started)
    finally:
        for process in reversed(started):
            process.stop(interrupt_timeout=10.0)


def _wait_for_interrupt(started: list[Any]) -> int:
    stop = {"now": False}
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    try:
        while not stop["now"]:
            for process in started:
                if process.returncode() is not None:
                    print(f"error: {process.name} exited ({process.returncode()}):\n{process.log_tail(15)}", file=sys.stderr)
                    return exit_codes.INVALID
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
    return exit_codes.OK


def _operate(args: argparse.Namespace, started: list[Any]) -> int:
    import rclpy

    from acorn_ros.launcher.robot_runs import RunError, RunOperator

    rclpy.init()
    node = rclpy.create_node("acorn_robot")
    try:
        operator = RunOperator(node, sim_reset=args.sim)
        stale: list[int] = []
        for seed in range(args.seed, args.seed + args.runs):
            try:
                end = operator.run(seed, end_timeout_s=args.run_max_steps * 0.02 + END_MARGIN_S)
            except RunError as error:
                print(f"error: {error}", file=sys.stderr)
                return exit_codes.INVALID
            judged = f", sim: {operator.outcome()}" if args.sim else ""
            print(f"run {end.run_id} seed {seed}: ended {end.reason} after {end.steps} steps{judged}", flush=True)
            if end.reason == "stale":
                stale.append(seed)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    code = exit_codes.OK if args.no_record else _score(args, started)
    if stale:  # a stream stopped, not the policy: the run says nothing of it (the safety stop did its job)
        print(f"error: run(s) of seed(s) {', '.join(map(str, stale))} stopped because a joint state or camera "
              f"stream went stale (older than {args.max_observation_age:g} s; see the policy node's log)", file=sys.stderr)
        return exit_codes.INVALID
    return code


def _score(args: argparse.Namespace, started: list[Any]) -> int:
    """Wait for the monitor's last bag, then print the runs' scores."""
    from acorn.bag.episodes import read_episode_records
    from acorn.safety.report import format_table
    from acorn.safety.scoring import score_episodes

    deadline = time.monotonic() + 30.0
    def finished() -> list[Path]:
        return sorted(bag for bag in args.bag_dir.iterdir() if (bag / "metadata.yaml").is_file()) if args.bag_dir.is_dir() else []
    while len(finished()) < args.runs and time.monotonic() < deadline:
        time.sleep(0.2)
    bags = finished()
    if len(bags) < args.runs:
        print(f"error: {len(bags)} finished bag(s) in {args.bag_dir} for {args.runs} run(s)", file=sys.stderr)
        return exit_codes.INVALID
    references = None
    if args.references is not None:
        from acorn.data.references import TrainingReferences

        references = TrainingReferences.load(args.references)
    print(format_table(score_episodes(read_episode_records(bags), references)))
    print(f"(bags in {args.bag_dir}; acorn score {args.bag_dir} scores them again)")
    return exit_codes.OK
