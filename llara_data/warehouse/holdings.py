"""What a warehouse already holds, in the units the stages work in: what `llara-data annotate`
and `llara-data generate` redo over a warehouse without simulating or importing anything.

A part (one simulated shard, one import unit) is known by its `episodes` part file, which
lists the MCAP file of every episode annotated in it, and by its `annotate/<part>` unit in
the manifest, whose key the datasets generated from it depend on.
"""

from __future__ import annotations

from llara_data import storage
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import current_files, load_units, split_name


def mcaps_by_part(warehouse: Warehouse) -> dict[str, list[str]]:
    """part -> the MCAP locations of its episodes (in the order they were annotated), for
    every part of the last commit."""
    parts: dict[str, list[str]] = {}
    for loc in current_files(warehouse, "episodes"):
        part = split_name(loc)[0]
        stored = storage.read_parquet(loc, columns=["mcap_path"])["mcap_path"].to_pylist()
        parts.setdefault(part, []).extend(warehouse.resolve(p) for p in stored if p)
    return dict(sorted(parts.items()))


def annotated_parts(warehouse: Warehouse) -> dict[str, str]:
    """part -> the key of its last annotation, for every part that has episodes."""
    units = load_units(warehouse)
    held = mcaps_by_part(warehouse)
    return {part: units[f"annotate/{part}"]["key"] for part in held if f"annotate/{part}" in units}


def datasets_by_part(warehouse: Warehouse) -> dict[str, list[str]]:
    """dataset -> the parts it was generated over (from the manifest's generate units)."""
    out: dict[str, list[str]] = {}
    for name in load_units(warehouse):
        kind, _, rest = name.partition("/")
        if kind == "generate":
            dataset, _, part = rest.rpartition("/")
            out.setdefault(dataset, []).append(part)
    return {dataset: sorted(parts) for dataset, parts in sorted(out.items())}
