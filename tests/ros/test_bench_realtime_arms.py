"""acorn bench realtime's arms: one real-time stack per combination of the options given, each
labelled by the options given more than one value."""

from __future__ import annotations

import argparse

import pytest

pytest.importorskip("rclpy")

from acorn_ros.bench.realtime import Arm, add_arguments, arms  # noqa: E402


def _parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(["--policy", "expert", *argv])


def test_one_arm_per_combination_labelled_by_the_options_that_vary() -> None:
    labelled = arms(_parse("--priorities", "0", "50", "--background-scheduler", "normal", "idle", "--render", "process"))
    assert labelled == [
        ("realtime P0 normal", Arm(0, 0, "normal", "process")), ("realtime P0 idle", Arm(0, 0, "idle", "process")),
        ("realtime P50 normal", Arm(50, 0, "normal", "process")), ("realtime P50 idle", Arm(50, 0, "idle", "process")),
    ]


def test_the_defaults_are_one_arm_as_the_stack_ships() -> None:
    assert arms(_parse()) == [("realtime P50", Arm(50))]


def test_an_unknown_scheduling_policy_is_refused_with_the_choices(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        _parse("--background-scheduler", "fifo")
    assert "invalid choice: 'fifo' (choose from 'normal', 'idle')" in capsys.readouterr().err


def test_sessions_and_time_slices_are_arms_too() -> None:
    labelled = arms(_parse("--priorities", "0", "--sessions", "per-node", "shared", "--time-slice-ms", "0", "10"))
    assert [label for label, _ in labelled] == [
        "realtime P0 sessions-per-node slice-0ms", "realtime P0 sessions-per-node slice-10ms",
        "realtime P0 sessions-shared slice-0ms", "realtime P0 sessions-shared slice-10ms",
    ]
    assert labelled[-1][1] == Arm(0, sessions="shared", time_slice_ms=10.0)


def test_replanning_margins_are_arms_and_reach_the_run() -> None:
    labelled = arms(_parse("--priorities", "0", "--margin-steps", "2", "5"))
    assert labelled == [("realtime P0 margin-2", Arm(0, margin_steps=2)), ("realtime P0 margin-5", Arm(0, margin_steps=5))]


def test_unprivileged_sets_every_real_time_arm_and_an_option_given_wins() -> None:
    assert arms(_parse("--priorities", "0", "50", "--unprivileged")) == [
        ("realtime P0", Arm(0, 19, "idle", "process", "shared")), ("realtime P50", Arm(50, 19, "idle", "process", "shared")),
    ]
    assert arms(_parse("--priorities", "0", "--unprivileged", "--render", "tick", "process")) == [
        ("realtime P0 render-tick", Arm(0, 19, "idle", "tick", "shared")),
        ("realtime P0 render-process", Arm(0, 19, "idle", "process", "shared")),
    ]
