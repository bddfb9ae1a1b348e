"""Read-only SQL over the warehouse, as `llara-data sql` offers it."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import duckdb

from llara_data import storage
from llara_data.warehouse.views import DATABASE_NAME, create_views

READ_STATEMENTS = {"SELECT", "EXPLAIN", "PRAGMA"}
FORMATS = ("table", "csv", "json")


class SqlError(ValueError):
    """A query the warehouse refuses or cannot answer; its message is for the user."""


def _statement_kinds(query: str) -> list[str]:
    try:
        statements = duckdb.extract_statements(query)
    except duckdb.Error as exc:
        raise SqlError(f"cannot parse SQL: {exc}".splitlines()[0]) from None
    if not statements:
        raise SqlError("no SQL statement given")
    return [s.type.name for s in statements]


def connect(warehouse: str | Path) -> duckdb.DuckDBPyConnection:
    """A connection to the warehouse's views, quiet (no progress bar): the database file,
    read-only, for a local warehouse; for a remote one, the same views made in memory over
    its URLs, read through its fsspec filesystem (so no DuckDB extension is needed)."""
    try:
        root = storage.location(warehouse)
        database = storage.join(root, DATABASE_NAME)
        found = storage.is_file(database)
    except (OSError, ValueError) as exc:
        raise SqlError(f"cannot read warehouse {warehouse}: {exc}".splitlines()[0]) from None
    if not found:
        raise SqlError(f"no warehouse at {root} (no {DATABASE_NAME}); run `llara-data run` first")
    if not storage.is_remote(root):
        con = duckdb.connect(database, read_only=True)
    else:
        con = duckdb.connect()
        create_views(root, con)
    con.execute("SET enable_progress_bar = false")
    return con


def query(warehouse: str | Path, sql: str) -> tuple[list[str], list[tuple[Any, ...]]]:
    """Run a reading statement; anything that would write is refused before it runs."""
    for kind in _statement_kinds(sql):
        if kind not in READ_STATEMENTS:
            raise SqlError(f"the warehouse is read-only here: {kind} statements are refused")
    con = connect(warehouse)
    try:
        result = con.execute(sql)
        columns = [d[0] for d in result.description or []]
        return columns, result.fetchall()
    except duckdb.Error as exc:
        raise SqlError(str(exc).splitlines()[0]) from None
    finally:
        con.close()


def render(columns: list[str], rows: list[tuple[Any, ...]], fmt: str) -> str:
    """Query output as an aligned table, CSV or JSON (a list of objects)."""
    if fmt == "json":
        return json.dumps([dict(zip(columns, r, strict=True)) for r in rows], default=str, indent=1)
    if fmt == "csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows(rows)
        return buffer.getvalue().rstrip("\n")
    cells = [[str(c) for c in columns]] + [["NULL" if v is None else str(v) for v in r] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip() for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(f"({len(rows)} row{'s' if len(rows) != 1 else ''})")
    return "\n".join(lines)
