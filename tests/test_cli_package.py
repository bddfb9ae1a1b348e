"""The `llara-data` command line as one package: every subcommand reachable from `main` and
`python -m llara_data_cli`, in `--help`'s order, with one set of shared helpers; and the
`--subset` flag reaching the run's configuration (no Prefect, no run)."""

from __future__ import annotations

import argparse
import gc
import subprocess
import sys
from pathlib import Path

import pytest

from llara_data.datasets.subsets import SUBSETS
from llara_data_cli import COMMANDS, build_parser
from llara_data_cli.common import USAGE_ERROR
from llara_data_cli.pipeline import run_config

EXPECTED = ("run", "collect", "import", "annotate", "generate", "serve", "deploy")
EXPECTED += ("report", "export", "audit", "eval", "check", "sql", "migrate")


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_command_is_wired_once_in_the_order_help_lists_them() -> None:
    assert tuple(c.name for c in COMMANDS) == EXPECTED
    assert tuple(_subcommands(build_parser())) == EXPECTED


def test_python_dash_m_runs_the_same_command_line() -> None:
    bad = subprocess.run([sys.executable, "-m", "llara_data_cli", "run", "--nope"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == USAGE_ERROR and bad.stdout == ""
    assert bad.stderr == "llara-data: error: unrecognized arguments: --nope (see llara-data --help)\n"


def test_the_console_script_runs_main_and_exits_with_its_code_and_the_collector_frozen(monkeypatch) -> None:
    """The declared script is `console`: `main`'s exit code, with every object then frozen
    (the interpreter's last collections at exit skip them)."""
    import tomllib

    import llara_data_cli as cli

    scripts = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["llara-data"] == "llara_data_cli:console"
    monkeypatch.setattr(cli, "main", lambda: 3)
    gc.unfreeze()
    try:
        assert cli.console() == 3
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


@pytest.mark.parametrize("command", ["run", "generate"])
def test_subset_reaches_the_run_configuration(command: str, tmp_path: Path) -> None:
    parser = build_parser()
    for name in SUBSETS:
        args = parser.parse_args([command, "--subset", name, "--warehouse", str(tmp_path / "wh")])
        assert run_config(args).subset == name
    assert run_config(parser.parse_args([command, "--warehouse", str(tmp_path / "wh")])).subset is None


@pytest.mark.parametrize("command", ["collect", "serve", "deploy"])
def test_subset_is_only_on_the_commands_that_generate(command: str) -> None:
    assert "--subset" not in _subcommands(build_parser())[command].format_help()


def test_an_unknown_subset_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        build_parser().parse_args(["run", "--subset", "9k"])
    err = capsys.readouterr().err
    assert caught.value.code == USAGE_ERROR and err.count("\n") == 1 and "invalid choice: '9k'" in err
