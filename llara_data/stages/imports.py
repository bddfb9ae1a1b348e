"""Import: VIMA-Data episodes, COCO-boxed images, MCAP files of our layout or LeRobot
datasets into the
warehouse's MCAP files, in units of work that then go through the same annotate and
generate stages as simulated shards."""

from __future__ import annotations

from dataclasses import dataclass

from llara_data.config import IMPORT_SHARD_SIZE, RunConfig
from llara_data.ids import stable_id
from llara_data.importers import ImportSummary, VimaSource, find_vima_episodes, import_coco, import_vima_sources
from llara_data.importers.lerobot import find_lerobot_episodes, import_lerobot
from llara_data.importers.mcap import find_mcap_files, import_mcap_files
from llara_data.importers.results import reject_row
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows


@dataclass(frozen=True)
class ImportUnit:
    """Some inputs imported together; `key` names its part files, from its content."""

    key: str
    vima: tuple[VimaSource, ...] = ()
    coco: tuple[str, str] | None = None  # (annotations file, images folder)
    mcap: tuple[str, ...] = ()  # MCAP files with our topics
    lerobot: tuple[str, str | None, tuple[int, ...]] | None = None  # (dataset folder, mapping file, episode indices)


def plan_imports(config: RunConfig) -> tuple[list[ImportUnit], list[dict[str, str]]]:
    """The units of an import, and the rejects of inputs that hold no episode at all."""
    if config.source == "coco":
        annotations, images = config.inputs[0], str(config.images)
        return [ImportUnit(f"coco-{stable_id(annotations, images, length=12)}", coco=(annotations, images))], []
    if config.source == "lerobot":
        root, units, rejects = config.inputs[0], [], []
        indices, rejected = find_lerobot_episodes(root)
        for start in range(0, len(indices), IMPORT_SHARD_SIZE):
            chunk = tuple(indices[start : start + IMPORT_SHARD_SIZE])
            key = f"lerobot-{stable_id(root, config.mapping or '', *chunk, length=12)}"
            units.append(ImportUnit(key, lerobot=(root, config.mapping, chunk)))
        return units, [reject_row(r.source_path, r.reason, config.run_id) for r in rejected]
    if config.source == "mcap":
        files, rejected = find_mcap_files(config.inputs)
        chunks = [tuple(files[i : i + IMPORT_SHARD_SIZE]) for i in range(0, len(files), IMPORT_SHARD_SIZE)]
        units = [ImportUnit(f"mcap-{stable_id(*chunk, length=12)}", mcap=chunk) for chunk in chunks]
        return units, [reject_row(r.source_path, r.reason, config.run_id) for r in rejected]
    sources, rejected = find_vima_episodes(config.inputs)
    sources = sorted(sources, key=lambda s: s.source_path)
    units = []
    for start in range(0, len(sources), IMPORT_SHARD_SIZE):
        chunk = tuple(sources[start : start + IMPORT_SHARD_SIZE])
        units.append(ImportUnit(f"vima-{stable_id(*(s.source_path for s in chunk), length=12)}", vima=chunk))
    return units, [reject_row(r.source_path, r.reason, config.run_id) for r in rejected]


def import_unit(unit: ImportUnit, warehouse: Warehouse, run_id: str) -> ImportSummary:
    """Write the unit's episodes to MCAP; bad inputs come back as `rejects` rows."""
    if unit.coco is not None:
        return import_coco(unit.coco[0], unit.coco[1], warehouse, run_id)
    if unit.mcap:
        return import_mcap_files(unit.mcap, warehouse, run_id, unit.key)
    if unit.lerobot is not None:
        return import_lerobot(*unit.lerobot, warehouse, run_id)
    return import_vima_sources(unit.vima, warehouse, run_id)


def write_import_rejects(attempt: Attempt, config: RunConfig, rejects: list[dict[str, str]]) -> list[str]:
    """Write an import's rejects (each row names its run) under a part named for what was
    imported: other imports' rejects stay current beside them, and importing the same
    inputs again replaces its own (whatever the datasets, seed or code version)."""
    key = stable_id(config.source, config.images or "", *config.inputs, *((config.mapping,) if config.mapping else ()), length=16)
    return write_rows(attempt, "rejects", rejects, f"import-{key}")
