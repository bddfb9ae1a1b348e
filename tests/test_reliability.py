"""What a run promises when things go wrong around it: a full disk, Ctrl-C, a busy warehouse,
two runs at once. Each time: one line, a prompt exit, the lock released, the previous
state intact and nothing of the failed run left behind."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import fsspec
import pytest
from fsspec.implementations.memory import MemoryFileSystem

from llara_data import storage
from llara_data.config import RunConfig
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import MANIFEST, writer_lock
from llara_data.warehouse.parquet import read_table
from llara_data_flows.pipeline import RunFailed, run_pipeline

pytestmark = pytest.mark.usefixtures("prefect_server")  # end to end: commands run flows

CLI = Path(sys.executable).with_name("llara-data")
SMALL = ("--episodes-per-task", "1", "--datasets", "inbc,loc", "--audit", "1")
COUNTS = "SELECT dataset, count(*) FROM conversations GROUP BY 1 ORDER BY 1"


def llara(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CLI, *args], capture_output=True, text=True, cwd=cwd, env=os.environ.copy(), timeout=timeout)


def one_line(result: subprocess.CompletedProcess[str]) -> str:
    """The single stderr line of a refused or failed command (and no traceback anywhere)."""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stdout + result.stderr and "ERROR" not in result.stdout
    return lines[0]


def leftovers(warehouse: Path) -> list[str]:
    """Files of unfinished writes: hidden temporaries and uncommitted attempts' part files."""
    manifest = json.loads((warehouse / MANIFEST).read_text())
    current = {f for files in manifest["tables"].values() for f in files}
    found = []
    for path in warehouse.rglob("*"):
        relative = path.relative_to(warehouse).as_posix()
        if path.is_file() and (path.name.endswith(".tmp") or (path.name.startswith("part-") and relative not in current)):
            found.append(relative)
    return found


def lock_is_free(warehouse: Path) -> bool:
    with writer_lock(Warehouse.at(warehouse)):  # this process does not hold it: it would raise WarehouseBusy if taken
        return True


