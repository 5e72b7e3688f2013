"""Damaged weights are refused at load, and a non-finite chunk at inference is an error at once.

A checkpoint records the SHA-256 of its files at save; a file whose bytes changed since is
refused naming it. Whatever the hashes, a NaN/Inf weight is refused naming the tensor. At run
time a chunk holding NaN/Inf raises :class:`InferenceError`, which the policy stage does not
swallow: the episode stops with the reason instead of stalling.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import struct
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from acorn.deploy.policy_stage import PolicyStage, PolicyStageConfig, blank_observation
from acorn.errors import CheckpointError, InferenceError
from acorn.payloads import EpisodeEvent, PolicyStatus, SimStep
from acorn.policy.checkpoint import load_act_policy, load_checkpoint, save_checkpoint
from acorn.policy.modeling_act import ACTPolicy
from acorn.policy.rollout import as_text
from acorn.policy.runtime import ACTRuntime
from acorn.sim.constants import DT_NS

REPO = Path(__file__).resolve().parents[2]
LEROBOT = REPO.parent / "shared" / "fixtures" / "lerobot" / "legacy" / "dev"
SIZE = 64  # the tiny config's image size
START_NS = 10 * DT_NS


@pytest.fixture()
def saved(tmp_path: Path, make_config: Any, stats: Any) -> tuple[ACTPolicy, Path]:
    torch.manual_seed(0)
    policy = ACTPolicy(make_config(), stats)
    return policy, save_checkpoint(policy, tmp_path / "ckpt")


def _header(folder: Path) -> dict[str, Any]:
    return json.loads((folder / "config.json").read_text())  # type: ignore[no-any-return]


def _drop_hashes(folder: Path) -> None:
    """Make ``folder`` a checkpoint as saved before hashes were recorded."""
    header = _header(folder)
    del header["sha256"]
    (folder / "config.json").write_text(json.dumps(header))


def _data_offset(path: Path) -> int:
    """Where a safetensors file's tensor data starts (after its 8-byte length and JSON header)."""
    with path.open("rb") as file:
        return 8 + int(struct.unpack("<Q", file.read(8))[0])


def _set_nan(folder: Path, name: str, count: int) -> None:
    tensors = load_file(str(folder / "model.safetensors"))
    values = tensors[name].clone()
    values.view(-1)[:count] = float("nan")
    tensors[name] = values
    save_file(tensors, str(folder / "model.safetensors"), metadata={"format": "acorn-act"})


# -- the content hash ------------------------------------------------------------------------


def test_a_saved_checkpoint_records_the_sha256_of_its_files(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    recorded = _header(folder)["sha256"]
    for name in ("model.safetensors", "stats.safetensors"):
        assert recorded[name] == hashlib.sha256((folder / name).read_bytes()).hexdigest()


def test_random_bytes_inside_the_weights_are_refused_by_the_hash(saved: tuple[ACTPolicy, Path]) -> None:
    # The case: 4 KB of random bytes in the tensor data; the file still parses and its
    # shapes fit, so only the hash tells.
    _, folder = saved
    path = folder / "model.safetensors"
    data = bytearray(path.read_bytes())
    start = _data_offset(path) + (len(data) - _data_offset(path)) // 2
    data[start:start + 4096] = np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=r"model\.safetensors: its content does not match the SHA-256 hash "
                                              r"recorded .* when the checkpoint was saved \(the file is corrupt or "
                                              r"was modified\); copy the checkpoint again") as caught:
        load_act_policy(folder)
    assert "\n" not in str(caught.value)


