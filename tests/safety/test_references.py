"""TrainingReferences: band construction, step alignment, file round trip and bad files."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from acorn.data import EpisodeDataset
from acorn.data.synthetic import write_synthetic_dataset
from acorn.errors import ReferencesError
from acorn.safety import TrainingReferences


def test_band_is_mean_plus_minus_z_std_with_shorter_episodes_held() -> None:
    short = np.zeros((2, 14))
    long = np.ones((4, 14)) * np.array([[0.0], [1.0], [2.0], [3.0]])
    refs = TrainingReferences.from_episodes([short, long], [np.zeros((2, 6)), np.zeros((4, 6))],
                                            z=2.0, min_half_width=0.0)
    # step 3: short held at 0, long = 3 -> mean 1.5, population std 1.5
    np.testing.assert_allclose(refs.band_mean[3], 1.5)
    np.testing.assert_allclose(refs.band_high[3], 1.5 + 2 * 1.5)
    np.testing.assert_allclose(refs.band_low[3], 1.5 - 2 * 1.5)
    assert refs.band_length == 4


def test_band_has_a_minimum_half_width_where_demonstrations_agree() -> None:
    same = np.zeros((3, 14))
    refs = TrainingReferences.from_episodes([same, same], [np.zeros((3, 6))] * 2, min_half_width=0.01)
    np.testing.assert_allclose(refs.band_high - refs.band_low, 0.02)


def test_band_past_the_longest_demonstration_holds_its_last_step(references: TrainingReferences) -> None:
    low, high = references.band_at(10_000)
    np.testing.assert_array_equal(low, references.band_low[-1])
    np.testing.assert_array_equal(high, references.band_high[-1])


def test_save_and_load_round_trip(tmp_path: Path, references: TrainingReferences) -> None:
    path = references.save(tmp_path / "refs.safetensors")
    loaded = TrainingReferences.load(path)
    for name in ("actions", "ee_positions", "band_mean", "band_std", "band_low", "band_high"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(references, name))
    assert loaded.metadata["dataset"] == "synthetic" and loaded.metadata["z"] == 1.96


def test_saved_file_has_the_permissions_the_umask_allows_and_no_staging_file_left(
        tmp_path: Path, references: TrainingReferences) -> None:
    umask = os.umask(0o022)
    try:
        path = references.save(tmp_path / "refs.safetensors")
    finally:
        os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # safetensors' save_file alone makes 0600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["refs.safetensors"]


def test_save_refuses_to_overwrite(tmp_path: Path, references: TrainingReferences) -> None:
    path = references.save(tmp_path / "refs.safetensors")
    with pytest.raises(ReferencesError, match="exists already"):
        references.save(path)


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ReferencesError, match="does not exist"):
        TrainingReferences.load(tmp_path / "none.safetensors")


def test_corrupt_file_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.safetensors"
    path.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00garbage")
    with pytest.raises(ReferencesError, match="bad.safetensors is corrupt"):
        TrainingReferences.load(path)


def test_foreign_safetensors_file_is_refused(tmp_path: Path) -> None:
    from safetensors.numpy import save_file

    path = tmp_path / "weights.safetensors"
    save_file({"w": np.zeros(3)}, str(path))
    with pytest.raises(ReferencesError, match=r"not an acorn references file: it has no 'acorn' metadata header "
                       r"\(expected format 'acorn-references'\) and holds w \(3,\)"):
        TrainingReferences.load(path)


def test_references_of_the_wrong_shape_say_which_file_and_what_is_wrong(
        tmp_path: Path, references: TrainingReferences) -> None:
    import json

    from safetensors.numpy import save_file

    from acorn.data.references import _TENSORS

    path = references.save(tmp_path / "refs.safetensors")
    from safetensors import safe_open

    with safe_open(str(path), framework="numpy") as handle:
        header = handle.metadata()
        tensors = {name: handle.get_tensor(name) for name in _TENSORS}
    tensors["actions"] = tensors["actions"][:, :7]  # a 7-joint robot's references
    path.unlink()
    save_file(tensors, str(path), metadata=header)
    assert json.loads(header["acorn"])["format"] == "acorn-references"
    with pytest.raises(ReferencesError, match=r"references file .*refs.safetensors: references need \(N, 14\) "
                       r"actions with N >= 1, got \(\d+, 7\); make it again"):
        TrainingReferences.load(path)


def test_from_dataset_uses_every_action_and_ee_sample(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", [5, 3])
    refs = TrainingReferences.from_dataset(EpisodeDataset.open(root))
    assert refs.actions.shape == (8, 14) and refs.ee_positions.shape == (8, 6)
    assert refs.band_length == 5
    assert refs.metadata["dataset"] == str(root.resolve())
    assert refs.metadata["dataset_episodes"] == [0, 1]
