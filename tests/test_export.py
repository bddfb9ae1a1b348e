"""LLaVA export and the composition report, on a warehouse built from hand-made episodes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from llara_data.annotate.rows import episode_rows
from llara_data.export import llava
from llara_data.export.llava import ExportError, export_llava
from llara_data.stages.generate import generate_unit
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.report import SECTIONS, composition, to_markdown
from llara_data.warehouse.views import publish_views
from tests.conftest import make_episode


@pytest.fixture
def warehouse(tmp_path: Path) -> Path:
    wh = tmp_path / "wh"
    for seed in (0, 1):
        for name, rows in episode_rows(make_episode(seed), f"ep{seed}", f"ep{seed}.mcap").items():
            write_rows(Warehouse.at(wh), name, rows, f"p{seed}")
        for dataset in ("inbc", "loc", "det"):
            generate_unit(dataset, Warehouse.at(wh), {f"p{seed}": ""}, 0, "run", None)
    publish_views(Warehouse.at(wh))
    return wh


def test_llava_export_round_trips(warehouse: Path, tmp_path: Path) -> None:
    summary = export_llava(Warehouse.at(warehouse), "loc", tmp_path / "out")
    records = json.loads((tmp_path / "out" / "llava.json").read_text())
    assert summary.samples == len(records) == 2 * (3 * 3 + 2)
    assert len({r["id"] for r in records}) == len(records)
    for record in records:
        assert (tmp_path / "out" / "images" / record["image"]).is_file()
        human, gpt = record["conversations"]
        assert human["from"] == "human" and gpt["from"] == "gpt"
        assert human["value"].startswith("<image>\n") and human["value"].count("<image>") == 1
        assert "<image>" not in gpt["value"]
    assert summary.images == len({r["image"] for r in records})
    assert (tmp_path / "out" / "images" / records[0]["image"]).read_bytes().startswith(b"\x89PNG")


def test_missing_dataset_or_configuration_lists_what_exists(warehouse: Path, tmp_path: Path) -> None:
    with pytest.raises(ExportError, match="it has: det, inbc, loc"):
        export_llava(Warehouse.at(warehouse), "dinbc", tmp_path / "out")
    with pytest.raises(ExportError, match="no configuration 'inbc\\+D'"):
        export_llava(Warehouse.at(warehouse), "inbc", tmp_path / "out", aux_config="D")
    assert not (tmp_path / "out").exists()


def test_a_failed_export_leaves_the_previous_one(warehouse: Path, tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "out"
    export_llava(Warehouse.at(warehouse), "inbc", out)
    before = (out / "llava.json").read_text()
    with pytest.raises(ExportError, match="not empty"):
        export_llava(Warehouse.at(warehouse), "det", out)

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(llava, "_write_json", boom)
    with pytest.raises(OSError):
        export_llava(Warehouse.at(warehouse), "det", out, overwrite=True)
    assert (out / "llava.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "wh"]


def test_composition_report_counts(warehouse: Path) -> None:
    sections = {s.title: s for s in composition(Warehouse.at(warehouse))}
    assert set(sections) == set(SECTIONS)
    assert sections["episodes per task and partition"].rows == [("visual_manipulation", "L1", 2, 2, 4)]
    per_dataset = {(r[0], r[1]): r[2] for r in sections["samples per dataset and variant"].rows}
    assert per_dataset == {("inbc", ""): 4, ("loc", "*"): 18, ("loc", "ref"): 4, ("det", "*"): 6, ("det", "ref"): 4}
    assert "## objects by texture" in to_markdown(list(sections.values()))


def test_frames_and_conversations_load_with_hugging_face_datasets(warehouse: Path, monkeypatch) -> None:
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(warehouse / ".hf"))
    import datasets  # imported here so that HF_HOME above applies
    frames = datasets.load_dataset("parquet", data_files=[str(p) for p in (warehouse / "frames").rglob("*.parquet")])
    image = frames["train"][0]["image"]
    assert isinstance(frames["train"].features["image"], datasets.Image)
    assert image.size == (256, 128)
    files = [str(p) for p in (warehouse / "conversations").rglob("*.parquet")]
    conversations = datasets.load_dataset("parquet", data_files=files)["train"]
    assert set(conversations["dataset"]) == {"inbc", "loc", "det"}
    assert all(h.count("<image>") == 1 for h in conversations["human"])
