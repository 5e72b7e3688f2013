"""The launcher (`acorn run`): configuration, domain leasing, and whole runs through real DDS."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from acorn.deploy.recording import expected_bag_bytes
from acorn.errors import CheckpointError, ConfigError
from acorn.launcher.config import RunConfig, node_parameters, write_parameters_file
from acorn.launcher.launch_arguments import run_config_from_launch
from acorn.launcher.outcome import EpisodeOutcome
from acorn_ros.launcher.domain import discovery_port, lease_domain
from acorn_ros.launcher.nodes import package_config_dir
from acorn_ros.launcher.run import run, summary_table

SMALL = ["--image-size", "96", "128"]
SHIPPED_ACT = Path(__file__).resolve().parents[2] / "checkpoints" / "act_compact"
RUN_TIMEOUT = 240


# -- configuration (no processes) ------------------------------------------------------------


def test_run_config_refuses_a_missing_checkpoint_with_what_to_do() -> None:
    with pytest.raises(ConfigError, match="does not exist; give a checkpoint folder or 'expert'"):
        RunConfig(policy="/nonexistent/checkpoint")


def test_composed_runs_lockstep_only_and_names_only_known_nodes() -> None:
    with pytest.raises(ConfigError, match="composed runs lockstep only"):
        RunConfig(mode="realtime", composed=True)
    result = subprocess.run([sys.executable, "-m", "acorn_ros.composed", "sim_bridge_node", "sim_brige_node"],
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2 and "NODE is one of" in result.stderr and "sim_brige_node" in result.stderr


def test_run_config_refuses_an_unknown_noise_preset() -> None:
    with pytest.raises(ConfigError, match="unknown noise preset 'medium'"):
        RunConfig(noise="medium")


def test_a_custom_noise_level_reaches_the_noise_node_and_labels_the_bags(tmp_path: Path) -> None:
    config = RunConfig(noise="p=0.25,sigma=0.05", image_size=(96, 128), bag_dir=tmp_path / "bags")
    document = yaml.safe_load(write_parameters_file(config, tmp_path / "p.yaml").read_text())
    assert document["/**/noise_injector_node"]["ros__parameters"] == {
        "preset": "custom", "p": 0.25, "sigma": 0.05, "mode": "lockstep"}
    assert document["/**/safety_monitor_node"]["ros__parameters"]["noise_preset"] == "custom-p0.25-s0.05"
    assert run_config_from_launch({"noise": "p=0.25,sigma=0.05"}).noise_spec == config.noise_spec


def test_parameters_file_sets_the_first_seed_once_and_the_same_mode_on_sim_and_policy(tmp_path: Path) -> None:
    config = RunConfig(seed=17, mode="realtime", noise="heavy", image_size=(96, 128), record=False)
    document = yaml.safe_load(write_parameters_file(config, tmp_path / "p.yaml").read_text())
    sim = document["/**/sim_bridge_node"]["ros__parameters"]
    assert sim["seed"] == 17 and sim["mode"] == "realtime"
    assert (sim["image_height"], sim["image_width"]) == (96, 128)
    assert document["/**/acorn_policy_node"]["ros__parameters"]["mode"] == "realtime"
    assert document["/**/acorn_policy_node"]["ros__parameters"]["torch_threads"] == 1  # real time: bounded
    assert document["/**/noise_injector_node"]["ros__parameters"] == {"preset": "heavy", "mode": "realtime"}
    assert "/**/safety_monitor_node" not in document


def test_the_sim_renders_only_the_frames_a_lockstep_chunking_policy_replans_from(tmp_path: Path) -> None:
    from acorn.launcher.config import camera_image_period
    from acorn.policy.checkpoint import save_checkpoint
    from acorn.policy.configuration_act import ACTConfig
    from acorn.policy.modeling_act import ACTPolicy

    def checkpoint(name: str, **fields: object) -> Path:
        config = ACTConfig(image_size=(32, 32), chunk_size=8, dim_model=16, n_heads=2, dim_feedforward=32,
                           n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, latent_dim=4, **fields)
        stats = {key: {"mean": np.zeros(shape, np.float32), "std": np.ones(shape, np.float32)}
                 for key, shape in (("observation.state", 14), ("action", 14), ("observation.images.top", (3, 1, 1)))}
        return save_checkpoint(ACTPolicy(config, stats), tmp_path / name)

    queue = checkpoint("queue", n_action_steps=6)
    ensembled = checkpoint("ensembled", n_action_steps=1, temporal_ensemble_coeff=0.01)
    assert camera_image_period(RunConfig(policy=str(queue))) == 6
    assert node_parameters(RunConfig(policy=str(queue)))["sim_bridge_node"]["image_period"] == 6
    assert camera_image_period(RunConfig(policy=str(ensembled))) == 1
    assert camera_image_period(RunConfig(policy=str(queue), mode="realtime")) == 1
    assert camera_image_period(RunConfig(policy="expert")) == 1
    assert camera_image_period(RunConfig(policy=str(queue), image_period=2)) == 2
    (tmp_path / "broken").mkdir()  # the policy node refuses it with its own error; the sim renders every frame
    assert camera_image_period(RunConfig(policy=str(tmp_path / "broken"))) == 1
    with pytest.raises(ConfigError, match="image_period"):
        RunConfig(image_period=0)


def test_cpu_threads_bound_every_nodes_numeric_libraries_and_the_policys_torch() -> None:
    from acorn.launcher.config import node_environment

    limited = RunConfig(cpu_threads=1)
    assert node_environment(limited, {"A": "b"}) == {
        "A": "b", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"
    }
    assert node_parameters(limited)["acorn_policy_node"]["torch_threads"] == 1
    assert node_environment(RunConfig(), {"A": "b"}) == {"A": "b"}
    assert "torch_threads" not in node_parameters(RunConfig())["acorn_policy_node"]
    with pytest.raises(ConfigError, match="cpu_threads"):
        RunConfig(cpu_threads=0)


def test_monitor_gets_bag_dir_and_labels_when_recording(tmp_path: Path) -> None:
    monitor = node_parameters(RunConfig(noise="light", bag_dir=tmp_path))["safety_monitor_node"]
    expected_mb = expected_bag_bytes(image_size=(480, 640), max_steps=400, image_period=1) / 2**20
    assert monitor == {"bag_dir": str(tmp_path.resolve()), "policy_name": "expert", "noise_preset": "light",
                       "expected_bag_mb": expected_mb, "mode": "lockstep", "task": "transfer_cube"}


def test_the_task_reaches_the_sim_the_policy_and_the_monitor(tmp_path: Path) -> None:
    parameters = node_parameters(RunConfig(task="insertion", bag_dir=tmp_path))
    assert {node: values.get("task") for node, values in parameters.items()} == {
        "sim_bridge_node": "insertion", "acorn_policy_node": "insertion", "noise_injector_node": None,
        "safety_monitor_node": "insertion",
    }
    with pytest.raises(ConfigError, match="task must be one of transfer_cube, insertion"):
        RunConfig(task="peg")


def test_a_checkpoint_given_relative_or_absolute_is_one_policy_label(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "ckpt").mkdir()
    monkeypatch.chdir(tmp_path)
    labels = {node_parameters(RunConfig(policy=policy, bag_dir=tmp_path))["safety_monitor_node"]["policy_name"]
              for policy in ("ckpt", "./ckpt", str(tmp_path / "ckpt"))}
    assert labels == {str((tmp_path / "ckpt").resolve())}


def test_the_sim_gets_the_runs_realtime_priority_and_a_bad_one_is_refused() -> None:
    assert node_parameters(RunConfig(mode="realtime", realtime_priority=20))["sim_bridge_node"]["realtime_priority"] == 20
    assert run_config_from_launch({"realtime_priority": "0"}).realtime_priority == 0
    with pytest.raises(ConfigError, match="realtime_priority must be a SCHED_FIFO priority 1..99 or 0"):
        RunConfig(realtime_priority=100)


def test_in_real_time_the_policy_noise_and_monitor_run_nicer_than_the_sim_and_a_bad_nice_is_refused(
    tmp_path: Path,
) -> None:
    realtime = node_parameters(RunConfig(mode="realtime", background_nice=12, bag_dir=tmp_path))
    assert [realtime[node].get("nice") for node in ("acorn_policy_node", "noise_injector_node", "safety_monitor_node")] == [12] * 3
    assert "nice" not in realtime["sim_bridge_node"]
    default = node_parameters(RunConfig(mode="realtime", bag_dir=tmp_path))  # background_nice 0: as before it existed
    assert not [node for node, values in default.items() if "nice" in values]
    lockstep = node_parameters(RunConfig(bag_dir=tmp_path))  # every node waits on the others: no one to favour
    assert not [node for node, values in lockstep.items() if "nice" in values]
    assert run_config_from_launch({"background_nice": "0"}).background_nice == 0
    with pytest.raises(ConfigError, match="background_nice must be a nice value 0..19"):
        RunConfig(background_nice=20)


def test_in_real_time_the_policy_noise_and_monitor_may_run_under_sched_idle_and_a_bad_policy_is_refused(
    tmp_path: Path,
) -> None:
    realtime = node_parameters(RunConfig(mode="realtime", background_scheduler="idle", bag_dir=tmp_path))
    assert [realtime[node].get("scheduler") for node in ("acorn_policy_node", "noise_injector_node", "safety_monitor_node")] == ["idle"] * 3
    assert "scheduler" not in realtime["sim_bridge_node"]  # its background_scheduler: the next test
    for config in (RunConfig(mode="realtime", bag_dir=tmp_path), RunConfig(background_scheduler="idle", bag_dir=tmp_path)):
        assert not [node for node, values in node_parameters(config).items() if "scheduler" in values]  # default; lockstep
    assert run_config_from_launch({"mode": "realtime", "background_scheduler": "idle"}).background_scheduler == "idle"
    with pytest.raises(ConfigError, match="background_scheduler must be one of normal, idle, got 'fifo'"):
        RunConfig(background_scheduler="fifo")  # type: ignore[arg-type]


def test_in_real_time_the_sim_gets_its_time_slice_and_the_other_nodes_scheduler_for_its_own_work_that_waits(
    tmp_path: Path,
) -> None:
    config = run_config_from_launch({"mode": "realtime", "render": "process", "background_scheduler": "idle",
                                     "time_slice_ms": "10", "bag_dir": str(tmp_path)})
    sim = node_parameters(config)["sim_bridge_node"]
    assert (sim["time_slice_ms"], sim["background_scheduler"]) == (10.0, "idle")
    for quiet in (RunConfig(mode="realtime", bag_dir=tmp_path), RunConfig(time_slice_ms=10, bag_dir=tmp_path),
                  RunConfig(background_scheduler="idle", bag_dir=tmp_path)):  # defaults; lockstep
        assert not {"time_slice_ms", "background_scheduler"} & set(node_parameters(quiet)["sim_bridge_node"])
    for bad in (0.05, 101, True):
        with pytest.raises(ConfigError, match=r"time_slice_ms must be 0.1..100 ms or 0 \(the kernel's own\)"):
            RunConfig(time_slice_ms=bad)
    with pytest.raises(ConfigError, match="time_slice_ms:='long' is not a number"):
        run_config_from_launch({"time_slice_ms": "long"})
    with pytest.raises(ConfigError, match="sessions must be one of per-node, shared, got 'one'"):
        RunConfig(sessions="one")  # type: ignore[arg-type]


def test_in_real_time_the_policy_gets_the_runs_replanning_margin_and_a_bad_one_is_refused(tmp_path: Path) -> None:
    config = run_config_from_launch({"mode": "realtime", "margin_steps": "5", "bag_dir": str(tmp_path)})
    assert node_parameters(config)["acorn_policy_node"]["margin_steps"] == 5
    for quiet in (RunConfig(mode="realtime", bag_dir=tmp_path), RunConfig(margin_steps=5, bag_dir=tmp_path)):
        assert "margin_steps" not in node_parameters(quiet)["acorn_policy_node"]  # the node's default; lockstep
    for bad in (-1, 1001, True, 2.5):
        with pytest.raises(ConfigError, match="margin_steps must be a number of steps 0..1000"):
            RunConfig(margin_steps=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("render", ["thread", "process"])
def test_where_the_sim_renders_reaches_it_in_real_time_and_off_the_tick_is_refused_in_lockstep(
    tmp_path: Path, render: str
) -> None:
    config = run_config_from_launch({"mode": "realtime", "render": render, "bag_dir": str(tmp_path)})
    assert node_parameters(config)["sim_bridge_node"]["render"] == render
    assert node_parameters(RunConfig(mode="realtime", bag_dir=tmp_path))["sim_bridge_node"]["render"] == "tick"
    with pytest.raises(ConfigError, match=f"render {render} is for mode realtime"):
        RunConfig(render=render)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="render must be one of tick, thread, process; got 'yes'"):
        run_config_from_launch({"mode": "realtime", "render": "yes"})


def test_a_node_can_be_started_through_its_entry_point_as_a_module_and_a_wrong_name_is_refused() -> None:
    from acorn_ros.launcher.nodes import node_executable

    assert Path(node_executable("sim_bridge_node")[-1]).name == "sim_bridge_node"
    refused = subprocess.run([sys.executable, "-m", "acorn_ros.entry", "sim_node"], capture_output=True, text=True,
                             timeout=60, check=False)
    assert refused.returncode == 1 and "NODE is one of sim_bridge_node" in refused.stderr and "'sim_node'" in refused.stderr


def test_launch_arguments_left_out_give_acorn_runs_defaults() -> None:
    assert run_config_from_launch({}) == RunConfig()


def test_launch_arguments_as_text_give_the_run_config_acorn_run_would_build(tmp_path: Path) -> None:
    references = SHIPPED_ACT.parent / "references.safetensors"  # RunConfig reads its task
    config = run_config_from_launch({
        "policy": str(SHIPPED_ACT), "noise": "heavy", "seed": "7", "image_height": "48", "image_width": "64",
        "max_steps": "20", "record": "false", "bag_dir": str(tmp_path), "references": str(references),
        "image_period": "", "cpu_threads": "1",
    })
    assert config == RunConfig(policy=str(SHIPPED_ACT), noise="heavy", seed=7, image_size=(48, 64), max_steps=20,
                               record=False, bag_dir=tmp_path, references=references, cpu_threads=1)
    assert node_parameters(config)["sim_bridge_node"]["image_period"] == 50  # automatic, as acorn run


@pytest.mark.parametrize(("values", "message"), [
    ({"noise": "loud"}, "unknown noise preset 'loud'"),
    ({"seed": "one"}, "seed:='one' is not an integer"),
    ({"record": "yes"}, "record:='yes' must be true or false"),
    ({"references": "/no/such/file"}, "references file /no/such/file does not exist"),
    ({"presett": "heavy"}, "unknown launch argument(s) presett"),
])
def test_a_bad_launch_argument_is_refused_naming_it(values: dict[str, str], message: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(message)):
        run_config_from_launch(values)


def test_every_node_has_a_package_default_parameters_file() -> None:
    for node in RunConfig().nodes:
        assert (package_config_dir() / f"{node}.yaml").is_file(), node


def test_two_leases_get_different_domains() -> None:
    with lease_domain() as first, lease_domain() as second:
        assert first.domain_id != second.domain_id


def test_a_domain_whose_discovery_port_is_bound_is_not_leased() -> None:
    with lease_domain() as probe_lease:
        busy = probe_lease.domain_id
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        squatter.bind(("127.0.0.1", discovery_port(busy)))
        with pytest.raises(ConfigError, match=f"ROS domain {busy} is in use"):
            lease_domain(busy)


def test_a_domain_id_outside_0_to_232_is_refused_by_the_configuration() -> None:
    with pytest.raises(ConfigError, match=r"ROS domain id must be in 0\.\.232, got 500; leave --domain-id out"):
        RunConfig(domain_id=500)


def test_acorn_run_refuses_a_bad_domain_id_before_printing_anything() -> None:
    done = subprocess.run([sys.executable, "-m", "acorn.cli", "run", "--policy", "expert", "--domain-id", "500"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stdout == ""
    assert "ROS domain id must be in 0..232, got 500" in done.stderr


def test_a_checkpoint_missing_a_config_field_is_refused_before_any_node_starts(tmp_path: Path) -> None:
    folder = tmp_path / "ckpt"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"format": "acorn-act", "version": 2, "config": {"chunk_size": 8}}))
    logs = tmp_path / "logs"
    with pytest.raises(CheckpointError, match=r"ACTConfig fields missing: \[.*'dim_model'"):
        run(RunConfig(policy=str(folder)), log_dir=logs)
    assert not logs.exists()  # no node was started (they would have written logs there)


def test_a_checkpoint_without_its_weights_is_refused(tmp_path: Path) -> None:
    from acorn.policy.config_files import check_checkpoint

    folder = tmp_path / "ckpt"
    folder.mkdir()
    (folder / "config.json").write_text((SHIPPED_ACT / "config.json").read_text())
    with pytest.raises(CheckpointError, match=r"lacks model\.safetensors, stats\.safetensors; give a complete"):
        check_checkpoint(folder)


def test_summary_marks_invalid_episodes_and_scores_only_valid_ones() -> None:
    outcomes = [
        EpisodeOutcome(index=0, seed=0, valid=True, success=True, max_reward=4, steps=200, reason="success", wall_time_s=4.0),
        EpisodeOutcome(index=1, seed=1, reason="node acorn_policy_node died"),
    ]
    table = summary_table(outcomes, planned=3)
    assert "INVALID" in table
    assert "success 1/1 valid episodes (2 of 3 not scored)" in table
    # the table numbers episodes as the progress lines do ("episode 1/3 seed 0: ...")
    assert [line.split()[0] for line in table.splitlines()[1:3]] == ["1/3", "2/3"]


def test_summary_shows_the_steps_each_bag_holds_and_flags_lost_messages() -> None:
    outcomes = [
        EpisodeOutcome(index=0, seed=0, valid=True, success=True, max_reward=4, steps=200, reason="success",
                       wall_time_s=4.0, bag_steps=200, lost_messages="/acorn/camera/top/image_raw 190/201"),
        EpisodeOutcome(index=1, seed=1, reason="node acorn_policy_node died", bag_steps=25),
    ]
    rows = summary_table(outcomes, planned=2).splitlines()
    assert rows[0].split()[5:7] == ["in", "bag"]
    assert rows[1].split()[5] == "200" and rows[1].endswith("; LOST /acorn/camera/top/image_raw 190/201")
    assert rows[2].split()[4:6] == ["0", "25"]
    assert rows[-1].startswith("LOST messages: 1 episode bag(s)")


# -- whole runs ------------------------------------------------------------------------------


def _default_sigint() -> None:
    # A test run started in the background (`cmd &`, nohup) has SIGINT ignored, and every child
    # inherits that: acorn run would never see the Ctrl-C a test sends it.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def acorn_run(args: list[str], log_dir: Path, **popen: object) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "acorn.cli", "run", *args, "--log-dir", str(log_dir)]
    popen.setdefault("preexec_fn", _default_sigint)
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)  # type: ignore[call-overload]


def bag_steps(episode_bags: list[Path], namespace: str = "/acorn") -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The observed joint states and the executed commands of episode bags, one per stamp."""
    from acorn import topics
    from acorn.bag.messages import time_ns_of, values_of
    from acorn.bag.reader import BagReader

    def by_stamp(messages: list) -> list[np.ndarray]:
        unique = {time_ns_of(m.header.stamp): np.asarray(m.position) for m in messages}  # re-sends collapse
        return [unique[stamp] for stamp in sorted(unique)]

    states: list[np.ndarray] = []
    commands: list[np.ndarray] = []
    for bag in episode_bags:
        reader = BagReader(bag)
        read = lambda topic, r=reader: [m.message for m in r.messages([topics.in_namespace(topic, namespace)])]  # noqa: E731
        # The policy also answers each episode's final observation; the sim ignores that command.
        final = {time_ns_of(m.header.stamp) for m in read(topics.SIM_STEP) if values_of(m)["done"] == "true"}
        states += by_stamp(read(topics.JOINT_STATES))
        commands += by_stamp([m for m in read(topics.COMMAND) if time_ns_of(m.header.stamp) not in final])
    return states, commands


