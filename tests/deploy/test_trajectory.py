"""TrajectoryExecutor: which point runs at each step, and which trajectories are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acorn.deploy.trajectory import TrajectoryExecutor, TrajectoryRefused
from acorn.errors import ConfigError
from acorn.sim.commands import command_limits
from acorn.sim.constants import DT_NS, JOINT_NAMES

START_NS = 7 * DT_NS  # the episode's reset observation is tick 7
HOLD = command_limits().mean(axis=1)  # (14,), the middle of every joint's range


def plan(k: int, offset: float) -> np.ndarray:
    """``(k, 14)`` distinct in-limit points: HOLD plus ``offset + 0.001 * row`` on every joint."""
    return HOLD + offset + 0.001 * np.arange(k)[:, None]


def times(k: int) -> list[int]:
    return [i * DT_NS for i in range(k)]


def executor(max_points: int = 100) -> TrajectoryExecutor:
    result = TrajectoryExecutor(max_points=max_points)
    result.reset(start_ns=START_NS, hold=HOLD)
    return result


def offer(ex: TrajectoryExecutor, anchor: int, points: np.ndarray, *, current: int, names=JOINT_NAMES) -> int:
    return ex.offer(START_NS + anchor * DT_NS, names, points, times(len(points)), current_step=current)


def run(ex: TrajectoryExecutor, steps: range) -> list[np.ndarray]:
    return [ex.tick(step).command for step in steps]


def test_a_trajectory_replacing_another_mid_way_runs_the_new_points_from_its_first_step() -> None:
    ex = executor()
    old, new = plan(10, 0.01), plan(10, 0.02)
    offer(ex, 0, old, current=0)
    executed = run(ex, range(0, 4))
    offer(ex, 2, new, current=4)  # computed from step 2's observation, lands while step 4 is next
    executed += run(ex, range(4, 12))
    expected = [old[0], old[1], old[2], old[3], *(new[step - 2] for step in range(4, 12))]
    for got, want in zip(executed, expected, strict=True):
        np.testing.assert_array_equal(got, want)
    assert ex.counters["missed_commands"] == 0 and ex.counters["chunk_switches"] == 2


def test_a_switch_records_its_step_the_jump_between_plans_and_the_age_of_its_observation() -> None:
    ex = executor()
    old, new = plan(10, 0.01), plan(10, 0.03)
    offer(ex, 0, old, current=0)
    first = ex.tick(0).switch
    assert first is not None and first.step == 0 and first.age_steps == 0
    assert first.jump == pytest.approx(np.linalg.norm(old[0] - HOLD))
    run(ex, range(1, 5))
    offer(ex, 2, new, current=5)
    tick = ex.tick(5)
    assert tick.switch is not None
    assert (tick.switch.step, tick.switch.anchor_step, tick.switch.age_steps) == (5, 2, 3)
    assert tick.switch.age_ms == pytest.approx(60.0)
    assert tick.switch.jump == pytest.approx(np.linalg.norm(new[3] - old[5]))
    assert ex.tick(6).switch is None
    assert ex.switch_age_summary() == {"switch_age_p50_ms": 30.0, "switch_age_max_ms": 60.0}


def test_a_late_trajectory_leaves_the_older_plan_running_and_an_uncovered_step_is_missed() -> None:
    ex = executor()
    old, new = plan(3, 0.01), plan(10, 0.02)
    offer(ex, 0, old, current=0)
    ticks = [ex.tick(step) for step in range(0, 5)]  # the old plan covers steps 0..2 only
    for step in range(3):
        np.testing.assert_array_equal(ticks[step].command, old[step])
        assert not ticks[step].missed
    for step in (3, 4):  # nobody covers them: the last command (old[2]) is held
        assert ticks[step].missed
        np.testing.assert_array_equal(ticks[step].command, old[2])
    assert ex.counters["missed_commands"] == 2
    offer(ex, 1, new, current=5)
    tick = ex.tick(5)
    assert not tick.missed
    np.testing.assert_array_equal(tick.command, new[4])
    assert ex.counters["missed_commands"] == 2


def test_no_trajectory_at_all_holds_the_start_pose_and_counts_every_step() -> None:
    ex = executor()
    for step in range(4):
        np.testing.assert_array_equal(ex.tick(step).command, HOLD)
    assert ex.counters["missed_commands"] == 4


def test_a_duplicate_stamp_is_refused_and_counted_and_the_first_plan_kept() -> None:
    ex = executor()
    first = plan(10, 0.01)
    offer(ex, 0, first, current=0)
    with pytest.raises(TrajectoryRefused, match="from step 0 was accepted already"):
        offer(ex, 0, plan(10, 0.02), current=1)
    assert ex.counters["duplicate_trajectories"] == 1
    np.testing.assert_array_equal(ex.tick(0).command, first[0])


def test_an_out_of_order_stamp_is_refused_and_the_newer_plan_kept() -> None:
    ex = executor()
    newer = plan(10, 0.02)
    offer(ex, 3, newer, current=3)
    with pytest.raises(TrajectoryRefused, match="arrived after the newer one from step 3"):
        offer(ex, 2, plan(10, 0.01), current=3)
    assert ex.counters["out_of_order_trajectories"] == 1
    np.testing.assert_array_equal(ex.tick(3).command, newer[0])


@pytest.mark.parametrize(
    ("stamp_ns", "match"),
    [(START_NS - DT_NS, "before the episode's start"), (START_NS + 2 * DT_NS, "ends at step 3, before the next step 4")],
)
def test_a_stale_stamp_is_refused_and_counted(stamp_ns: int, match: str) -> None:
    ex = executor()
    with pytest.raises(TrajectoryRefused, match=match) as refused:
        ex.offer(stamp_ns, JOINT_NAMES, plan(2, 0.01), times(2), current_step=4)
    assert refused.value.counter == "stale_trajectories"
    assert ex.counters["stale_trajectories"] == 1


def _bad(kind: str) -> tuple[list[str], np.ndarray, list[int], int]:
    names, points, stamps, max_points = list(JOINT_NAMES), plan(5, 0.01), times(5), 100
    if kind == "nan":
        points[2, 4] = math.nan
    elif kind == "inf":
        points[1, 0] = math.inf
    elif kind == "unknown":
        names[3] = "left_elbow_typo"
    elif kind == "missing":
        names, points = names[:13], points[:, :13]
    elif kind == "limits":
        points[3, 1] = 10.0
    elif kind == "too_many":
        points, stamps, max_points = plan(9, 0.01), times(9), 8
    elif kind == "empty":
        points, stamps = points[:0], []
    elif kind == "timing":
        stamps[2] += 1
    elif kind == "future":
        pass  # stamped at step 9 while step 4 is next: see below
    return names, points, stamps, max_points


REASONS = {
    "nan": "point 2: command has NaN/Inf",
    "inf": "point 1: command has NaN/Inf",
    "unknown": "unknown joint names \\['left_elbow_typo'\\]",
    "missing": "missing joint names",
    "limits": "point 3: command .* is outside",
    "too_many": "9 points, more than max_trajectory_points=8",
    "empty": "no points",
    "timing": "point 2 has time_from_start 40000001 ns, expected 40000000 ns",
    "future": "newer than the current observation",
}


@pytest.mark.parametrize("kind", list(REASONS))
def test_a_bad_trajectory_is_refused_whole_and_the_last_valid_plan_keeps_running(kind: str) -> None:
    names, points, stamps, max_points = _bad(kind)
    ex = executor(max_points=max_points)
    valid = plan(8, 0.03)  # steps 0..7
    offer(ex, 0, valid, current=0)
    run(ex, range(0, 4))
    anchor = 9 if kind == "future" else 3
    with pytest.raises(TrajectoryRefused, match=REASONS[kind]):
        ex.offer(START_NS + anchor * DT_NS, names, points, stamps, current_step=4)
    assert ex.counters["rejected_trajectories"] == 1
    for step in range(4, 8):
        np.testing.assert_array_equal(ex.tick(step).command, valid[step])
    assert ex.counters["missed_commands"] == 0


def test_joint_names_in_another_order_are_reordered() -> None:
    ex = executor()
    points = plan(4, 0.01)
    order = list(reversed(range(14)))
    offer(ex, 0, points[:, order], current=0, names=[JOINT_NAMES[i] for i in order])
    np.testing.assert_array_equal(ex.tick(0).command, points[0])


def test_reset_forgets_the_plans_and_the_counters() -> None:
    ex = executor()
    offer(ex, 0, plan(3, 0.01), current=0)
    run(ex, range(0, 5))
    ex.reset(start_ns=START_NS + 100 * DT_NS, hold=HOLD)
    assert ex.counters["missed_commands"] == 0
    assert ex.tick(0).missed


def test_max_points_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="max_points must be a positive integer, got 0"):
        TrajectoryExecutor(max_points=0)
