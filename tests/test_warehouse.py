"""Parquet writes, DuckDB views and the read-only SQL front door."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from llara_data.annotate.rows import episode_rows
from llara_data.warehouse import parquet
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table, write_rows
from llara_data.warehouse.sql import SqlError, query, render
from llara_data.warehouse.tables import SCHEMAS
from llara_data.warehouse.views import publish_views
from tests.conftest import make_episode


@pytest.fixture
def warehouse(tmp_path: Path) -> Path:
    for seed in (0, 1):
        for name, rows in episode_rows(make_episode(seed), f"ep{seed}", f"ep{seed}.mcap").items():
            write_rows(Warehouse.at(tmp_path), name, rows, f"p{seed}")
    publish_views(Warehouse.at(tmp_path))
    return tmp_path


def test_every_table_has_a_view_even_when_empty(warehouse: Path) -> None:
    for name in SCHEMAS:
        columns, _ = query(Warehouse.at(warehouse), f"SELECT * FROM {name} LIMIT 0")
        assert set(SCHEMAS[name].names) <= set(columns)
    assert query(Warehouse.at(warehouse), "SELECT count(*) FROM rejects")[1] == [(0,)]
    assert query(Warehouse.at(warehouse), "SELECT count(*) FROM episodes")[1] == [(2,)]


def test_views_work_from_another_directory(warehouse: Path, tmp_path_factory, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    assert query(Warehouse.at(warehouse), "SELECT count(DISTINCT task) FROM episodes")[1] == [(1,)]


def test_partitioned_tables_are_hive_directories_with_columns_kept(warehouse: Path) -> None:
    (part,) = (warehouse / "episodes").glob("task=*/part-p0.parquet")
    assert part.parent.name == "task=visual_manipulation"
    assert "task" in pq.read_schema(part).names


def test_rewriting_a_part_replaces_it(warehouse: Path) -> None:
    rows = episode_rows(make_episode(0), "ep0", "ep0.mcap")["episodes"]
    write_rows(Warehouse.at(warehouse), "episodes", rows, "p0")
    assert read_table(Warehouse.at(warehouse), "episodes").num_rows == 2


def test_a_failed_write_leaves_the_previous_file(warehouse: Path, monkeypatch) -> None:
    before = read_table(Warehouse.at(warehouse), "boxes", "p0")

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(parquet.pq, "write_table", boom)
    with pytest.raises(OSError):
        write_rows(Warehouse.at(warehouse), "boxes", before.to_pylist()[:1], "p0")
    assert read_table(Warehouse.at(warehouse), "boxes", "p0").equals(before)
    assert not [p for p in warehouse.rglob("*") if p.name.endswith(".tmp")]


@pytest.mark.parametrize(
    "statement",
    ["DELETE FROM episodes", "DROP VIEW episodes", "COPY (SELECT 1) TO 'out.csv'", "ATTACH 'other.db'", "CREATE TABLE t (a INT)"],
)
def test_writing_statements_are_refused(warehouse: Path, statement: str) -> None:
    with pytest.raises(SqlError, match="read-only"):
        query(Warehouse.at(warehouse), statement)
    assert not (warehouse / "out.csv").exists()


def test_bad_sql_and_missing_warehouse_give_one_line_errors(warehouse: Path, tmp_path_factory) -> None:
    with pytest.raises(SqlError) as exc:
        query(Warehouse.at(warehouse), "SELECT * FROM nowhere")
    assert "\n" not in str(exc.value)
    with pytest.raises(SqlError, match="no warehouse"):
        query(Warehouse.at(tmp_path_factory.mktemp("empty")), "SELECT 1")


def test_render_formats() -> None:
    columns, rows = ["a", "b"], [(1, "x"), (2, None)]
    assert render(columns, rows, "csv") == "a,b\n1,x\n2,"
    assert '"b": null' in render(columns, rows, "json")
    assert render(columns, rows, "table").splitlines()[-1] == "(2 rows)"


def test_an_uncommitted_attempt_is_invisible_and_cleared_by_the_next_commit(warehouse: Path) -> None:
    from llara_data.warehouse.manifest import part_files

    before = {name: read_table(Warehouse.at(warehouse), name) for name in SCHEMAS}
    views_before = query(Warehouse.at(warehouse), "SELECT episode_id, frame, view, object_id FROM boxes ORDER BY ALL")
    killed = "20990101T000000000000x1"
    rows = episode_rows(make_episode(7), "ep7", "ep7.mcap")
    for name, table_rows in rows.items():
        write_rows(Attempt(Warehouse.at(warehouse), killed), name, table_rows, "p0")  # would supersede p0, had it committed
    assert all(read_table(Warehouse.at(warehouse), name).equals(table) for name, table in before.items())
    assert query(Warehouse.at(warehouse), "SELECT episode_id, frame, view, object_id FROM boxes ORDER BY ALL") == views_before

    Attempt(Warehouse.at(warehouse), "20990101T000000000001x2").commit()  # the next run commits nothing of its own
    publish_views(Warehouse.at(warehouse))
    assert all(read_table(Warehouse.at(warehouse), name).equals(table) for name, table in before.items())
    assert not [p for name in SCHEMAS for p in part_files(Warehouse.at(warehouse), name) if killed in Path(p).name]


def test_a_commit_supersedes_a_shard_and_removes_the_old_file(warehouse: Path) -> None:
    from llara_data.warehouse.manifest import part_files

    attempt = Attempt(Warehouse.at(warehouse), "20990101T000000000000x1")
    rows = episode_rows(make_episode(7), "ep7", "ep7.mcap")
    for name, table_rows in rows.items():
        write_rows(attempt, name, table_rows, "p0")
    attempt.commit()
    publish_views(Warehouse.at(warehouse))
    assert sorted(query(Warehouse.at(warehouse), "SELECT episode_id FROM episodes ORDER BY 1")[1]) == [("ep1",), ("ep7",)]
    names = sorted(Path(p).name for p in part_files(Warehouse.at(warehouse), "episodes"))
    assert names == [f"part-p0.{attempt.name}.parquet", "part-p1.parquet"]


def test_one_writer_at_a_time(tmp_path: Path) -> None:
    """Another process is refused (or waits); this process may take its own lock again, as the
    CLI does before it starts the flow that takes it too."""
    from llara_data.warehouse.manifest import writer_lock

    other = (
        "import sys; from llara_data.warehouse.layout import Warehouse\n"
        "from llara_data.warehouse.manifest import WarehouseBusy, writer_lock\n"
        "try:\n    ctx = writer_lock(Warehouse.at(sys.argv[1])); ctx.__enter__(); print('got it')\n"
        "except WarehouseBusy as exc: print(exc)"
    )
    with writer_lock(Warehouse.at(tmp_path)):
        with writer_lock(Warehouse.at(tmp_path)):  # re-entrant within the holder
            pass
        refused = subprocess.run([sys.executable, "-c", other, str(tmp_path)], capture_output=True, text=True)
        assert "in use by another run" in refused.stdout, refused.stdout + refused.stderr
    taken = subprocess.run([sys.executable, "-c", other, str(tmp_path)], capture_output=True, text=True)
    assert taken.stdout.strip() == "got it", taken.stdout + taken.stderr


def test_a_remote_lock_broken_and_retaken_is_left_to_its_new_holder(tmp_path: Path) -> None:
    """An object store's lock is an object: a run whose lock was broken (`--break-lock`) and
    taken by another run must not delete that run's lock when it ends."""
    import json

    from llara_data import storage
    from llara_data.warehouse.manifest import LOCK, writer_lock

    root = Warehouse.at(f"memory://llara-lock-{tmp_path.name}/wh")
    lock = root.path(LOCK)
    with writer_lock(root):
        mine = json.loads(storage.read_text(lock))
        storage.remove(lock)  # broken by hand, as --break-lock does
        newcomer = {**mine, "token": "the-new-holder"}
        assert storage.create_exclusive(lock, json.dumps(newcomer).encode())
    assert json.loads(storage.read_text(lock)) == newcomer  # still the new holder's
    storage.remove(lock)
    with writer_lock(root):
        pass
    assert not storage.exists(lock)  # its own lock, it does remove
