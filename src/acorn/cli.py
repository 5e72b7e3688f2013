"""The ``acorn`` command: one sub-command per module in :mod:`acorn.commands`, plus those other
installed packages add through the ``acorn.commands`` entry-point group (the ROS 2 commands).

Each command module offers ``add_parser(subparsers)``, which registers its parser and sets
``func`` to a callable taking the parsed arguments and returning an exit code. Modules are
imported lazily by name so that ``acorn score`` does not pay for importing torch.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Mapping, Sequence
from importlib.metadata import EntryPoint

from acorn import exit_codes
from acorn.commands import COMMAND_GROUP, INSTALL_ROS_SIDE, ROS_COMMANDS, plugins
from acorn.environment import apply_defaults
from acorn.errors import AcornError

# sub-command name -> module under acorn.commands
COMMANDS: dict[str, str] = {
    "collect": "collect",
    "references": "references",
    "train": "train",
    "rollout": "rollout",
    "score": "score",
    "export": "export",
    "bench": "bench",
}


DESCRIPTION = ("ACT-ACORN on ROS 2: collect expert data, train ACT / ACT-ACORN, run policies through the ROS 2 "
               "stack, score the paper's safety metrics, and exchange checkpoints and datasets with LeRobot. "
               "'acorn COMMAND --help' describes each command.")


class HelpFormatter(argparse.HelpFormatter):
    """Adds "(default: X)" to an option's help unless the text already names its default."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        switch = isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))
        unset = switch or action.default is None or action.default is False or action.default == argparse.SUPPRESS
        if "default" in text or unset or not action.option_strings:
            return action.help
        value = action.default
        shown = " ".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)
        return f"{text} (default: {shown.replace('%', '%%')})"


def _plain_help(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _plain_help(sub)


def _wanted(argv: Sequence[str]) -> str | None:
    """The command named on the line (its first word that is not an option), if any."""
    return next((arg for arg in argv if not arg.startswith("-")), None)


def _missing(added: Mapping[str, EntryPoint]) -> list[str]:
    """The ROS 2 commands no installed package provides, of the entry points ``added``."""
    return [name for name in ROS_COMMANDS if name not in added]


def _missing_epilog(missing: Sequence[str]) -> str | None:
    if not missing:
        return None
    return (f"not installed here: {', '.join(missing)} (and the bench targets that start the ROS stack), "
            f"the commands that run on ROS 2; to get them, {INSTALL_ROS_SIDE}.")


def _build_parser(argv: Sequence[str], added: Mapping[str, EntryPoint] | None = None) -> argparse.ArgumentParser:
    """The parser; ``added``: the ``acorn.commands`` entry points (read when not given)."""
    added = plugins(COMMAND_GROUP) if added is None else added
    missing = _missing(added)
    parser = argparse.ArgumentParser(prog="acorn", description=DESCRIPTION, epilog=_missing_epilog(missing))
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    wanted = _wanted(argv)
    modules = {name: f"acorn.commands.{module}" for name, module in COMMANDS.items()}
    modules.update({name: point.value for name, point in added.items() if name not in modules})
    for name, module_name in modules.items():
        if wanted is not None and wanted != name:
            # Only the chosen command's module is imported; the rest get a placeholder entry.
            subparsers.add_parser(name, help=f"(see: acorn {name} --help)")
            continue
        importlib.import_module(module_name).add_parser(subparsers)
    for name in missing:
        subparsers.add_parser(name, help="(not installed: see below)")
    _plain_help(parser)
    return parser


def _not_installed(name: str) -> int:
    print(f"acorn {name}: runs on ROS 2 and is not installed here; {INSTALL_ROS_SIDE}", file=sys.stderr)
    return exit_codes.CONFIG_ERROR


def main(argv: Sequence[str] | None = None) -> int:
    apply_defaults()
    args_list = list(sys.argv[1:] if argv is None else argv)
    added = plugins(COMMAND_GROUP)  # read once: scanning the installed metadata is a start-up cost
    wanted = _wanted(args_list)
    if wanted is not None and wanted in _missing(added):
        return _not_installed(wanted)
    parser = _build_parser(args_list, added)
    args = parser.parse_args(args_list)
    try:
        return int(args.func(args) or 0)
    except AcornError as error:
        print(f"acorn {args.command}: error: {error}", file=sys.stderr)
        return exit_codes.CONFIG_ERROR
    except KeyboardInterrupt:
        print(f"acorn {args.command}: interrupted", file=sys.stderr)
        return exit_codes.INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
