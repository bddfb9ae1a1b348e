"""`llara.duckdb`: one view per table over its current Parquet files, written atomically.

Views list the files of the last commit by absolute path or URL, so the database works
from any working directory and never shows an uncommitted run; a table with no files yet
gets an empty view of the right columns, so every documented table exists. A remote
warehouse gets the database file too (for DuckDB clients that read its URLs themselves);
`llara-data sql` rebuilds the same views in memory from the manifest, whose paths are
relative to the warehouse root (`sql.connect`).

A warehouse can move (`cp -r`, `rsync`, a copy to a bucket): the view `warehouse_info`
records the root the database was built for, and any llara-data command that meets the
database somewhere else rebuilds it for where it now is (`refresh_if_moved`).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import duckdb

from llara_data import storage
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import current_files
from llara_data.warehouse.tables import PARTITIONS, SCHEMAS

DATABASE_NAME = "llara.duckdb"
INFO_VIEW = "warehouse_info"  # one row: the root the views were built for


def _sql_string(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def view_sql(warehouse: Warehouse, name: str, con: duckdb.DuckDBPyConnection) -> str:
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


def create_views(warehouse: Warehouse, con: duckdb.DuckDBPyConnection) -> None:
    """A view per table, in `con` (DuckDB reads the files as it makes a view: a remote
    warehouse's filesystem is registered with `con` for that), and `warehouse_info`."""
    if warehouse.remote:
        con.register_filesystem(warehouse.store)
    for name in SCHEMAS:
        con.execute(view_sql(warehouse, name, con))
    con.execute(f"CREATE OR REPLACE VIEW {INFO_VIEW} AS SELECT {_sql_string(warehouse.root)} AS root")


def built_for(warehouse: Warehouse) -> str | None:
    """The root the warehouse's `llara.duckdb` was built for (None: no database, or one made
    before `warehouse_info` existed, or unreadable)."""
    database = warehouse.path(DATABASE_NAME)
    if warehouse.remote or not os.path.isfile(database):
        return None  # a remote database is only for outside clients; sql builds its own views
    try:
        con = duckdb.connect(database, read_only=True)
    except duckdb.Error:
        return None
    try:
        found = con.execute(f"SELECT root FROM {INFO_VIEW}").fetchone()
    except duckdb.Error:
        found = None
    finally:
        con.close()
    return found[0] if found else None


def refresh_if_moved(warehouse: Warehouse) -> bool:
    """Rebuild `llara.duckdb` when it was built for another location (the warehouse was
    copied or moved); True when it did. A warehouse this user cannot write is left as it is."""
    before = built_for(warehouse)
    if before is None or before == warehouse.root:
        return False
    try:
        publish_views(warehouse)
    except OSError:
        return False
    return True


def publish_views(warehouse: Warehouse) -> str:
    """(Re)write `<warehouse>/llara.duckdb` with a view per table; atomic by rename (or by
    one upload)."""
    scratch_dir = None if warehouse.remote else warehouse.root  # a local rename stays on one disk
    with tempfile.TemporaryDirectory(prefix=".views-", dir=scratch_dir) as scratch:
        database = Path(scratch) / DATABASE_NAME
        con = duckdb.connect(str(database))
        try:
            create_views(warehouse, con)
            con.execute("CHECKPOINT")
        finally:
            con.close()
        final = warehouse.path(DATABASE_NAME)
        storage.put(database, final)
    return final
