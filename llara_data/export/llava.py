"""LLaVA training data: one JSON list of conversations plus an images folder.

Streamed: first the images the chosen samples need (only their names are held in memory,
the frames files are read a row batch at a time), then the conversations from DuckDB in
record batches. Built in a hidden sibling directory and renamed into place, so a
failed export never leaves a half-written one at the destination. An export replaces only
an earlier export (marked by `MARKER`) and never touches the warehouse it reads.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import duckdb
import pyarrow.parquet as pq

from llara_data import storage
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import current_files
from llara_data.warehouse.sql import SqlError, connect

BATCH_ROWS = 2048
IMAGE_BATCH_ROWS = 256
JSON_NAME = "llava.json"
IMAGES_DIR = "images"
MARKER = ".llara-data-export"  # in every export's folder: what --overwrite may replace


class ExportError(ValueError):
    """An export that cannot be made; the message says what exists instead."""


@dataclass(frozen=True)
class ExportSummary:
    """What an export wrote."""

    out: Path
    samples: int
    images: int


def check_destination(warehouse: Warehouse, out: Path, overwrite: bool) -> None:
    """Refuse an `out` whose replacement would lose data: the warehouse itself, a folder
    inside it or holding it, a file, or a non-empty folder that is not an earlier export
    (`--overwrite` replaces only those)."""
    target = Path(os.path.realpath(out))
    if not warehouse.remote:
        home = Path(os.path.realpath(warehouse.root))
        if target == home or home in target.parents or target in home.parents:
            raise ExportError(f"--out {out} would overwrite the warehouse {warehouse}; choose a folder outside it")
    if not target.exists():
        return
    if not target.is_dir():
        raise ExportError(f"--out {out} exists and is not a folder; choose another --out")
    names = {p.name for p in target.iterdir()}
    if not names:
        return
    if MARKER not in names and not names <= {JSON_NAME, IMAGES_DIR}:
        raise ExportError(f"{out} is not empty and holds no earlier export; choose another --out (--overwrite cannot replace it)")
    if not overwrite:
        raise ExportError(f"{out} exists and is not empty; choose another --out or pass --overwrite")


def _selection(con: duckdb.DuckDBPyConnection, dataset: str, aux_config: str | None) -> tuple[str, list[str]]:
    """The SQL that picks the samples, and its parameters, after checking they exist."""
    datasets = [r[0] for r in con.execute("SELECT DISTINCT dataset FROM conversations ORDER BY 1").fetchall()]
    if dataset not in datasets:
        raise ExportError(f"no dataset {dataset!r} in the warehouse; it has: {', '.join(datasets) or 'none'}")
    if aux_config is None:
        return "SELECT * FROM conversations WHERE dataset = ?", [dataset]
    config = f"{dataset}+{aux_config}"
    configs = [r[0] for r in con.execute("SELECT DISTINCT config FROM mixtures ORDER BY 1").fetchall()]
    if config not in configs:
        raise ExportError(f"no configuration {config!r} in the warehouse; it has: {', '.join(configs) or 'none'}")
    sql = "SELECT c.* FROM conversations c JOIN mixtures m USING (sample_id) WHERE m.config = ?"
    return sql, [config]


def _write_images(warehouse: Warehouse, con: duckdb.DuckDBPyConnection, selection: str, params: list[str], images: Path) -> int:
    """Write each image the samples name, streaming the frames files a row batch at a time
    (DuckDB would materialise the image bytes of a join)."""
    needed = {r[0] for r in con.execute(f"SELECT DISTINCT unnest(images) FROM ({selection})", params).fetchall()}
    count = 0
    for path in current_files(warehouse, "frames"):
        with storage.open_read(path) as handle:
            for batch in pq.ParquetFile(handle).iter_batches(batch_size=IMAGE_BATCH_ROWS, columns=["image"]):
                for image in batch.column("image").to_pylist():
                    if image["path"] in needed:
                        target = images / image["path"]
                        target.parent.mkdir(parents=True, exist_ok=True)
                        target.write_bytes(image["bytes"])
                        needed.discard(image["path"])
                        count += 1
    return count


def _write_json(con: duckdb.DuckDBPyConnection, selection: str, params: list[str], path: Path) -> int:
    sql = f"SELECT sample_id, images, human, gpt FROM ({selection}) ORDER BY sample_id"
    count = 0
    with open(path, "w") as out:
        out.write("[")
        for batch in con.sql(sql, params=params).to_arrow_reader(BATCH_ROWS):
            for row in batch.to_pylist():
                record = {
                    "id": row["sample_id"],
                    "image": row["images"][0],
                    "conversations": [{"from": "human", "value": row["human"]}, {"from": "gpt", "value": row["gpt"]}],
                }
                out.write(("\n" if count == 0 else ",\n") + json.dumps(record, ensure_ascii=False))
                count += 1
        out.write("\n]\n")
    return count


def export_llava(
    warehouse: Warehouse, dataset: str, out: Path, aux_config: str | None = None, overwrite: bool = False
) -> ExportSummary:
    """Write `<out>/llava.json` and `<out>/images/` for a dataset, or for a dataset's
    training mixture with auxiliary configuration `aux_config` (A, B, C, D, A*, D*).

    Image paths in the JSON are relative to `<out>/images` (LLaVA's `--image_folder`).
    """
    con, partial = start_export(warehouse, out, overwrite)
    try:
        selection, params = _selection(con, dataset, aux_config)
        (partial / IMAGES_DIR).mkdir(parents=True)
        images = _write_images(warehouse, con, selection, params, partial / IMAGES_DIR)
        samples = _write_json(con, selection, params, partial / JSON_NAME)
        put_in_place(partial, out)
    finally:
        con.close()
        shutil.rmtree(partial, ignore_errors=True)
    return ExportSummary(out, samples, images)


def start_export(warehouse: Warehouse, out: Path, overwrite: bool) -> tuple[duckdb.DuckDBPyConnection, Path]:
    """Check `out` may be written, connect to the warehouse's views, and name the hidden
    folder the export is built in (next to `out`, so `put_in_place` is a rename)."""
    check_destination(warehouse, out, overwrite)
    try:
        con = connect(warehouse)
    except SqlError as exc:
        raise ExportError(str(exc)) from None
    partial = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(partial, ignore_errors=True)
    return con, partial


def put_in_place(partial: Path, out: Path) -> None:
    """Mark a finished export folder as ours and move it to `out`, replacing an earlier
    export there: `out` is the old export or the new one, never half of either."""
    (partial / MARKER).write_text("llara-data export: --overwrite may replace this folder\n")
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        os.replace(out, old)
        os.replace(partial, out)
        shutil.rmtree(old)
    else:
        os.replace(partial, out)
