"""Command-line options generated from :class:`~acorn.launcher.config.RunConfig`'s fields.

``acorn run`` and ``acorn eval`` offer the run configuration's fields as options; each option's
type, default and help are the field's (its :class:`~acorn.launcher.config.Option` metadata), so
a field added, renamed or given another default changes every command that offers it. The rules:
``--field-name`` (a trailing ``_s`` of seconds dropped) unless the field names its flag; a bool
that defaults to False is a switch, one that defaults to True is its ``--no-...`` switch; ``X |
None`` takes an X (leaving it out keeps None); a ``tuple[int, int]`` takes two integers. Where
every field of :data:`~acorn.launcher.config.UNPRIVILEGED` is offered, ``--unprivileged`` sets
them, each option given on its own winning.
"""

from __future__ import annotations

import argparse
import types
import typing
from collections.abc import Sequence
from dataclasses import Field, fields
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

from acorn.errors import ConfigError
from acorn.launcher.config import UNPRIVILEGED, Option, RunConfig

__all__ = ["add_run_options", "flag_of", "option_words", "run_values", "unprivileged_words"]

#: The namespace attribute listing the RunConfig fields given on the command line.
_GIVEN = "_run_options_given"


class _Given(argparse.Action):
    """Stores an option's value (a switch's ``const``) and notes that it was given, so a preset
    (``--unprivileged``) sets only the fields left out."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)
        setattr(namespace, _GIVEN, {*getattr(namespace, _GIVEN, ()), self.dest})


def _fields(names: Sequence[str] | None) -> list[Field[Any]]:
    by_name = {f.name: f for f in fields(RunConfig)}
    unknown = [name for name in names or () if name not in by_name]
    if unknown:
        raise KeyError(f"RunConfig has no field {', '.join(unknown)}")
    return [by_name[name] for name in names] if names is not None else list(by_name.values())


def _option(f: Field[Any]) -> Option:
    option = f.metadata.get("option")
    if not isinstance(option, Option):
        raise TypeError(f"RunConfig.{f.name} has no Option metadata")
    return option


def flag_of(name: str) -> str:
    """The command-line flag of RunConfig field ``name``."""
    (f,) = _fields([name])
    return _option(f).flag or "--" + name.removesuffix("_s").replace("_", "-")


def _base_type(hint: Any) -> Any:
    """``X`` of ``X | None``, else the hint itself."""
    if get_origin(hint) in (types.UnionType, typing.Union):
        args = [arg for arg in get_args(hint) if arg is not type(None)]
        return args[0] if len(args) == 1 else str
    return hint


def add_run_options(parser: argparse.ArgumentParser, names: Sequence[str] | None = None, *,
                    required: Sequence[str] = ()) -> None:
    """Add the options of RunConfig's fields ``names`` (all when None), in field order; ``required``
    ones have no default."""
    hints = get_type_hints(RunConfig)
    for f in _fields(names):
        option = _option(f)
        default = f.default
        kind = _base_type(hints[f.name])
        kwargs: dict[str, Any] = {"dest": f.name, "help": option.help, "action": _Given}
        if kind is bool:
            kwargs.update(nargs=0, const=not default, default=default)
        else:
            if get_origin(kind) is tuple:
                kwargs.update(type=get_args(kind)[0], nargs=len(get_args(kind)))
            elif kind in (int, float, str, Path):
                kwargs["type"] = kind
            elif get_origin(kind) is typing.Literal:
                kwargs["choices"] = list(get_args(kind))
            else:
                kwargs["type"] = str
            kwargs["metavar"] = option.metavar or flag_of(f.name).lstrip("-").upper().replace("-", "_")
            if f.name in required:
                kwargs["required"] = True
            else:
                kwargs["default"] = default
        parser.add_argument(flag_of(f.name), **kwargs)
    if names is None or set(UNPRIVILEGED) <= set(names):
        parser.add_argument("--unprivileged", action="store_true",
                            help=f"real time without privileges: {unprivileged_words()} (measured the best for the sim's "
                                 "control tick under normal scheduling: docs/results/realtime/; an option given on its "
                                 "own wins)")


def unprivileged_words() -> str:
    """What ``--unprivileged`` stands for, as command-line options."""
    return " ".join(f"{flag_of(name)} {value}" for name, value in UNPRIVILEGED.items())


def run_values(args: argparse.Namespace, names: Sequence[str] | None = None) -> dict[str, Any]:
    """The parsed values of the fields ``names`` (all when None), ready for ``RunConfig(**values)``;
    with ``--unprivileged``, its settings for the fields not given on their own.

    Raises:
        ConfigError: ``--unprivileged`` outside real time.
    """
    values: dict[str, Any] = {}
    for f in _fields(names):
        value = getattr(args, f.name)
        values[f.name] = tuple(value) if isinstance(value, list) else value
    if getattr(args, "unprivileged", False):
        if values.get("mode", "realtime") != "realtime":
            raise ConfigError("--unprivileged sets how the nodes share the CPU in real time; add --mode realtime")
        given: set[str] = getattr(args, _GIVEN, set())
        values.update({name: value for name, value in UNPRIVILEGED.items() if name in values and name not in given})
    return values


def option_words(config: RunConfig, names: Sequence[str]) -> list[str]:
    """``config``'s fields ``names`` as command-line words (what re-runs it with every option
    explicit): a switch when on, nothing for None, two words for a pair."""
    hints = get_type_hints(RunConfig)
    words: list[str] = []
    for f in _fields(names):
        value = getattr(config, f.name)
        flag = flag_of(f.name)
        if _base_type(hints[f.name]) is bool:
            if value != f.default:
                words.append(flag)
        elif value is None:
            continue
        elif isinstance(value, tuple):
            words += [flag, *map(str, value)]
        elif isinstance(value, float):
            words += [flag, f"{value:g}"]
        else:
            words += [flag, str(value)]
    return words
