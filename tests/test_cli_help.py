"""Every subcommand's ``--help`` ends with example command lines that parse, states its
defaults as "(default X)", shows no literal ``%%`` and says where its documentation is."""

from __future__ import annotations

import argparse
import re
import shlex

import pytest

from flexarm.cli import COMMAND_HELP, build_parser
from flexarm.cli._common import join_negative_values

PARSER = build_parser()
SUBCOMMANDS = next(a for a in PARSER._actions if a.dest == "command").choices


def _help(name: str) -> str:
    return SUBCOMMANDS[name].format_help()


def _examples(text: str) -> list[str]:
    tail = text.split("\nexamples:\n", 1)[1]
    return [line.strip() for line in tail.splitlines() if line.startswith("  flexarm ")]


@pytest.mark.parametrize("name", list(COMMAND_HELP))
def test_help_ends_with_examples_that_parse(name):
    text = _help(name)
    assert "\nexamples:\n" in text, name
    examples = _examples(text)
    assert 2 <= len(examples) <= 3, examples
    for line in examples:
        argv = shlex.split(line)[1:]
        args = PARSER.parse_args(join_negative_values(argv))     # SystemExit if not
        assert args.command == name
    # the examples come last, before only the pointer to the documentation
    tail = " ".join(text.split("\nexamples:\n", 1)[1].split())
    assert tail.endswith("installed with the package: python -m pydoc flexarm"), tail
    assert "Documentation: docs/" in tail


@pytest.mark.parametrize("name", list(COMMAND_HELP))
def test_help_has_no_literal_percent_escape(name):
    assert "%%" not in _help(name)


@pytest.mark.parametrize("name", list(COMMAND_HELP))
def test_every_default_is_stated(name):
    """An option with a default (not None, False or an empty list) says "default" in its
    help, as "(default X)" or "(default: ...)"."""
    missing = []
    for action in SUBCOMMANDS[name]._actions:
        if not action.option_strings or action.help in (None, argparse.SUPPRESS):
            continue
        if isinstance(action, (argparse._HelpAction, argparse._StoreTrueAction,
                               argparse._AppendAction)):
            continue
        default = action.default
        if default is None or default is False or default is argparse.SUPPRESS or (
                isinstance(default, (list, tuple)) and not default):
            continue
        if "default" not in action.help.lower():
            missing.append(action.option_strings[0])
    assert not missing, f"flexarm {name}: no default stated for {missing}"


def test_identify_description_is_a_sentence():
    description = SUBCOMMANDS["identify"].description
    assert re.fullmatch(r"[A-Z].*\.", description.strip(), flags=re.S), description
