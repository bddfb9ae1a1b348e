"""Read-only SQL over the warehouse, as `llara-data sql` offers it.

The boundary is DuckDB's own, not a keyword filter: the views are made in an in-memory
database from the manifest, resolved against the warehouse location given (so a copied
warehouse answers at once, whatever absolute paths its `llara.duckdb` holds); then file
access is cut to the warehouse's own files (`allowed_directories`, with
`enable_external_access` off) and the configuration locked, so no statement can write a
file outside it, read one, attach a database or load an extension. Inside the warehouse
only statements DuckDB parses as SELECT run (EXPLAIN, PRAGMA, COPY, CALL, ... are refused
before any connection), so nothing can write there either.

Results stream: rows are fetched in batches and written as they come, in every format.
"""

from __future__ import annotations

import csv
import io
import json
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TextIO

import duckdb

from llara_data import storage
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import MANIFEST
from llara_data.warehouse.views import DATABASE_NAME, create_views

READ_STATEMENTS = {"SELECT"}
FORMATS = ("table", "csv", "json")
BATCH_ROWS = 10_000
TABLE_WINDOW = 1_000  # rows the table format holds to size its columns; later rows keep those widths

Row = tuple[Any, ...]


class SqlError(ValueError):
    """A query the warehouse refuses or cannot answer; its message is for the user."""


def _one_line(text: str) -> str:
    return text.strip().splitlines()[0] if text.strip() else "empty error"


def _reading_statements(sql: str) -> list[duckdb.Statement]:
    """The parsed statements, all of them SELECTs, else SqlError before anything runs."""
    try:
        statements = duckdb.extract_statements(sql)
    except duckdb.Error as exc:
        raise SqlError(f"cannot parse SQL: {_one_line(str(exc))}") from None
    if not statements:
        raise SqlError("no SQL statement given")
    for statement in statements:
        kind = statement.type.name
        if kind not in READ_STATEMENTS:
            raise SqlError(f"the warehouse is read-only here: {kind} statements are refused (only SELECT runs)")
    return statements


def connect(warehouse: Warehouse) -> duckdb.DuckDBPyConnection:
    """An in-memory connection holding a view per table over the warehouse's current files,
    able to read those files and nothing else, with its configuration locked."""
    try:
        found = storage.is_file(warehouse.path(MANIFEST)) or storage.is_file(warehouse.path(DATABASE_NAME))
    except (OSError, ValueError) as exc:
        raise SqlError(f"cannot read warehouse {warehouse}: {_one_line(str(exc))}") from None
    if not found:
        raise SqlError(f"no warehouse at {warehouse} (no {MANIFEST}); run `llara-data run` first")
    con = duckdb.connect(config={"autoinstall_known_extensions": False, "autoload_known_extensions": False})
    try:
        create_views(warehouse, con)
        con.execute("SET allowed_directories = [?]", [warehouse.root.rstrip("/") + "/"])
        con.execute("SET enable_external_access = false")
        con.execute("SET enable_progress_bar = false")
        con.execute("SET lock_configuration = true")
    except duckdb.Error as exc:
        con.close()
        raise SqlError(f"cannot read warehouse {warehouse}: {_one_line(str(exc))}") from None
    return con


def _execute(con: duckdb.DuckDBPyConnection, statements: list[duckdb.Statement]) -> duckdb.DuckDBPyConnection:
    """Run checked reading statements on `con`, returning the last one's result; errors are SqlError."""
    try:
        for statement in statements[:-1]:
            con.execute(statement)
        return con.execute(statements[-1])
    except duckdb.Error as exc:
        raise SqlError(_one_line(str(exc))) from None


def _batches(result: duckdb.DuckDBPyConnection, batch_rows: int) -> Iterator[list[Row]]:
    try:
        while rows := result.fetchmany(batch_rows):
            yield rows
    except duckdb.Error as exc:
        raise SqlError(_one_line(str(exc))) from None


@contextmanager
def stream(warehouse: Warehouse, sql: str, batch_rows: int = BATCH_ROWS) -> Iterator[tuple[list[str], Iterator[list[Row]]]]:
    """(columns, batches of rows) of a reading statement (the last, if several), fetched a
    batch at a time so a result of any size runs in flat memory; errors are SqlError."""
    statements = _reading_statements(sql)  # refused before the warehouse is opened
    con = connect(warehouse)
    try:
        result = _execute(con, statements)
        yield [d[0] for d in result.description or []], _batches(result, batch_rows)
    finally:
        con.close()


