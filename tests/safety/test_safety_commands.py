"""acorn references and acorn score end to end (synthetic dataset, synthetic bags)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from acorn.cli import main
from acorn.data.synthetic import write_synthetic_dataset
from acorn.safety import TrainingReferences


@pytest.fixture
def references_file(tmp_path: Path) -> Path:
    root = write_synthetic_dataset(tmp_path / "ds", [30, 25])
    out = tmp_path / "refs.safetensors"
    assert main(["references", str(root), "--out", str(out)]) == 0
    return out


@pytest.fixture
def bags(tmp_path: Path) -> list[Path]:
    from acorn.bag.synthetic import make_episode, write_episode_bag

    paths = []
    for index, (policy, noise, success) in enumerate(
            [("act", "normal", True), ("act", "normal", False), ("acorn", "normal", False)]):
        paths.append(write_episode_bag(tmp_path / f"bag{index}", make_episode(steps=20, seed=index, success=success),
                                       metadata={"policy": policy, "noise": noise, "seed": str(index)}))
    return paths


def test_references_command_writes_a_loadable_file(references_file: Path) -> None:
    refs = TrainingReferences.load(references_file)
    assert refs.actions.shape == (55, 14) and refs.band_length == 30


def test_references_command_refuses_a_missing_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["references", str(tmp_path / "none"), "--out", str(tmp_path / "r.safetensors")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_score_prints_the_table_with_policies_side_by_side(
        bags: list[Path], references_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["score", *map(str, bags), "--references", str(references_file)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == ["Metric", "Noise", "act", "acorn"]
    assert any(line.startswith("AM-J ") for line in out.splitlines())


def test_score_json_goes_to_stdout(bags: list[Path], references_file: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["score", *map(str, bags), "--references", str(references_file), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    act = next(g for g in document["groups"] if g["policy"] == "act")
    assert act["episodes"] == 2 and act["failed"] == 1 and act["sr"] == 50.0


def test_score_writes_csv_and_plots(tmp_path: Path, bags: list[Path], references_file: Path) -> None:
    assert main(["score", *map(str, bags), "--references", str(references_file),
                 "--csv", str(tmp_path / "s.csv"), "--plots", str(tmp_path / "plots")]) == 0
    assert (tmp_path / "s.csv").read_text().startswith("policy,noise,metric,value")
    assert len(list((tmp_path / "plots").glob("*.png"))) == 2


def test_score_without_references_scores_rewards_only(bags: list[Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["score", str(bags[1])]) == 0
    captured = capsys.readouterr()
    assert "AM-J, AM-E and TDL are not scored" in captured.err
    assert "—" in captured.out


def test_score_of_a_bag_without_our_topics_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    talker = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "realbags" / "rosbag2" / "talker"
    if not talker.is_dir():
        pytest.skip("shared realbags fixtures not present")
    assert main(["score", str(talker)]) == 1
    err = capsys.readouterr().err
    assert f"warning: skipping {talker}: " in err and "lacks the topics scoring needs" in err
    assert "nothing could be scored" in err


def test_score_scores_every_readable_bag_warns_once_per_skipped_one_and_exits_3(
        tmp_path: Path, bags: list[Path], capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty_bag"
    empty.mkdir()
    (empty / "empty_bag_0.mcap").write_bytes(b"")
    assert main(["score", str(bags[0]), str(bags[1]), str(empty), "--json"]) == 3
    captured = capsys.readouterr()
    act = next(g for g in json.loads(captured.out)["groups"] if g["policy"] == "act")
    assert act["episodes"] == 2
    warnings = [line for line in captured.err.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 1 and warnings[0].startswith(f"warning: skipping {empty}: ")
    assert "is not an MCAP file" in warnings[0]


def test_score_help_documents_the_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["score", "--help"])
    assert "3 scored, but some bags were skipped" in " ".join(capsys.readouterr().out.split())


def test_score_warns_about_an_episode_whose_bag_lost_messages(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from acorn.bag.synthetic import make_episode, write_episode_bag

    bag = write_episode_bag(tmp_path / "lossy", make_episode(steps=20, seed=0, success=True),
                            metadata={"policy": "act", "noise": "normal", "seed": "0",
                                      "sent:/acorn/camera/top/image_raw": "21",
                                      "recorded:/acorn/camera/top/image_raw": "17"})
    assert main(["score", str(bag)]) == 0
    assert "lost messages (recorded/sent): /acorn/camera/top/image_raw 17/21" in capsys.readouterr().err
