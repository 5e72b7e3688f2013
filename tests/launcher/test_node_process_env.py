"""The one environment every node process starts with (the launcher's stack, `acorn robot`, tests)."""

from __future__ import annotations

from acorn.environment import DEFAULTS, FASTDDS_PROFILE
from acorn.launcher.config import PROFILE_VARIABLES, node_process_env


def test_the_stack_defaults_fill_what_the_base_lacks_and_the_base_wins_where_it_has_them() -> None:
    name, value = next(iter(DEFAULTS.items()))
    env = node_process_env({"HOME": "/somewhere"})
    assert env["HOME"] == "/somewhere" and env[name] == value and env["PYTHONUNBUFFERED"] == "1"
    assert node_process_env({name: "chosen"})[name] == "chosen"


def test_the_domain_is_set_only_where_given() -> None:
    assert node_process_env({"ROS_DOMAIN_ID": "7"})["ROS_DOMAIN_ID"] == "7"
    assert node_process_env({"ROS_DOMAIN_ID": "7"}, 42)["ROS_DOMAIN_ID"] == "42"


def test_the_shipped_fast_dds_profile_unless_the_user_chose_one_under_either_name() -> None:
    shipped = node_process_env({})
    assert any(shipped.get(variable) == str(FASTDDS_PROFILE) for variable in PROFILE_VARIABLES)
    for variable in PROFILE_VARIABLES:
        env = node_process_env({variable: "/my/profile.xml"})
        assert [env.get(name) for name in PROFILE_VARIABLES if env.get(name)] == ["/my/profile.xml"]
