"""The trajectory follower: joint_trajectory_controller's semantics on the robot's clock."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.robot.follower import TrajectoryFollower, TrajectoryRefused
from acorn.sim.constants import START_ARM_POSE
from acorn.task import JOINT_NAMES

MS = 1_000_000
HOLD = np.concatenate([START_ARM_POSE[:6], [1.0], START_ARM_POSE[8:14], [1.0]])  # (14,)


def _points(*offsets: float) -> list[np.ndarray]:
    return [HOLD + offset for offset in offsets]


def test_before_any_trajectory_the_start_pose_is_held() -> None:
    follower = TrajectoryFollower(HOLD)
    np.testing.assert_array_equal(follower.command(0), HOLD)
    np.testing.assert_array_equal(follower.command(10**9), HOLD)


def test_it_moves_linearly_from_where_it_was_then_between_points_then_holds_the_last() -> None:
    follower = TrajectoryFollower(HOLD)
    follower.offer(100 * MS, JOINT_NAMES, [20 * MS, 40 * MS], _points(0.1, 0.3), now_ns=90 * MS)
    np.testing.assert_allclose(follower.command(95 * MS), HOLD)  # not started: the hold
    np.testing.assert_allclose(follower.command(110 * MS), HOLD + 0.05)  # halfway to the first point
    np.testing.assert_allclose(follower.command(130 * MS), HOLD + 0.2)  # halfway between the points
    np.testing.assert_allclose(follower.command(500 * MS), HOLD + 0.3)  # the last, held


def test_a_zero_stamp_starts_now_and_names_in_another_order_are_reordered() -> None:
    follower = TrajectoryFollower(HOLD)
    order = list(reversed(JOINT_NAMES))
    point = HOLD + np.linspace(0.0, 0.13, 14)
    follower.offer(0, order, [0], [point[::-1]], now_ns=50 * MS)
    np.testing.assert_allclose(follower.command(50 * MS), point)


def test_a_newer_trajectory_replaces_the_old_one_from_its_start_on() -> None:
    follower = TrajectoryFollower(HOLD)
    follower.offer(0, JOINT_NAMES, [0, 100 * MS], _points(0.0, 0.2), now_ns=0)
    follower.offer(60 * MS, JOINT_NAMES, [0, 20 * MS], _points(-0.1, -0.1), now_ns=40 * MS)
    np.testing.assert_allclose(follower.command(50 * MS), HOLD + 0.1)  # the old one still runs
    np.testing.assert_allclose(follower.command(60 * MS), HOLD - 0.1)  # the new one from its start
    np.testing.assert_allclose(follower.command(200 * MS), HOLD - 0.1)


def test_a_plan_that_would_start_after_a_newer_one_is_dropped() -> None:
    follower = TrajectoryFollower(HOLD)
    follower.offer(80 * MS, JOINT_NAMES, [0], _points(0.2), now_ns=0)
    follower.offer(40 * MS, JOINT_NAMES, [0], _points(0.1), now_ns=10 * MS)  # newer, starts earlier
    np.testing.assert_allclose(follower.command(100 * MS), HOLD + 0.1)


@pytest.mark.parametrize(
    ("names", "times", "points", "message"),
    [
        (JOINT_NAMES[:-1], [0], [HOLD[:-1]], "missing right_arm_gripper"),
        ((*JOINT_NAMES, "base"), [0], [np.append(HOLD, 0.0)], "unknown base"),
        ((*JOINT_NAMES[:-1], JOINT_NAMES[0]), [0], [HOLD], "missing right_arm_gripper; repeated left_arm_waist"),
        (JOINT_NAMES, [], [], "at least one point"),
        (JOINT_NAMES, [0, 0], _points(0.0, 0.1), "strictly increasing"),
        (JOINT_NAMES, [-1], [HOLD], ">= 0"),
        (JOINT_NAMES, [0], [HOLD[:5]], "point 0 has 5 positions"),
        (JOINT_NAMES, [0, MS], [HOLD, np.full(14, np.nan)], "point 1: command has NaN"),
        (JOINT_NAMES, [0], [HOLD + np.eye(14)[1] * 5.0], "left_arm_shoulder=.* is outside"),
    ],
)
def test_a_bad_trajectory_is_refused_whole_and_the_current_one_goes_on(names, times, points, message) -> None:  # type: ignore[no-untyped-def]
    follower = TrajectoryFollower(HOLD)
    follower.offer(0, JOINT_NAMES, [0], _points(0.05), now_ns=0)
    with pytest.raises(TrajectoryRefused, match=message):
        follower.offer(0, names, times, points, now_ns=MS)
    np.testing.assert_allclose(follower.command(2 * MS), HOLD + 0.05)
    assert (follower.accepted, follower.refused) == (1, 1)


def test_a_clock_that_goes_back_gets_where_the_plan_started_not_an_extrapolation() -> None:
    follower = TrajectoryFollower(HOLD)
    follower.offer(100 * MS, JOINT_NAMES, [20 * MS], _points(0.1), now_ns=100 * MS)
    np.testing.assert_allclose(follower.command(110 * MS), HOLD + 0.05)
    np.testing.assert_allclose(follower.command(50 * MS), HOLD)  # before its start: its start, held
