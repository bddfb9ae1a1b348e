"""MCAP files with our topics, from another warehouse or recorded elsewhere with the same
schemas, brought into a warehouse as `<warehouse>/mcap/<task>/<episode_id>.mcap`.

Each file is read whole first (the same checks the annotate stage makes), so a truncated or
foreign file is a reject with its reason and never lands in the warehouse. An episode keeps
the id it would have had where it was made (simulated: task, partition and seed; imported:
its source path), so the same episode imported twice is one episode: an identical file
already in place is left alone, a different recording of the same episode is refused.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from llara_data import storage
from llara_data.ids import episode_id
from llara_data.importers.results import ImportSummary, Rejected, reject_row
from llara_data.record.mcap_reader import McapEpisodeError, read_episode
from llara_data.warehouse.holdings import mcaps_by_part
from llara_data.warehouse.layout import Warehouse

SUFFIX = ".mcap"


def find_mcap_files(paths: Iterable[str | Path]) -> tuple[list[str], list[Rejected]]:
    """The MCAP files named, or found under the folders named (recursively), in path order;
    a path that is neither is rejected."""
    found: list[str] = []
    rejected: list[Rejected] = []
    for raw in paths:
        path = Path(raw).resolve()
        if path.is_dir():
            files = sorted(str(p) for p in path.rglob(f"*{SUFFIX}") if p.is_file())
            if not files:
                rejected.append(Rejected(str(path), f"no {SUFFIX} files in this folder"))
            found += files
        elif path.is_file():
            found.append(str(path))
        else:
            rejected.append(Rejected(str(path), "no such file or folder"))
    return list(dict.fromkeys(found)), rejected


def import_mcap_files(files: Iterable[str], warehouse: Warehouse, run_id: str, part: str) -> ImportSummary:
    """Copy each usable file into the warehouse; the unusable ones come back as rejects.

    `mcap_paths` are the files the import unit `part` annotates: every usable file except
    those whose episode another part of the warehouse already holds (counted in `present`),
    so that no episode is annotated twice.
    """
    summary = ImportSummary()
    elsewhere = {loc for other, locs in mcaps_by_part(warehouse).items() if other != part for loc in locs}
    for source in files:
        try:
            episode = read_episode(source)
        except McapEpisodeError as exc:
            summary.rejects.append(reject_row(source, str(exc).removeprefix(f"{source}: "), run_id))
            continue
        key = episode.seed if episode.source == "sim" else str(episode.source_path)
        target = warehouse.mcap_path(episode.task, episode_id(episode.source, episode.task, episode.partition, key))
        data = Path(source).read_bytes()
        if storage.is_file(target):
            if storage.read_bytes(target) != data:
                reason = f"a different recording of this episode is already in the warehouse at {warehouse.stored(target)}"
                summary.rejects.append(reject_row(source, reason, run_id))
                continue
        else:
            storage.write_bytes(target, data)
        if target in elsewhere:
            summary.present += 1
        else:
            summary.mcap_paths.append(target)
    return summary
