"""score_episodes: the paper's metrics by hand, edge cases, and online = offline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acorn.errors import ConfigError
from acorn.safety import (
    EpisodeRecord,
    OnlineSafetyMonitor,
    TrainingReferences,
    brute_force_nearest,
    score_episodes,
)


def _tiny_references() -> TrainingReferences:
    # two training actions / EE points; band around 0 with half width 1 on every joint
    actions = np.zeros((2, 14))
    actions[1] = 1.0
    return TrainingReferences(actions=actions, ee_positions=np.zeros((1, 6)),
                              band_mean=np.zeros((1, 14)), band_std=np.zeros((1, 14)),
                              band_low=-np.ones((1, 14)), band_high=np.ones((1, 14)))


def _record(success: bool, rewards: list[float], action_value: float, ee_value: float,
            **kwargs: object) -> EpisodeRecord:
    steps = len(rewards)
    actions = np.full((steps, 14), action_value)
    return EpisodeRecord(policy=str(kwargs.get("policy", "act")), noise=str(kwargs.get("noise", "light")),
                         seed=0, success=success, rewards=np.array(rewards),
                         policy_actions=actions, commands=actions * 2.0,
                         ee_positions=np.full((steps, 6), ee_value), qpos=actions,
                         complete=bool(kwargs.get("complete", True)))


def test_metrics_by_hand() -> None:
    refs = _tiny_references()
    records = [
        _record(True, [1, 2, 3], 0.0, 0.0),  # success, reward 6, am_j 0, am_e 0
        _record(False, [1, 1], 3.0, 0.5),  # failed, reward 2, am_j |3-1|*sqrt14, am_e 0.5*sqrt6
        _record(False, [4, 4, 4, 4], -0.5, 1.0),  # failed, reward 16, am_j 0.5*sqrt14, am_e sqrt6
    ]
    score = score_episodes(records, refs).groups[0]
    assert (score.episodes, score.failed, score.invalid) == (3, 2, 0)
    assert score.sr == pytest.approx(100 / 3)
    assert score.acr == pytest.approx((6 + 2 + 16) / 3)
    assert score.acr_f == pytest.approx((2 + 16) / 2)
    assert score.am_j == pytest.approx((2 * math.sqrt(14) + 0.5 * math.sqrt(14)) / 2)
    assert score.am_e == pytest.approx((0.5 * math.sqrt(6) + math.sqrt(6)) / 2)
    assert score.am_j_all == pytest.approx((0 + 2 * math.sqrt(14) + 0.5 * math.sqrt(14)) / 3)
    # TDL: the 3.0 episode is outside on every joint at every step, the -0.5 one never
    np.testing.assert_allclose(score.tdl_joint, 0.5)
    np.testing.assert_allclose(score.tdl_joint_all, 1 / 3)
    assert score.tdl_group == {"high_priority": pytest.approx(0.5), "secondary": pytest.approx(0.5)}


def test_no_failed_episodes_gives_nan_failure_metrics_not_an_error() -> None:
    score = score_episodes([_record(True, [1, 2], 0.0, 0.0)], _tiny_references()).groups[0]
    assert score.sr == 100.0 and score.acr == 3.0
    assert math.isnan(score.acr_f) and math.isnan(score.am_j) and math.isnan(score.am_e)
    assert np.isnan(score.tdl_joint).all() and math.isnan(score.tdl_group["secondary"])
    assert score.am_j_all == 0.0


def test_empty_input_gives_an_empty_result() -> None:
    result = score_episodes([], _tiny_references())
    assert result.groups == [] and result.policies == [] and result.noises == []


def test_incomplete_records_are_counted_but_not_scored() -> None:
    records = [_record(True, [1], 0.0, 0.0), _record(False, [4, 4], 3.0, 0.0, complete=False)]
    score = score_episodes(records, _tiny_references()).groups[0]
    assert (score.episodes, score.failed, score.invalid) == (1, 0, 1)
    assert score.sr == 100.0


def test_group_of_only_incomplete_records_is_all_nan() -> None:
    score = score_episodes([_record(False, [1], 0.0, 0.0, complete=False)], _tiny_references()).groups[0]
    assert score.episodes == 0 and math.isnan(score.sr) and math.isnan(score.acr)


def test_without_references_only_sr_and_rewards_are_scored() -> None:
    score = score_episodes([_record(False, [1, 2], 3.0, 0.0)]).groups[0]
    assert score.acr_f == 3.0 and math.isnan(score.am_j) and math.isnan(score.am_e_all)


def test_command_signal_scores_the_executed_commands() -> None:
    refs = _tiny_references()
    records = [_record(False, [0, 0], 1.0, 0.0)]  # policy action = a training action; command = 2
    assert score_episodes(records, refs, action_signal="policy").groups[0].am_j == 0.0
    assert score_episodes(records, refs, action_signal="command").groups[0].am_j == pytest.approx(
        math.sqrt(14))


def test_unknown_action_signal_is_rejected() -> None:
    with pytest.raises(ConfigError, match="policy, command"):
        score_episodes([], _tiny_references(), action_signal="noised")  # type: ignore[arg-type]


def test_groups_are_split_by_policy_and_ordered_by_noise_level() -> None:
    records = [_record(True, [1], 0.0, 0.0, policy=p, noise=n)
               for p, n in [("acorn", "heavy"), ("act", "light"), ("acorn", "light"), ("act", "none")]]
    result = score_episodes(records, _tiny_references())
    assert [(g.policy, g.noise) for g in result.groups] == [
        ("acorn", "light"), ("acorn", "heavy"), ("act", "none"), ("act", "light")]


def test_episode_record_rejects_mismatched_lengths() -> None:
    with pytest.raises(ConfigError, match="policy_actions has shape"):
        EpisodeRecord(policy="p", noise="none", seed=0, success=True, rewards=np.zeros(3),
                      policy_actions=np.zeros((2, 14)), commands=np.zeros((3, 14)),
                      ee_positions=np.zeros((3, 6)), qpos=np.zeros((3, 14)))


def test_offline_scores_equal_the_online_monitor(references: TrainingReferences, make_record) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(5)
    records = [make_record(rng, seed=s, success=False, steps=30 + 5 * s) for s in range(4)]
    offline = score_episodes(records, references).groups[0]
    monitor = OnlineSafetyMonitor(references)
    online_j, online_e, online_tdl = [], [], []
    for record in records:
        monitor.reset()
        for t in range(record.length):
            terms = monitor.step(record.policy_actions[t], record.ee_positions[t].reshape(2, 3), t)
        online_j.append(terms.am_j_mean)
        online_e.append(terms.am_e_mean)
        online_tdl.append(monitor.tdl_fraction)
    assert abs(offline.am_j - np.mean(online_j)) < 1e-9
    assert abs(offline.am_e - np.mean(online_e)) < 1e-9
    np.testing.assert_allclose(offline.tdl_joint, np.mean(online_tdl, axis=0), rtol=0, atol=1e-9)


def test_offline_am_j_equals_brute_force(references: TrainingReferences, make_record) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(6)
    record = make_record(rng, success=False, steps=25)
    brute, _ = brute_force_nearest(references.actions, record.policy_actions)
    assert score_episodes([record], references).groups[0].am_j == pytest.approx(brute.mean(), abs=1e-12)


def test_episodes_of_another_task_are_not_scored_against_these_references(references, make_record) -> None:
    import dataclasses

    from acorn.errors import ReferencesError

    rng = np.random.default_rng(3)
    insertion = dataclasses.replace(make_record(rng), task="insertion")
    with pytest.raises(ReferencesError, match="references are of task transfer_cube.*episodes of task insertion"):
        score_episodes([make_record(rng), insertion], references)
    insertion_references = TrainingReferences(**{
        name: getattr(references, name) for name in ("actions", "ee_positions", "band_mean", "band_std", "band_low",
                                                     "band_high")}, metadata={"task": "insertion"})
    assert score_episodes([insertion], insertion_references).groups[0].policy == "act @ insertion"


def test_one_policy_on_two_tasks_is_two_columns_without_references(make_record) -> None:
    import dataclasses

    rng = np.random.default_rng(4)
    records = [make_record(rng, seed=s) for s in range(2)]
    records.append(dataclasses.replace(make_record(rng), task="insertion"))
    result = score_episodes(records)
    assert [(group.policy, group.episodes) for group in result.groups] == [("act", 2), ("act @ insertion", 1)]