def in_process_steps(policy: str, noise: str, seeds: tuple[int, ...]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The same episodes run by the in-process loop: observed joint states and noised commands."""
    from acorn.noise import NoiseSpec, perturb
    from acorn.policy.checkpoint import load_policy
    from acorn.policy.rollout import run_episode
    from acorn.sim import AlohaSim, SimConfig

    sim = AlohaSim(SimConfig(image_height=96, image_width=128))
    loaded = load_policy(policy)
    states: list[np.ndarray] = []
    commands: list[np.ndarray] = []
    spec = NoiseSpec.from_text(noise)
    for seed in seeds:
        result = run_episode(sim, loaded, spec, seed)
        replay = AlohaSim(SimConfig(render_images=False))
        states.append(replay.reset(seed).qpos)
        for record in result.steps:
            # COMMAND carries the noised action; the sim executes it (or holds, as the loop does).
            commands.append(perturb(record.action, spec, seed=seed, step=record.step)[0])
            states.append(replay.step(record.command).observation.qpos)
    sim.close()
    return states, commands


def wait_for_file_text(path: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors="replace"):
            return
        time.sleep(0.1)
    raise AssertionError(f"{text!r} never appeared in {path}")


def node_pids(log_dir: Path) -> dict[str, int]:
    return {name: info["pid"] for name, info in json.loads((log_dir / "processes.json").read_text())["nodes"].items()}


def assert_no_process_left(pids: dict[str, int]) -> None:
    alive = []
    for name, pid in pids.items():
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        alive.append(f"{name} ({pid})")
    assert not alive, f"left running: {', '.join(alive)}"


@pytest.mark.slow
@pytest.mark.ros
def test_two_lockstep_expert_episodes_succeed_through_the_stack(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    process = acorn_run(
        ["--policy", "expert", "--episodes", "2", "--seed", "0", "--no-record", "--summary-json", str(summary), *SMALL],
        tmp_path / "logs",
    )
    out, err = process.communicate(timeout=RUN_TIMEOUT)
    assert process.returncode == 0, out + err
    episodes = json.loads(summary.read_text())["episodes"]
    assert [(e["seed"], e["valid"], e["success"], e["max_reward"]) for e in episodes] == [(0, True, True, 4), (1, True, True, 4)]
    assert "success 2/2 valid episodes" in out
    assert_no_process_left(node_pids(tmp_path / "logs"))


@pytest.mark.slow
@pytest.mark.ros
def test_an_insertion_episode_runs_through_the_stack_and_its_bag_names_its_task(tmp_path: Path) -> None:
    bags = tmp_path / "bags"
    process = acorn_run(["--task", "insertion", "--policy", "expert", "--episodes", "1", "--seed", "3",
                         "--bag-dir", str(bags), *SMALL], tmp_path / "logs")
    out, err = process.communicate(timeout=RUN_TIMEOUT)
    assert process.returncode == 0, out + err
    assert "success 1/1 valid episodes" in out
    (bag,) = (path.parent for path in bags.glob("*/metadata.yaml"))
    assert yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]["task"] == "insertion"
    scored = subprocess.run([sys.executable, "-m", "acorn.cli", "score", str(bags), "--episodes-csv", str(tmp_path / "e.csv")],
                            capture_output=True, text=True, timeout=120)
    assert scored.returncode == 0, scored.stdout + scored.stderr
    assert "expert @ insertion" in scored.stdout
    refused = subprocess.run([sys.executable, "-m", "acorn.cli", "score", str(bags), "--references",
                              str(SHIPPED_ACT.parent / "references.safetensors")], capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "references are of task transfer_cube" in refused.stderr, refused.stderr


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.parametrize(
    ("policy", "noise", "composed"),
    [("expert", "none", False), ("expert", "p=0.5,sigma=0.15", False), (str(SHIPPED_ACT), "normal", False),
     (str(SHIPPED_ACT), "normal", True)],
    ids=["expert-none", "expert-custom-noise", "act-normal", "act-normal-composed"],
)
def test_lockstep_reproduces_the_in_process_loop_step_for_step(
    tmp_path: Path, ros_domain: int, policy: str, noise: str, composed: bool
) -> None:
    # The ACT case also checks that rendering only the frames the policy replans from (the
    # launcher's automatic image_period, 50 here) changes nothing: the in-process loop renders
    # every step. The steps are read back from the bags: the launcher starts an episode only once
    # the recorder has matched every recorded topic, whereas a probe of the test's own could still
    # be undiscovered by the sim when the first episode starts (it then misses the first steps).
    seeds = (4, 5)
    bags = tmp_path / "bags"
    process = acorn_run(
        ["--policy", policy, "--episodes", "2", "--seed", str(seeds[0]), "--noise", noise, "--bag-dir", str(bags),
         "--domain-id", str(ros_domain), *SMALL, *(["--composed"] if composed else [])],
        tmp_path / "logs",
    )
    out, err = process.communicate(timeout=RUN_TIMEOUT)
    assert process.returncode == 0, out + err
    episode_bags = sorted((path.parent for path in bags.glob("*/metadata.yaml")), key=lambda bag: bag.name[-4:])
    assert [bag.name[-6:] for bag in episode_bags] == ["ep0000", "ep0001"], out
    if composed:  # the loop's three nodes in one process, the monitor in its own
        assert set(node_pids(tmp_path / "logs")) == {"composed_stack", "safety_monitor_node"}
    ros_states, ros_commands = bag_steps(episode_bags)
    expected_states, expected_commands = in_process_steps(policy, noise, seeds)
    assert len(ros_states) == len(expected_states), "a different number of observations"
    np.testing.assert_array_equal(np.array(ros_commands), np.array(expected_commands))
    np.testing.assert_array_equal(np.array(ros_states), np.array(expected_states))


@pytest.mark.slow
@pytest.mark.ros
def test_two_stacks_in_two_namespaces_of_one_domain_run_side_by_side_each_as_alone(tmp_path: Path, ros_domain: int) -> None:
    # Different seeds: a stack that heard the other's sim, policy or commands would not reproduce
    # its own in-process episode (and its bag would hold the other's messages).
    runs = {"r1": 4, "r2": 5}
    processes = {
        namespace: acorn_run(
            ["--policy", "expert", "--seed", str(seed), "--noise", "normal", "--namespace", namespace,
             "--bag-dir", str(tmp_path / namespace), "--domain-id", str(ros_domain), *SMALL],
            tmp_path / f"logs_{namespace}",
        )
        for namespace, seed in runs.items()
    }
    outputs = {namespace: process.communicate(timeout=RUN_TIMEOUT) for namespace, process in processes.items()}
    for namespace, process in processes.items():
        assert process.returncode == 0, "".join(outputs[namespace])
    for namespace, seed in runs.items():
        (metadata,) = (tmp_path / namespace).glob("*/metadata.yaml")
        recorded = re.findall(r"name: (/\S+)", metadata.read_text())
        assert recorded and all(name.startswith(f"/{namespace}/") for name in recorded), recorded
        states, commands = bag_steps([metadata.parent], namespace=namespace)
        expected_states, expected_commands = in_process_steps("expert", "normal", (seed,))
        assert len(states) == len(expected_states), f"{namespace}: a different number of observations"
        np.testing.assert_array_equal(np.array(commands), np.array(expected_commands))
        np.testing.assert_array_equal(np.array(states), np.array(expected_states))
        scored = subprocess.run([sys.executable, "-m", "acorn.cli", "score", str(tmp_path / namespace)],
                                capture_output=True, text=True, timeout=120, check=False)
        assert scored.returncode == 0, scored.stdout + scored.stderr


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_a_signal_stops_every_node_cleanly_and_leaves_no_process(tmp_path: Path, signum: int) -> None:
    logs = tmp_path / "logs"
    process = acorn_run(
        ["--policy", "expert", "--episodes", "5", "--bag-dir", str(tmp_path / "bags"), *SMALL], logs
    )
    wait_for_file_text(logs / "sim_bridge_node.log", "episode 0 started", 90)
    time.sleep(1.0)
    pids = node_pids(logs)
    process.send_signal(signum)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, out + err
    assert "interrupted; every node was stopped" in err
    assert_no_process_left(pids)
    for name in pids:
        assert "Traceback" not in (logs / f"{name}.log").read_text(), name
    bags = list((tmp_path / "bags").glob("*/metadata.yaml"))
    assert bags, "the monitor did not finalise the open bag"


@pytest.mark.slow
@pytest.mark.ros
def test_a_loop_that_stops_stepping_makes_the_episode_invalid_though_the_sim_still_re_sends(tmp_path: Path) -> None:
    # A frozen policy node: the sim keeps re-sending its waiting observation (the same step), which
    # is not progress, so after stall_timeout_s the episode is reported invalid, never scored.
    from acorn.launcher.config import POLICY_NODE
    from acorn_ros.launcher.stack import Stack

    config = RunConfig(policy="expert", image_size=(96, 128), record=False, stall_timeout_s=3.0)
    frozen: list[float] = []
    with Stack(config, log_dir=tmp_path / "logs") as stack:
        policy = stack.processes[POLICY_NODE]

        def freeze_after_ten_steps(step: int) -> None:
            if step >= 10 and not frozen:
                policy.signal_group(signal.SIGSTOP)
                frozen.append(time.monotonic())
            elif frozen and time.monotonic() - frozen[0] > 30.0:
                raise AssertionError("30 s after the policy froze the launcher still sees progress (re-sends?)")

        try:
            outcome = stack.run_episode(0, on_progress=freeze_after_ten_steps)
        finally:
            policy.signal_group(signal.SIGCONT)
    assert frozen, "the episode ended before the policy could be frozen"
    assert not outcome.valid and outcome.reason == "stalled: no sim step for 3 s"


@pytest.mark.slow
@pytest.mark.ros
def test_a_killed_node_makes_the_launcher_fail_loudly_and_the_episode_invalid(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    summary = tmp_path / "summary.json"
    process = acorn_run(
        ["--policy", "expert", "--episodes", "3", "--no-record", "--summary-json", str(summary), *SMALL], logs
    )
    wait_for_file_text(logs / "sim_bridge_node.log", "episode 0 started", 90)
    pids = node_pids(logs)
    os.kill(pids["acorn_policy_node"], signal.SIGKILL)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 1, out + err
    assert "node acorn_policy_node exited with code -9" in err
    episodes = json.loads(summary.read_text())["episodes"]
    assert episodes[-1]["valid"] is False and "acorn_policy_node died" in episodes[-1]["reason"]
    assert "INVALID" in out
    assert_no_process_left(pids)


@pytest.mark.slow
@pytest.mark.ros
def test_a_clean_recorded_run_reports_the_bag_steps_loses_nothing_and_removes_its_temporary_logs(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    command = [sys.executable, "-m", "acorn.cli", "run", "--policy", "expert", "--episodes", "1", "--bag-dir",
               str(tmp_path / "bags"), "--summary-json", str(summary), *SMALL]
    done = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT,
                          env={**os.environ, "TMPDIR": str(tmp_path)})
    assert done.returncode == 0, done.stdout + done.stderr
    episode = json.loads(summary.read_text())["episodes"][0]
    assert episode["valid"] and episode["bag_steps"] == episode["steps"] > 0
    assert episode["lost_messages"] == ""
    assert f"{episode['steps']} steps ({episode['steps']} in its bag)" in done.stdout
    assert not list(tmp_path.glob("acorn-run-*")), "the temporary log folder was left behind"


@pytest.mark.slow
@pytest.mark.ros
def test_a_full_disk_makes_the_episode_invalid_and_the_run_fail(tmp_path: Path, small_disk) -> None:
    if not small_disk.real:
        pytest.skip("the nodes are separate processes: a full disk needs a real tmpfs (run as root)")
    summary = tmp_path / "summary.json"
    process = acorn_run(["--policy", "expert", "--episodes", "2", "--bag-dir", str(small_disk.path),
                         "--summary-json", str(summary), *SMALL], tmp_path / "logs")
    out, err = process.communicate(timeout=RUN_TIMEOUT)
    assert process.returncode == 1, out + err
    assert "success 2/2" not in out
    invalid = [e for e in json.loads(summary.read_text())["episodes"] if not e["valid"]]
    assert len(invalid) == 1 and invalid[0]["reason"].startswith("recording failed: ")
    assert "MiB free" in invalid[0]["reason"] or "No space left on device" in invalid[0]["reason"]


@pytest.mark.slow
@pytest.mark.ros
def test_a_killed_episode_reports_the_steps_its_bag_holds(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    summary = tmp_path / "summary.json"
    process = acorn_run(["--policy", "expert", "--episodes", "1", "--bag-dir", str(tmp_path / "bags"),
                         "--summary-json", str(summary), *SMALL], logs)
    wait_for_file_text(logs / "sim_bridge_node.log", "episode 0 started", 90)
    time.sleep(1.5)
    os.kill(node_pids(logs)["acorn_policy_node"], signal.SIGKILL)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 1, out + err
    episode = json.loads(summary.read_text())["episodes"][-1]
    assert episode["valid"] is False and episode["bag_steps"] > 0
    assert episode["seed"] == 0 and episode["episode_id"] == 0


@pytest.mark.slow
@pytest.mark.ros
def test_an_episode_cut_by_an_outside_reset_is_invalid_and_the_next_runs_its_own_seed(tmp_path: Path,
                                                                                      ros_domain: int) -> None:
    """Issue 30, defect 2: a /acorn/sim/reset call from another node ended the episode as a valid
    "fail (reset)" and the next episode ran another seed, unflagged; the cut bag was scored. Now
    the cut episode is invalid and, since the launcher names each episode's seed in its reset
    request (acorn_interfaces/srv/Reset), the next one runs its own seed."""
    import rclpy
    from acorn_interfaces.srv import Reset
    from rclpy.context import Context

    from acorn_ros.launcher.stack import Stack

    config = RunConfig(policy="expert", image_size=(96, 128), seed=20, episodes=2, domain_id=ros_domain,
                       bag_dir=tmp_path / "bags")
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain)
    outsider = rclpy.create_node("outsider", context=context)
    client = outsider.create_client(Reset, "/acorn/sim/reset")
    calls: list[object] = []
    try:
        with Stack(config, log_dir=tmp_path / "logs") as stack:
            def reset_from_outside(step: int) -> None:
                if step >= 10 and not calls:
                    assert client.wait_for_service(timeout_sec=10.0)
                    calls.append(client.call_async(Reset.Request()))
                    executor = rclpy.executors.SingleThreadedExecutor(context=context)
                    executor.add_node(outsider)
                    executor.spin_until_future_complete(calls[0], timeout_sec=10.0)  # type: ignore[arg-type]

            first = stack.run_episode(0, on_progress=reset_from_outside)
            second = stack.run_episode(1)
    finally:
        outsider.destroy_node()
        rclpy.shutdown(context=context)
    assert calls, "the episode ended before the outside reset"
    assert not first.valid and "cut short by a reset this launcher did not make" in first.reason
    assert second.valid and second.seed == 21, second.reason
    scored = subprocess.run([sys.executable, "-m", "acorn.cli", "score", str(tmp_path / "bags")],
                            capture_output=True, text=True, timeout=120, check=False)
    assert "cut short by a reset" in scored.stderr  # the cut bags are not scored


@pytest.mark.slow
@pytest.mark.ros
def test_a_run_refuses_a_domain_where_another_stack_already_runs_in_its_namespace(tmp_path: Path,
                                                                                   ros_domain: int) -> None:
    from acorn.launcher.outcome import StackError
    from acorn_ros.launcher.stack import Stack

    config = RunConfig(policy="expert", image_size=(96, 128), record=False, domain_id=ros_domain)
    with Stack(config, log_dir=tmp_path / "first"):
        second = acorn_run(["--policy", "expert", "--domain-id", str(ros_domain), "--no-record", *SMALL],
                           tmp_path / "second")
        _, err = second.communicate(timeout=RUN_TIMEOUT)
        with pytest.raises(StackError, match="already has a stack"):  # the launcher's own check, in process
            with Stack(config, log_dir=tmp_path / "third"):
                pass
    assert second.returncode != 0
    assert f"ROS domain {ros_domain} already has a stack in namespace /acorn" in err
    assert not list((tmp_path / "second").rglob("*_node.log"))  # refused before any node started


@pytest.mark.slow
@pytest.mark.ros
def test_a_frozen_policy_below_the_stall_timeout_is_reported_with_its_episode(tmp_path: Path) -> None:
    """Issue 30: a 15 s freeze of the policy in lockstep passed silently (the results are the
    same, lockstep waits; but nothing said it happened)."""
    from acorn.launcher.config import POLICY_NODE
    from acorn.launcher.outcome import PAUSE_NOTE_S
    from acorn_ros.launcher.run import summary_table
    from acorn_ros.launcher.stack import Stack

    config = RunConfig(policy="expert", image_size=(96, 128), record=False, stall_timeout_s=30.0)
    frozen: list[float] = []
    with Stack(config, log_dir=tmp_path / "logs") as stack:
        policy = stack.processes[POLICY_NODE]

        def freeze_once(step: int) -> None:
            if step >= 10 and not frozen:
                policy.signal_group(signal.SIGSTOP)
                frozen.append(time.monotonic())
            elif len(frozen) == 1 and time.monotonic() - frozen[0] > PAUSE_NOTE_S + 1.5:
                policy.signal_group(signal.SIGCONT)
                frozen.append(time.monotonic())

        try:
            outcome = stack.run_episode(0, on_progress=freeze_once)
        finally:
            policy.signal_group(signal.SIGCONT)
    assert len(frozen) == 2, "the policy was not frozen and thawed during the episode"
    assert outcome.valid and outcome.longest_pause_s >= PAUSE_NOTE_S
    assert re.fullmatch(r"PAUSED \d+\.\d s after step \d+", outcome.pause_note)
    assert outcome.pause_note in summary_table([outcome], 1)


@pytest.mark.slow
@pytest.mark.ros
def test_a_composed_run_leaves_no_rewritten_dds_profile_in_the_temp_folder(tmp_path: Path) -> None:
    """Issue 27: the composed process wrote its Fast DDS profile copy to the temp folder and left it."""
    command = [sys.executable, "-m", "acorn.cli", "run", "--policy", "expert", "--episodes", "1", "--composed",
               "--bag-dir", str(tmp_path / "bags"), "--max-steps", "40", *SMALL]
    done = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT,
                          env={**os.environ, "TMPDIR": str(tmp_path)})
    assert done.returncode == 0, done.stdout + done.stderr
    assert "40 steps (40 in its bag)" in done.stdout  # composed delivery worked: every message once
    assert not list(tmp_path.rglob("acorn-fastdds-local-*")), "the profile copy was left behind"


def test_a_run_refuses_references_of_another_task_before_any_node_starts() -> None:
    references = SHIPPED_ACT.parent / "references.safetensors"
    assert RunConfig(references=references).references == references  # the shipped ones are the cube's
    with pytest.raises(ConfigError, match="are of task transfer_cube, but this run is insertion"):
        RunConfig(task="insertion", references=references)


def test_a_checkpoint_trained_on_one_task_is_refused_for_the_other(tmp_path: Path) -> None:
    import shutil

    assert RunConfig(policy=str(SHIPPED_ACT)).task == "transfer_cube"  # shipped before tasks were recorded: the cube
    with pytest.raises(ConfigError, match="trained on task transfer_cube, but this run is insertion"):
        RunConfig(policy=str(SHIPPED_ACT), task="insertion")
    copy = shutil.copytree(SHIPPED_ACT, tmp_path / "insertion_act")
    header = json.loads((copy / "config.json").read_text())
    header["metadata"]["task"] = "insertion"
    (copy / "config.json").write_text(json.dumps(header))
    assert RunConfig(policy=str(copy), task="insertion").task == "insertion"
    with pytest.raises(ConfigError, match="give --task insertion"):
        RunConfig(policy=str(copy))
