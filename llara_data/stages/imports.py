"""Import: VIMA-Data episodes or COCO-boxed images into MCAP files, in units of work that
then go through the same annotate and generate stages as simulated shards."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from llara_data.config import IMPORT_SHARD_SIZE, RunConfig
from llara_data.ids import stable_id
from llara_data.importers import ImportSummary, VimaSource, find_vima_episodes, import_coco, import_vima_sources
from llara_data.importers.results import reject_row


@dataclass(frozen=True)
class ImportUnit:
    """Some inputs imported together; `key` names its part files, from its content."""

    key: str
    vima: tuple[VimaSource, ...] = ()
    coco: tuple[str, str] | None = None  # (annotations file, images folder)


def plan_imports(config: RunConfig) -> tuple[list[ImportUnit], list[dict[str, str]]]:
    """The units of an import, and the rejects of inputs that hold no episode at all."""
    if config.source == "coco":
        annotations, images = config.inputs[0], str(config.images)
        return [ImportUnit(f"coco-{stable_id(annotations, images, length=12)}", coco=(annotations, images))], []
    sources, rejected = find_vima_episodes(config.inputs)
    sources = sorted(sources, key=lambda s: s.source_path)
    units = []
    for start in range(0, len(sources), IMPORT_SHARD_SIZE):
        chunk = tuple(sources[start : start + IMPORT_SHARD_SIZE])
        units.append(ImportUnit(f"vima-{stable_id(*(s.source_path for s in chunk), length=12)}", vima=chunk))
    return units, [reject_row(r.source_path, r.reason, config.run_id) for r in rejected]


def import_unit(unit: ImportUnit, warehouse: str | Path, run_id: str) -> ImportSummary:
    """Write the unit's episodes to MCAP; bad inputs come back as `rejects` rows."""
    if unit.coco is not None:
        return import_coco(unit.coco[0], unit.coco[1], warehouse, run_id)
    return import_vima_sources(unit.vima, warehouse, run_id)
