"""Planning: every policy meets the same seeds, tasks are batches of consecutive seeds."""

from __future__ import annotations

from pathlib import Path

import pytest

from acorn.errors import ConfigError
from acorn.evaluation.plan import (
    PolicyEntry,
    Task,
    check_plan,
    consecutive_runs,
    effective_batch_size,
    plan_tasks,
    sweep_seeds,
)

POLICIES = (PolicyEntry("act", "expert"), PolicyEntry("acorn", "expert"))
NOISES = ("light", "normal", "heavy")


def _all_pending(seeds: tuple[int, ...]) -> dict[tuple[str, str], list[int]]:
    return {(p.label, n): list(seeds) for p in POLICIES for n in NOISES}


def test_every_policy_and_noise_meets_the_same_seeds() -> None:
    seeds = sweep_seeds(7, 100)
    tasks = plan_tasks(POLICIES, NOISES, _all_pending(seeds), batch_size=3)
    per_condition: dict[tuple[str, str], list[int]] = {}
    for task in tasks:
        per_condition.setdefault((task.policy.label, task.noise), []).extend(task.seeds)
    assert set(per_condition) == {(p.label, n) for p in POLICIES for n in NOISES}
    assert all(sorted(s) == list(range(100, 107)) for s in per_condition.values())


def test_tasks_are_batches_of_at_most_batch_size_consecutive_seeds() -> None:
    tasks = plan_tasks(POLICIES, NOISES, _all_pending(sweep_seeds(7, 0)), batch_size=3)
    assert [len(t.seeds) for t in tasks[:6]] == [3] * 6
    assert {t.seeds for t in tasks} == {(0, 1, 2), (3, 4, 5), (6,)}
    assert [t.index for t in tasks] == list(range(len(tasks)))


def test_tasks_are_interleaved_over_conditions() -> None:
    tasks = plan_tasks(POLICIES, NOISES, _all_pending(sweep_seeds(4, 0)), batch_size=2)
    first_round = [(t.policy.label, t.noise) for t in tasks[:6]]
    assert len(set(first_round)) == 6 and all(t.seeds == (0, 1) for t in tasks[:6])


def test_pending_seeds_with_gaps_become_separate_consecutive_batches() -> None:
    pending = {("act", "normal"): [0, 1, 3, 4, 5, 9]}
    tasks = plan_tasks(POLICIES[:1], ("normal",), pending, batch_size=10)
    assert [t.seeds for t in tasks] == [(0, 1), (3, 4, 5), (9,)]


def test_a_condition_without_pending_seeds_gets_no_task() -> None:
    assert plan_tasks(POLICIES, ("normal",), {("act", "normal"): []}, batch_size=5) == []


def test_consecutive_runs_sorts_and_splits_at_gaps() -> None:
    assert consecutive_runs([5, 1, 2, 7, 6]) == [(1, 2), (5, 6, 7)]


def test_a_task_with_non_consecutive_seeds_is_refused() -> None:
    with pytest.raises(ConfigError, match="consecutive"):
        Task(0, POLICIES[0], "normal", (1, 3))


def test_policy_entry_parses_label_and_checkpoint(tmp_path: Path) -> None:
    entry = PolicyEntry.parse(f"act={tmp_path}")
    assert entry == PolicyEntry("act", str(tmp_path.resolve()))
    assert PolicyEntry.parse("expert=expert") == PolicyEntry("expert", "expert")
    assert PolicyEntry.parse("expert") == PolicyEntry("expert", "expert")


@pytest.mark.parametrize(
    ("text", "message"),
    [("act", "LABEL=CHECKPOINT"), ("a/b=expert", "label"), ("act=", "no checkpoint"),
     ("act=/no/such/folder", "does not exist")],
)
def test_malformed_policy_entries_are_refused_with_the_reason(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        PolicyEntry.parse(text)


def test_duplicate_labels_and_unknown_noise_are_refused() -> None:
    with pytest.raises(ConfigError, match="unique"):
        check_plan((POLICIES[0], POLICIES[0]), ("normal",), 1, 0)
    with pytest.raises(ConfigError, match="unknown noise"):
        check_plan(POLICIES, ("loud",), 1, 0)
    with pytest.raises(ConfigError, match="episodes"):
        check_plan(POLICIES, ("normal",), 0, 0)


def test_a_small_sweep_is_cut_so_every_worker_gets_a_task() -> None:
    assert effective_batch_size(4, workers=2, batch_size=10) == 2
    assert effective_batch_size(3, workers=2, batch_size=10) == 2
    assert effective_batch_size(1, workers=4, batch_size=10) == 1
    assert effective_batch_size(3000, workers=2, batch_size=10) == 10
