"""One real-time episode through the whole stack: real processes, real DDS, the bag it leaves."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from acorn import topics  # noqa: E402
from acorn.bag import BagReader  # noqa: E402
from acorn.bag.episodes import read_episode_records  # noqa: E402
from acorn.bag.messages import values_of  # noqa: E402
from acorn.launcher.config import RunConfig  # noqa: E402
from acorn_ros.launcher.stack import Stack  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
COUNTERS = ("missed_commands", "rejected_trajectories", "duplicate_trajectories", "out_of_order_trajectories",
            "stale_trajectories", "chunk_switches", "switch_age_p50_ms", "switch_age_max_ms")


@pytest.mark.parametrize("render", ["tick", "thread", "process"], ids=["render-in-tick", "render-thread", "render-process"])
def test_a_realtime_expert_episode_ends_valid_with_its_counters_in_the_end_event_and_the_bag(
    tmp_path: Path, render: str
) -> None:
    config = RunConfig(policy="expert", noise="normal", episodes=1, seed=1000, mode="realtime", image_size=(96, 128),
                       bag_dir=tmp_path / "bags", cpu_threads=1, render=render)  # type: ignore[arg-type]
    with Stack(config, log_dir=tmp_path / "logs") as stack:
        outcome = stack.run_episode(0)
        deadline = time.monotonic() + 15.0  # the monitor finalises the bag after its close grace
        while time.monotonic() < deadline and not list((tmp_path / "bags").glob("*/metadata.yaml")):
            time.sleep(0.2)
    assert outcome.valid, outcome.reason
    end = outcome.end_event
    assert all(key in end for key in COUNTERS), sorted(end)
    assert int(end["chunk_switches"]) >= 1 and int(end["rejected_trajectories"]) == 0
    assert int(end["steps"]) == outcome.steps > 0
    # the control tick ran at the robot-controller priority (CI runs as root), or said why not
    sim_log = (tmp_path / "logs" / "sim_bridge_node.log").read_text()
    assert end["sched_priority"] == str(config.realtime_priority) or "not permitted to use SCHED_FIFO" in sim_log

    (bag,) = [path.parent for path in (tmp_path / "bags").glob("*/metadata.yaml")]
    reader = BagReader(bag)
    events = [m.message for m in reader.messages([topics.EPISODE_EVENTS])]
    recorded_end = values_of(events[-1])  # the typed EpisodeEvent's fields as the payload's key/values
    assert recorded_end["event"] == "end" and all(recorded_end[key] == end[key] for key in COUNTERS)
    switches = [m.message for m in reader.messages([topics.CHUNK_SWITCH])]
    assert len(switches) == int(end["chunk_switches"])
    assert reader.topics[topics.COMMAND_TRAJECTORY].message_count >= 1
    # every frame the sim sent (from its tick, its frame thread or its frame process) is in the bag;
    # off the tick, what was dropped is counted (a newer frame due while one waited)
    frames = reader.topics[topics.CAMERA_IMAGE].message_count
    dropped = int(float(end.get("dropped_frames", 0)))
    assert ("dropped_frames" in end) == (render != "tick")
    assert frames == int(end[f"{topics.SENT_KEY_PREFIX}{reader.topics[topics.CAMERA_IMAGE].name}"]) == (
        outcome.steps + 1 + int(end["resends"]) - dropped  # the reset's frame is re-sent until the first plan
    )
    # The executed command of every step is in the bag, so the episode scores like a lockstep one.
    (record,) = read_episode_records(bag)
    assert len(record.commands) == outcome.steps and record.success == outcome.success


def _threads(pid: int) -> list[tuple[int, str, int, int]]:
    """(thread id, name, scheduling policy, nice) of each thread of ``pid`` (/proc's stat fields 41, 19)."""
    threads = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):  # ended meanwhile
            continue
        threads.append((int(task.name), name, int(fields[38]), int(fields[16])))
    return threads


def test_without_privileges_the_tick_keeps_its_thread_and_slice_and_everything_else_waits_in_one_session(
    tmp_path: Path,
) -> None:
    """What `acorn bench realtime` measures as the unprivileged settings, seen from /proc while the
    stack runs: every node in the launcher's session (one autogroup), the other nodes and the sim's
    middleware and frame process under SCHED_IDLE, the tick's thread under normal scheduling with
    the time slice asked for; the launcher's own middleware threads (this process's) under SCHED_IDLE,
    its main thread and the threads it had before not."""
    import os
    import threading

    from acorn.deploy.scheduling import time_slice_ms

    config = RunConfig(policy="expert", noise="normal", episodes=1, seed=1000, mode="realtime", image_size=(96, 128),
                       bag_dir=tmp_path / "bags", cpu_threads=1, max_steps=60, realtime_priority=0, background_nice=19,
                       background_scheduler="idle", render="process", sessions="shared", time_slice_ms=50)
    before = {thread: policy for thread, _, policy, _ in _threads(os.getpid())}
    with Stack(config, log_dir=tmp_path / "logs") as stack:
        outcome = stack.run_episode(0)
        launcher = [thread for thread in _threads(os.getpid()) if thread[0] not in before]
        kept = {thread: policy for thread, _, policy, _ in _threads(os.getpid()) if thread in before}
        pids = {name: process.pid for name, process in stack.processes.items()}
        seen = {name: _threads(pid) for name, pid in pids.items()}
        sim = pids["sim_bridge_node"]
        (camera,) = [int(pid) for pid in os.listdir("/proc") if pid.isdigit()
                     and f"{sim} " in Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1][:40]
                     and b"acorn.sim.frame_process" in Path(f"/proc/{pid}/cmdline").read_bytes()]
        camera_threads = _threads(camera)
        tick_slice = time_slice_ms(sim)
        sessions = {name: os.getsid(pid) for name, pid in pids.items()}
    assert outcome.valid, outcome.reason
    assert set(sessions.values()) == {os.getsid(0)}
    for name in ("acorn_policy_node", "noise_injector_node", "safety_monitor_node"):
        assert {(policy, nice) for _, _, policy, nice in seen[name]} == {(os.SCHED_IDLE, 19)}, (name, seen[name])
    # Mesa moves its shader disk-cache thread to SCHED_BATCH itself, after the child's switch
    assert {policy for _, name, policy, _ in camera_threads if not name.endswith(":disk$0")} == {os.SCHED_IDLE}, camera_threads
    tick = [thread for thread in seen["sim_bridge_node"] if thread[0] == sim]
    assert tick and tick[0][2] == os.SCHED_OTHER
    middleware = [thread for thread in seen["sim_bridge_node"] if thread[1].startswith("dds.")]
    assert middleware and {policy for _, _, policy, _ in middleware} == {os.SCHED_IDLE}, middleware
    assert any(name.startswith("dds.") for _, name, _, _ in launcher), launcher
    assert {policy for _, _, policy, _ in launcher} == {os.SCHED_IDLE}, launcher
    assert kept == {thread: before[thread] for thread in kept}  # the caller's threads as they were
    assert kept[threading.get_native_id()] == os.SCHED_OTHER  # the thread that starts the nodes
    assert any(name.startswith("dds.") for _, name, _, _ in launcher), launcher
    assert {policy for _, _, policy, _ in launcher} == {os.SCHED_IDLE}, launcher
    assert kept == {thread: before[thread] for thread in kept}  # the caller's threads as they were
    assert kept[threading.get_native_id()] == os.SCHED_OTHER  # the thread that starts the nodes
    sim_log = (tmp_path / "logs" / "sim_bridge_node.log").read_text()
    assert tick_slice == 50.0 or "keeps the kernel's time slice" in sim_log
