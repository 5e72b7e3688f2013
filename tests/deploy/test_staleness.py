import math

import pytest

from acorn.deploy.staleness import StalenessGate
from acorn.errors import ConfigError

MS = 1_000_000


def test_observation_at_the_newest_sim_time_has_age_zero_and_is_accepted():
    gate = StalenessGate(max_age_s=0.05)
    assert gate.accept(100 * MS) == (True, 0.0)


def test_observation_older_than_the_limit_is_refused_and_counted():
    gate = StalenessGate(max_age_s=0.05)
    gate.observe_clock(200 * MS)
    accepted, age = gate.accept(100 * MS)
    assert not accepted and math.isclose(age, 0.1)
    assert gate.stale_count == 1


def test_observation_just_within_the_limit_is_accepted():
    gate = StalenessGate(max_age_s=0.04)
    gate.observe_clock(140 * MS)
    assert gate.accept(100 * MS)[0]
    assert gate.stale_count == 0


def test_clock_never_goes_backwards():
    gate = StalenessGate(max_age_s=1.0)
    gate.observe_clock(500 * MS)
    gate.observe_clock(100 * MS)
    assert math.isclose(gate.age_s(400 * MS), 0.1)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "fast"])
def test_non_positive_max_age_is_refused(bad):
    with pytest.raises(ConfigError, match="max_observation_age"):
        StalenessGate(max_age_s=bad)
