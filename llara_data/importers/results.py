"""What an importer yields for each input, and how results become MCAP files and reject rows.

Importers never raise for bad input: each input becomes either an `Imported` episode or a
`Rejected` one with a one-line reason, so one broken file costs one row in `rejects` and
the rest still import.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from llara_data.episode import Episode
from llara_data.ids import episode_id
from llara_data.record import write_episode
from llara_data.warehouse.layout import Warehouse

IMPORT_STAGE = "import"
IMPORT_PARTITION = "train"  # imported data is training data, not one of the L1-L4 evaluation levels


@dataclass(frozen=True)
class Imported:
    """An input that became an episode; `episode.source_path` says where it came from."""

    episode: Episode

    @property
    def source_path(self) -> str:
        return str(self.episode.source_path)


@dataclass(frozen=True)
class Rejected:
    """An input that could not be used, and why."""

    source_path: str
    reason: str


ImportResult = Imported | Rejected


@dataclass
class ImportSummary:
    """The MCAP files written and the `rejects` rows (source_path, stage, reason, run_id)."""

    mcap_paths: list[str] = field(default_factory=list)
    rejects: list[dict[str, str]] = field(default_factory=list)
    present: int = 0  # usable inputs whose episode the warehouse already held

    def extend(self, other: ImportSummary) -> None:
        """Add another summary's files and rejects (workers' summaries are merged this way)."""
        self.mcap_paths.extend(other.mcap_paths)
        self.rejects.extend(other.rejects)
        self.present += other.present


def imported_episode_id(episode: Episode) -> str:
    """The id the annotate stage gives this episode: imports are keyed by source path."""
    return episode_id(episode.source, episode.task, episode.partition, str(episode.source_path))


def reject_row(source_path: str, reason: str, run_id: str) -> dict[str, str]:
    """One `rejects` row of the import stage."""
    return {"source_path": source_path, "stage": IMPORT_STAGE, "reason": reason, "run_id": run_id}


def record_results(results: Iterable[ImportResult], warehouse: Warehouse, run_id: str) -> ImportSummary:
    """Write each imported episode to `<warehouse>/mcap/<task>/<episode_id>.mcap` and collect
    the rejects. An episode the MCAP writer refuses (ValueError) is rejected too; an
    OSError (disk full, no permission) is not about the input and propagates."""
    summary = ImportSummary()
    for result in results:
        if isinstance(result, Rejected):
            summary.rejects.append(reject_row(result.source_path, result.reason, run_id))
            continue
        episode = result.episode
        path = warehouse.mcap_path(episode.task, imported_episode_id(episode))
        try:
            write_episode(episode, path, durable=False)  # the run's commit syncs it
        except ValueError as exc:
            summary.rejects.append(reject_row(result.source_path, f"cannot record the episode: {exc}", run_id))
            continue
        summary.mcap_paths.append(str(path))
    return summary
