"""A small warehouse of simulated episodes built with the library alone (no Prefect): each
episode simulated, recorded to MCAP, annotated and turned into every default dataset, the
way a run's stages do it. For the LeRobot export and import tests and benchmark."""

from __future__ import annotations

from pathlib import Path

from llara_data.datasets.registry import DATASETS
from llara_data.ids import episode_id
from llara_data.record.mcap_writer import write_episode
from llara_data.stages.annotate import PartRows
from llara_data.stages.generate import generate_unit
from llara_data.tasks.episode_loop import simulate_episode
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.views import publish_views

RUN_ID = "run-lerobot"


def build_warehouse(root: Path, tasks: tuple[str, ...], seeds: range, datasets: tuple[str, ...] = DATASETS) -> Warehouse:
    """Simulate `seeds` of each task into a warehouse at `root`, one part per task; the
    solved episodes are annotated and generated (an unsolved one stays in `episodes`)."""
    warehouse = Warehouse.at(root)
    parts = {}
    for task in tasks:
        rows = PartRows(warehouse, RUN_ID, "llara")
        for seed in seeds:
            episode = simulate_episode(task, seed)
            path = warehouse.mcap_path(task, episode_id("sim", task, episode.partition, seed))
            write_episode(episode, path)
            rows.add_file(path)
        rows.write(task)
        parts[task] = ""
    for dataset in datasets:
        generate_unit(dataset, warehouse, parts, 0, RUN_ID, None)
    publish_views(warehouse)
    return warehouse
