"""Resume: finished episodes (complete, readable bags) are kept; everything else is moved aside."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acorn import topics
from acorn.bag import BagWriter, messages
from acorn.bag.episodes import RECORDED_TOPICS
from acorn.bag.synthetic import DT_NS, episode_messages, joint_names, make_episode
from acorn.evaluation.plan import bag_folder
from acorn.evaluation.resume import read_finished, scan_condition
from conftest import cut_bag, write_sweep_bag


def _write_custom_bag(path: Path, seed: int, *, extra_terminal_command: bool, drop_joint_state_at: int | None) -> Path:
    episode = make_episode(steps=20, seed=seed, success=True)
    with BagWriter(path, metadata={"policy": "act", "noise": "normal", "seed": str(seed)}) as bag:
        for name, msgtype in RECORDED_TOPICS.items():
            bag.add_topic(name, msgtype)
        for topic, t, cdr in episode_messages(episode):
            if drop_joint_state_at is not None and topic == topics.JOINT_STATES and t == (
                    episode.start_ns + drop_joint_state_at * DT_NS):
                continue
            bag.write(topic, t, cdr)
        if extra_terminal_command:  # the live stack answers the final (done) observation too
            t = episode.start_ns + episode.steps * DT_NS
            bag.write(topics.COMMAND, t, messages.joint_state(t, joint_names(), episode.commands[-1]))
            bag.write(topics.POLICY_ACTION, t, messages.joint_state(t, joint_names(), episode.policy_actions[-1]))
    return path


def test_complete_bags_are_finished_and_not_read_as_pending(tmp_path: Path) -> None:
    for seed in (0, 1, 2):
        write_sweep_bag(tmp_path, "act", "normal", seed, episode_id=seed)
    state = scan_condition(tmp_path, "act", "normal", [0, 1, 2, 3])
    assert sorted(state.done) == [0, 1, 2]
    assert state.pending([0, 1, 2, 3]) == [3]
    assert state.moved == []
    assert all(r.policy == "act" and r.noise == "normal" and r.complete for r in state.done.values())


def test_a_half_written_bag_is_moved_aside_and_its_episode_redone(tmp_path: Path) -> None:
    write_sweep_bag(tmp_path, "act", "normal", 0)
    killed = cut_bag(write_sweep_bag(tmp_path, "act", "normal", 1, episode_id=1))
    state = scan_condition(tmp_path, "act", "normal", [0, 1])
    assert state.pending([0, 1]) == [1]
    (moved,) = state.moved
    assert moved.source == killed and not killed.exists()
    assert moved.target.is_dir() and "aside" in moved.target.parts
    assert "incomplete" in moved.reason and "not closed" in moved.reason
    assert Path(f"{moved.target}.why.txt").read_text().strip() == moved.reason


def test_an_unreadable_bag_is_moved_aside(tmp_path: Path) -> None:
    folder = bag_folder(tmp_path, "act", "normal")
    junk = folder / "act_normal_seed4_ep0000"
    junk.mkdir(parents=True)
    (junk / "junk_0.mcap").write_bytes(b"not an mcap file")
    state = scan_condition(tmp_path, "act", "normal", [4])
    assert state.pending([4]) == [4]
    assert state.moved[0].reason.startswith("unreadable")


def test_a_second_bag_of_a_finished_seed_is_moved_aside(tmp_path: Path) -> None:
    write_sweep_bag(tmp_path, "act", "normal", 5, episode_id=0)
    write_sweep_bag(tmp_path, "act", "normal", 5, episode_id=3)
    state = scan_condition(tmp_path, "act", "normal", [5])
    assert list(state.done) == [5] and len(state.moved) == 1
    assert "second bag" in state.moved[0].reason


def test_bags_of_seeds_outside_the_plan_are_left_alone(tmp_path: Path) -> None:
    other = write_sweep_bag(tmp_path, "act", "normal", 9)
    state = scan_condition(tmp_path, "act", "normal", [0])
    assert state.done == {} and state.moved == [] and other.exists()


def test_seed_10_is_not_mistaken_for_seed_1(tmp_path: Path) -> None:
    write_sweep_bag(tmp_path, "act", "normal", 10)
    assert scan_condition(tmp_path, "act", "normal", [1]).done == {}


def test_a_command_answering_the_terminal_observation_does_not_make_a_bag_incomplete(tmp_path: Path) -> None:
    bag = _write_custom_bag(tmp_path / "act_normal_seed3_ep0000", 3, extra_terminal_command=True,
                            drop_joint_state_at=None)
    record, why = read_finished(bag, label="act", noise="normal", seed=3)
    assert why == "" and record is not None and record.complete
    assert record.length == 20 and record.info["terminal_command_ignored"]
    np.testing.assert_array_equal(record.commands, make_episode(steps=20, seed=3, success=True).commands)


def test_a_broken_step_inside_the_episode_still_makes_it_incomplete(tmp_path: Path) -> None:
    bag = _write_custom_bag(tmp_path / "act_normal_seed3_ep0000", 3, extra_terminal_command=True,
                            drop_joint_state_at=5)
    record, why = read_finished(bag, label="act", noise="normal", seed=3)
    assert record is None and "broken steps" in why


def test_the_launchers_stamp_only_check_judges_every_bag_as_the_full_read_does(tmp_path: Path) -> None:
    from acorn.bag.episodes import check_whole_episode, read_episode_records, why_unfinished

    bags = {
        "whole": (_write_custom_bag(tmp_path / "a", 3, extra_terminal_command=False, drop_joint_state_at=None), 3),
        "terminal command": (_write_custom_bag(tmp_path / "b", 3, extra_terminal_command=True, drop_joint_state_at=None), 3),
        "broken step": (_write_custom_bag(tmp_path / "c", 3, extra_terminal_command=False, drop_joint_state_at=5), 3),
        "other seed": (_write_custom_bag(tmp_path / "d", 3, extra_terminal_command=False, drop_joint_state_at=None), 4),
        "cut": (cut_bag(write_sweep_bag(tmp_path / "e", "act", "normal", 1, episode_id=1)), 1),
    }
    verdicts = {}
    for case, (bag, seed) in bags.items():
        records = read_episode_records(bag)
        steps, metadata, why = check_whole_episode(bag, seed)
        assert (steps, why) == (sum(record.length for record in records), why_unfinished(records, seed)), case
        assert metadata == records[0].info["metadata"], case
        verdicts[case] = why
    assert verdicts["whole"] == verdicts["terminal command"] == ""
    assert "broken steps" in verdicts["broken step"] and "seed 3" in verdicts["other seed"]
    assert "not closed" in verdicts["cut"]
