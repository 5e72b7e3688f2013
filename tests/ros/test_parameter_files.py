"""The package's parameter files are generated from the parameter tables, and up to date."""

from __future__ import annotations

import subprocess
import sys

import yaml

from acorn_ros.tools.parameter_files import NODE_TABLES, expected_files


def test_every_parameter_file_is_the_one_its_table_generates() -> None:
    done = subprocess.run([sys.executable, "-m", "acorn_ros.tools.parameter_files", "--check"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr


def test_a_generated_file_sets_exactly_the_declared_parameters_with_their_types() -> None:
    import importlib

    for path, text in expected_files().items():
        node = path.stem
        values = yaml.safe_load(text)[f"/**/{node}"]["ros__parameters"]
        declared = {spec.name: spec.default for spec in importlib.import_module(NODE_TABLES[node]).PARAMETERS}
        assert values == declared
        assert {name: type(value) for name, value in values.items()} == {n: type(v) for n, v in declared.items()}
