"""Every option's help text reaches `--help` whole: rich reads "[word]" as markup and would
swallow it (`sweep --help` once lost "[sweep]", `certify --help` its units "[s]")."""

from __future__ import annotations

import re

import pytest
import typer.main
from typer.testing import CliRunner

from platoonlab.cli import app

runner = CliRunner()
COMMAND = typer.main.get_command(app)


def _squashed(text: str) -> str:
    """The text without box-drawing characters and whitespace (rich wraps and frames the help)."""
    return re.sub(r"[\s│╭╮╰╯─]+", "", text)


@pytest.mark.parametrize("name", sorted(COMMAND.commands))
def test_every_help_text_is_printed_whole(name):
    result = runner.invoke(app, [name, "--help"], env={"COLUMNS": "200"}, terminal_width=200)
    assert result.exit_code == 0, result.output
    shown = _squashed(result.output)
    for param in COMMAND.commands[name].params:
        text = getattr(param, "help", None)
        if text:
            assert _squashed(text.replace("\\[", "[")) in shown, (param.name, text)


def test_the_bracketed_words_that_used_to_vanish_are_shown():
    sweep = runner.invoke(app, ["sweep", "--help"], env={"COLUMNS": "200"}, terminal_width=200).output
    certify = runner.invoke(app, ["certify", "--help"], env={"COLUMNS": "200"}, terminal_width=200).output
    assert "[sweep] table" in sweep and "file's [sweep] axes" in sweep
    assert "string stability [s]" in certify
