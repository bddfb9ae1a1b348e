"""Issue 7 benchmark: the composition report on a warehouse of 100,000 samples, and LLaVA
export speed in samples per second.

    python -m bench.bench_warehouse [--samples 100000] [--out FILE]

The warehouse is synthetic but has the real layout: conversations in shards of the real
schema, frames with real PNG bytes, committed and published as a run would.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import peak_rss_mb, write_result
from llara_data.annotate.rows import frame_ref, png_bytes
from llara_data.export.llava import export_llava
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.report import SECTIONS, composition
from llara_data.warehouse.sql import query
from llara_data.warehouse.views import publish_views

DATASETS = ("inbc", "loc", "det", "act", "fut", "spa", "temp")
SHARD_EPISODES = 250


def build(warehouse: Path, samples: int) -> int:
    """Write ~`samples` conversations over episodes of 2 steps; returns the episode count."""
    rng = np.random.default_rng(0)
    per_episode = 2 * len(DATASETS) * 2
    episodes = samples // per_episode
    image = png_bytes(rng.integers(0, 255, (128, 256, 3), dtype=np.uint8))
    attempt = Attempt(Warehouse.at(warehouse), "bench")
    for shard_start in range(0, episodes, SHARD_EPISODES):
        conversations, frames, eps = [], [], []
        for e in range(shard_start, min(episodes, shard_start + SHARD_EPISODES)):
            eid = f"ep{e:07d}"
            eps.append({"episode_id": eid, "source": "sim", "task": f"task{e % 13}", "partition": "L1", "seed": e,
                        "prompt": "Put the {dragged_obj} into the {base_obj}.", "n_steps": 2, "success": True})  # fmt: skip
            for step in range(2):
                frames.append({"episode_id": eid, "frame": str(step), "view": "front", "width": 256, "height": 128,
                               "image": {"bytes": image, "path": frame_ref(eid, "front", str(step))}})  # fmt: skip
                for d in DATASETS:
                    for k in range(2):
                        conversations.append(
                            {"sample_id": f"{eid}-{step}-{d}-{k}", "dataset": d, "variant": "*", "episode_id": eid,
                             "task": f"task{e % 13}", "step": step, "frame": str(step),
                             "images": [frame_ref(eid, "front", str(step))],
                             "human": "<image>\n" + "q" * int(rng.integers(100, 400)),
                             "gpt": "a" * int(rng.integers(50, 300)), "template_id": int(rng.integers(15)),
                             "run_id": "bench"})  # fmt: skip
        part = f"s{shard_start:07d}"
        write_rows(attempt, "episodes", eps, part)
        write_rows(attempt, "frames", frames, part)
        write_rows(attempt, "conversations", conversations, part)
    attempt.commit()
    publish_views(Warehouse.at(warehouse))
    return episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        warehouse = Path(tmp) / "wh"
        start = time.perf_counter()
        episodes = build(warehouse, args.samples)
        build_s = time.perf_counter() - start
        timings = {}
        for title, sql in SECTIONS.items():
            start = time.perf_counter()
            query(Warehouse.at(warehouse), sql)
            timings[title] = round(time.perf_counter() - start, 3)
        start = time.perf_counter()
        full_report = composition(Warehouse.at(warehouse))
        report_s = time.perf_counter() - start
        samples = sum(r[2] for s in full_report if s.title == "samples per dataset and variant" for r in s.rows)
        start = time.perf_counter()
        summary = export_llava(Warehouse.at(warehouse), "loc", Path(tmp) / "export")
        export_s = time.perf_counter() - start
    write_result(
        "warehouse",
        {
            "samples": samples,
            "episodes": episodes,
            "build_seconds": round(build_s, 2),
            "report_seconds": round(report_s, 3),
            "per_section_seconds": timings,
            "export_samples": summary.samples,
            "export_images": summary.images,
            "export_seconds": round(export_s, 3),
            "export_samples_per_s": round(summary.samples / export_s),
            "peak_rss_mb": round(peak_rss_mb(), 1),
        },
        args.out,
    )


if __name__ == "__main__":
    main()
