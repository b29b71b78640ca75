"""The command line's help: readable metavars, an example per command, the bundled scenarios
named when a name is unknown, the report's study ids under ``reproduce --only``."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from hevdp.cli import app

from cli_harness import hevdp

COMMANDS = [["run"], ["status"], ["validate"], ["cycles", "list"], ["cycles", "info"], ["cycles", "import"],
            ["plot", "models"], ["table"], ["reproduce"], ["version"]]


def _help(args: list[str]) -> str:
    r = CliRunner().invoke(app, [*args, "--help"], env={"COLUMNS": "200", "TERM": "dumb"})
    assert r.exit_code == 0, r.output
    return r.output


@pytest.mark.parametrize("args", COMMANDS, ids=" ".join)
def test_help_reads_like_a_command(args):
    text = _help(args)
    for python_type in ("<bool>", "<list[", "<str>", "<path>", "<int", "{"):
        assert python_type not in text, (python_type, text)
    assert f"Example: hevdp {' '.join(args)}" in text


def test_options_say_what_they_take():
    assert "KEY=VALUE" in _help(["run"]).split("--set", 1)[1].splitlines()[0]
    assert "no progress output" in _help(["table"]).split("--quiet", 1)[1].splitlines()[0]
    only = _help(["reproduce"]).split("--only", 1)[1]
    assert "reference" in only and "cost_optimal" in only


def test_unknown_scenario_lists_the_bundled_ones(tmp_path):

    r = hevdp("run", "nosuch", cwd=tmp_path, timeout=120)
    assert r.returncode == 2
    assert "not a bundled scenario" in r.stderr and "reference" in r.stderr and "cost_optimal" in r.stderr
