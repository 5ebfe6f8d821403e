"""Every option explains itself; ``--method`` lists the registered solvers."""

from __future__ import annotations

import runpy
import sys

import click
import pytest
from click.testing import CliRunner

from lpopt.cli import main
from lpopt.solvers import METHODS

COMMANDS = main.list_commands(None)


def _command(name):
    return main.get_command(None, name)


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_has_help(name):
    cmd = _command(name)
    for param in cmd.params:
        if isinstance(param, click.Option):
            assert param.help and len(param.help) > 10, f"{name} {param.opts} has no help"
    r = CliRunner().invoke(main, [name, "--help"])
    assert r.exit_code == 0 and "Usage:" in r.output


@pytest.mark.parametrize("name", [n for n in COMMANDS
                                  if any("--method" in p.opts for p in _command(n).params)])
def test_method_help_lists_every_method(name):
    out = CliRunner().invoke(main, [name, "--help"], terminal_width=200).output
    for method in METHODS:
        assert f"{method}:" in out


def test_units_and_defaults_are_stated():
    runner = CliRunner()
    place = runner.invoke(main, ["place", "--help"], terminal_width=200).output
    assert "[s]" in place and "Processes" in place and "[default: 1" in place
    plot = runner.invoke(main, ["plot", "--help"], terminal_width=200).output
    assert "dots per inch" in plot and "[default: 150" in plot


@pytest.mark.parametrize("module", ["lpopt", "lpopt.cli"])
def test_python_dash_m_runs_the_command_line(module, monkeypatch, capsys):
    """``python -m lpopt`` and ``python -m lpopt.cli``: their ``__main__`` modules, in this
    process (test_cli_solve.py runs the installed ``lpopt`` script in a real one)."""
    monkeypatch.setattr(sys, "argv", [module, "--version"])
    with pytest.raises(SystemExit) as exc:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    assert exc.value.code == 0
    assert "lpopt, version" in capsys.readouterr().out
