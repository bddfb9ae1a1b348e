"""Hugging Face chat-format export: Parquet shards that `datasets` loads and TRL's SFTTrainer
(or any processor that reads `messages`) trains on, with the images inside the files.

Each row is one sample: an `images` column (a list of the `datasets` Image feature, bytes
embedded, so the folder needs nothing beside it) and a `messages` column, one user turn and
one assistant turn whose content is a list of `{"type": "image"}` and `{"type": "text"}`
parts; the `<image>` placeholders of the stored query become image parts, in order, so the
n-th image part is `images[n]`. Provenance columns (sample_id, dataset, episode_id, ...)
come along.

The train/validation split is by episode: every sample of an episode lands on the same
side, so validation loss measures episodes the model never saw. Which side an episode is on
depends on the seed and its id alone, not on the order rows are read in.

Streamed like the LLaVA export: the images the samples need go to a scratch folder first
(one frames file batch at a time), then the conversations come from DuckDB in record
batches and each batch reads its images from there, so memory holds one batch. The folder
is built under a hidden sibling name and renamed into place; like the LLaVA export, it
refuses an `--out` in or around the warehouse, and `--overwrite` replaces only an earlier
export (`llava.check_destination`).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq

from llara_data.export.llava import ExportError, _selection, _write_images, put_in_place, start_export
from llara_data.ids import stable_id
from llara_data.warehouse.layout import Warehouse

BATCH_ROWS = 256
SHARD_BYTES = 256 * 1024 * 1024  # a shard is closed once its image bytes pass this
DATA_DIR = "data"
SPLITS = ("train", "validation")
IMAGE_TOKEN = "<image>"
STRING = {"dtype": "string", "_type": "Value"}

_PART = pa.struct([("type", pa.string()), ("text", pa.string())])
_MESSAGE = pa.struct([("role", pa.string()), ("content", pa.list_(_PART))])
_IMAGE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
_PROVENANCE = ("sample_id", "dataset", "variant", "task", "episode_id", "frame", "template_id", "run_id")
SCHEMA = pa.schema(
    [
        ("images", pa.list_(_IMAGE)),
        ("messages", pa.list_(_MESSAGE)),
        *((name, pa.int32() if name == "template_id" else pa.string()) for name in _PROVENANCE),
    ]
)
# The `datasets` features, in the list form every `datasets` release reads ([x] = a list of x).
FEATURES: dict[str, Any] = {
    "images": [{"_type": "Image"}],
    "messages": [{"role": STRING, "content": [{"type": STRING, "text": STRING}]}],
    **{name: {"dtype": "int32", "_type": "Value"} if name == "template_id" else STRING for name in _PROVENANCE},
}


@dataclass(frozen=True)
class HfExportSummary:
    """What an export wrote: rows and episodes per split, and the shard files."""

    out: Path
    samples: dict[str, int]
    episodes: dict[str, int]
    files: list[str]


def messages(human: str, gpt: str) -> list[dict[str, Any]]:
    """The chat form of one sample: the query's `<image>` placeholders become image parts in
    order (the newline LLaVA puts after one is dropped), its text the text parts between."""
    content: list[dict[str, Any]] = []
    for i, piece in enumerate(human.split(IMAGE_TOKEN)):
        if i > 0:
            content.append({"type": "image", "text": None})
            piece = piece.removeprefix("\n")
        if piece:
            content.append({"type": "text", "text": piece})
    return [
        {"role": "user", "content": content},
        {"role": "assistant", "content": [{"type": "text", "text": gpt}]},
    ]


def validation_episodes(episode_ids: list[str], fraction: float, seed: int) -> set[str]:
    """The episodes held out: the `round(fraction * n)` first in an order set by the seed and
    each id's hash (at least one when the fraction is positive and there are two or more)."""
    if fraction <= 0 or len(episode_ids) < 2:
        return set()
    count = min(len(episode_ids) - 1, max(1, round(fraction * len(episode_ids))))
    ranked = sorted(episode_ids, key=lambda e: (stable_id("split", seed, e), e))
    return set(ranked[:count])


