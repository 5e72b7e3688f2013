"""The nodes' parameter tables, ROS-free: name, default (its type is the parameter's type), help, check.

Each stage module defines the table of the node that runs it (``PARAMETERS``); the node declares
it with the ROS package's ``declare_parameters`` and builds its stage's configuration from the
values, so a default or a check is written once, beside the behaviour it configures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: A validator returns the reason a value is refused, or None.
Validator = Callable[[object], "str | None"]


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter: name, default (its type is the parameter's type), help text."""

    name: str
    default: object
    description: str
    validate: Validator | None = None
    read_only: bool = True


def _spec_of(specs: tuple[ParameterSpec, ...], name: str) -> ParameterSpec:
    for spec in specs:
        if spec.name == name:
            return spec
    raise KeyError(f"no parameter {name!r} in the table")


def default_of(specs: tuple[ParameterSpec, ...], name: str) -> Any:
    """The default of parameter ``name`` in ``specs``: what a stage config's field of that
    parameter defaults to, so the table is the one place the default is written."""
    return _spec_of(specs, name).default


def refusal_of(specs: tuple[ParameterSpec, ...], name: str, value: object) -> str | None:
    """Why parameter ``name`` of ``specs`` would refuse ``value`` (None: it takes it), so a config
    that sets the parameter checks it by the table's own rule."""
    validate = _spec_of(specs, name).validate
    return validate(value) if validate is not None else None


def one_of(*choices: str) -> Validator:
    """A validator accepting exactly ``choices``."""

    def check(value: object) -> str | None:
        if value not in choices:
            return f"{value!r} is not one of: {', '.join(choices)}"
        return None

    return check


def zero_or(check: Validator) -> Validator:
    """A validator accepting 0 (a parameter's "off") or what ``check`` accepts."""

    def either(value: object) -> str | None:
        if not isinstance(value, bool) and isinstance(value, (int, float)) and value == 0:
            return None
        refused = check(value)
        return None if refused is None else f"{refused} (0: off)"

    return either


def in_range(low: float | None = None, high: float | None = None, *, integer: bool = False) -> Validator:
    """A validator accepting numbers in [low, high] (either bound optional)."""

    def check(value: object) -> str | None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{value!r} is not a number"
        if integer and not isinstance(value, int):
            return f"{value!r} is not an integer"
        if value != value:  # NaN
            return "NaN is not allowed"
        if low is not None and value < low:
            return f"{value!r} is below {low}"
        if high is not None and value > high:
            return f"{value!r} is above {high}"
        return None

    return check