def query(warehouse: Warehouse, sql: str) -> tuple[list[str], list[Row]]:
    """Run a reading statement and hold its (small) result; anything else is refused."""
    return queries(warehouse, [sql])[0]


def queries(warehouse: Warehouse, sqls: Sequence[str]) -> list[tuple[list[str], list[Row]]]:
    """`query` for several statements over one connection, so the views are made once."""
    checked = [_reading_statements(sql) for sql in sqls]
    con = connect(warehouse)
    try:
        out = []
        for statements in checked:
            result = _execute(con, statements)
            columns = [d[0] for d in result.description or []]
            out.append((columns, [row for batch in _batches(result, BATCH_ROWS) for row in batch]))
        return out
    finally:
        con.close()


def statement_text(statement: str | None, file: Path | None, stdin: TextIO | None = None) -> str:
    """The query from the command line: the statement, `-` for stdin, or a file's text (a
    long query cannot pass as one argument)."""
    if (statement is None) == (file is None):
        raise SqlError("give one query: a statement, - to read it from stdin, or --file FILE")
    if file is not None:
        try:
            return file.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise SqlError(f"cannot read {file}: {getattr(exc, 'strerror', None) or exc}") from None
    return (stdin or sys.stdin).read() if statement == "-" else str(statement)


def _cell(value: Any) -> str:
    return "NULL" if value is None else str(value)


def _write_table(columns: list[str], batches: Iterator[list[Row]], out: TextIO) -> int:
    """Aligned to the widest cell of the header and the first TABLE_WINDOW rows (the window
    is held, the rest printed as it comes, so memory stays bounded)."""
    window: list[list[str]] = []
    for batch in batches:
        window += [[_cell(v) for v in row] for row in batch]
        if len(window) >= TABLE_WINDOW:
            break
    cells = [[str(c) for c in columns], *window]
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]

    def lines(rows: list[list[str]]) -> str:
        return "".join("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip() + "\n" for row in rows)

    out.write(lines(cells[:1]) + "  ".join("-" * w for w in widths) + "\n" + lines(window))
    count = len(window)
    for batch in batches:
        out.write(lines([[_cell(v) for v in row] for row in batch]))
        count += len(batch)
    out.write(f"({count} row{'s' if count != 1 else ''})\n")
    return count


_JSON_SCALAR = json.JSONEncoder(default=str).encode  # the C encoder: no indent needed for one value


def _json_value(value: Any) -> str:
    if isinstance(value, (list, tuple, dict)):  # nested: indented as one level deeper
        return json.dumps(value, default=str, indent=1).replace("\n", "\n  ")
    return _JSON_SCALAR(value)


def _write_json(columns: list[str], batches: Iterator[list[Row]], out: TextIO) -> int:
    """The same text as `json.dumps([dict(zip(columns, row)) ...], indent=1)`, written an
    object at a time (a repeated column name keeps its last value, as a dict would)."""
    last = {name: i for i, name in enumerate(columns)}
    keys = [(f'  {json.dumps(name)}: ', last[name]) for name in dict.fromkeys(columns)]
    count = 0
    out.write("[")
    for batch in batches:
        objects = [
            " {\n" + ",\n".join(key + _json_value(row[i]) for key, i in keys) + "\n }" if keys else " {}" for row in batch
        ]
        if objects:
            out.write(("\n" if count == 0 else ",\n") + ",\n".join(objects))
        count += len(batch)
    out.write("\n]\n" if count else "]\n")
    return count


def _write_csv(columns: list[str], batches: Iterator[list[Row]], out: TextIO) -> int:
    chunk = io.StringIO()
    writer = csv.writer(chunk, lineterminator="\n")
    writer.writerow(columns)
    count = 0
    for batch in batches:
        writer.writerows(batch)
        count += len(batch)
        out.write(chunk.getvalue())
        chunk.seek(0)
        chunk.truncate()
    out.write(chunk.getvalue())
    return count


def write_result(columns: list[str], batches: Iterator[list[Row]], fmt: str, out: TextIO) -> int:
    """Write a result as an aligned table, CSV or JSON (a list of objects) as its batches
    come, one write per batch (an unbuffered stdout stays fast); returns the row count."""
    writers = {"table": _write_table, "csv": _write_csv, "json": _write_json}
    return writers[fmt](columns, batches, out)


def render(columns: list[str], rows: list[Row], fmt: str) -> str:
    """A held result as text in one of FORMATS (no final newline)."""
    buffer = io.StringIO()
    write_result(columns, iter([rows]), fmt, buffer)
    return buffer.getvalue().removesuffix("\n")
