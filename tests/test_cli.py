"""The console as a user meets it: one-line errors, exit code 2, nothing half-written."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from llara_data.datasets.registry import DATASETS

CLI = Path(sys.executable).with_name("llara-data")


def llara(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CLI, *args], capture_output=True, text=True, cwd=cwd, env=os.environ.copy(), timeout=600)


def embedded_servers() -> set[int]:
    """The live embedded Prefect servers of this session's PREFECT_HOME (Linux /proc); a
    test compares them with those alive before it ran."""
    wanted = {b"PREFECT__SERVER_EPHEMERAL=1", f"PREFECT_HOME={os.environ['PREFECT_HOME']}".encode()}
    found = set()
    for process in Path("/proc").glob("[0-9]*"):
        try:
            environment = set((process / "environ").read_bytes().split(b"\0"))
        except OSError:
            continue
        if wanted <= environment:
            found.add(int(process.name))
    return found


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "--tasks", "no_such_task"], "unknown task 'no_such_task'"),
        (["run", "--episodes-per-task", "0"], "episodes-per-task must be a positive integer"),
        (["run", "--episodes-per-task", "-3"], "episodes-per-task must be a positive integer"),
        (["run", "--episodes-per-task", "many"], "invalid int value"),
        (["run", "--partition", "L9"], "unknown partition"),
        (["run", "--config", "missing.toml"], "cannot read config file"),
        (["sql", "DROP VIEW episodes"], "read-only"),
        (["sql", "SELECT 1"], "no warehouse"),
        (["run", "--warehouse", "nosuchfs://bucket/wh"], "unknown filesystem nosuchfs://"),
        (["sql", "SELECT 1", "--warehouse", "nosuchfs://bucket/wh"], "unknown filesystem nosuchfs://"),
        (["report", "--warehouse", "nosuchfs://bucket/wh"], "unknown filesystem nosuchfs://"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    result = llara(*args, cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    assert not (tmp_path / "warehouse").exists()


def test_unwritable_warehouse_is_refused_before_any_work(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    result = llara("run", "--warehouse", str(blocker / "wh"), cwd=tmp_path)
    assert result.returncode == 2 and "not writable" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_a_default_run_from_the_console_is_clean_and_queryable(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("PREFECT_API_URL")  # the README's way: Prefect's embedded server
    before = embedded_servers()
    result = llara("run", "--episodes-per-task", "2", "--audit", "1", cwd=tmp_path)
    assert "starting the embedded server" in result.stdout
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert "Traceback" not in output and "ERROR" not in output and "database is locked" not in output
    assert "Samples per dataset:" in result.stdout and "llara-data sql" in result.stdout
    assert not embedded_servers() - before  # the server the run started stopped with it
    assert (tmp_path / "warehouse" / "data" / "llara.duckdb").is_file()
    by_url = f"file://{tmp_path}/warehouse/data"  # a file:// URL is the local directory
    sql = llara(
        "sql",
        "SELECT dataset, count(*) AS n FROM conversations GROUP BY 1 ORDER BY 1",
        "--format",
        "csv",
        "--warehouse",
        by_url,
        cwd=tmp_path,
    )
    assert sql.returncode == 0, sql.stderr
    lines = sql.stdout.strip().splitlines()
    assert lines[0] == "dataset,n" and [line.split(",")[0] for line in lines[1:]] == sorted(DATASETS)
    assert all(int(line.split(",")[1]) > 0 for line in lines[1:])


def test_the_embedded_server_dies_with_a_run_killed_outright(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("PREFECT_API_URL")
    before = embedded_servers()
    args = ["run", "--episodes-per-task", "50", "--audit", "0", "--warehouse", str(tmp_path / "wh")]
    process = subprocess.Popen([CLI, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=os.environ.copy())
    deadline = time.monotonic() + 120
    while not embedded_servers() - before and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert embedded_servers() - before, "the run started no embedded server"
    process.kill()  # SIGKILL: no atexit, no signal handler; only the parent-death signal is left
    process.wait(timeout=30)
    deadline = time.monotonic() + 30
    while embedded_servers() - before and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not embedded_servers() - before, "the embedded server outlived the killed run"
