"""Issue 6 benchmark: every dataset generated from a synthetic warehouse of 1,000 and of
10,000 episodes, shard by shard, as the flow's generate tasks run them.

    python -m bench.bench_datasets [--episodes 1000 10000] [--modes ...] [--shard-size 16] [--out FILE]

The warehouse rows (episodes, objects, prompt_assets, boxes, actions; generators never
read frames) come from one episode template with seeded jitter, written straight as
Parquet parts of `SHARD_SIZE` episodes. Each size runs in a fresh process so that its peak
resident memory is its own; samples per second are per dataset, including reading the
shard tables and writing the conversations parts.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import RESULTS, peak_rss_mb, write_result
from llara_data.config import CORES
from llara_data.stages.waves import SHARD_SIZE
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows

TASK = "bench_rearrange"
MODES = ("tasks", "one_pass", "parallel")
# The template: five objects, two pick-and-place steps (three frames), two reference images.
OBJECTS = [
    (5, "red letter V", "letter V", "red", "dragged"),
    (6, "green paisley letter V", "letter V", "green paisley", "dragged"),
    (7, "rainbow letter V", "letter V", "rainbow", "distractor"),
    (8, "wooden bowl", "bowl", "wooden", "base"),
    (9, "yellow block", "block", "yellow", "distractor"),
]
SIZES = {5: (24, 20), 6: (24, 20), 7: (24, 20), 8: (50, 42), 9: (22, 28)}


def _box(eid: str, frame: str, oid: int, cx: int, cy: int) -> dict:
    w, h = SIZES[oid]
    x1, y1 = cx - w // 2, cy - h // 2
    x2, y2 = x1 + w, y1 + h
    return {
        "episode_id": eid, "frame": frame, "view": "front", "object_id": oid, "name": OBJECTS[oid - 5][1],
        "x1": x1, "y1": y1, "x2": x2, "y2": y2,
        "cx": ((x1 + x2) // 2) / 256, "cy": ((y1 + y2) // 2) / 128, "w": w / 256, "h": h / 128,
    }  # fmt: skip


def episode(i: int) -> dict[str, list[dict]]:
    """Rows of synthetic episode `i`: the template with every position jittered."""
    rng = np.random.default_rng(i)
    eid = f"bench-{i:06d}"
    pos = {oid: [int(rng.integers(20, 236)), int(rng.integers(40, 118))] for oid, *_ in OBJECTS}
    boxes, actions = [], []
    for step in range(3):
        boxes += [_box(eid, str(step), oid, *p) for oid, p in pos.items()]
        if step == 2:
            break
        moved = 5 + step
        target = [int(rng.integers(20, 236)), int(rng.integers(40, 118))]
        actions.append(
            {
                "episode_id": eid, "step": step, "primitive": "pick_place",
                "pick_pos": [0.25 + pos[moved][1] / 256, pos[moved][0] / 256 - 0.5, 0.02],
                "place_pos": [0.25 + target[1] / 256, target[0] / 256 - 0.5, 0.04],
                "rotation_deg": int(rng.integers(-180, 180)),
                "pick_xy": [pos[moved][0] / 256, pos[moved][1] / 128], "place_xy": [target[0] / 256, target[1] / 128],
                "moved_object_id": moved, "moved_object_from": "simulator",
            }
        )  # fmt: skip
        pos[moved] = target
    boxes += [_box(eid, "dragged_obj", 5, 128, 76), _box(eid, "base_obj", 8, 128, 70)]
    return {
        "episodes": [
            {
                "episode_id": eid, "source": "sim", "source_path": None, "task": TASK, "partition": "L1", "seed": i,
                "prompt": "Put the {dragged_obj} into the {base_obj}, then put the green paisley letter V next to it.",
                "n_steps": 2, "success": True, "end_effector": "suction", "mcap_path": f"{eid}.mcap",
            }
        ],
        "objects": [
            {"episode_id": eid, "object_id": oid, "name": n, "shape": s, "texture": t, "role": r} for oid, n, s, t, r in OBJECTS
        ],
        "prompt_assets": [
            {"episode_id": eid, "name": "dragged_obj", "kind": "object", "object_ids": [5]},
            {"episode_id": eid, "name": "base_obj", "kind": "object", "object_ids": [8]},
        ],
        "boxes": boxes,
        "actions": actions,
    }  # fmt: skip


def build_warehouse(root: Path, n: int, shard_size: int = SHARD_SIZE) -> list[str]:
    """Write `n` synthetic episodes as shards; returns the part names."""
    parts = []
    for start in range(0, n, shard_size):
        part = f"{TASK}-L1-{start // shard_size:06d}"
        tables: dict[str, list[dict]] = {}
        for i in range(start, min(n, start + shard_size)):
            for name, rows in episode(i).items():
                tables.setdefault(name, []).extend(rows)
        for name, rows in tables.items():
            write_rows(Warehouse.at(root), name, rows, part)
        parts.append(part)
    return parts


def _all(root: Path, parts: list[str]) -> dict[str, int]:
    """Samples per dataset, each dataset over `parts` by the flow's `generate_unit`."""
    from llara_data.datasets.registry import DATASETS
    from llara_data.stages.generate import generate_unit

    return {name: generate_unit(name, Warehouse.at(root), dict.fromkeys(parts, ""), 0, "bench", None)[0] for name in DATASETS}


