"""Publish: record the run in `runs`, commit its files and refresh the DuckDB views.

A completed run commits everything it wrote; a failed run commits only its `runs` row, so
its partial output never becomes visible and is removed; an import with no usable input
commits its `runs` row and its `rejects`. When even that cannot be written (a full disk),
`discard_attempt` removes what the attempt left, and the warehouse is as it was.
"""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

from llara_data import storage
from llara_data.config import RunConfig
from llara_data.warehouse.manifest import commit, split_name
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.tables import SCHEMAS
from llara_data.warehouse.views import publish_views

COMPLETED, FAILED, REJECTED = "completed", "failed", "rejected"  # rejected: no input was usable


def publish_run(
    warehouse: str | Path,
    config: RunConfig,
    attempt: str,
    started_at: datetime,
    finished_at: datetime,
    status: str,
    counts: dict[str, int],
    units: dict[str, dict] | None = None,
) -> str:
    """The location of `llara.duckdb` after committing this attempt (and, for a completed run,
    the keys of the units of work it did or kept)."""
    row = {
        "run_id": config.run_id,
        "started_at": started_at,
        "finished_at": finished_at,
        "config_json": config.to_json(),
        "code_version": config.code_version,
        "status": status,
        "counts_json": json.dumps(counts, sort_keys=True),
    }
    write_rows(warehouse, "runs", [row], f"{config.run_id}-{attempt}", attempt)
    if status == COMPLETED:
        commit(warehouse, attempt, None, units)
    else:
        commit(warehouse, attempt, ("runs", "rejects") if status == REJECTED else ("runs",))
    return publish_views(warehouse)


def discard_attempt(warehouse: str | Path, attempt: str) -> None:
    """Remove every file the attempt wrote and every hidden temporary, best effort: what a
    run that cannot even record its failure leaves behind is nothing."""
    root = storage.location(warehouse)
    for name in SCHEMAS:
        for loc in storage.find(storage.join(root, name)):
            base = storage.basename(loc)
            if split_name(loc)[1] == attempt or (base.startswith(".") and base.endswith(".tmp")):
                try:
                    storage.remove(loc)
                except OSError:
                    pass
