"""A run attempt: the files one run writes beside the committed ones, under its own name,
invisible to readers until `commit` makes them current in one rename, or `discard`ed.

Stages of a running attempt read through it (`files_as_of`), so a unit the run did not
redo reads as it was, and write into it (`warehouse.parquet.write_rows(attempt, ...)`), so
that nothing they write shows before the run commits.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from datetime import UTC, datetime

from llara_data import storage
from llara_data.version import code_version
from llara_data.warehouse.info import describe, write_info
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import (
    FORMAT_VERSION,
    check_format,
    current_files,
    is_part,
    load_units,
    part_files,
    split_name,
    write_manifest,
)
from llara_data.warehouse.tables import SCHEMAS


@dataclass(frozen=True)
class Attempt:
    """One run attempt's files in `warehouse`, named `name` (unique, sortable, free of dots)."""

    warehouse: Warehouse
    name: str

    @classmethod
    def new(cls, warehouse: Warehouse) -> Attempt:
        return cls(warehouse, f"{datetime.now(UTC):%Y%m%dT%H%M%S%f}x{os.getpid()}")

    durable = False  # an attempt's files need no fsync each: its commit syncs the disk once before naming them

    def part_file(self, part: str) -> str:
        """The file name of a part this attempt writes."""
        return f"part-{part}.{self.name}.parquet"

    def files(self, table: str) -> list[str]:
        """The files this attempt wrote for `table` (not yet committed)."""
        return [p for p in part_files(self.warehouse, table) if split_name(p)[1] == self.name]

    def files_as_of(self, table: str) -> list[str]:
        """The files of `table` as they will be once this attempt commits: the current ones,
        each superseded by the attempt's file of the same directory and shard."""
        entries = {self._key(p): p for p in current_files(self.warehouse, table)}
        for loc in self.files(table):
            entries[self._key(loc)] = loc
        return sorted(entries.values())

    def _key(self, loc: str) -> tuple[str, str]:
        return storage.relative(storage.parent(loc), self.warehouse.root), split_name(loc)[0]

    def remove_part(self, table: str, part: str) -> None:
        """Remove the files this attempt wrote for one part of `table`."""
        for loc in self.files(table):
            if split_name(loc)[0] == part:
                storage.remove(loc)

    def commit(
        self, tables: tuple[str, ...] | None = None, units: dict[str, dict] | None = None, written_by: str | None = None
    ) -> dict[str, list[str]]:
        """Make this attempt's files of `tables` (default: all) current, atomically, with the
        work `units` it recorded; describe the result in `info.json` (made by the code version
        `written_by`, default this code's); delete the files that are no longer current,
        including other attempts' leftovers. Returns the new table manifest."""
        warehouse = self.warehouse
        check_format(warehouse)
        chosen = tables or tuple(SCHEMAS)
        files = {name: self.files_as_of(name) if name in chosen else current_files(warehouse, name) for name in SCHEMAS}
        manifest = {name: [storage.relative(p, warehouse.root) for p in locations] for name, locations in files.items()}
        known_units = {**load_units(warehouse), **(units or {})}
        storage.sync(warehouse.root)  # every file the manifest is about to name is on disk before it names them
        document = {"format_version": FORMAT_VERSION, "attempt": self.name, "tables": manifest, "units": known_units}
        write_manifest(warehouse, document)
        write_info(warehouse, describe(warehouse, document, written_by or code_version()))
        for name in SCHEMAS:
            keep = {warehouse.path(f) for f in manifest[name]}
            for loc in storage.find(warehouse.path(name)):
                hidden_temporary = storage.basename(loc).startswith(".") and loc.endswith(".tmp")
                if (is_part(loc) and loc not in keep) or hidden_temporary:
                    storage.remove(loc)
        return manifest

    def discard(self) -> None:
        """Remove every file this attempt wrote and every hidden temporary, best effort: what
        a run that cannot even record its failure leaves behind is nothing."""
        for name in SCHEMAS:
            for loc in storage.find(self.warehouse.path(name)):
                base = storage.basename(loc)
                if split_name(loc)[1] == self.name or (base.startswith(".") and base.endswith(".tmp")):
                    try:
                        storage.remove(loc)
                    except OSError:
                        pass


Tables = Warehouse | Attempt  # a warehouse's tables as they are committed, or as of an attempt
