"""The warehouse's episodes as a LeRobot dataset (format v3.0), for LeRobot's own policies
and the trainers that read its format.

One LeRobot episode per solved warehouse episode, one frame per decision step: frame t is
the observation before action t, with that action. The observation after the last action
is a frame too, marked `next.done`, as LeRobot's conversions of RLDS data keep their last
step: LLaRA's datasets use it, and without it a one-step task (most of VIMA's) would be a
one-frame episode, which LeRobot's statistics and `lerobot-doctor` refuse. Its action is the
no-op: pick and place where the end effector already is. What LeRobot's frames cannot hold
goes to `meta/llara/`. The layout, field by field, is `llara_data.lerobot.layout` and
docs/lerobot.md.

Streamed: episodes are read from their MCAP files one at a time, frames go straight into
the video encoders (or the data file), and every table is written in batches, so memory
stays flat in the number of episodes. Built in a hidden sibling folder and renamed into
place, with the same guard as the other exports (`llava.start_export`, `put_in_place`).
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from llara_data.episode import Action, Episode, View
from llara_data.export.hf import validation_episodes
from llara_data.export.llava import ExportError, put_in_place, start_export
from llara_data.lerobot import layout as lr
from llara_data.lerobot.video import VideoError, VideoWriter, video_info
from llara_data.record.encoded import EncodedView, image_format
from llara_data.record.layout import CAMERAS
from llara_data.record.mcap_reader import McapEpisodeError, read_episode
from llara_data.record.png import encode_png
from llara_data.text.coordinates import clockwise_degrees, table_to_front_norm
from llara_data.warehouse.layout import Warehouse

BATCH_EPISODES = 64  # rows of the episodes tables written at once
SPLITS = ("train", "validation")
PLACEHOLDER_WORDS = str.maketrans("_", " ")


@dataclass
class LeRobotExportSummary:
    """What an export wrote, and which warehouse episodes it left out and why."""

    out: Path
    episodes: dict[str, int]
    frames: int
    tasks: int
    video: bool
    left_out: dict[str, int] = field(default_factory=dict)


def task_words(episode: Episode) -> str:
    """The prompt with each placeholder written in words: an object's name ("red letter
    T"), anything else (a scene, several objects) its placeholder's words ("scene")."""
    names = {o.object_id: o.name for o in episode.objects}

    def word(name: str) -> str:
        asset = episode.prompt_assets.get(name)
        if asset is not None and asset.kind == "object" and len(asset.object_ids) == 1 and asset.object_ids[0] in names:
            return names[asset.object_ids[0]]
        return name.translate(PLACEHOLDER_WORDS)

    out, rest = [], episode.prompt
    while "{" in rest and "}" in rest.split("{", 1)[1]:
        before, after = rest.split("{", 1)
        name, rest = after.split("}", 1)
        out += [before, word(name)]
    return "".join([*out, rest])


def noop(episode: Episode) -> Action:
    """The final frame's action: pick and place where the last action let go, no turn."""
    last = episode.actions[-1]
    return Action(len(episode.actions), last.primitive, last.pose1_position, last.pose1_rotation,
                  last.pose1_position, last.pose1_rotation, None, last.place_xy, last.place_xy)  # fmt: skip


def frame_actions(episode: Episode) -> list[Action]:
    """One action per frame: the episode's, then the final frame's no-op."""
    return [*episode.actions, noop(episode)]


def action_vector(a: Any) -> list[float]:
    """The `action` feature: pick pose then place pose, position and xyzw rotation, world frame."""
    return [*a.pose0_position, *a.pose0_rotation, *a.pose1_position, *a.pose1_rotation]


def image_action(a: Any) -> list[float]:
    """The `action.image` feature: what LLaRA's text writes, in normalised front-image coordinates."""
    pick = a.pick_xy or table_to_front_norm(*a.pose0_position[:2])
    place = a.place_xy or table_to_front_norm(*a.pose1_position[:2])
    return [*pick, *place, float(clockwise_degrees(a.pose0_rotation, a.pose1_rotation))]


def states(episode: Episode) -> list[list[float]]:
    """`observation.state` at each frame: where the end effector last let go (the
    previous place pose), zeros before the first action."""
    out = [[0.0] * len(lr.POSE_NAMES)]
    out += [[*a.pose1_position, *a.pose1_rotation] for a in episode.actions]
    return out


