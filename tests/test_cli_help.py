"""``iamarl --help`` and every subcommand's: its own plain description, help text for every option."""

from __future__ import annotations

import argparse
import contextlib
import io

import pytest

from iamarl.cli import build_parser


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


SUBCOMMANDS = sorted(_subparsers())


def test_every_subcommand_is_listed() -> None:
    assert SUBCOMMANDS == ["evaluate", "reproduce", "sumo-eval", "sumo-net", "sweep", "train"]


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_every_option_of_every_subcommand_has_help(name: str) -> None:
    sub = _subparsers()[name]
    missing = [a.option_strings or [a.dest] for a in sub._actions
               if not isinstance(a, argparse._HelpAction) and not (a.help and a.help.strip())]
    assert missing == [], f"iamarl {name}: options without help: {missing}"
    text = io.StringIO()
    with contextlib.redirect_stdout(text), pytest.raises(SystemExit) as done:
        build_parser().parse_args([name, "--help"])
    assert done.value.code == 0
    for action in sub._actions:  # each help text is printed beside its option
        if action.help and action.help != argparse.SUPPRESS:
            first_words = " ".join(action.help.split()[:3]).replace("%%", "%")
            assert first_words in " ".join(text.getvalue().split()), (name, action.dest)


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_every_subcommand_has_its_own_plain_description(name: str) -> None:
    sub = _subparsers()[name]
    description = sub.description or ""
    assert len(description.split()) >= 15, f"iamarl {name} has no real description: {description!r}"
    for rst in ("``", ":mod:", ":func:", ":class:", "::\n"):
        assert rst not in description, f"iamarl {name}'s description has RST markup {rst!r}"
    others = [other for other in SUBCOMMANDS if other != name]
    assert all(_subparsers()[other].description != description for other in others)
