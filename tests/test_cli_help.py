"""Every `acorn` sub-command's --help lists its choices and defaults; the top-level help is plain text."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from acorn.cli import COMMANDS, _build_parser


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = _build_parser([])  # no command named: every command module is imported
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_lists_every_choice_and_every_default(name: str) -> None:
    parsers = _subparsers()
    walk = [(name, parsers[name])]
    while walk:
        label, parser = walk.pop()
        text = " ".join(parser.format_help().split())  # unwrapped
        for action in _options(parser):
            flag = action.option_strings[0] if action.option_strings else action.dest
            for choice in action.choices or ():
                assert str(choice) in text, f"acorn {label} --help does not list {flag}'s choice {choice!r}"
            unset = action.default is None or action.default is False or action.default == argparse.SUPPRESS
            if not unset and action.help != argparse.SUPPRESS:
                shown = " ".join(map(str, action.default)) if isinstance(action.default, (list, tuple)) else str(action.default)
                assert "default" in (action.help or "") or f"default: {shown}" in text, \
                    f"acorn {label} --help gives no default for {flag} ({shown})"
        for action in parser._actions:  # nested sub-commands (acorn bench ...)
            if isinstance(action, argparse._SubParsersAction):
                walk += [(f"{label} {sub}", p) for sub, p in action.choices.items()]


def test_help_has_no_doubled_percent_signs() -> None:
    for name, parser in _subparsers().items():
        assert "%%" not in parser.format_help(), name


def test_top_level_help_is_plain_text_without_rst_markup() -> None:
    text = subprocess.run([sys.executable, "-m", "acorn.cli", "--help"], capture_output=True, text=True,
                          check=True).stdout
    assert "``" not in text and ":mod:" not in text and ":class:" not in text
    assert all(name in text for name in COMMANDS)