class _ShardWriter:
    """One split's Parquet shards, rolled over at SHARD_BYTES of images; named
    `<split>-NNNNN-of-MMMMM.parquet` (the Hub's convention) once the count is known."""

    def __init__(self, folder: Path, split: str) -> None:
        self.folder, self.split = folder, split
        self.paths: list[Path] = []
        self.writer: pq.ParquetWriter | None = None
        self.bytes = 0

    def write(self, table: pa.Table, image_bytes: int) -> None:
        if self.writer is None or self.bytes >= SHARD_BYTES:
            self.close()
            self.paths.append(self.folder / f".{self.split}-{len(self.paths):05d}.parquet")
            self.writer = pq.ParquetWriter(self.paths[-1], table.schema)
            self.bytes = 0
        self.writer.write_table(table)
        self.bytes += image_bytes

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None

    def finish(self) -> list[str]:
        """Close, give the shards their final names, and return those (relative to the export)."""
        self.close()
        names = []
        for i, path in enumerate(self.paths):
            name = f"{self.split}-{i:05d}-of-{len(self.paths):05d}.parquet"
            os.replace(path, self.folder / name)
            names.append(f"{DATA_DIR}/{name}")
        return names


def _episode_ids(con: duckdb.DuckDBPyConnection, selection: str, params: list[str]) -> list[str]:
    return [r[0] for r in con.execute(f"SELECT DISTINCT episode_id FROM ({selection}) ORDER BY 1", params).fetchall()]


def _write_shards(
    con: duckdb.DuckDBPyConnection, selection: str, params: list[str], images: Path, data: Path, held_out: set[str]
) -> tuple[dict[str, list[str]], Counter, set[str]]:
    """Stream the samples into the two splits; return the shard names per split, the counts
    per (split, dataset, task) and the run ids the rows came from."""
    columns = ", ".join(_PROVENANCE)
    sql = f"SELECT images AS refs, human, gpt, {columns} FROM ({selection}) ORDER BY sample_id"
    writers = {split: _ShardWriter(data, split) for split in SPLITS}
    counts: Counter = Counter()
    run_ids: set[str] = set()
    schema = SCHEMA.with_metadata({b"huggingface": json.dumps({"info": {"features": FEATURES}}).encode()})
    try:
        for batch in con.sql(sql, params=params).to_arrow_reader(BATCH_ROWS):
            rows: dict[str, list[dict[str, Any]]] = {split: [] for split in SPLITS}
            sizes = dict.fromkeys(SPLITS, 0)
            for row in batch.to_pylist():
                refs = list(row.pop("refs") or [])
                parts = messages(row.pop("human"), row.pop("gpt"))
                n_images = sum(part["type"] == "image" for part in parts[0]["content"])
                if n_images != len(refs):
                    raise ExportError(f"sample {row['sample_id']} has {n_images} <image> placeholder(s) but {len(refs)} image(s)")
                pictures = [{"bytes": (images / ref).read_bytes(), "path": ref} for ref in refs]
                split = "validation" if row["episode_id"] in held_out else "train"
                rows[split].append({"images": pictures, "messages": parts, **row})
                sizes[split] += sum(len(p["bytes"]) for p in pictures)
                counts[(split, row["dataset"], row["task"])] += 1
                run_ids.add(row["run_id"])
            for split in SPLITS:
                if rows[split]:
                    writers[split].write(pa.Table.from_pylist(rows[split], schema=schema), sizes[split])
        return {split: writers[split].finish() for split in SPLITS}, counts, run_ids
    finally:
        for writer in writers.values():
            writer.close()


def _runs(con: duckdb.DuckDBPyConnection, run_ids: set[str]) -> list[tuple[Any, ...]]:
    if not run_ids:
        return []
    marks = ", ".join("?" for _ in run_ids)
    sql = f"SELECT run_id, started_at, code_version, status FROM runs WHERE run_id IN ({marks}) ORDER BY started_at, run_id"
    found = con.execute(sql, sorted(run_ids)).fetchall()
    missing = run_ids - {r[0] for r in found}
    return found + [(r, None, None, "not in the runs table") for r in sorted(missing)]


