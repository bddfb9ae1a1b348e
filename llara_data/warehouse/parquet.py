"""Atomic Parquet writes: a reader sees a table file whole or not at all.

Each file is written atomically (`storage.open_atomic`: a temporary name and a rename on
a local disk, one whole upload on an object store); the commit syncs a local disk once
before it makes a run's files current. A run names its files by its attempt, so they
stay invisible until the run commits them (`llara_data.warehouse.attempt`).

What rows are written into and read from is a `Warehouse` (its committed state, and direct
writes) or an `Attempt` (as of its own files): both say which files a table has
(`files_as_of`) and what a part's file is named (`part_file`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.parquet as pq

from llara_data import storage
from llara_data.warehouse.manifest import split_name
from llara_data.warehouse.tables import PARTITIONS, SCHEMAS, with_hf_features

if TYPE_CHECKING:
    from llara_data.warehouse.attempt import Tables

ROW_GROUP_ROWS = {"frames": 512}  # image rows are large; text rows are small
DEFAULT_ROW_GROUP_ROWS = 64 * 1024


def atomic_write_table(table: pa.Table, loc: str, row_group_rows: int, durable: bool = True) -> str:
    """Write one Parquet file at `loc`, atomically (`durable=False`: without an fsync)."""
    with storage.open_atomic(loc, durable) as handle:
        pq.write_table(table, handle, row_group_size=row_group_rows, compression="zstd")
    return loc


def write_rows(
    into: Tables,
    name: str,
    rows: Iterable[Mapping[str, Any]] | pa.Table,
    part: str,
    empty_partition: tuple[str, ...] = (),
) -> list[str]:
    """Write a table's rows as `<warehouse>/<name>/[col=value/]part-<part>[.<attempt>].parquet`.

    Rows are split by the table's hive partition columns; `part` names the unit of work
    (by position, not content), so a later write of the same unit supersedes this one
    rather than adding duplicates. Into an attempt, the files wait for its commit.
    No rows go to `empty_partition`'s directory (its partition values), so that an empty
    unit supersedes the file it wrote before.
    """
    schema = with_hf_features(SCHEMAS[name])
    # a table already in Arrow is written as is: no Python object per row
    table = rows.cast(schema) if isinstance(rows, pa.Table) else pa.Table.from_pylist(list(rows), schema=schema)
    keys = PARTITIONS.get(name, ())
    groups: dict[tuple[str, ...], pa.Table] = {}
    if keys and table.num_rows:
        values = list(zip(*(table.column(k).to_pylist() for k in keys), strict=True))
        for key in sorted(set(values)):
            mask = pa.array([v == key for v in values])
            groups[key] = table.filter(mask)
    else:
        groups[empty_partition if keys else ()] = table
    written = []
    for key, group in groups.items():
        directories = [f"{column}={value}" for column, value in zip(keys, key, strict=True)]
        rows_per_group = ROW_GROUP_ROWS.get(name, DEFAULT_ROW_GROUP_ROWS)
        loc = into.warehouse.path(name, *directories, into.part_file(part))
        written.append(atomic_write_table(group, loc, rows_per_group, durable=into.durable))
    return written


def read_table(of: Tables, name: str, part: str | None = None) -> pa.Table:
    """Rows of one table with its schema (all, or one part's): the current files, or as of
    an attempt, with the files it wrote and has not committed yet."""
    files = of.files_as_of(name)
    if part is not None:
        files = [f for f in files if split_name(f)[0] == part]
    if not files:
        return SCHEMAS[name].empty_table()
    return pa.concat_tables([storage.read_parquet(f, schema=SCHEMAS[name], partitioning=None) for f in files])