@pytest.fixture
def small_disk(tmp_path: Path):
    """A real 4 MB tmpfs (root only), unmounted afterwards."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mount)], capture_output=True)
    if done.returncode != 0:
        if os.environ.get("CI") and os.geteuid() == 0:
            pytest.fail(f"cannot mount a tmpfs as root: {done.stderr.decode().strip()}")
        pytest.skip("mounting a tmpfs needs root")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(disk: Path, leave: int) -> Path:
    """A filler file that leaves about `leave` bytes free on `disk`."""
    free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
    filler = disk / "filler"
    with open(filler, "wb") as handle:
        handle.write(b"\0" * max(free - leave, 0))
    return filler


def test_a_full_disk_fails_in_one_line_and_leaves_the_last_commit(small_disk: Path, tmp_path: Path) -> None:
    warehouse = small_disk / "wh"
    first = llara("run", *SMALL, "--warehouse", str(warehouse), cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    before = (warehouse / MANIFEST).read_bytes()
    answer = llara("sql", COUNTS, "--warehouse", str(warehouse), cwd=tmp_path)

    for leave in (60_000, 700_000):  # out of space while writing tables, or later, while writing the audit
        filler = fill(small_disk, leave)
        started = time.monotonic()
        result = llara("run", "--episodes-per-task", "3", "--audit", "3", "--warehouse", str(warehouse), cwd=tmp_path)
        assert result.returncode == 1, result.stdout + result.stderr
        line = one_line(result)
        assert "no space left on device writing " + str(warehouse) in line, line
        assert time.monotonic() - started < 120
        if "its tables were committed" not in line:
            assert (warehouse / MANIFEST).read_bytes() == before
            again = llara("sql", COUNTS, "--warehouse", str(warehouse), cwd=tmp_path)
            assert again.stdout == answer.stdout
        assert leftovers(warehouse) == [] and lock_is_free(warehouse)
        filler.unlink()


class FullMemoryFileSystem(MemoryFileSystem):
    """An in-memory store that fills up: every write past `capacity` bytes fails with ENOSPC."""

    protocol = "fullmem"
    store: dict = {}  # its own, not memory://'s
    pseudo_dirs = [""]
    capacity = 0
    written = 0

    def pipe_file(self, path, value, mode="overwrite", **kwargs):  # noqa: ANN001, ANN201 - fsspec's signature
        type(self).written += len(value)
        if type(self).written > type(self).capacity:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().pipe_file(path, value, mode=mode, **kwargs)


def test_a_store_that_fills_up_at_any_point_keeps_the_last_commit(harness) -> None:
    fsspec.register_implementation("fullmem", FullMemoryFileSystem, clobber=True)
    FullMemoryFileSystem.store.clear()
    FullMemoryFileSystem.capacity, FullMemoryFileSystem.written = 10**12, 0
    url = "fullmem://bucket/wh"
    base = {"warehouse": url, "workers": 1, "datasets": ("inbc", "loc")}
    run_pipeline(RunConfig(episodes_per_task=1, audit_episodes=0, **base))
    committed = storage.read_bytes(storage.join(url, MANIFEST))
    total = FullMemoryFileSystem.written
    grown = RunConfig(episodes_per_task=2, audit_episodes=1, **base)
    for fraction in (0.05, 0.4, 0.8):  # the store fills during collect, annotate or generate
        FullMemoryFileSystem.written, FullMemoryFileSystem.capacity = 0, int(total * fraction)
        with pytest.raises(RunFailed) as failure:
            run_pipeline(grown)
        assert isinstance(failure.value.__cause__, OSError) and failure.value.__cause__.errno == errno.ENOSPC
        assert not failure.value.committed and not failure.value.recorded
        assert storage.read_bytes(storage.join(url, MANIFEST)) == committed
        assert not storage.exists(storage.join(url, ".writer.lock"))
    FullMemoryFileSystem.capacity = 10**12
    assert run_pipeline(grown).episodes == 2


def test_a_failure_that_can_be_recorded_is_recorded_and_said(tmp_path: Path) -> None:
    pools = tmp_path / "pools"
    pools.mkdir()
    (pools / "loc.json").write_text("{not json")
    result = llara("run", *SMALL, "--templates", str(pools), "--warehouse", str(tmp_path / "wh"), cwd=tmp_path)
    assert result.returncode == 1
    line = one_line(result)
    assert line.startswith("llara-data: run failed: template pool ") and line.endswith("the failure is recorded in runs")
    assert [r["status"] for r in read_table(Warehouse.at(tmp_path / "wh"), "runs").to_pylist()] == ["failed"]
    assert read_table(Warehouse.at(tmp_path / "wh"), "conversations").num_rows == 0


def processes_in_session(sid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def test_ctrl_c_stops_the_run_at_once_like_a_terminal_would(tmp_path: Path) -> None:
    """SIGINT to the whole process group, as a terminal sends it: Prefect's server and the
    workers get it too."""
    warehouse = tmp_path / "wh"
    process = subprocess.Popen(
        [CLI, "run", "--episodes-per-task", "60", "--workers", "2", "--warehouse", str(warehouse)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, start_new_session=True,
    )  # fmt: skip
    assert process.stdout is not None
    for line in process.stdout:
        if line.strip().startswith("collect"):  # a progress line: the server is up, the workers are simulating
            break
    os.killpg(process.pid, signal.SIGINT)
    sent = time.monotonic()
    out, err = process.communicate(timeout=60)
    assert time.monotonic() - sent < 10
    assert process.returncode == 130, out + err
    assert err.strip().splitlines() == ["llara-data: interrupted; the warehouse keeps its last committed state"]
    deadline = time.monotonic() + 10
    while processes_in_session(process.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert processes_in_session(process.pid) == []
    assert not (warehouse / MANIFEST).exists()  # nothing committed
    assert lock_is_free(warehouse)


def test_a_busy_warehouse_is_refused_in_one_line_before_prefect_starts(tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    with writer_lock(Warehouse.at(warehouse)):
        started = time.monotonic()
        result = llara("run", *SMALL, "--warehouse", str(warehouse), cwd=tmp_path)
        elapsed = time.monotonic() - started
    assert result.returncode == 2 and result.stdout == ""
    assert "is in use by another run (wait for it with --wait)" in one_line(result)
    assert elapsed < 15  # no embedded server was started

    def release_soon() -> None:
        with writer_lock(Warehouse.at(warehouse)):
            time.sleep(3)

    holder = threading.Thread(target=release_soon)
    holder.start()
    time.sleep(0.5)
    waited = llara("run", *SMALL, "--warehouse", str(warehouse), "--wait", cwd=tmp_path)
    holder.join()
    assert waited.returncode == 0, waited.stderr


def test_two_runs_started_together_one_proceeds_and_the_other_says_why(tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    command = [CLI, "run", *SMALL, "--warehouse", str(warehouse)]
    runs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path) for _ in range(2)]
    results = [(p.wait(timeout=600), *p.communicate()) for p in runs]
    codes = sorted(code for code, _, _ in results)
    assert codes == [0, 2], results
    refused = next(err for code, _, err in results if code == 2)
    busy = f"llara-data: error: warehouse {warehouse} is in use by another run (wait for it with --wait)"
    assert refused.strip().splitlines() == [busy]
