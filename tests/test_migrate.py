"""`llara-data migrate` from a warehouse of layout format 1, as the code before format 2
wrote it: `tests/fixtures/warehouse-format-1` is `llara-data run --episodes-per-task 1
--datasets inbc,loc --audit 0 --workers 1` made by that code (commit f8c9f05), checked in
without its `llara.duckdb` (derived: every command rebuilds it for where the warehouse now
is) and its lock file."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from llara_data.warehouse.info import INFO, load_info
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import FORMAT_VERSION, MANIFEST, writer_lock
from llara_data.warehouse.sql import query
from llara_data.warehouse.tables import SCHEMAS

FIXTURE = Path(__file__).parent / "fixtures" / "warehouse-format-1"
CLI = Path(sys.executable).with_name("llara-data")


def llara(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.fixture
def old(tmp_path: Path) -> Path:
    """A copy of the format-1 warehouse, somewhere else than where it was made."""
    warehouse = tmp_path / "wh"
    shutil.copytree(FIXTURE, warehouse)
    return warehouse


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file() and p.name != ".writer.lock"}


def test_the_fixture_is_a_format_1_warehouse_as_the_old_code_left_it(old: Path) -> None:
    manifest = json.loads((old / MANIFEST).read_text())
    assert manifest["format_version"] == 1 and not (old / INFO).exists()
    listed = {f for files in manifest["tables"].values() for f in files}
    parquet = {str(p.relative_to(old)) for p in old.rglob("*.parquet")}
    assert listed == parquet and len(listed) == 16  # nothing stray: exactly the committed files


def test_an_older_warehouse_is_read_but_not_written_until_migrated(old: Path) -> None:
    counted = llara("sql", "SELECT count(*) FROM conversations", "--format", "csv", "--warehouse", str(old), cwd=old.parent)
    assert counted.returncode == 0 and counted.stdout.splitlines()[1] == "11", counted.stderr
    refused = llara("run", "--episodes-per-task", "1", "--audit", "0", "--warehouse", str(old), cwd=old.parent)
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    assert "layout format 1, older than the 2" in refused.stderr and f"llara-data migrate --warehouse {old}" in refused.stderr
    assert json.loads((old / MANIFEST).read_text())["format_version"] == 1


def test_migrate_describes_the_warehouse_in_place_once_and_in_one_line(old: Path, prefect_server: dict[str, str]) -> None:
    before = json.loads((old / MANIFEST).read_text())
    migrated = llara("migrate", "--warehouse", str(old), cwd=old.parent)
    assert migrated.returncode == 0, migrated.stderr
    assert migrated.stdout == f"llara-data: warehouse {old} upgraded in place from layout format 1 to {FORMAT_VERSION}\n"

    after = json.loads((old / MANIFEST).read_text())
    assert after == {**before, "format_version": FORMAT_VERSION}  # the same commit, files and unit keys
    info = load_info(Warehouse.at(old))
    assert info is not None and info["format_version"] == str(FORMAT_VERSION) and info["attempt"] == before["attempt"]
    assert info["code_version"].startswith("0.") and set(info["tables"]) == set(SCHEMAS)
    for name, table in info["tables"].items():
        assert sorted(table["files"]) == sorted(before["tables"][name])  # relative paths: the warehouse stays movable
        assert table["columns"] == {field.name: str(field.type) for field in SCHEMAS[name]}
        assert table["rows"] == query(Warehouse.at(old), f"SELECT count(*) FROM {name}")[1][0][0], name
    assert info["tables"]["episodes"]["partitioned_by"] == ["task"] and info["tables"]["conversations"]["rows"] == 11

    tree = _tree(old)
    again = llara("migrate", "--warehouse", str(old), cwd=old.parent)
    nothing = f"layout format {FORMAT_VERSION}, the one this llara-data writes: nothing to do"
    assert again.returncode == 0 and again.stdout.strip().endswith(nothing)
    assert _tree(old) == tree  # idempotent: not a byte changed

    # a writer takes it again: the old episodes feed a new generate (no simulation involved,
    # so this holds whatever the task code became since the fixture was made)
    run = llara("generate", "--datasets", "inbc,loc", "--workers", "1", "--warehouse", str(old), cwd=old.parent)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "0 episodes simulated" in run.stdout and "Episodes:  1 " in run.stdout
    info = load_info(Warehouse.at(old))
    assert info["attempt"] == json.loads((old / MANIFEST).read_text())["attempt"] != before["attempt"]
    assert info["tables"]["runs"]["rows"] == 2


def test_migrate_waits_for_the_writer_lock_and_refuses_what_it_cannot_upgrade(old: Path, tmp_path: Path) -> None:
    with writer_lock(Warehouse.at(tmp_path / "elsewhere")):  # this process's lock on another warehouse: no effect
        pass
    busy = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom llara_data.warehouse.layout import Warehouse\n"
         "from llara_data.warehouse.manifest import writer_lock\n"
         "with writer_lock(Warehouse.at(sys.argv[1]), migrating=True):\n    print('held', flush=True); time.sleep(60)", str(old)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert busy.stdout.readline().strip() == "held"
        refused = llara("migrate", "--warehouse", str(old), cwd=tmp_path)
        assert refused.returncode == 2 and "in use by another run" in refused.stderr and len(refused.stderr.splitlines()) == 1
    finally:
        busy.kill()
        busy.wait()
    assert json.loads((old / MANIFEST).read_text())["format_version"] == 1

    newer = json.loads((old / MANIFEST).read_text()) | {"format_version": FORMAT_VERSION + 1}
    (old / MANIFEST).write_text(json.dumps(newer))
    refused = llara("migrate", "--warehouse", str(old), cwd=tmp_path)
    assert refused.returncode == 2 and f"layout format {FORMAT_VERSION + 1}, newer than" in refused.stderr
    nothing = llara("migrate", "--warehouse", str(tmp_path / "empty"), cwd=tmp_path)
    assert nothing.returncode == 2 and "no warehouse at" in nothing.stderr and "Traceback" not in nothing.stderr
