"""Locations: local paths and fsspec URLs, and the warehouse layer on a store with no rename.

`memory://` stands for an object store here (there is no network): files are reached only
through fsspec, nothing can be renamed or flocked, and nothing lands on the local disk.
"""

from __future__ import annotations

import io
import json
import os
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from llara_data import storage
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import WarehouseBusy, break_lock, current_files, load_manifest, writer_lock
from llara_data.warehouse.parquet import read_table, write_rows
from llara_data.warehouse.sql import SqlError, query
from llara_data.warehouse.views import publish_views


@pytest.fixture
def url() -> str:
    return f"memory://llara-{uuid.uuid4().hex[:8]}/warehouse"


def _run_row(run_id: str) -> dict:
    return {"run_id": run_id, "status": "completed", "source": "sim", "seed": 0}


def test_locations_are_canonical_and_local_ones_absolute(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert storage.location("wh") == str(tmp_path / "wh")
    assert storage.location(f"file://{tmp_path}/wh") == str(tmp_path / "wh")
    assert not storage.is_remote("wh") and not storage.is_remote(f"file://{tmp_path}")
    assert storage.location("memory://bucket/wh/") == storage.location("memory:///bucket/wh") == "memory:///bucket/wh"
    assert storage.is_remote("memory://bucket/wh")
    assert storage.join("memory:///bucket/wh", "a", "b.parquet") == "memory:///bucket/wh/a/b.parquet"
    assert storage.relative("memory:///bucket/wh/a/b.parquet", "memory:///bucket/wh") == "a/b.parquet"
    assert storage.relative(str(tmp_path / "wh" / "a" / "b"), str(tmp_path / "wh")) == "a/b"


def test_an_unknown_scheme_is_one_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown filesystem nosuchfs://"):
        storage.location("nosuchfs://bucket/wh")


def test_files_at_a_url_are_written_whole_found_and_removed(url: str, tmp_path: Path) -> None:
    target = storage.join(storage.location(url), "mcap", "task", "e.mcap")
    with pytest.raises(RuntimeError), storage.open_atomic(target) as handle:
        handle.write(b"half")
        raise RuntimeError("the writer died")
    assert not storage.exists(target)  # nothing was uploaded
    storage.write_bytes(target, b"whole")
    assert storage.read_bytes(target) == b"whole" and storage.is_file(target)
    local = tmp_path / "r.rrd"
    local.write_bytes(b"recording")
    moved = storage.join(storage.location(url), "audit", "r.rrd")
    storage.put(local, moved)
    assert not local.exists() and storage.read_bytes(moved) == b"recording"
    assert storage.find(storage.location(url)) == sorted([moved, target])
    storage.remove(target)
    assert storage.find(storage.join(storage.location(url), "mcap")) == []
    assert storage.find(storage.join(storage.location(url), "nothing-here")) == []


def test_local_writes_leave_no_temporary_behind(tmp_path: Path) -> None:
    target = str(tmp_path / "d" / "f.bin")
    with pytest.raises(RuntimeError), storage.open_atomic(target) as handle:
        handle.write(b"half")
        raise RuntimeError("the writer died")
    assert not Path(target).exists() and list((tmp_path / "d").iterdir()) == []
    storage.write_bytes(target, b"whole")
    assert Path(target).read_bytes() == b"whole" and len(list((tmp_path / "d").iterdir())) == 1


def test_parquet_reads_through_the_filesystem(url: str) -> None:
    buffer = io.BytesIO()
    pq.write_table(pa.table({"a": [1, 2, 3]}), buffer)
    loc = storage.join(storage.location(url), "t", "part-0.parquet")
    storage.write_bytes(loc, buffer.getvalue())
    assert storage.read_parquet(loc).column("a").to_pylist() == [1, 2, 3]


def test_a_warehouse_at_a_url_commits_atomically_and_answers_sql(url: str) -> None:
    warehouse = Warehouse.at(url)
    warehouse.check_writable()
    assert storage.find(warehouse.root) == []  # the probe is gone
    write_rows(warehouse, "runs", [_run_row("first")], "first")
    attempt = Attempt.new(warehouse)
    write_rows(attempt, "runs", [_run_row("second")], "second")
    assert read_table(warehouse, "runs").column("run_id").to_pylist() == ["first"]  # not committed yet
    assert load_manifest(warehouse) is None
    attempt.commit()
    assert sorted(read_table(warehouse, "runs").column("run_id").to_pylist()) == ["first", "second"]
    assert all(f.startswith("memory://") for f in current_files(warehouse, "runs"))
    database = publish_views(warehouse)
    assert database == warehouse.path("llara.duckdb") and storage.is_file(database)
    assert query(warehouse, "SELECT run_id FROM runs ORDER BY 1")[1] == [("first",), ("second",)]
    assert query(warehouse, "SELECT count(*) FROM episodes")[1] == [(0,)]  # every table has its view
    with pytest.raises(SqlError, match="read-only"):
        query(warehouse, "DROP VIEW runs")


def test_sql_on_an_empty_url_says_to_run_first(url: str) -> None:
    with pytest.raises(SqlError, match="run `llara-data run` first"):
        query(Warehouse.at(url), "SELECT 1")


def test_the_writer_lock_at_a_url_is_an_object_naming_its_holder(url: str) -> None:
    lock = storage.join(storage.location(url), ".writer.lock")
    with writer_lock(Warehouse.at(url)):
        assert json.loads(storage.read_text(lock))["pid"] == os.getpid()
    assert not storage.exists(lock)
    # Another machine's run holds it (memory:// is one process's, so its lock is planted).
    other = {"host": "elsewhere", "pid": 1, "since": "2026-01-01T00:00:00Z", "token": "theirs"}
    storage.write_bytes(lock, json.dumps(other).encode())
    with pytest.raises(WarehouseBusy, match=r"in use by pid 1 on elsewhere since 2026-01-01T00:00:00Z .*--break-lock"):
        with writer_lock(Warehouse.at(url)):
            pass
    broken = break_lock(Warehouse.at(url)) or ""
    assert broken.startswith("pid 1 on elsewhere since 2026-01-01T00:00:00Z (") and not storage.exists(lock)
    with writer_lock(Warehouse.at(url)):  # broken: the next run takes it
        pass


def test_layout_locations_follow_the_warehouse(url: str, tmp_path: Path) -> None:
    assert Warehouse.at(url).mcap_path("rotate", "e1") == storage.location(url) + "/mcap/rotate/e1.mcap"
    assert Warehouse.at(tmp_path).mcap_path("rotate", "e1") == str(tmp_path / "mcap" / "rotate" / "e1.mcap")


def test_a_file_of_an_older_schema_reads_with_the_missing_columns_null(tmp_path: Path) -> None:
    new = pa.schema([("episode_id", pa.string()), ("n_steps", pa.int32()), ("image_format", pa.string())])
    old, current = tmp_path / "old.parquet", tmp_path / "current.parquet"
    pq.write_table(pa.table({"episode_id": ["a", "b"], "n_steps": pa.array([1, 2], pa.int32())}), old)
    row = {"episode_id": ["c"], "n_steps": pa.array([3], pa.int32()), "image_format": ["jpeg"]}
    pq.write_table(pa.table(row, schema=new), current)
    assert storage.read_parquet(str(old), schema=new).to_pylist() == [
        {"episode_id": "a", "n_steps": 1, "image_format": None},
        {"episode_id": "b", "n_steps": 2, "image_format": None},
    ]
    for path in (old, current):  # the direct read and pyarrow's dataset read agree
        for columns in (None, ["n_steps"]):
            direct = storage.read_parquet(str(path), schema=new, columns=columns)
            assert direct.equals(pq.read_table(path, schema=new, columns=columns, partitioning=None))
