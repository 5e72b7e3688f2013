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


def test_score_writes_one_row_per_episode_whose_means_are_the_table(
        tmp_path: Path, bags: list[Path], references_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import csv

    assert main(["score", *map(str, bags), "--references", str(references_file), "--json",
                 "--episodes-csv", str(tmp_path / "episodes.csv")]) == 0
    groups = {(g["policy"], g["noise"]): g for g in json.loads(capsys.readouterr().out)["groups"]}
    rows = list(csv.DictReader((tmp_path / "episodes.csv").open()))
    assert [(r["policy"], r["seed"], r["success"]) for r in rows] == [("acorn", "2", "0"), ("act", "0", "1"),
                                                                       ("act", "1", "0")]
    act = [r for r in rows if r["policy"] == "act"]
    assert sum(float(r["reward_sum"]) for r in act) / 2 == pytest.approx(groups[("act", "normal")]["acr"])
    failed = [r for r in act if r["success"] == "0"]
    assert float(failed[0]["am_j"]) == pytest.approx(groups[("act", "normal")]["am_j"])
    assert all(int(r["steps"]) == 20 and r["tdl.high_priority"] != "" for r in rows)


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
                                      "sent:/acorn/clock": "25", "recorded:/acorn/clock": "21"})
    assert main(["score", str(bag)]) == 0
    assert "lost messages (recorded/sent): /acorn/clock 21/25" in capsys.readouterr().err


@pytest.mark.parametrize(("claim", "reason"), [
    ({"recorded:/acorn/sim/step": "30"}, "the recorder wrote 30 messages on /acorn/sim/step, the bag holds 21"),
    ({"end_steps": "30"}, "its metadata claims 30 steps, the bag holds 20"),
])
def test_a_bag_whose_metadata_claims_more_than_it_holds_is_not_scored_and_says_why(
        tmp_path: Path, bags: list[Path], capsys: pytest.CaptureFixture[str], claim: dict[str, str],
        reason: str) -> None:
    from acorn.bag.synthetic import make_episode, write_episode_bag

    bag = write_episode_bag(tmp_path / "claims", make_episode(steps=20, seed=7, success=True),
                            metadata={"policy": "act", "noise": "normal", "seed": "7", **claim})
    assert main(["score", str(bags[0]), str(bag), "--json"]) == 3
    captured = capsys.readouterr()
    [act] = [g for g in json.loads(captured.out)["groups"] if g["policy"] == "act"]
    assert act["episodes"] == 1 and act["invalid"] == 1
    [warning] = [line for line in captured.err.splitlines() if line.startswith("warning: ")]
    assert "is incomplete and not scored" in warning and reason in warning


def test_a_bag_whose_metadata_yaml_lists_more_messages_than_it_holds_is_not_scored(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from acorn.bag.synthetic import make_episode, write_episode_bag

    bag = write_episode_bag(tmp_path / "edited", make_episode(steps=20, seed=7, success=True),
                            metadata={"policy": "act", "noise": "normal", "seed": "7"})
    metadata = bag / "metadata.yaml"
    text = metadata.read_text()
    marker = "name: /acorn/policy/action"
    head, tail = text.split(marker, 1)
    metadata.write_text(head + marker + tail.replace("message_count: 20", "message_count: 26", 1))
    assert main(["score", str(bag)]) == 1
    err = capsys.readouterr().err
    assert "metadata.yaml lists 26 messages on /acorn/policy/action, the bag holds 20" in err


@pytest.mark.parametrize("how", ["the same bag twice", "a copy of a bag"])
def test_score_counts_an_episode_given_twice_once_and_says_which(
        tmp_path: Path, bags: list[Path], capsys: pytest.CaptureFixture[str], how: str) -> None:
    import shutil

    second = bags[1]
    if how == "a copy of a bag":
        second = tmp_path / "copied"
        shutil.copytree(bags[1], second)
    assert main(["score", str(bags[0]), str(bags[1]), str(second), "--json"]) == 3
    captured = capsys.readouterr()
    act = next(g for g in json.loads(captured.out)["groups"] if g["policy"] == "act")
    assert act["episodes"] == 2 and act["failed"] == 1  # not 3 / 2
    [warning] = [line for line in captured.err.splitlines() if line.startswith("warning: ")]
    assert "episode seed 1 (act, normal)" in warning and "counted once" in warning
    assert str(second) in warning and "with the same result" in warning


def test_score_counts_a_second_recording_of_one_episode_once(
        tmp_path: Path, bags: list[Path], capsys: pytest.CaptureFixture[str]) -> None:
    from acorn.bag.synthetic import make_episode, write_episode_bag

    again = write_episode_bag(tmp_path / "again", make_episode(steps=20, seed=1, success=True),
                              metadata={"policy": "act", "noise": "normal", "seed": "1"})
    assert main(["score", str(bags[1]), str(again), "--json"]) == 3
    captured = capsys.readouterr()
    [act] = [g for g in json.loads(captured.out)["groups"] if g["policy"] == "act"]
    assert act["episodes"] == 1
    assert "with a different result (success False vs True" in captured.err
