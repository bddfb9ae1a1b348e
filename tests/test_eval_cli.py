"""`llara-data eval` as a user meets it: one-line errors and exit 2 before any work; a run
through the Prefect flow that prints the success table and commits its rows; exit 1 when
the policy cannot answer at all."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.sql import query
from llara_data_cli.common import Parser
from llara_data_cli.evaluate import add_eval_arguments, cmd_eval

pytestmark = pytest.mark.usefixtures("harness")  # the eval flow runs in this process


def parser() -> argparse.ArgumentParser:
    """`llara-data` with the eval subcommand, as the main parser wires it."""
    main = Parser(prog="llara-data")
    sub = main.add_subparsers(dest="command", required=True, parser_class=Parser)
    add_eval_arguments(sub.add_parser("eval"))
    return main


def run(*args: str) -> int:
    try:
        return cmd_eval(parser().parse_args(["eval", *args]))
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--tasks", "no_such_task"], "unknown task(s) no_such_task"),
        (["--partition", "L9"], "unknown partition(s) L9"),
        (["--tasks", "visual_manipulation", "--partition", "L4"], "not in L4"),
        (["--episodes", "0"], "--episodes must be 1 or more"),
        (["--episodes", "many"], "invalid int value"),
        (["--drop-prob", "2"], "--drop-prob must be between 0 and 1"),
        (["--describe", "oracle-boxes"], "use --dataset dinbc"),
        (["--describe", "pictures"], "--describe takes names"),
        (["--dataset", "rt2", "--action-prompt"], "no instruction to add an action prompt to"),
        (["--action-prompt", "first"], "--action-prompt takes random or an index"),
        (["--policy", "openai"], "needs a model"),
        (["--policy", "gpt"], "unknown policy 'gpt'"),
        (["--policy", "no_such_module:policy"], "cannot import 'no_such_module'"),
        (["--dataset", "dinbc", "--describe", "os:getcwd"], "is not a detector"),
        (["--out", "eval.txt"], "--out must name an .rrd file"),
        (["--timeout", "0"], "--timeout must be more than 0"),
        (["--templates", "/no/such/dir"], "is not a directory"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("LLARA_EVAL_MODEL", raising=False)
    assert run(*args, "--warehouse", str(tmp_path / "wh")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("llara-data: error:"), err
    assert not (tmp_path / "wh").exists()


def test_an_evaluation_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    warehouse, out = tmp_path / "wh", tmp_path / "eval.rrd"
    code = run(
        "--tasks", "visual_manipulation", "--partition", "L1,L2", "--episodes", "3", "--dataset", "dinbc",
        "--workers", "1", "--record", "1", "--warehouse", str(warehouse), "--out", str(out),
    )  # fmt: skip
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "visual_manipulation  100.0 (3/3)  100.0 (3/3)" in printed.out
    assert "mean of L1, L2: 100.0" in printed.out and f"Recording: {out}" in printed.out
    assert "Traceback" not in printed.out + printed.err
    assert out.is_file()
    rows = query(Warehouse.at(warehouse), "SELECT n_episodes, n_success, described_by, recording FROM eval_runs")[1]
    assert rows == [(6, 6, "oracle-boxes", str(out))]


def test_a_policy_that_cannot_answer_exits_1_and_commits_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    warehouse = tmp_path / "wh"
    code = run(
        "--policy", "openai", "--model", "m", "--base-url", "http://127.0.0.1:9/v1", "--retries", "0",
        "--tasks", "visual_manipulation", "--partition", "L1", "--episodes", "1", "--warehouse", str(warehouse),
    )  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "the policy cannot answer: no answer from http://127.0.0.1:9" in err[0], err
    assert not (warehouse / "eval_runs").exists()
