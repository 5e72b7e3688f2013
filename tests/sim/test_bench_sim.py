import argparse

import pytest

from acorn.bench import sim as bench_sim
from acorn.errors import ConfigError


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    bench_sim.add_arguments(parser)
    return parser.parse_args(argv)


def test_core_only_bench_prints_a_table_row_per_loop(capsys):
    assert bench_sim.run(parse(["--steps", "2", "--image-size", "48", "64", "--skip-gym-aloha"])) == 0
    out = capsys.readouterr().out
    assert "acorn core, fast render" in out and "acorn core, no render" in out
    assert "gym-aloha env.step" not in out


def test_non_positive_steps_raise_config_error():
    with pytest.raises(ConfigError, match="--steps"):
        bench_sim.run(parse(["--steps", "0"]))


def test_ratio_column_is_relative_to_the_reference():
    fast = bench_sim.Timing("a", 10, 1.0)
    slow = bench_sim.Timing("b", 10, 20.0)
    assert "20.0x" in bench_sim.format_table([fast, slow], slow).splitlines()[1]
