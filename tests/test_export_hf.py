"""Hugging Face chat-format export, read back by the real `datasets` and TRL's data utilities."""

from __future__ import annotations

import io
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

import datasets
import pyarrow.parquet as pq
import pytest
from PIL import Image

from llara_data.annotate.rows import episode_rows
from llara_data.datasets.mixtures import write_mixtures
from llara_data.export import hf
from llara_data.export.hf import ExportError, export_hf, messages, validation_episodes
from llara_data.stages.generate import generate_unit
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.sql import query
from llara_data.warehouse.views import publish_views
from llara_data_cli import main
from tests.conftest import make_episode

EPISODES = 5
RUN_ID = "run-hf"


@pytest.fixture(scope="module")
def warehouse(tmp_path_factory: pytest.TempPathFactory) -> Path:
    wh = tmp_path_factory.mktemp("hf") / "wh"
    for seed in range(EPISODES):
        for name, rows in episode_rows(make_episode(seed), f"ep{seed}", f"ep{seed}.mcap").items():
            write_rows(Warehouse.at(wh), name, rows, f"p{seed}")
        for dataset in ("inbc", "loc", "det"):
            generate_unit(dataset, Warehouse.at(wh), {f"p{seed}": ""}, 0, RUN_ID, None)
    now = datetime.now(UTC)
    run = dict(run_id=RUN_ID, started_at=now, finished_at=now, config_json="{}", code_version="9.9.9+abc1234", status="ok")
    write_rows(Warehouse.at(wh), "runs", [run], "runs")
    write_mixtures(Warehouse.at(wh), 0, RUN_ID)
    publish_views(Warehouse.at(wh))
    return wh


