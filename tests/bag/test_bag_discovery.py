"""Folders holding bags at any depth expand into their bags (acorn score, acorn replay)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from acorn.bag.discovery import find_bags
from acorn.bag.synthetic import make_episode, write_episode_bag
from acorn.cli import main
from acorn.errors import BagError


@pytest.fixture
def eval_out(tmp_path: Path) -> Path:
    """OUT/bags/<policy>/<noise>/<episode> as acorn eval writes it: 2 policies x 1 noise, 3 bags."""
    for policy, seed in (("act", 0), ("act", 1), ("acorn", 0)):
        write_episode_bag(tmp_path / "bags" / policy / "normal" / f"{policy}_normal_seed{seed}_ep{seed:04d}",
                          make_episode(steps=12, seed=seed, success=seed == 0), metadata={"policy": policy, "noise": "normal"})
    return tmp_path


def test_a_folder_of_bags_at_any_depth_expands_into_the_bags_sorted(eval_out: Path) -> None:
    bags = find_bags([eval_out / "bags"])
    assert [b.relative_to(eval_out / "bags").as_posix() for b in bags] == [
        "acorn/normal/acorn_normal_seed0_ep0000", "act/normal/act_normal_seed0_ep0000",
        "act/normal/act_normal_seed1_ep0001"]


def test_a_bag_is_kept_as_given_and_not_searched_inside(eval_out: Path) -> None:
    bag = eval_out / "bags" / "act" / "normal" / "act_normal_seed0_ep0000"
    mcap = next(bag.glob("*.mcap"))
    assert find_bags([bag, mcap]) == [bag, mcap]


def test_a_folder_without_bags_and_a_missing_path_are_refused(tmp_path: Path) -> None:
    (tmp_path / "empty" / "deeper").mkdir(parents=True)
    with pytest.raises(BagError, match="holds no rosbag2 bag at any depth"):
        find_bags([tmp_path / "empty"])
    with pytest.raises(BagError, match="does not exist"):
        find_bags([tmp_path / "nothing"])


def test_score_of_the_eval_bags_folder_scores_every_bag_and_says_how_many(
        eval_out: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["score", str(eval_out / "bags"), "--json"]) == 0
    captured = capsys.readouterr()
    assert f"found 3 bags in {eval_out / 'bags'}" in captured.err
    groups = json.loads(captured.out)["groups"]
    assert sorted(g["policy"] for g in groups) == ["acorn", "act"]
    assert sum(g["episodes"] for g in groups) == 3


def test_replay_refuses_a_folder_of_several_bags_naming_the_count(
        eval_out: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(eval_out / "bags")]) == 2
    assert "holds 3 bags" in capsys.readouterr().err
