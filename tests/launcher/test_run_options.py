"""acorn run's options from RunConfig's fields, and the --unprivileged preset over them."""

from __future__ import annotations

import argparse

import pytest

from acorn.errors import ConfigError
from acorn.launcher.config import UNPRIVILEGED, RunConfig
from acorn.launcher.options import add_run_options, run_values


def _values(*argv: str, names: tuple[str, ...] | None = None) -> dict[str, object]:
    parser = argparse.ArgumentParser()
    add_run_options(parser, names)
    return run_values(parser.parse_args(list(argv)), names)


def test_without_options_the_values_are_the_run_configs_defaults() -> None:
    assert RunConfig(**_values()) == RunConfig()


def test_switches_and_options_given_reach_the_config() -> None:
    values = _values("--mode", "realtime", "--no-record", "--composed", "--background-nice", "5")
    assert (values["record"], values["composed"], values["background_nice"]) == (False, True, 5)


def test_unprivileged_sets_its_settings_and_each_option_given_on_its_own_wins() -> None:
    values = _values("--mode", "realtime", "--unprivileged")
    assert {name: values[name] for name in UNPRIVILEGED} == dict(UNPRIVILEGED)
    assert RunConfig(**values).sessions == "shared"
    # given before or after the preset, an option of its own is kept, even the default value
    for argv in (("--background-nice", "0", "--unprivileged"), ("--unprivileged", "--background-nice", "0")):
        values = _values("--mode", "realtime", *argv)
        assert (values["background_nice"], values["render"]) == (0, "process")


def test_unprivileged_outside_real_time_is_refused_saying_what_to_add() -> None:
    with pytest.raises(ConfigError, match="add --mode realtime"):
        _values("--unprivileged")


def test_a_command_offering_only_some_fields_has_no_unprivileged_option() -> None:
    parser = argparse.ArgumentParser()
    add_run_options(parser, ("task", "mode"))
    with pytest.raises(SystemExit):
        parser.parse_args(["--unprivileged"])