@pytest.fixture(scope="module")
def exported(warehouse: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("hf-out") / "loc"
    export_hf(Warehouse.at(warehouse), "loc", out, validation=0.4, seed=0)
    return out


def _load(out: Path) -> datasets.DatasetDict:
    files = {split: str(out / "data" / f"{split}-*.parquet") for split in ("train", "validation")}
    return datasets.load_dataset("parquet", data_files=files)


def test_datasets_loads_images_and_messages(exported: Path, warehouse: Path) -> None:
    ds = _load(exported)
    features = ds["train"].features
    assert features["images"] == datasets.List(datasets.Image())
    message = features["messages"].feature
    assert message["role"] == datasets.Value("string")
    assert message["content"].feature == {"type": datasets.Value("string"), "text": datasets.Value("string")}
    row = ds["train"][0]
    picture = row["images"][0]
    assert isinstance(picture, Image.Image) and picture.size == (256, 128)
    ref = query(Warehouse.at(warehouse), f"SELECT images[1] FROM conversations WHERE sample_id = '{row['sample_id']}'")[1][0][0]
    stored = query(Warehouse.at(warehouse), f"SELECT image.bytes FROM frames WHERE image.path = '{ref}'")[1][0][0]
    assert picture.tobytes() == Image.open(io.BytesIO(stored)).tobytes()  # the very frame the sample names
    user, assistant = row["messages"]
    assert (user["role"], assistant["role"]) == ("user", "assistant")
    assert [p["type"] for p in user["content"]] == ["image", "text"]
    assert assistant["content"] == [{"type": "text", "text": assistant["content"][0]["text"]}]


def test_the_folder_is_self_contained_and_the_card_configures_it(exported: Path, tmp_path: Path) -> None:
    moved = tmp_path / "elsewhere"
    exported.rename(moved)
    try:
        ds = datasets.load_dataset(str(moved))  # the README's configs, no data_files given
        assert set(ds) == {"train", "validation"}
        assert ds["validation"][0]["images"][0].size == (256, 128)
    finally:
        moved.rename(exported)


def test_every_sample_once_split_by_episode(exported: Path, warehouse: Path) -> None:
    ds = _load(exported)
    train, validation = ({r["episode_id"] for r in ds[s]} for s in ("train", "validation"))
    assert train and validation and not train & validation
    assert train | validation == {f"ep{i}" for i in range(EPISODES)}
    ids = sorted([*ds["train"]["sample_id"], *ds["validation"]["sample_id"]])
    loc = query(Warehouse.at(warehouse), "SELECT sample_id FROM conversations WHERE dataset = 'loc'")[1]
    assert ids == sorted(r[0] for r in loc)


def test_split_is_seeded_and_order_free() -> None:
    ids = [f"ep{i}" for i in range(20)]
    held = validation_episodes(ids, 0.2, seed=3)
    assert len(held) == 4 and held == validation_episodes(list(reversed(ids)), 0.2, seed=3)
    assert len({frozenset(validation_episodes(ids, 0.2, seed=s)) for s in range(5)}) > 1
    assert validation_episodes(["only"], 0.5, 0) == set() and validation_episodes(ids, 0.0, 0) == set()


def test_placeholders_become_image_parts_in_order() -> None:
    user, assistant = messages("<image>\nFirst <image>\nthen this.", "Step 1: go.")
    assert user["content"] == [
        {"type": "image", "text": None},
        {"type": "text", "text": "First "},
        {"type": "image", "text": None},
        {"type": "text", "text": "then this."},
    ]
    assert assistant == {"role": "assistant", "content": [{"type": "text", "text": "Step 1: go."}]}


def test_card_counts_and_provenance(exported: Path, warehouse: Path) -> None:
    card = (exported / "README.md").read_text()
    ds = _load(exported)
    counts = Counter((s, r["dataset"], r["task"]) for s in ds for r in ds[s])
    line = f"| loc | visual_manipulation | {counts[('train', 'loc', 'visual_manipulation')]} | "
    assert line + f"{counts[('validation', 'loc', 'visual_manipulation')]} |" in card
    assert f"| {RUN_ID} |" in card and "9.9.9+abc1234" in card
    assert "| images | list of Image" in card and "split: validation" in card


def test_a_mixture_exports_its_datasets(warehouse: Path, tmp_path: Path) -> None:
    summary = export_hf(Warehouse.at(warehouse), "inbc", tmp_path / "mix", aux_config="A")
    ds = _load(tmp_path / "mix")
    expected = query(Warehouse.at(warehouse), "SELECT dataset, count(*) FROM mixtures WHERE config = 'inbc+A' GROUP BY 1")[1]
    got = Counter(r["dataset"] for s in ds for r in ds[s])
    assert got == dict(expected) and sum(summary.samples.values()) == sum(got.values())
    assert "# inbc+A" in (tmp_path / "mix" / "README.md").read_text()


def test_shards_roll_over_and_stream_in_batches(warehouse: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(hf, "SHARD_BYTES", 1)
    monkeypatch.setattr(hf, "BATCH_ROWS", 4)
    summary = export_hf(Warehouse.at(warehouse), "loc", tmp_path / "out", validation=0.0)
    shards = sorted((tmp_path / "out" / "data").iterdir())
    assert len(shards) > 2 and shards[0].name == f"train-00000-of-{len(shards):05d}.parquet"
    assert all(pq.ParquetFile(s).metadata.num_rows <= 4 for s in shards)
    assert summary.samples == {"train": sum(pq.ParquetFile(s).metadata.num_rows for s in shards), "validation": 0}
    assert len(_load_train(tmp_path / "out")) == summary.samples["train"]


def _load_train(out: Path) -> datasets.Dataset:
    return datasets.load_dataset("parquet", data_files=str(out / "data" / "*.parquet"), split="train")


def test_a_failed_export_leaves_the_previous_one(warehouse: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    export_hf(Warehouse.at(warehouse), "det", out)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    monkeypatch.setattr(hf, "messages", lambda human, gpt: [{"role": "user", "content": []}])
    with pytest.raises(ExportError, match="placeholder"):
        export_hf(Warehouse.at(warehouse), "loc", out, overwrite=True)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_out_in_the_warehouse_or_over_other_files_is_refused(warehouse: Path, tmp_path: Path) -> None:
    with pytest.raises(ExportError, match="would overwrite the warehouse"):
        export_hf(Warehouse.at(warehouse), "loc", warehouse / "hf", overwrite=True)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(ExportError, match="holds no earlier export"):
        export_hf(Warehouse.at(warehouse), "loc", mine, overwrite=True)
    assert (mine / "notes.txt").read_text() == "keep" and not (warehouse / "hf").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def test_cli(warehouse: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    assert main(["export", "hf", "--dataset", "det", "--out", str(out), "--warehouse", str(warehouse)]) == 0
    printed = capsys.readouterr().out
    assert "samples" in printed and str(out) in printed and "load_dataset" in printed
    fresh = tmp_path / "fresh"
    for argv, message in (
        (["--dataset", "nope", "--out", str(fresh)], "no dataset 'nope'"),
        (["--dataset", "det", "--validation", "1.5", "--out", str(fresh)], "--validation"),
        (["--dataset", "det", "--out", str(out)], "not empty"),
    ):
        with pytest.raises(SystemExit) as exc:
            main(["export", "hf", *argv, "--warehouse", str(warehouse)])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not fresh.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["cli"]


def test_trl_reads_the_rows(exported: Path, warehouse: Path) -> None:
    """TRL's own data utilities on a loaded row: it is conversational, TRL puts the row's
    images into the image parts in order (what its vision collator does before the processor),
    and its chat-template step renders the user turn back to the stored query, placeholder in
    place. The tokenizer is built here (no weights, no hub): a word-level vocabulary and a
    LLaVA-like template."""
    data_utils = pytest.importorskip("trl.data_utils")
    from tokenizers import Tokenizer, models
    from transformers import PreTrainedTokenizerFast

    tokenizer = PreTrainedTokenizerFast(tokenizer_object=Tokenizer(models.WordLevel({"[UNK]": 0}, "[UNK]")), unk_token="[UNK]")
    tokenizer.chat_template = (
        "{% for m in messages %}{{ m['role'] + ': ' }}{% for p in m['content'] %}"
        "{% if p['type'] == 'image' %}{{ '<image>\n' }}{% else %}{{ p['text'] }}{% endif %}"
        "{% endfor %}{{ '\n\n' }}{% endfor %}"
    )
    row = _load(exported)["train"][0]
    assert data_utils.is_conversational(row)
    filled = data_utils.prepare_multimodal_messages(row["messages"], row["images"])
    assert [p["image"] for p in filled[0]["content"] if p["type"] == "image"] == row["images"]
    text = data_utils.maybe_apply_chat_template({"messages": row["messages"]}, tokenizer)["text"]
    sql = f"SELECT human, gpt FROM conversations WHERE sample_id = '{row['sample_id']}'"
    human, gpt = query(Warehouse.at(warehouse), sql)[1][0]
    assert text == f"user: {human}\n\nassistant: {gpt}\n\n"