class _Stats:
    """Running min, max, mean and std of one feature, LeRobot's `stats.json` entry."""

    def __init__(self) -> None:
        self.count = 0
        self.total = self.squares = self.low = self.high = None  # type: ignore[assignment]

    def add(self, values: np.ndarray, count: int) -> None:
        """`values`: (n, *shape) samples, or per-channel sums already (see `add_image`)."""
        self.merge(values.min(axis=0), values.max(axis=0), values.sum(axis=0), (values**2).sum(axis=0), count)

    def merge(self, low: np.ndarray, high: np.ndarray, total: np.ndarray, squares: np.ndarray, count: int) -> None:
        if self.total is None:
            self.low, self.high, self.total, self.squares = low, high, total, squares
        else:
            self.low, self.high = np.minimum(self.low, low), np.maximum(self.high, high)
            self.total, self.squares = self.total + total, self.squares + squares
        self.count += count

    def entry(self) -> dict[str, list[Any]]:
        mean = self.total / self.count
        std = np.sqrt(np.maximum(self.squares / self.count - mean**2, 0.0))
        return {"min": self.low.tolist(), "max": self.high.tolist(), "mean": mean.tolist(), "std": std.tolist(), "count": [self.count]}


def _image_stats(frames: list[np.ndarray]) -> _Stats:
    """Per-channel stats of RGB frames scaled to [0, 1], shaped (3, 1, 1) as LeRobot keeps them."""
    stack = np.stack(frames).astype(np.float64) / 255.0  # (n, h, w, 3)
    per = stack.reshape(-1, 3)
    stats = _Stats()
    shape = (3, 1, 1)
    stats.merge(
        per.min(axis=0).reshape(shape),
        per.max(axis=0).reshape(shape),
        (per.sum(axis=0) / (per.shape[0] / len(frames))).reshape(shape),
        ((per**2).sum(axis=0) / (per.shape[0] / len(frames))).reshape(shape),
        len(frames),
    )
    return stats


def _png(mask: np.ndarray) -> bytes:
    return encode_png(np.asarray(mask, np.uint8))