def _chunk(args: tuple[str, list[str]]) -> dict[str, int]:
    """One process's share of a parallel pass (top level, so a process pool can run it)."""
    root, parts = args
    return _all(Path(root), parts)


def generate(root: Path, parts: list[str], mode: str) -> dict:
    """Every dataset over the warehouse, in one of three ways:
    tasks     one `generate_unit` per dataset, each over all shards (the flow), timed each;
    one_pass  the same in one go, then mixtures and the check (`worker`);
    parallel  one_pass over contiguous shard chunks in one process per CPU."""
    from concurrent.futures import ProcessPoolExecutor

    from llara_data.datasets.registry import DATASETS
    from llara_data.stages.generate import generate_unit

    per_dataset: dict[str, dict] = {}
    start, cpu = time.perf_counter(), cpu_seconds()
    if mode == "tasks":
        for name in DATASETS:
            t = time.perf_counter()
            samples = generate_unit(name, Warehouse.at(root), dict.fromkeys(parts, ""), 0, "bench", None)[0]
            seconds = time.perf_counter() - t
            per_dataset[name] = {"samples": samples, "seconds": round(seconds, 3), "samples_per_s": round(samples / seconds)}
    elif mode == "one_pass":
        per_dataset = {k: {"samples": v} for k, v in _all(root, parts).items()}
    else:
        workers = CORES
        size = -(-len(parts) // workers)
        chunks = [(str(root), parts[i : i + size]) for i in range(0, len(parts), size)]
        with ProcessPoolExecutor(workers) as pool:
            counts = list(pool.map(_chunk, chunks))
        per_dataset = {name: {"samples": sum(c[name] for c in counts)} for name in DATASETS}
    seconds = time.perf_counter() - start
    return {"seconds": round(seconds, 3), "cpu_seconds": round(cpu_seconds() - cpu, 3), "datasets": per_dataset}


def cpu_seconds() -> float:
    """CPU time of this process and its finished children: robust to other load on the machine."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def worker(root: Path, parts: list[str], n: int, mode: str) -> dict:
    """One mode in this (fresh) process; the one_pass run also mixes and checks."""
    run = generate(root, parts, mode)
    samples = sum(d["samples"] for d in run["datasets"].values())
    out = {
        "episodes": n,
        "mode": mode,
        "samples": samples,
        "seconds": run["seconds"],
        "episodes_per_s": round(n / run["seconds"], 1),
        "samples_per_s": round(samples / run["seconds"]),
        "cpu_seconds": run["cpu_seconds"],
        "episodes_per_cpu_s": round(n / run["cpu_seconds"], 1),
        "datasets": run["datasets"],
        "peak_rss_mb": round(max(peak_rss_mb(), resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024), 1),
    }
    if mode == "one_pass":
        from llara_data.datasets.check import check_warehouse
        from llara_data.datasets.mixtures import write_mixtures

        start = time.perf_counter()
        mixed = write_mixtures(Warehouse.at(root), 0, "bench")
        out["mixtures"] = {"rows": sum(mixed.values()), "configs": len(mixed), "seconds": round(time.perf_counter() - start, 3)}
        out["peak_rss_mb_after_mixtures"] = round(peak_rss_mb(), 1)
        start = time.perf_counter()
        mismatches = check_warehouse(Warehouse.at(root))
        seconds = time.perf_counter() - start
        out["check"] = {"mismatches": len(mismatches), "seconds": round(seconds, 3), "episodes_per_s": round(n / seconds, 1)}
        out["peak_rss_mb_after_check"] = round(peak_rss_mb(), 1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--out", type=Path, default=RESULTS / "datasets.json")
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    parser.add_argument("--shard-size", type=int, default=SHARD_SIZE, help=f"episodes per part file (pipeline: {SHARD_SIZE})")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        spec = json.loads((args.worker / "spec.json").read_text())
        print(json.dumps(worker(args.worker, spec["parts"], spec["episodes"], spec["mode"])))
        return
    runs = []
    for n in args.episodes:
        with tempfile.TemporaryDirectory(prefix="llara-bench-datasets-") as tmp:
            root = Path(tmp)
            parts = build_warehouse(root, n, args.shard_size)
            for mode in args.modes:
                (root / "spec.json").write_text(json.dumps({"parts": parts, "episodes": n, "mode": mode}))
                command = [sys.executable, "-m", "bench.bench_datasets", "--worker", str(root)]
                out = subprocess.run(command, check=True, capture_output=True, text=True)
                runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
                print(f"{n} episodes, {mode}: {runs[-1]['episodes_per_s']} episodes/s", file=sys.stderr, flush=True)
    template = {"objects": len(OBJECTS), "steps": 2, "frames": 3, "reference_images": 2, "shard_size": args.shard_size}
    reference = {"episodes_per_s": 17.5, "note": "the reference implementation's ten generators together, same machine"}
    write_result("datasets", {"template": template, "reference": reference, "target_episodes_per_s": 350, "runs": runs}, args.out)


if __name__ == "__main__":
    main()
