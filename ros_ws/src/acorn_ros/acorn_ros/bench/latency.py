"""Success and missed steps against a one-way latency between the policy's host and the robot's.

``acorn bench latency --policy P --episodes N --seed S --latencies 0 25 50 100 200`` runs, per
latency L, the same N runs (seeds S..S+N-1, their noise draws a function of (seed, step)) with
the stack split over two "hosts": two network namespaces this command creates and removes, joined
by a veth pair (:mod:`acorn_ros.tools.netns`; root only), DDS across them as a user sets it
(:func:`acorn.environment.across_hosts`). The robot's namespace holds the sim as a ros2_control
robot and the noise node in robot mode; the policy's holds the policy node in robot mode behind
:mod:`acorn_ros.tools.delay_relay`, which holds every joint state, camera frame and plan crossing
the link for L ms (a delaying relay in user space: this kernel has no netem), and the replanning
period adapts to the latency the policy measures (``replan_steps:=-1``,
:meth:`acorn.robot.policy_run.RobotRun.replan_period`). A driver in the robot's namespace
(:mod:`acorn_ros.bench.latency_driver`) resets the sim, starts each run and reads the sim's
judgement after it (success; missed steps: ticks at which the trajectory followed had run out).

Prints one row per latency (success with its 95 % Wilson interval, missed steps, the relay's
measured hold, the policy's measured lead and replanning period) and writes ``latency.json``,
``latency.md`` and ``latency.png`` to ``--out``. Goal (issue 29): 0 missed steps and success
inside the 0 ms interval up to 100 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from acorn import exit_codes
from acorn.task import EPISODE_STEPS, IMAGE_SIZE

READY_S = 120.0
#: camera rate [Hz] -> the sim's image_period at 50 Hz control.
CAMERA_RATES: dict[int, int] = {50: 1, 25: 2, 10: 5}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", default="checkpoints/act_compact",
                        help="checkpoint folder or 'expert' (default checkpoints/act_compact)")
    parser.add_argument("--episodes", type=int, default=20, help="runs per latency (default 20)")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first run (default 1000)")
    parser.add_argument("--noise", default="normal", help="noise preset (default normal)")
    parser.add_argument("--latencies", type=float, nargs="+", default=[0, 25, 50, 100, 200],
                        help="one-way latencies to add [ms] (default 0 25 50 100 200)")
    parser.add_argument("--max-steps", type=int, default=EPISODE_STEPS,
                        help=f"a run's time limit [steps] (default {EPISODE_STEPS})")
    parser.add_argument("--image-size", type=int, nargs=2, default=IMAGE_SIZE, metavar=("H", "W"),
                        help=f"camera frame size (default {IMAGE_SIZE[0]} {IMAGE_SIZE[1]})")
    parser.add_argument("--camera-rate", type=int, choices=sorted(CAMERA_RATES), default=10,
                        help="camera frames per second (default 10)")
    parser.add_argument("--replan-steps", type=int, default=-1,
                        help="the policy's replan_steps (default -1: adapted to the measured latency)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the results (default: a temporary one)")
    parser.add_argument("--logs", type=Path, default=None, help="folder for the nodes' logs (default: a temporary one)")


def run_latency(args: argparse.Namespace, latency_ms: float, work: Path, env: dict[str, str]) -> dict[str, Any]:
    """The runs at one latency; their rows and the measured holds and leads."""
    from acorn.launcher.processes import NodeProcess
    from acorn_ros.launcher.nodes import command_with_parameters as node_command
    from acorn_ros.tools.netns import in_namespace, two_hosts

    work.mkdir(parents=True, exist_ok=True)
    started: list[NodeProcess] = []
    relays = ["sensor_msgs/msg/JointState /joint_states /relayed/joint_states",
              "sensor_msgs/msg/Image /camera/top/image_raw /relayed/image",
              "trajectory_msgs/msg/JointTrajectory /relayed/plan /acorn/policy/trajectory"]
    height, width = args.image_size
    with two_hosts(f"{os.getpid() % 10000}{int(latency_ms)}") as hosts:
        def start(namespace: str, name: str, command: list[str]) -> NodeProcess:
            process = NodeProcess.start(name, in_namespace(namespace, command), env=env, log_path=work / f"{name}.log")
            started.append(process)
            if not process.wait_for_output("ready", READY_S):
                raise RuntimeError(f"{name} did not become ready in {READY_S} s:\n{process.log_tail(20)}")
            return process

        try:
            start(hosts.robot, "sim", node_command("sim_bridge_node", {
                "interface": "ros2_control", "image_height": height, "image_width": width,
                "image_period": CAMERA_RATES[args.camera_rate], "max_steps": args.max_steps + 200}))
            start(hosts.robot, "noise", node_command("noise_injector_node", {"interface": "robot", "preset": args.noise}))
            relay = start(hosts.policy, "relay", [sys.executable, "-m", "acorn_ros.tools.delay_relay", "--ros-args",
                                                   "-p", f"delay_ms:={float(latency_ms)}", "-p", f"relays:={relays}"])
            policy = start(hosts.policy, "policy", node_command("acorn_policy_node", {
                "policy": args.policy, "interface": "robot", "robot_joint_state_topic": "/relayed/joint_states",
                "robot_image_topic": "/relayed/image", "controller_topic": "/relayed/plan",
                "image_height": height, "image_width": width, "run_max_steps": args.max_steps,
                "replan_steps": args.replan_steps, "torch_threads": 1,
                "max_observation_age": 0.25 + 2 * latency_ms / 1000.0 + 1.0 / args.camera_rate}))
            driver = subprocess.run(
                in_namespace(hosts.robot, [sys.executable, "-m", "acorn_ros.bench.latency_driver", "--episodes",
                                           str(args.episodes), "--seed", str(args.seed)]),
                env=env, capture_output=True, text=True, timeout=args.episodes * (args.max_steps * 0.02 + 60) + 120)
            (work / "driver.log").write_text(driver.stdout + driver.stderr)
            if driver.returncode != 0:
                raise RuntimeError(f"the driver failed at {latency_ms} ms: {driver.stderr.strip()[-500:]}")
        finally:
            for process in reversed(started):
                process.stop(interrupt_timeout=10.0)
    rows = [json.loads(line) for line in driver.stdout.splitlines() if line.startswith("{")]
    holds = [float(m) for m in re.findall(r"hold median ([\d.]+) ms", relay.log_text())]
    leads = [(int(a), int(b)) for a, b in re.findall(r"lead (\d+) steps, replanning every (\d+)", policy.log_text())]
    return {"latency_ms": latency_ms, "runs": rows, "relay_hold_median_ms": holds,
            "lead_steps": [a for a, _ in leads], "replan_every": [b for _, b in leads]}


def table(results: list[dict[str, Any]]) -> str:
    from acorn.evaluation.statistics import wilson_interval

    lines = ["| added latency (one way) | success | 95 % interval | missed steps | relay hold (median, per stream) "
             "| policy lead [steps] | replanning every [steps] |", "|---|---|---|---|---|---|---|"]
    for result in results:
        runs = result["runs"]
        k, n = sum(bool(r["success"]) for r in runs), len(runs)
        low, high = wilson_interval(k, n) if n else (float("nan"), float("nan"))
        missed, steps = sum(int(r["starved_ticks"]) for r in runs), sum(int(r["steps"]) for r in runs)
        holds = ", ".join(f"{h:.1f}" for h in result["relay_hold_median_ms"]) or "—"
        leads = result["lead_steps"]
        lead = f"{min(leads)}–{max(leads)}" if leads else "—"
        every = f"{min(result['replan_every'])}–{max(result['replan_every'])}" if result["replan_every"] else "—"
        lines.append(f"| {result['latency_ms']:g} ms | {k}/{n} | {low:.2f}–{high:.2f} | {missed} / {steps} | {holds} ms "
                     f"| {lead} | {every} |")
    return "\n".join(lines)


def plot(results: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from acorn.evaluation.statistics import wilson_interval

    latencies = [r["latency_ms"] for r in results]
    rates, lows, highs, missed = [], [], [], []
    for r in results:
        k, n = sum(bool(x["success"]) for x in r["runs"]), len(r["runs"])
        low, high = wilson_interval(k, n)
        rates.append(k / n)
        lows.append(k / n - low)
        highs.append(high - k / n)
        missed.append(sum(int(x["starved_ticks"]) for x in r["runs"]))
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.4))
    left.errorbar(latencies, rates, yerr=[lows, highs], marker="o", capsize=4)
    left.set_xlabel("added one-way latency [ms]")
    left.set_ylabel("success (95 % Wilson)")
    left.set_ylim(0, 1.05)
    bars = right.bar([str(int(x)) for x in latencies], missed)
    right.bar_label(bars, labels=[str(m) for m in missed])
    right.set_ylim(0, max(1, max(missed)) * 1.2)
    right.set_xlabel("added one-way latency [ms]")
    right.set_ylabel("missed steps (all runs)")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def run(args: argparse.Namespace) -> int:
    from acorn.environment import DEFAULTS, across_hosts
    from acorn_ros.launcher.domain import lease_domain
    from acorn_ros.tools.netns import NetnsError, can_make_namespaces

    why = can_make_namespaces()
    if why:
        print(f"error: {why}", file=sys.stderr)
        return exit_codes.CONFIG_ERROR
    out = args.out or Path(tempfile.mkdtemp(prefix="acorn_latency_"))
    out.mkdir(parents=True, exist_ok=True)
    logs = args.logs or Path(tempfile.mkdtemp(prefix="acorn_latency_logs_"))
    print(f"policy {args.policy}, noise {args.noise}, seeds {args.seed}..{args.seed + args.episodes - 1}, "
          f"{args.image_size[0]}x{args.image_size[1]} at {args.camera_rate} Hz, latencies {args.latencies} ms; "
          f"out {out}, logs {logs}", flush=True)
    results = []
    began = time.monotonic()
    with lease_domain() as lease:
        env = {**os.environ, **{k: v for k, v in DEFAULTS.items() if k not in os.environ},
               "ROS_DOMAIN_ID": str(lease.domain_id), "PYTHONUNBUFFERED": "1"}
        across_hosts(env)
        for latency in args.latencies:
            try:
                result = run_latency(args, latency, logs / f"{latency:g}ms", env)
            except (NetnsError, RuntimeError, subprocess.TimeoutExpired) as error:
                print(f"error at {latency:g} ms: {error}", file=sys.stderr)
                return exit_codes.INVALID
            results.append(result)
            runs = result["runs"]
            print(f"  {latency:g} ms: {sum(bool(r['success']) for r in runs)}/{len(runs)} success, "
                  f"{sum(int(r['starved_ticks']) for r in runs)} missed steps ({time.monotonic() - began:.0f} s)",
                  flush=True)
    text = table(results)
    print(text)
    (out / "latency.json").write_text(json.dumps(results, indent=1))
    (out / "latency.md").write_text(text + "\n")
    plot(results, out / "latency.png")
    print(f"wrote {out / 'latency.md'}, {out / 'latency.json'}, {out / 'latency.png'} "
          f"(wall {time.monotonic() - began:.0f} s)")
    return exit_codes.OK