def _card(
    name: str,
    files: dict[str, list[str]],
    counts: Counter,
    episodes: dict[str, int],
    runs: list[tuple[Any, ...]],
    seed: int,
    fraction: float,
) -> str:
    """The dataset card: the configuration the Hub and `load_dataset(DIR)` read, the
    features, the counts, and where the rows came from."""
    splits = [split for split in SPLITS if files[split]]
    yaml = ["---", "configs:", "- config_name: default", "  data_files:"]
    yaml += [f"  - split: {split}\n    path: {DATA_DIR}/{split}-*.parquet" for split in splits]
    yaml.append("---")
    totals = {split: sum(n for (s, _, _), n in counts.items() if s == split) for split in SPLITS}
    by_dataset: Counter = Counter()
    for (split, dataset, _), n in counts.items():
        by_dataset[(split, dataset)] += n
    lines = [
        *yaml,
        "",
        f"# {name}",
        "",
        "LLaRA instruction-tuning samples exported by `llara-data export hf`, in the chat format of",
        "TRL's SFTTrainer and vision-language processors: `images` plus `messages`.",
        "",
        "```python",
        "from datasets import load_dataset",
        'ds = load_dataset("path/to/this/folder")  # reads the configs above',
        "# or, from inside this folder:",
        'ds = load_dataset("parquet", data_files={' + ", ".join(f'"{s}": "{DATA_DIR}/{s}-*.parquet"' for s in splits) + "})",
        "```",
        "",
        "## Features",
        "",
        "| column | feature |",
        "|---|---|",
        "| images | list of Image (PNG bytes embedded; `path` names the warehouse frame) |",
        "| messages | list of {role: user or assistant, content: list of {type: image or text, text}} |",
        "| sample_id, dataset, variant, task, episode_id, frame, run_id | string (provenance) |",
        "| template_id | int32 |",
        "",
        'The n-th `{"type": "image"}` part of the user turn is `images[n]`.',
        "",
        "## Splits",
        "",
        f"By episode, never by sample: {fraction:.0%} of the episodes (seed {seed}) are validation;"
        " no episode has samples on both sides.",
        "",
        "| split | samples | episodes |",
        "|---|---|---|",
        *(f"| {split} | {totals[split]} | {episodes[split]} |" for split in SPLITS),
        "",
        "## Samples per dataset",
        "",
        "| dataset | train | validation |",
        "|---|---|---|",
        *(f"| {d} | {by_dataset[('train', d)]} | {by_dataset[('validation', d)]} |" for d in sorted({d for _, d in by_dataset})),
        "",
        "## Samples per dataset and task",
        "",
        "| dataset | task | train | validation |",
        "|---|---|---|---|",
    ]
    for dataset, task in sorted({(d, t) for (_, d, t) in counts}):
        lines.append(f"| {dataset} | {task} | {counts[('train', dataset, task)]} | {counts[('validation', dataset, task)]} |")
    lines += ["", "## Provenance", "", "| run_id | started_at | code_version | status |", "|---|---|---|---|"]
    lines += [f"| {r[0]} | {r[1] or ''} | {r[2] or ''} | {r[3] or ''} |" for r in runs]
    return "\n".join(lines) + "\n"


def export_hf(
    warehouse: Warehouse,
    dataset: str,
    out: Path,
    aux_config: str | None = None,
    *,
    validation: float = 0.1,
    seed: int = 0,
    overwrite: bool = False,
) -> HfExportSummary:
    """Write `<out>/data/{train,validation}-*.parquet` and `<out>/README.md` for a dataset, or
    a dataset's training mixture with auxiliary configuration `aux_config`; `validation` is
    the fraction of episodes held out."""
    if not 0 <= validation < 1 or math.isnan(validation):
        raise ExportError(f"--validation must be a fraction in [0, 1), got {validation}")
    con, partial = start_export(warehouse, out, overwrite)
    try:
        selection, params = _selection(con, dataset, aux_config)
        scratch = partial / ".images"
        scratch.mkdir(parents=True)
        (partial / DATA_DIR).mkdir()
        _write_images(warehouse, con, selection, params, scratch)
        episode_ids = _episode_ids(con, selection, params)
        held_out = validation_episodes(episode_ids, validation, seed)
        files, counts, run_ids = _write_shards(con, selection, params, scratch, partial / DATA_DIR, held_out)
        shutil.rmtree(scratch)
        episodes = {"train": len(episode_ids) - len(held_out), "validation": len(held_out)}
        name = dataset if aux_config is None else f"{dataset}+{aux_config}"
        card = _card(name, files, counts, episodes, _runs(con, run_ids), seed, validation)
        (partial / "README.md").write_text(card)
        put_in_place(partial, out)
    finally:
        con.close()
        shutil.rmtree(partial, ignore_errors=True)
    samples = {split: sum(n for (s, _, _), n in counts.items() if s == split) for split in SPLITS}
    return HfExportSummary(out, samples, episodes, files["train"] + files["validation"])
