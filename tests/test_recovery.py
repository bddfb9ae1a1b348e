"""A run killed with SIGKILL or stopped with SIGTERM part-way: readers keep the previous
state, no process of the run lives on, and the next run ends with the same warehouse as a
run never interrupted."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from llara_data.warehouse.layout import MCAP_DIR, Warehouse
from llara_data.warehouse.manifest import load_manifest, part_files, split_name
from llara_data.warehouse.parquet import read_table
from llara_data.warehouse.sql import query
from llara_data.warehouse.tables import SCHEMAS

pytestmark = pytest.mark.usefixtures("prefect_server")  # end to end: commands run flows

CLI = Path(sys.executable).with_name("llara-data")
SNAPSHOT = "SELECT dataset, episode_id, step, frame, human, gpt FROM conversations ORDER BY ALL"


def llara(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=600, env=os.environ.copy())


def _uncommitted(warehouse: Path) -> list[str]:
    """Part files of an attempt that the manifest does not list."""
    current = {f for files in (load_manifest(Warehouse.at(warehouse)) or {}).values() for f in files}
    return [
        p
        for name in SCHEMAS
        for p in part_files(Warehouse.at(warehouse), name)
        if split_name(p)[1] is not None and Path(p).relative_to(warehouse).as_posix() not in current
    ]


def _mcaps(warehouse: Path) -> set[Path]:
    """The episode recordings under the warehouse's `mcap/`. `os.walk` skips a folder that a
    running writer renames away mid-scan, where `rglob` would raise."""
    return {
        Path(root) / name
        for root, _, names in os.walk(warehouse / MCAP_DIR)
        for name in names
        if name.endswith(".mcap")
    }


def _new_mcap(warehouse: Path, before: set[Path]) -> bool:
    return bool(_mcaps(warehouse) - before)


def _uncommitted_in(warehouse: Path, table: str) -> bool:
    return any(Path(p).relative_to(warehouse).parts[0] == table for p in _uncommitted(warehouse))


def _descendants(pid: int) -> set[int]:
    """Every process below `pid` (Linux /proc)."""
    found: set[int] = set()
    for children in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            kids = {int(k) for k in children.read_text().split()}
        except OSError:
            continue
        for kid in kids:
            found |= {kid} | _descendants(kid)
    return found


def _forkserver_processes(pid: int) -> set[int]:
    """The run's forkserver and the worker processes it forked (all run its main)."""
    found = set()
    for kid in _descendants(pid):
        try:
            if b"forkserver" in Path(f"/proc/{kid}/cmdline").read_bytes():
                found.add(kid)
        except OSError:
            continue
    return found


def _alive(pids: set[int]) -> set[int]:
    """Those of `pids` still running (not gone, not a zombie waiting for its parent)."""
    alive = set()
    for pid in pids:
        try:
            if "zombie" not in Path(f"/proc/{pid}/status").read_text():
                alive.add(pid)
        except OSError:
            continue
    return alive


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The warehouse of the bigger run, never interrupted."""
    warehouse = tmp_path_factory.mktemp("clean")
    assert llara("run", "--episodes-per-task", "20", "--audit", "0", "--warehouse", str(warehouse)).returncode == 0
    return warehouse


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The warehouse of a two-episode run, made once: each test interrupts a run over its own
    copy (a warehouse may move; its views follow it)."""
    warehouse = tmp_path_factory.mktemp("small") / "wh"
    assert llara("run", "--episodes-per-task", "2", "--audit", "0", "--warehouse", str(warehouse)).returncode == 0
    return warehouse


@pytest.mark.parametrize("stage", ["collect", "annotate", "generate"])
def test_sigkill_mid_run_keeps_the_old_state_and_the_rerun_matches_a_clean_run(
    tmp_path: Path, clean: Path, small: Path, stage: str
) -> None:
    killed = shutil.copytree(small, tmp_path / "killed")
    before = query(Warehouse.at(killed), SNAPSHOT)
    recorded = _mcaps(killed)
    reached = {
        "collect": lambda: _new_mcap(killed, recorded),
        "annotate": lambda: _uncommitted_in(killed, "boxes"),
        "generate": lambda: _uncommitted_in(killed, "conversations"),
    }[stage]

    bigger = ["run", "--episodes-per-task", "20", "--audit", "0", "--warehouse", str(killed)]
    process = subprocess.Popen([CLI, *bigger], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=os.environ.copy())
    deadline = time.monotonic() + 300
    while not reached() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert process.poll() is None, "the run ended before it could be killed"
    workers = _forkserver_processes(process.pid)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    deadline = time.monotonic() + 30
    while _alive(workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert workers and not _alive(workers), "the run's worker processes outlived it"

    assert query(Warehouse.at(killed), SNAPSHOT) == before
    assert read_table(Warehouse.at(killed), "episodes").num_rows == 2

    assert llara(*bigger).returncode == 0
    assert not _uncommitted(killed)
    for name in ("episodes", "objects", "boxes", "actions", "conversations", "frames"):
        a, b = read_table(Warehouse.at(killed), name), read_table(Warehouse.at(clean), name)
        if "mcap_path" in a.column_names:
            a, b = a.drop_columns(["mcap_path"]), b.drop_columns(["mcap_path"])
        assert a.equals(b), name
    assert query(Warehouse.at(killed), SNAPSHOT) == query(Warehouse.at(clean), SNAPSHOT)
    assert query(Warehouse.at(killed), "SELECT status, count(*) FROM runs GROUP BY 1 ORDER BY 1")[1] == [("completed", 2)]


def test_sigterm_mid_run_exits_143_keeps_the_old_state_and_leaves_no_process(tmp_path: Path, small: Path) -> None:
    warehouse = shutil.copytree(small, tmp_path / "warehouse")
    before = query(Warehouse.at(warehouse), SNAPSHOT)
    recorded = _mcaps(warehouse)

    bigger = ["run", "--episodes-per-task", "20", "--audit", "0", "--warehouse", str(warehouse)]
    process = subprocess.Popen([CLI, *bigger], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not _new_mcap(warehouse, recorded) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert process.poll() is None, "the run ended before it could be stopped"
    below = _descendants(process.pid)
    assert _forkserver_processes(process.pid), "the run has no worker processes"
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)

    assert process.returncode == 128 + signal.SIGTERM
    assert stderr.splitlines()[-1] == "llara-data: stopped by SIGTERM; the warehouse keeps its last committed state"
    assert "Traceback" not in stderr
    deadline = time.monotonic() + 30
    while _alive(below) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(below), "processes of the stopped run (workers, Prefect's server) outlived it"
    assert query(Warehouse.at(warehouse), SNAPSHOT) == before
    assert read_table(Warehouse.at(warehouse), "episodes").num_rows == 2
    assert llara(*bigger).returncode == 0
    assert read_table(Warehouse.at(warehouse), "episodes").num_rows == 20