def test_changed_statistics_are_refused_by_the_hash(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    stats = load_file(str(folder / "stats.safetensors"))
    stats["action.std"] = stats["action.std"] * 2
    save_file(stats, str(folder / "stats.safetensors"), metadata={"format": "acorn-act"})
    with pytest.raises(CheckpointError, match=r"stats\.safetensors: its content does not match the SHA-256 hash"):
        load_checkpoint(folder)


def test_a_malformed_hash_record_is_refused(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    header = _header(folder)
    header["sha256"] = "abc"
    (folder / "config.json").write_text(json.dumps(header))
    with pytest.raises(CheckpointError, match="'sha256' must map file names to hex digests"):
        load_checkpoint(folder)


def test_a_checkpoint_saved_without_hashes_still_loads(saved: tuple[ACTPolicy, Path], make_batch: Any) -> None:
    policy, folder = saved
    assert "sha256" in _header(folder)
    _drop_hashes(folder)
    batch = make_batch(policy.config)
    loaded = load_checkpoint(folder)
    torch.testing.assert_close(loaded.predict_action_chunk(batch), policy.predict_action_chunk(batch), atol=0, rtol=0)


@pytest.mark.parametrize("name", ["act_compact", "acorn_compact", "acorn_compact_elements",
                                  "act_compact_insertion", "acorn_compact_insertion"])
def test_the_shipped_checkpoints_load(name: str) -> None:
    folder = REPO / "checkpoints" / name
    if not (folder / "config.json").is_file():
        pytest.skip(f"{folder} is not in this checkout")
    assert load_act_policy(folder).config.chunk_size > 0


#: What each shipped ACORN checkpoint's name promises (issue 26): ACT-ACORN is the paper's literal reading.
SHIPPED_READINGS = {"acorn_compact": "steps", "acorn_compact_elements": "elements", "acorn_compact_insertion": "steps"}


@pytest.mark.parametrize("name", sorted(SHIPPED_READINGS))
def test_a_shipped_acorn_checkpoint_holds_the_reading_its_name_says(name: str) -> None:
    folder = REPO / "checkpoints" / name
    if not (folder / "config.json").is_file():
        pytest.skip(f"{folder} is not in this checkout")
    config = json.loads((folder / "config.json").read_text())["config"]
    assert config["objective"] == "acorn" and config["use_contrastive"] is True
    assert config["contrastive_average"] == SHIPPED_READINGS[name]


# -- non-finite values at load -----------------------------------------------------------------


def test_a_nan_weight_without_a_recorded_hash_is_refused_naming_the_tensor(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    _drop_hashes(folder)
    _set_nan(folder, "model.action_head.weight", 3)
    with pytest.raises(CheckpointError, match=r"model\.safetensors: tensor model\.action_head\.weight holds 3 NaN/Inf "
                                              r"values \(of \d+\); .* copy or export it again"):
        load_checkpoint(folder)


def test_a_nan_weight_saved_by_a_diverged_run_is_refused_although_its_hash_matches(
    tmp_path: Path, make_config: Any, stats: Any
) -> None:
    torch.manual_seed(0)
    policy = ACTPolicy(make_config(), stats)
    with torch.no_grad():
        policy.model.action_head.bias[2] = float("inf")
    folder = save_checkpoint(policy, tmp_path / "diverged")
    with pytest.raises(CheckpointError, match=r"tensor model\.action_head\.bias holds 1 NaN/Inf values"):
        load_checkpoint(folder)


def test_huge_but_finite_weights_are_not_refused(saved: tuple[ACTPolicy, Path]) -> None:
    # The fast check sums each tensor; a sum that overflows must not pass for a NaN.
    _, folder = saved
    _drop_hashes(folder)
    tensors = load_file(str(folder / "model.safetensors"))
    tensors["model.action_head.weight"] = torch.full_like(tensors["model.action_head.weight"], 3e38)
    save_file(tensors, str(folder / "model.safetensors"))
    load_checkpoint(folder)


def test_a_nan_weight_of_a_lerobot_checkpoint_is_refused(tmp_path: Path) -> None:
    if not LEROBOT.is_dir():
        pytest.skip(f"the LeRobot fixture {LEROBOT} is not in this checkout")
    folder = shutil.copytree(LEROBOT, tmp_path / "lerobot")
    _set_nan(folder, "model.action_head.weight", 2)
    with pytest.raises(CheckpointError, match=r"tensor model\.action_head\.weight holds 2 NaN/Inf values"):
        load_act_policy(folder)


# -- non-finite chunks at inference ------------------------------------------------------------


def _nan_runtime(make_config: Any, stats: Any, **overrides: Any) -> ACTRuntime:
    """A runtime whose weights turned NaN after load (what the load checks cannot see)."""
    torch.manual_seed(0)
    policy = ACTPolicy(make_config(**overrides), stats)
    with torch.no_grad():
        policy.model.action_head.weight.fill_(float("nan"))
    return ACTRuntime(policy)


def test_the_runtime_refuses_a_non_finite_chunk(make_config: Any, stats: Any) -> None:
    runtime = _nan_runtime(make_config, stats)
    with pytest.raises(InferenceError, match=r"non-finite action chunk \(112 NaN/Inf values of 112\) from a finite "
                                             r"observation; the checkpoint's weights are likely corrupt"):
        runtime.predict_action_chunk(blank_observation(SIZE, SIZE))


def test_the_runtime_blames_a_non_finite_joint_state_rather_than_the_weights(make_config: Any, stats: Any) -> None:
    torch.manual_seed(0)
    runtime = ACTRuntime(ACTPolicy(make_config(), stats))
    observation = blank_observation(SIZE, SIZE)
    observation.qpos[0] = np.nan
    with pytest.raises(InferenceError, match="from an observation whose joint state holds NaN/Inf"):
        runtime.predict_action_chunk(observation)


class _Outputs:
    def __init__(self) -> None:
        self.actions: list[np.ndarray] = []

    def action(self, stamp_ns: int, action: np.ndarray) -> None:
        self.actions.append(action)

    def chunk(self, stamp_ns: int, actions: np.ndarray) -> None:
        pass

    def trajectory(self, stamp_ns: int, actions: np.ndarray) -> None:
        pass

    def status(self, stamp_ns: int, status: PolicyStatus) -> None:
        pass


def _started(policy: object, mode: str) -> tuple[PolicyStage, _Outputs, list[tuple[str, str]]]:
    outputs, lines = _Outputs(), []
    stage = PolicyStage(policy, PolicyStageConfig(mode=mode), outputs, lambda level, text: lines.append((level, text)))
    stage.episode_event(as_text(EpisodeEvent(event="start", episode_id=0, seed=3).values()), START_NS)
    return stage, outputs, lines


def _observe(stage: PolicyStage, step: int) -> None:
    stamp = START_NS + step * DT_NS
    stage.clock(stamp)
    stage.sim_step(as_text(SimStep(episode_id=0, step=step, reward=0, success=False, done=False, image=True).values()), stamp)
    stage.joint_state(stamp, np.zeros(14), np.zeros(14))
    stage.image(stamp, np.zeros((SIZE, SIZE, 3), np.uint8))


def test_the_lockstep_stage_raises_a_non_finite_chunk_instead_of_leaving_the_step_unanswered(
    make_config: Any, stats: Any
) -> None:
    stage, outputs, _ = _started(_nan_runtime(make_config, stats), "lockstep")
    with pytest.raises(InferenceError, match=r"policy inference failed at step 0 of episode 0: policy produced a "
                                             r"non-finite action chunk"):
        _observe(stage, 0)
    assert outputs.actions == [] and stage.counters["failed_inferences"] == 1
    stage.close()


def test_the_realtime_stage_raises_a_non_finite_chunk_of_its_worker(make_config: Any, stats: Any) -> None:
    stage, outputs, _ = _started(_nan_runtime(make_config, stats), "realtime")
    try:
        deadline = time.monotonic() + 10.0
        with pytest.raises(InferenceError, match="non-finite action chunk .* weights are likely corrupt"):
            step = 0
            while time.monotonic() < deadline:  # the worker's error surfaces at the next step after it
                _observe(stage, step)
                step += 1
                time.sleep(0.01)
        assert outputs.actions == []
    finally:
        stage.close()


def test_other_inference_failures_are_still_logged_and_counted(make_config: Any, stats: Any) -> None:
    class Failing(ACTRuntime):
        def predict_action_chunk(self, observation: Any) -> np.ndarray:
            raise RuntimeError("out of memory")

    torch.manual_seed(0)
    stage, _, lines = _started(Failing(ACTPolicy(make_config(), stats)), "lockstep")
    _observe(stage, 0)
    assert stage.counters["failed_inferences"] == 1
    assert any(level == "error" and "out of memory" in text for level, text in lines)
