"""`info.json`: the warehouse's description of itself, as LeRobot's `meta/info.json`
describes a dataset, so that a reader with a JSON parser alone knows what the tables hold.

It records the layout's format version (a string), the code version that made the last
commit, the attempt that commit made current, and per table its columns (Arrow types),
partition columns, rows and files (each with its rows; paths relative to the root, so the
warehouse stays relocatable). It is written with every commit, right after the manifest,
to a temporary name and renamed: it names the manifest's `attempt`, so a reader can tell
the description of the current commit from one a commit cut between the two renames left
behind (the next commit, or `llara-data migrate`, writes it again).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import pyarrow.parquet as pq

from llara_data import storage
from llara_data.warehouse.manifest import MANIFEST, split_name
from llara_data.warehouse.tables import PARTITIONS, SCHEMAS

if TYPE_CHECKING:
    from llara_data.warehouse.layout import Warehouse

INFO = "info.json"
LAYOUT = {  # where things live, as `warehouse/README.md` documents them
    "manifest": MANIFEST,
    "views": "llara.duckdb",
    "tables": "<table>/[<column>=<value>/]part-<part>[.<attempt>].parquet",
    "mcap": "mcap/<task>/<episode_id>.mcap",
    "audit": "audit/<run_id>.rrd",
}


def load_info(warehouse: Warehouse) -> dict[str, Any] | None:
    """The warehouse's description, or None where it has none (before its first commit, or
    a warehouse of format 1)."""
    try:
        return json.loads(storage.read_text(warehouse.path(INFO)))
    except FileNotFoundError:
        return None


def describe(warehouse: Warehouse, manifest: dict[str, Any], code_version: str) -> dict:
    """The description of the commit `manifest` records (its tables' files relative to the
    root). A file an attempt wrote never changes, so its rows are taken from the last
    description that lists it; any other file's are read from its Parquet footer."""
    known = {
        path: rows
        for table in (load_info(warehouse) or {}).get("tables", {}).values()
        for path, rows in table.get("files", {}).items()
        if split_name(path)[1] is not None
    }
    described = {}
    for name, schema in SCHEMAS.items():
        files = {f: known[f] if f in known else _rows(warehouse.path(f)) for f in manifest["tables"].get(name, [])}
        described[name] = {
            "rows": sum(files.values()),
            "columns": {field.name: str(field.type) for field in schema},
            "partitioned_by": list(PARTITIONS.get(name, ())),
            "files": files,
        }
    return {
        "format_version": str(manifest["format_version"]),
        "code_version": code_version,
        "attempt": manifest.get("attempt", ""),
        "layout": LAYOUT,
        "tables": described,
    }


def write_info(warehouse: Warehouse, info: dict) -> None:
    """Replace `info.json`, atomically."""
    storage.write_bytes(warehouse.path(INFO), json.dumps(info, indent=1, sort_keys=True).encode())


def _rows(location: str) -> int:
    with storage.open_read(location) as handle:
        return pq.read_metadata(handle).num_rows
