"""Issue 5 benchmark: box extraction frames/s per core, MCAP episodes read per second, and
bytes per episode on disk against the VIMA-Data layout (JPEG frames plus pickled masks).

    python -m bench.bench_record [--episodes 20] [--out FILE]
"""

from __future__ import annotations

import argparse
import io
import pickle
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from bench.common import write_result
from llara_data.annotate.boxes import boxes_from_mask
from llara_data.episode import Episode
from llara_data.record import read_episode, write_episode
from llara_data.tasks.episode_loop import simulate_episode


def vima_layout_bytes(episode: Episode) -> int:
    """Bytes the same episode takes in VIMA-Data's layout: a JPEG per frame and view, and
    obs/action/trajectory pickles holding the masks, actions and prompt assets."""
    total = 0
    for obs in episode.observations:
        for view in obs.views.values():
            buffer = io.BytesIO()
            Image.fromarray(view.rgb).save(buffer, format="JPEG", quality=95)
            total += buffer.tell()
    segm = {v: np.stack([o.views[v].segm for o in episode.observations]) for v in episode.observations[0].views}
    total += len(pickle.dumps({"segm": segm, "ee": np.zeros(len(episode.observations))}))
    actions = {
        "pose0_position": np.array([a.pose0_position for a in episode.actions]),
        "pose0_rotation": np.array([a.pose0_rotation for a in episode.actions]),
        "pose1_position": np.array([a.pose1_position for a in episode.actions]),
        "pose1_rotation": np.array([a.pose1_rotation for a in episode.actions]),
    }
    total += len(pickle.dumps(actions))
    assets = {
        name: {"rgb": {v: view.rgb for v, view in a.views.items()}, "segm": {v: view.segm for v, view in a.views.items()}}
        for name, a in episode.prompt_assets.items()
    }
    meta = {"prompt": episode.prompt, "prompt_assets": assets, "objects": [vars(o) for o in episode.objects]}
    return total + len(pickle.dumps(meta))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    episodes = [simulate_episode("visual_manipulation", seed) for seed in range(args.episodes)]
    masks = [v.segm for e in episodes for o in e.observations for v in o.views.values()]
    ids = [[o.object_id for o in e.objects] for e in episodes for o in e.observations for _ in o.views]
    repeats = max(1, 4000 // len(masks))
    start = time.perf_counter()
    for _ in range(repeats):
        for mask, object_ids in zip(masks, ids, strict=True):
            boxes_from_mask(mask, object_ids)
    box_fps = repeats * len(masks) / (time.perf_counter() - start)
    with tempfile.TemporaryDirectory() as tmp:
        paths = [write_episode(e, Path(tmp) / f"{i}.mcap") for i, e in enumerate(episodes)]
        start = time.perf_counter()
        for path in paths:
            read_episode(path)
        read_eps = len(paths) / (time.perf_counter() - start)
        mcap_bytes = [p.stat().st_size for p in paths]
    vima_bytes = [vima_layout_bytes(e) for e in episodes]
    write_result(
        "record",
        {
            "episodes": args.episodes,
            "frames_per_episode": len(masks) / len(episodes),
            "box_extraction_frames_per_s_one_core": round(box_fps),
            "box_extraction_target": 2000,
            "mcap_read_episodes_per_s": round(read_eps, 1),
            "mcap_read_target": 200,
            "mcap_bytes_per_episode": round(float(np.mean(mcap_bytes))),
            "vima_layout_bytes_per_episode": round(float(np.mean(vima_bytes))),
            "mcap_over_vima_bytes": round(float(np.mean(mcap_bytes)) / float(np.mean(vima_bytes)), 3),
            "note": "MCAP: lossless PNG frames and masks; VIMA layout: JPEG (quality 95) frames, raw pickled masks",
        },
        args.out,
    )


if __name__ == "__main__":
    main()