class _BatchedParquet:
    """A Parquet file written a batch of rows at a time."""

    def __init__(self, path: Path, schema: pa.Schema) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = pq.ParquetWriter(path, schema)
        self.schema, self.rows = schema, []  # type: list[dict[str, Any]]

    def add(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        if len(self.rows) >= BATCH_EPISODES:
            self.flush()

    def flush(self) -> None:
        if self.rows:
            self.writer.write_table(pa.Table.from_pylist(self.rows, schema=self.schema))
            self.rows = []

    def close(self) -> None:
        self.flush()
        self.writer.close()


_VEC = pa.list_(pa.float64())
_VIEW = pa.struct([("view", pa.string()), ("image", pa.binary()), ("mask", pa.binary())])
LLARA_SCHEMA = pa.schema(
    [
        ("episode_index", pa.int64()),
        *((name, pa.int64() if name == "seed" else pa.string()) for name in lr.IDENTITY),
        ("prompt", pa.string()),
        ("success", pa.bool_()),
        ("end_effector", pa.string()),
        ("image_format", pa.string()),
        ("objects", pa.list_(pa.struct([("object_id", pa.int32()), ("name", pa.string()), ("shape", pa.string()),
                                        ("texture", pa.string()), ("role", pa.string())]))),  # fmt: skip
        ("prompt_assets", pa.list_(pa.struct([("name", pa.string()), ("kind", pa.string()),
                                              ("object_ids", pa.list_(pa.int32())), ("views", pa.list_(_VIEW))]))),  # fmt: skip
        ("actions", pa.list_(pa.struct([("step", pa.int32()), ("primitive", pa.string()), ("pose0_position", _VEC),
                                        ("pose0_rotation", _VEC), ("pose1_position", _VEC), ("pose1_rotation", _VEC),
                                        ("moved_object_id", pa.int32()), ("pick_xy", _VEC), ("place_xy", _VEC)]))),  # fmt: skip
        # every observation's masks and object poses
        ("observations", pa.list_(pa.struct([("views", pa.list_(pa.struct([("view", pa.string()), ("mask", pa.binary())]))),
                                             ("poses", pa.list_(pa.struct([("object_id", pa.int32()), ("position", _VEC),
                                                                           ("rotation", _VEC)])))]))),  # fmt: skip
    ]
)


def _image_bytes(view: View) -> bytes:
    return view.data if isinstance(view, EncodedView) else encode_png(view.rgb)


def _llara_row(episode: Episode, index: int, identity: dict[str, Any]) -> dict[str, Any]:
    return {
        "episode_index": index,
        **identity,
        "prompt": episode.prompt,
        "success": episode.success,
        "end_effector": episode.end_effector,
        "image_format": image_format(episode.observations[0].views["front"]),
        "objects": [vars(o).copy() for o in episode.objects],
        "prompt_assets": [
            {
                "name": a.name,
                "kind": a.kind,
                "object_ids": list(a.object_ids),
                "views": [{"view": v, "image": _image_bytes(view), "mask": _png(view.segm)} for v, view in a.views.items()],
            }
            for a in episode.prompt_assets.values()
        ],
        "actions": [
            {
                "step": a.step,
                "primitive": a.primitive,
                "pose0_position": list(a.pose0_position),
                "pose0_rotation": list(a.pose0_rotation),
                "pose1_position": list(a.pose1_position),
                "pose1_rotation": list(a.pose1_rotation),
                "moved_object_id": a.moved_object_id,
                "pick_xy": None if a.pick_xy is None else list(a.pick_xy),
                "place_xy": None if a.place_xy is None else list(a.place_xy),
            }
            for a in episode.actions
        ],
        "observations": [
            {
                "views": [{"view": v, "mask": _png(view.segm)} for v, view in obs.views.items()],
                "poses": [
                    {"object_id": oid, "position": list(pos), "rotation": list(rot)} for oid, (pos, rot) in sorted(obs.poses.items())
                ],
            }
            for obs in episode.observations
        ],
    }


def _features(sizes: dict[str, tuple[int, int]], video: bool) -> dict[str, Any]:
    """info.json's features: the cameras (with their calibration where it is VIMA's), the
    state, the two forms of the action, and LeRobot's index features."""
    features: dict[str, Any] = {}
    for view, (height, width) in sizes.items():
        entry: dict[str, Any] = {"dtype": "video" if video else "image", "shape": [height, width, 3], "names": lr.IMAGE_NAMES}
        info: dict[str, Any] = video_info(width, height, lr.FPS) if video else {}
        camera = CAMERAS.get(view)
        if camera is not None and (camera.height, camera.width) == (height, width):
            info["camera"] = {
                "intrinsics": [camera.K[0:3], camera.K[3:6], camera.K[6:9]],
                "width": width,
                "height": height,
                "position": list(camera.position),
                "rotation_xyzw": list(camera.rotation),
                "frame": "pose in the world (VIMA's table) frame; optical axes x right, y down, z forward",
            }
        if info:
            entry["info"] = info
        features[lr.VIEWS[view]] = entry
    features[lr.STATE] = {"dtype": "float32", "shape": [len(lr.STATE_NAMES)], "names": lr.STATE_NAMES}
    features[lr.ACTION] = {"dtype": "float32", "shape": [len(lr.ACTION_NAMES)], "names": lr.ACTION_NAMES}
    features[lr.ACTION_IMAGE] = {"dtype": "float32", "shape": [len(lr.ACTION_IMAGE_NAMES)], "names": lr.ACTION_IMAGE_NAMES}
    features[lr.DONE] = {"dtype": "bool", "shape": [1], "names": None}
    return features | lr.INDEX_FEATURES


def _hf_features(features: dict[str, Any]) -> dict[str, Any]:
    """The `datasets` features of the data files' columns (their schema metadata)."""
    out: dict[str, Any] = {}
    for name, f in features.items():
        if f["dtype"] == "video":
            continue
        if f["dtype"] == "image":
            out[name] = {"_type": "Image"}
        elif f["shape"] == [1]:
            out[name] = {"dtype": f["dtype"], "_type": "Value"}
        else:
            out[name] = {"feature": {"dtype": f["dtype"], "_type": "Value"}, "length": f["shape"][0], "_type": "List"}
    return out


def _data_schema(features: dict[str, Any]) -> pa.Schema:
    fields = []
    for name, f in features.items():
        if f["dtype"] == "video":
            continue
        if f["dtype"] == "image":
            fields.append((name, pa.struct([("bytes", pa.binary()), ("path", pa.string())])))
        elif f["shape"] == [1]:
            fields.append((name, {"float32": pa.float32(), "bool": pa.bool_()}.get(f["dtype"], pa.int64())))
        else:
            fields.append((name, pa.list_(pa.float32(), f["shape"][0])))
    meta = {b"huggingface": json.dumps({"info": {"features": _hf_features(features)}}).encode()}
    return pa.schema(fields, metadata=meta)


class _DatasetWriter:
    """The LeRobot dataset under construction: data rows, videos, episodes, tasks, stats."""

    def __init__(self, root: Path, sizes: dict[str, tuple[int, int]], video: bool) -> None:
        self.root, self.sizes, self.video = root, sizes, video
        self.features = _features(sizes, video)
        self.data_schema = _data_schema(self.features)
        data = root / lr.DATA_PATH.format(chunk_index=0, file_index=0)
        data.parent.mkdir(parents=True)
        self.data = pq.ParquetWriter(data, self.data_schema)
        self.videos: dict[str, VideoWriter] = {}
        if video:
            for view, (height, width) in sizes.items():
                path = root / lr.VIDEO_PATH.format(video_key=lr.VIEWS[view], chunk_index=0, file_index=0)
                self.videos[view] = VideoWriter(path, lr.FPS, width, height)
        self.episodes: _BatchedParquet | None = None
        self.llara = _BatchedParquet(root / lr.LLARA_PATH.format(chunk_index=0, file_index=0), LLARA_SCHEMA)
        self.tasks: dict[str, int] = {}
        self.stats: dict[str, _Stats] = {}
        self.frames = 0
        self.count = 0
        self.splits: dict[str, list[int]] = {}

    def add(self, episode: Episode, identity: dict[str, Any]) -> None:
        index, n = self.count, len(episode.observations)
        task = task_words(episode)
        task_index = self.tasks.setdefault(task, len(self.tasks))
        actions = frame_actions(episode)
        columns: dict[str, Any] = {
            lr.STATE: np.array(states(episode), np.float32),
            lr.ACTION: np.array([action_vector(a) for a in actions], np.float32),
            lr.ACTION_IMAGE: np.array([image_action(a) for a in actions], np.float32),
            lr.DONE: np.arange(n) == n - 1,
            "timestamp": np.arange(n, dtype=np.float32) / lr.FPS,
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, index, np.int64),
            "index": np.arange(self.frames, self.frames + n, dtype=np.int64),
            "task_index": np.full(n, task_index, np.int64),
        }
        row: dict[str, Any] = {"episode_index": index, "tasks": [task], "length": n, "data/chunk_index": 0, "data/file_index": 0,
                               "dataset_from_index": self.frames, "dataset_to_index": self.frames + n}  # fmt: skip
        episode_stats: dict[str, _Stats] = {}
        for view in self.sizes:
            frames = [obs.views[view].rgb for obs in episode.observations]
            key = lr.VIEWS[view]
            episode_stats[key] = _image_stats(frames)
            if self.video:
                start = self.videos[view].frames / lr.FPS
                for rgb in frames:
                    self.videos[view].add(rgb)
                row |= {f"videos/{key}/chunk_index": 0, f"videos/{key}/file_index": 0,
                        f"videos/{key}/from_timestamp": start, f"videos/{key}/to_timestamp": start + n / lr.FPS}  # fmt: skip
            else:
                columns[key] = [{"bytes": _image_bytes(obs.views[view]), "path": None} for obs in episode.observations]
        for name in (lr.STATE, lr.ACTION, lr.ACTION_IMAGE, lr.DONE, "timestamp", "frame_index", "episode_index", "index", "task_index"):
            values = np.asarray(columns[name], np.float64).reshape(n, -1)
            episode_stats[name] = stats = _Stats()
            stats.add(values, n)
        for name, stats in episode_stats.items():
            self.stats.setdefault(name, _Stats()).merge(stats.low, stats.high, stats.total, stats.squares, stats.count)
            row |= {f"stats/{name}/{k}": v for k, v in stats.entry().items()}
        row |= {"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}
        row |= {lr.IDENTITY_COLUMN.format(k): v for k, v in identity.items()}
        table = pa.Table.from_pydict(
            {name: (columns[name].tolist() if isinstance(columns[name], np.ndarray) else columns[name]) for name in self.data_schema.names},
            schema=self.data_schema,
        )
        self.data.write_table(table)
        if self.episodes is None:
            schema = pa.Table.from_pylist([row]).schema
            for name in lr.IDENTITY:  # typed by name: a first episode's None says nothing of the rest
                column = lr.IDENTITY_COLUMN.format(name)
                schema = schema.set(schema.get_field_index(column), pa.field(column, pa.int64() if name == "seed" else pa.string()))
            self.episodes = _BatchedParquet(self.root / lr.EPISODES_PATH.format(chunk_index=0, file_index=0), schema)
        self.episodes.add(row)
        self.llara.add(_llara_row(episode, index, identity))
        self.splits.setdefault(identity["split"], []).append(index)
        self.frames += n
        self.count += 1

    def finish(self) -> None:
        self.data.close()
        for writer in self.videos.values():
            writer.close()
        if self.episodes is not None:
            self.episodes.close()
        self.llara.close()
        self._write_tasks()
        splits = {s: f"{min(ix)}:{max(ix) + 1}" for s, ix in self.splits.items()}
        info = {
            "codebase_version": lr.CODEBASE_VERSION,
            "robot_type": "vima_bench",
            "total_episodes": self.count,
            "total_frames": self.frames,
            "total_tasks": len(self.tasks),
            "chunks_size": lr.CHUNKS_SIZE,
            "data_files_size_in_mb": lr.DATA_FILES_SIZE_IN_MB,
            "video_files_size_in_mb": lr.VIDEO_FILES_SIZE_IN_MB,
            "fps": lr.FPS,
            "splits": splits,
            "data_path": lr.DATA_PATH,
            "video_path": lr.VIDEO_PATH if self.video else None,
            "features": self.features,
        }
        (self.root / lr.INFO_PATH).write_text(json.dumps(info, indent=4) + "\n")
        stats = {name: s.entry() for name, s in self.stats.items()}
        (self.root / lr.STATS_PATH).write_text(json.dumps(stats, indent=4) + "\n")

    def _write_tasks(self) -> None:
        """meta/tasks.parquet as LeRobot writes it with pandas: the task string is the index."""
        names = list(self.tasks)
        pandas_meta = {
            "index_columns": ["__index_level_0__"],
            "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
            "columns": [
                {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
                {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
            ],
            "attributes": {},
            "creator": {"library": "pyarrow", "version": pa.__version__},
            "pandas_version": "2.2.3",
        }
        schema = pa.schema([("task_index", pa.int64()), ("__index_level_0__", pa.string())], metadata={b"pandas": json.dumps(pandas_meta).encode()})
        table = pa.table({"task_index": [self.tasks[n] for n in names], "__index_level_0__": names}, schema=schema)
        pq.write_table(table, self.root / lr.TASKS_PATH)


def _listing(warehouse: Warehouse, con: Any) -> list[dict[str, Any]]:
    """The solved episodes with actions, by id (small rows: the MCAP files are read later)."""
    sql = """SELECT episode_id, source, source_path, task, partition, seed, mcap_path FROM episodes
             WHERE success AND n_steps > 0 ORDER BY episode_id"""
    cursor = con.execute(sql)
    names = [d[0] for d in cursor.description]
    return [dict(zip(names, r, strict=True)) for r in cursor.fetchall()]


def _read(warehouse: Warehouse, rows: list[dict[str, Any]], left_out: dict[str, int]) -> Iterator[tuple[dict[str, Any], Episode]]:
    for row in rows:
        try:
            yield row, read_episode(warehouse.resolve(row["mcap_path"]), keep_encoded=True)
        except McapEpisodeError:
            left_out["its MCAP file cannot be read"] = left_out.get("its MCAP file cannot be read", 0) + 1


def _sizes(episode: Episode) -> dict[str, tuple[int, int]]:
    return {v: episode.observations[0].views[v].segm.shape for v in lr.VIEWS if v in episode.observations[0].views}


def export_lerobot(
    warehouse: Warehouse, out: Path, *, video: bool = True, validation: float = 0.1, seed: int = 0, overwrite: bool = False
) -> LeRobotExportSummary:
    """Write the warehouse's solved episodes as a LeRobot v3.0 dataset in `out`; videos
    (MP4, H.264) unless `video` is False (PNG or the source's JPEG in the data files).
    `validation` is the fraction of episodes held out, chosen as `export hf` chooses."""
    if not 0 <= validation < 1 or math.isnan(validation):
        raise ExportError(f"--validation must be a fraction in [0, 1), got {validation}")
    con, partial = start_export(warehouse, out, overwrite)
    left_out: dict[str, int] = {}
    try:
        try:
            rows = _listing(warehouse, con)
        except Exception as exc:  # noqa: BLE001 - a warehouse without an episodes table
            raise ExportError(f"warehouse {warehouse} holds no episodes table ({type(exc).__name__})") from None
        if not rows:
            raise ExportError(f"no solved episode with actions in warehouse {warehouse}; run `llara-data run` first")
        held_out = validation_episodes([r["episode_id"] for r in rows], validation, seed)
        ordered = [r for r in rows if r["episode_id"] not in held_out] + [r for r in rows if r["episode_id"] in held_out]
        partial.mkdir(parents=True)
        writer: _DatasetWriter | None = None
        for row, episode in _read(warehouse, ordered, left_out):
            if writer is None:
                writer = _DatasetWriter(partial, _sizes(episode), video)
            if _sizes(episode) != writer.sizes:
                reason = "its cameras or frame sizes differ from the first episode's"
                left_out[reason] = left_out.get(reason, 0) + 1
                continue
            split = "validation" if row["episode_id"] in held_out else "train"
            identity = {k: row[k] for k in lr.IDENTITY if k != "split"} | {"split": split}
            writer.add(episode, identity)
        if writer is None:
            raise ExportError(f"no episode of warehouse {warehouse} could be read")
        writer.finish()
        (partial / "README.md").write_text(card(writer, warehouse, left_out))
        put_in_place(partial, out)
    except VideoError as exc:
        raise ExportError(str(exc)) from None
    finally:
        con.close()
        shutil.rmtree(partial, ignore_errors=True)
    episodes = {s: len(writer.splits.get(s, [])) for s in SPLITS}
    return LeRobotExportSummary(out, episodes, writer.frames, len(writer.tasks), video, left_out)


def card(writer: _DatasetWriter, warehouse: Warehouse, left_out: dict[str, int]) -> str:
    """The dataset card: the Hub's metadata (LeRobot's tags, the data files), what the
    features hold, the splits and the tasks."""
    lines = [
        "---",
        "license: other",
        "task_categories:",
        "- robotics",
        "tags:",
        "- LeRobot",
        "- llara-data",
        "- vima-bench",
        "configs:",
        "- config_name: default",
        "  data_files: data/*/*.parquet",
        "---",
        "",
        "# llara-data episodes as a LeRobot dataset",
        "",
        f"{writer.count} VIMA-style tabletop episodes ({writer.frames} frames, {len(writer.tasks)} tasks) exported by",
        "`llara-data export lerobot`, LeRobot dataset format v3.0. One frame per decision step: frame t is the",
        "observation before action t; the last frame (`next.done`) is the observation after the last action, with",
        "the no-op action (pick and place where the end effector is). Actions are pick-and-place primitives (VIMA's two poses).",
        "",
        "```python",
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
        'ds = LeRobotDataset("<repo_id>", root="path/to/this/folder")',
        "```",
        "",
        "## Features",
        "",
        "| feature | shape | what |",
        "|---|---|---|",
    ]
    for name, f in writer.features.items():
        what = {
            lr.ACTION: "pick pose then place pose: position (m) and rotation (xyzw), world (table) frame",
            lr.ACTION_IMAGE: "the same action as LLaRA writes it: pick (u, v), place (u, v) in the normalised front image, clockwise degrees",
            lr.STATE: "end-effector pose where it last let go (the previous place pose; zeros before the first action)",
            lr.DONE: "true on the last frame: the observation after the last action",
        }.get(name, "camera (calibration in meta/info.json) " if name.startswith("observation.images") else "LeRobot index")
        lines.append(f"| {name} | {f['shape']} | {what} |")
    splits = ", ".join(f"{s} episodes {r}" for s, r in json.loads((writer.root / lr.INFO_PATH).read_text())["splits"].items())
    lines += [
        "",
        "## Splits",
        "",
        f"By episode, as `meta/info.json` lists them: {splits}.",
        "",
        "## What else is kept",
        "",
        "`meta/episodes/` has each episode's identity in `llara/episode_id`, `llara/task`, `llara/partition`, `llara/seed`,",
        "`llara/source`, `llara/source_path` and `llara/split`. `meta/llara/` holds per episode what LeRobot's frames",
        "do not: the prompt with its placeholders and reference images, the objects, segmentation masks, exact poses and",
        "the observation after the last action. `llara-data import lerobot` reads it back into the same episodes.",
        "",
        "## Tasks",
        "",
        *(f"- {t}" for t in list(writer.tasks)[:50]),
    ]
    if left_out:
        lines += ["", "## Left out", "", *(f"- {n} episode(s): {why}" for why, n in left_out.items())]
    return "\n".join(lines) + "\n"
