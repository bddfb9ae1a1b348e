"""`llara-data sql` is read-only by DuckDB's own boundary, answers from a copied warehouse,
and streams its results (issue 20, defects 1 and 10; issue 15)."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from llara_data.annotate.rows import episode_rows
from llara_data.warehouse import sql
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.sql import SqlError, query, render, statement_text, stream, write_result
from llara_data.warehouse.views import publish_views
from tests.conftest import make_episode

CLI = Path(sys.executable).with_name("llara-data")
ATTEMPT = "20990101T000000000000x1"


@pytest.fixture
def warehouse(tmp_path: Path) -> Path:
    """A committed two-episode warehouse (manifest, Parquet, llara.duckdb)."""
    root = tmp_path / "wh"
    attempt = Attempt(Warehouse.at(root), ATTEMPT)
    for seed in (0, 1):
        for name, rows in episode_rows(make_episode(seed), f"ep{seed}", f"ep{seed}.mcap").items():
            write_rows(attempt, name, rows, f"p{seed}")
    attempt.commit()
    publish_views(Warehouse.at(root))
    return root


def llara(*args: str, cwd: Path, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CLI, *args], capture_output=True, text=True, cwd=cwd, input=stdin, timeout=120)


def _files(where: Path) -> set[Path]:
    return {p for p in where.rglob("*")}


def _refusals(wh: Path, outside: Path) -> list[str]:
    """Every statement family that could write (or reach beyond the warehouse)."""
    dump = outside / "dump"
    dump.mkdir()
    (dump / "schema.sql").write_text(f"COPY (SELECT 'pwned' AS x) TO '{outside}/from-import.csv';\n")
    (dump / "load.sql").write_text("")
    secret = outside / "secret.txt"
    secret.write_text("secret")
    return [
        f"EXPLAIN ANALYZE COPY (SELECT 'x' AS x) TO '{outside}/explain.csv'",
        "EXPLAIN SELECT 1",
        f"PRAGMA import_database('{dump}')",
        "PRAGMA version",
        f"COPY (SELECT 1 AS a) TO '{outside}/copy.csv'",
        f"COPY (SELECT * FROM episodes) TO '{wh}/episodes.csv'",  # inside the warehouse
        f"EXPORT DATABASE '{outside}/export'",
        f"ATTACH '{outside}/other.duckdb' AS other",
        "DETACH memory",
        "INSTALL httpfs",
        "LOAD httpfs",
        "SET enable_external_access = true",
        "RESET lock_configuration",
        "CALL pragma_version()",
        "CREATE TABLE t AS SELECT 1 AS a",
        "CREATE OR REPLACE VIEW episodes AS SELECT 1 AS a",
        "DROP VIEW episodes",
        "DELETE FROM episodes",
        "UPDATE episodes SET task = 'x'",
        "INSERT INTO episodes SELECT * FROM episodes",
        "CHECKPOINT",
        "VACUUM",
        "PIVOT episodes ON task USING count(*)",
        f"SELECT 1; COPY (SELECT 1 AS a) TO '{outside}/second.csv'",
        # SELECTs that reach past the warehouse's own files meet the file boundary
        f"SELECT * FROM read_text('{secret}')",
        f"SELECT * FROM read_blob('{wh}/../secret.txt')",
        f"SELECT * FROM read_csv('{secret}')",
        "SELECT * FROM glob('/*')",
        f"SELECT * FROM query('COPY (SELECT 1 AS a) TO ''{wh}/q.csv''')",
        "SELECT * FROM 'https://example.com/x.parquet'",
    ]


def test_every_writing_or_escaping_statement_is_refused(warehouse: Path, tmp_path: Path) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    statements = _refusals(warehouse, outside)
    before_outside, before_wh = _files(outside), _files(warehouse)
    for statement in statements:
        with pytest.raises(SqlError) as refused:
            query(Warehouse.at(warehouse), statement)
        assert "\n" not in str(refused.value), statement
    assert _files(outside) == before_outside and _files(warehouse) == before_wh
    assert query(Warehouse.at(warehouse), "SELECT count(*) FROM episodes")[1] == [(2,)]  # views untouched


def test_the_configuration_cannot_be_unlocked_by_a_select(warehouse: Path) -> None:
    setting = "SELECT current_setting('enable_external_access'), current_setting('lock_configuration')"
    assert query(Warehouse.at(warehouse), setting)[1] == [(False, True)]


def test_selects_may_read_the_warehouses_own_files(warehouse: Path) -> None:
    direct = f"SELECT count(*) FROM read_parquet('{warehouse}/episodes/**/*.parquet')"
    assert query(Warehouse.at(warehouse), direct)[1] == [(2,)]
    assert query(Warehouse.at(warehouse), "WITH e AS (SELECT * FROM episodes) FROM e SELECT count(*)")[1] == [(2,)]
    assert query(Warehouse.at(warehouse), "DESCRIBE episodes")[0][0] == "column_name"  # DESCRIBE parses as a SELECT


def test_the_console_refuses_explain_analyze_copy_in_one_line(warehouse: Path, tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    result = llara("sql", f"EXPLAIN ANALYZE COPY (SELECT 'x' AS x) TO '{target}'", "--warehouse", str(warehouse), cwd=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "read-only" in result.stderr and "Traceback" not in result.stderr
    assert not target.exists()


def test_a_copied_warehouse_answers_the_same_sql_at_once(warehouse: Path, tmp_path: Path) -> None:
    statement = "SELECT e.episode_id, count(*) FROM episodes e JOIN boxes b USING (episode_id) GROUP BY 1 ORDER BY 1"
    expected = query(Warehouse.at(warehouse), statement)
    copy = tmp_path / "elsewhere" / "copied"
    shutil.copytree(warehouse, copy)
    shutil.rmtree(warehouse)  # its llara.duckdb names files that are gone now
    assert query(Warehouse.at(copy), statement) == expected
    result = llara("sql", statement, "--warehouse", str(copy), "--format", "csv", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[1:] == [f"{a},{b}" for a, b in expected[1]]


def test_results_come_in_batches(warehouse: Path) -> None:
    with stream(Warehouse.at(warehouse), "SELECT range AS i FROM range(10)", batch_rows=3) as (columns, batches):
        sizes = [len(b) for b in batches]
    assert columns == ["i"] and sizes == [3, 3, 3, 1]


@pytest.mark.parametrize("fmt", ["table", "csv", "json"])
def test_streamed_output_matches_the_held_rendering(fmt: str, monkeypatch) -> None:
    monkeypatch.setattr(sql, "TABLE_WINDOW", 2)  # widths from the first two rows, the rest as they come
    columns, rows = ["i", "name"], [(i, None if i % 3 == 0 else f"n{i}") for i in range(7)]
    out = io.StringIO()
    assert write_result(columns, iter([rows[:3], rows[3:5], rows[5:]]), fmt, out) == 7
    text = out.getvalue()
    if fmt == "json":
        assert json.loads(text) == [{"i": i, "name": n} for i, n in rows]
    elif fmt == "csv":
        assert text.splitlines() == ["i,name"] + [f"{i},{'' if n is None else n}" for i, n in rows]
    else:
        lines = text.splitlines()
        assert lines[0].split() == columns and lines[-1] == "(7 rows)" and len(lines) == 7 + 3
        assert lines[2] == "0  NULL"
    assert render(columns, rows, fmt) + "\n" == text  # held and streamed agree


def test_the_query_can_come_from_a_file_or_stdin(warehouse: Path, tmp_path: Path) -> None:
    big = "/* " + "padding " * 40_000 + "*/ SELECT count(*) AS n FROM episodes"  # 320 kB: past Linux's 128 kB argument
    query_file = tmp_path / "q.sql"
    query_file.write_text(big)
    by_file = llara("sql", "--file", str(query_file), "--warehouse", str(warehouse), "--format", "csv", cwd=tmp_path)
    assert by_file.returncode == 0 and by_file.stdout == "n\n2\n", by_file.stderr
    by_stdin = llara("sql", "-", "--warehouse", str(warehouse), "--format", "json", cwd=tmp_path, stdin=big)
    assert by_stdin.returncode == 0 and json.loads(by_stdin.stdout) == [{"n": 2}], by_stdin.stderr
    for statement, file in ((None, None), ("SELECT 1", query_file), (None, tmp_path / "none.sql")):
        with pytest.raises(SqlError, match="give one query|cannot read"):
            statement_text(statement, file)



def test_the_connection_itself_cannot_write_or_unlock(warehouse: Path, tmp_path: Path) -> None:
    """The file boundary holds even for a statement the type check never saw."""
    import duckdb

    con = sql.connect(Warehouse.at(warehouse))
    try:
        for statement in (
            f"COPY (SELECT 1 AS a) TO '{tmp_path}/boundary.csv'",
            f"ATTACH '{tmp_path}/boundary.duckdb'",
            "SET enable_external_access = true",
            "SET allowed_directories = ['/']",
            "SET lock_configuration = false",
        ):
            with pytest.raises(duckdb.Error):
                con.execute(statement)
        assert con.execute("SELECT count(*) FROM episodes").fetchall() == [(2,)]
    finally:
        con.close()
    assert not list(tmp_path.glob("boundary*"))
