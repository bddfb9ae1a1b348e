"""`llara.duckdb`: one view per table over its current Parquet files, written atomically.

Views list the files of the last commit by absolute path or URL, so the database works
from any working directory and never shows an uncommitted run; a table with no files yet
gets an empty view of the right columns, so every documented table exists. A remote
warehouse gets the database file too (for DuckDB clients that read its URLs themselves);
`llara-data sql` rebuilds the same views in memory there (`sql.connect`).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import duckdb

from llara_data import storage
from llara_data.warehouse.manifest import current_files
from llara_data.warehouse.tables import PARTITIONS, SCHEMAS

DATABASE_NAME = "llara.duckdb"


def _sql_string(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def view_sql(warehouse: str | Path, name: str, con: duckdb.DuckDBPyConnection) -> str:
    """The CREATE VIEW statement for one table."""
    files = current_files(warehouse, name)
    if files:
        listed = ", ".join(_sql_string(f) for f in files)
        hive = "true" if name in PARTITIONS else "false"
        return (
            f"CREATE OR REPLACE VIEW {name} AS SELECT * FROM read_parquet([{listed}], "
            f"hive_partitioning={hive}, union_by_name=true)"
        )
    relation = con.from_arrow(SCHEMAS[name].empty_table())
    columns = ", ".join(
        f'CAST(NULL AS {dtype}) AS "{column}"' for column, dtype in zip(relation.columns, relation.types, strict=True)
    )
    return f"CREATE OR REPLACE VIEW {name} AS SELECT {columns} WHERE false"


def create_views(warehouse: str | Path, con: duckdb.DuckDBPyConnection) -> None:
    """A view per table, in `con` (DuckDB reads the files as it makes a view: a remote
    warehouse's filesystem is registered with `con` for that)."""
    root = storage.location(warehouse)
    if storage.is_remote(root):
        con.register_filesystem(storage.filesystem(root))
    for name in SCHEMAS:
        con.execute(view_sql(root, name, con))


def publish_views(warehouse: str | Path) -> str:
    """(Re)write `<warehouse>/llara.duckdb` with a view per table; atomic by rename (or by
    one upload)."""
    root = storage.location(warehouse)
    scratch_dir = None if storage.is_remote(root) else root  # a local rename stays on one disk
    with tempfile.TemporaryDirectory(prefix=".views-", dir=scratch_dir) as scratch:
        database = Path(scratch) / DATABASE_NAME
        con = duckdb.connect(str(database))
        try:
            create_views(root, con)
            con.execute("CHECKPOINT")
        finally:
            con.close()
        final = storage.join(root, DATABASE_NAME)
        storage.put(database, final)
    return final
