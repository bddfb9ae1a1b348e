"""Re-runs do only the work their changed inputs need; tests count the units done."""

from __future__ import annotations

import json
from pathlib import Path

from llara_data.config import RunConfig
from llara_data.datasets.registry import DATASETS
from llara_data.text.templates import DEFAULT_DIR
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from llara_data_flows.pipeline import run_pipeline


def test_work_follows_what_changed(harness, tmp_path: Path) -> None:
    base = RunConfig(episodes_per_task=3, audit_episodes=0, warehouse=str(tmp_path / "wh"), code_version="test")
    first = run_pipeline(base).work()
    assert first == {"simulated": 3, "annotated": 1, "generated": len(DATASETS), "mixed": 1, "skipped": 0}
    tables = {name: read_table(Warehouse.at(tmp_path / "wh"), name) for name in ("boxes", "conversations", "mixtures")}

    again = run_pipeline(base).work()
    assert again == {"simulated": 0, "annotated": 0, "generated": 0, "mixed": 0, "skipped": 1 + len(DATASETS) + 1}
    assert all(read_table(Warehouse.at(tmp_path / "wh"), name).equals(t) for name, t in tables.items())

    more = run_pipeline(RunConfig(**{**base.__dict__, "episodes_per_task": 5})).work()
    assert (more["simulated"], more["annotated"], more["generated"]) == (2, 1, len(DATASETS))

    pools = tmp_path / "pools"
    pools.mkdir()
    loc = json.loads((DEFAULT_DIR / "loc.json").read_text())
    loc["templates"] = [t.replace("Where is", "Where can I find") for t in loc["templates"]]
    (pools / "loc.json").write_text(json.dumps(loc))
    reworded = run_pipeline(RunConfig(**{**base.__dict__, "episodes_per_task": 5, "templates_dir": str(pools)}))
    assert (reworded.work()["simulated"], reworded.work()["annotated"]) == (0, 0)
    assert reworded.work()["generated"] == 1  # only loc uses the changed pool
    humans = read_table(Warehouse.at(tmp_path / "wh"), "conversations").to_pylist()
    assert any(r["human"].startswith("<image>\nWhere can I find") for r in humans if r["dataset"] == "loc")
