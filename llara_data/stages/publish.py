"""Publish: record the run in `runs`, commit its files and refresh the DuckDB views.

A completed run commits everything it wrote; a failed run commits only its `runs` row, so
its partial output never becomes visible and is removed; an import with no usable input
commits its `runs` row and its `rejects`. When even that cannot be written (a full disk),
the flow discards the attempt (`Attempt.discard`), and the warehouse is as it was.
"""

from __future__ import annotations

import json
from datetime import datetime

from llara_data.config import RunConfig
from llara_data.stages.summary import COMPLETED, REJECTED, RunSummary
from llara_data.stages.units import Unit
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.views import publish_views


def publish_run(
    attempt: Attempt, config: RunConfig, started_at: datetime, finished_at: datetime, summary: RunSummary, units: dict[str, Unit]
) -> str:
    """The location of `llara.duckdb` after committing this attempt (and, for a completed run,
    the keys of the units of work it did or kept)."""
    row = {
        "run_id": config.run_id,
        "started_at": started_at,
        "finished_at": finished_at,
        "config_json": config.to_json(),
        "code_version": config.code_version,
        "status": summary.status,
        "counts_json": json.dumps(summary.counts(), sort_keys=True),
    }
    write_rows(attempt, "runs", [row], f"{config.run_id}-{attempt.name}")
    if summary.status == COMPLETED:
        attempt.commit(None, units, config.code_version)
    else:
        attempt.commit(("runs", "rejects") if summary.status == REJECTED else ("runs",), written_by=config.code_version)
    return publish_views(attempt.warehouse)
