"""Atomic Parquet writes: a reader sees a table file whole or not at all.

Each file is written atomically (`storage.open_atomic`: a temporary name and a rename on
a local disk, one whole upload on an object store); the commit syncs a local disk once
before it makes a run's files current. A run names its files by its attempt, so they
stay invisible until the run commits them (`llara_data.warehouse.manifest`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from llara_data import storage
from llara_data.warehouse.manifest import files_as_of, split_name
from llara_data.warehouse.tables import PARTITIONS, SCHEMAS, with_hf_features

ROW_GROUP_ROWS = {"frames": 512}  # image rows are large; text rows are small
DEFAULT_ROW_GROUP_ROWS = 64 * 1024


def atomic_write_table(table: pa.Table, loc: str, row_group_rows: int, durable: bool = True) -> str:
    """Write one Parquet file at `loc`, atomically (`durable=False`: without an fsync)."""
    with storage.open_atomic(loc, durable) as handle:
        pq.write_table(table, handle, row_group_size=row_group_rows, compression="zstd")
    return loc


def write_rows(
    warehouse: str | Path,
    name: str,
    rows: Iterable[Mapping[str, Any]] | pa.Table,
    part: str,
    attempt: str | None = None,
    empty_partition: tuple[str, ...] = (),
) -> list[str]:
    """Write a table's rows as `<warehouse>/<name>/[col=value/]part-<part>[.<attempt>].parquet`.

    Rows are split by the table's hive partition columns; `part` names the unit of work
    (by position, not content), so a later write of the same unit supersedes this one
    rather than adding duplicates. With `attempt`, the files wait for that run's commit.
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
    root = storage.location(warehouse)
    for key, group in groups.items():
        directories = [f"{column}={value}" for column, value in zip(keys, key, strict=True)]
        filename = f"part-{part}.{attempt}.parquet" if attempt else f"part-{part}.parquet"
        rows_per_group = ROW_GROUP_ROWS.get(name, DEFAULT_ROW_GROUP_ROWS)
        loc = storage.join(root, name, *directories, filename)
        # an attempt's files need no fsync each: its commit syncs the disk once before naming them
        written.append(atomic_write_table(group, loc, rows_per_group, durable=attempt is None))
    return written


def read_table(warehouse: str | Path, name: str, part: str | None = None, attempt: str | None = None) -> pa.Table:
    """Rows of one table with its schema: the current files (all, or one part's), or with
    `attempt` the files that run attempt wrote and has not committed yet."""
    files = files_as_of(warehouse, name, attempt)
    if part is not None:
        files = [f for f in files if split_name(f)[0] == part]
    if not files:
        return SCHEMAS[name].empty_table()
    return pa.concat_tables([storage.read_parquet(f, schema=SCHEMAS[name], partitioning=None) for f in files])
