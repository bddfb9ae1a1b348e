"""`llara-data migrate`: upgrade a warehouse of an older layout format in place.

Each step takes the layout from one format to the next (`STEPS`), under the writer lock, so
no run writes meanwhile. A step writes what the newer format adds, each file atomically,
and the manifest last, with its new `format_version`: a migration cut short leaves the
warehouse at its old format, readable as before, and running it again finishes it. At the
format this code writes there is nothing to do, so migrating twice changes nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from llara_data.version import code_version
from llara_data.warehouse.info import describe, write_info
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import FORMAT_VERSION, read_manifest, write_manifest, writer_lock


class NotAWarehouse(ValueError):
    """There is no committed warehouse at the location given."""


def _describe_itself(warehouse: Warehouse, manifest: dict) -> dict:
    """1 -> 2: write `info.json` for the current commit (its rows read from every file's footer)."""
    upgraded = {**manifest, "format_version": 2}
    write_info(warehouse, describe(warehouse, upgraded, code_version()))
    return upgraded


STEPS: dict[int, Callable[[Warehouse, dict], dict]] = {1: _describe_itself}  # format -> the step to the next


@dataclass(frozen=True)
class Migrated:
    """What `migrate` found and left."""

    warehouse: Warehouse
    before: int
    after: int

    def line(self) -> str:
        """The one line `llara-data migrate` prints."""
        if self.before == self.after:
            return f"warehouse {self.warehouse} is at layout format {self.after}, the one this llara-data writes: nothing to do"
        return f"warehouse {self.warehouse} upgraded in place from layout format {self.before} to {self.after}"


def migrate(warehouse: Warehouse, wait: bool = False) -> Migrated:
    """Bring the warehouse to FORMAT_VERSION, step by step. NotAWarehouse where nothing was
    ever committed; WarehouseFormatError for a newer format, WarehouseBusy while a run writes."""
    with writer_lock(warehouse, wait=wait, migrating=True):
        manifest = read_manifest(warehouse)
        if manifest is None:
            raise NotAWarehouse(f"no warehouse at {warehouse} (no committed manifest): nothing to migrate")
        before = int(manifest.get("format_version", 1))
        for version in range(before, FORMAT_VERSION):
            manifest = {**STEPS[version](warehouse, manifest), "format_version": version + 1}
            write_manifest(warehouse, manifest)
        return Migrated(warehouse, before, max(before, FORMAT_VERSION))
