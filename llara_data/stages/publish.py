"""Publish: record the run in `runs`, commit its files and refresh the DuckDB views.

A completed run commits everything it wrote; a failed run commits only its `runs` row, so
its partial output never becomes visible and is removed.
"""

from __future__ import annotations

import json
from datetime import datetime
from pathlib import Path

from llara_data.config import RunConfig
from llara_data.warehouse.manifest import commit
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.views import publish_views

COMPLETED, FAILED = "completed", "failed"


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
        commit(warehouse, attempt, ("runs",))
    return publish_views(warehouse)
