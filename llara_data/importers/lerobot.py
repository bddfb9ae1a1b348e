"""Import a LeRobot dataset (format v3.0, or v2.1) as episodes, through the same MCAP path
as every other input.

Two kinds of input:

- An export of llara-data (it has `meta/llara/`): each episode comes back as the episode it
  was, with its source, task, partition and seed, so its id and its samples' ids are the
  ones of the warehouse it came from. The frames are LeRobot's (decoded from the videos, or
  the images in the data files); the masks, objects, prompt assets and exact poses are the
  sidecar's.
- Another robot's dataset, described by a mapping file (`lerobot_mapping`): pick and place
  from features holding image points, or from an end-effector trajectory and its gripper
  signal (pick where it closes, place where it opens), projected through the camera's
  model; objects from optional COCO-style boxes. Such episodes have source "lerobot", task
  "lerobot", partition "train", seed = the LeRobot episode index, and `source_path`
  `<dataset folder>#episode_<index>`, which keys their ids.

Every unusable episode is a `Rejected` result with its reason; the rest import.
"""

from __future__ import annotations

import io
import json
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.dataset as pa_ds
import pyarrow.parquet as pq
from PIL import Image

from llara_data.episode import FIRST_OBJECT_ID, Action, Episode, ObjectInfo, Observation, PromptAsset, View
from llara_data.ids import episode_id
from llara_data.importers.coco import CocoError, PixelBox, _pixel_box, boxes_mask
from llara_data.importers.lerobot_mapping import Mapping, load_mapping
from llara_data.importers.results import IMPORT_PARTITION, Imported, ImportResult, ImportSummary, Rejected, reject_row
from llara_data.lerobot import layout as lr
from llara_data.lerobot.video import VideoError, VideoReader
from llara_data.record.mcap_writer import write_episode
from llara_data.warehouse.layout import Warehouse

SOURCE = "lerobot"
TASK = "lerobot"
IDENTITY = {name: lr.IDENTITY_COLUMN.format(name) for name in lr.IDENTITY}


class LeRobotFormatError(ValueError):
    """A folder that is not a LeRobot dataset this importer reads; the message says why."""


@dataclass(frozen=True)
class LeRobotEpisode:
    """Where one episode's rows and frames are."""

    index: int
    length: int
    task: str
    data: str  # data file, relative to the root
    rows: tuple[int, int] | None  # v3.0: [from, to) of the global `index`; v2.1: the whole file
    videos: dict[str, tuple[str, float]]  # feature -> (file, from_timestamp)


class LeRobotDataset:
    """A LeRobot dataset folder: its info and where each episode lies."""

    def __init__(self, root: Path) -> None:
        self.root = root
        try:
            self.info = json.loads((root / lr.INFO_PATH).read_text())
        except FileNotFoundError:
            raise LeRobotFormatError(f"no {lr.INFO_PATH}: not a LeRobot dataset") from None
        except (OSError, ValueError) as exc:
            raise LeRobotFormatError(f"{lr.INFO_PATH} is not readable JSON ({type(exc).__name__})") from None
        self.version = str(self.info.get("codebase_version", "")) if isinstance(self.info, dict) else ""
        if self.version not in lr.READABLE_VERSIONS:
            readable = " or ".join(lr.READABLE_VERSIONS)
            raise LeRobotFormatError(f"LeRobot format {self.version or 'unknown'!r}; this importer reads {readable}")
        features, fps = self.info.get("features"), self.info.get("fps")
        if not isinstance(features, dict) or not isinstance(fps, int | float) or fps <= 0:
            raise LeRobotFormatError(f"{lr.INFO_PATH} needs 'features' and a positive 'fps'")
        self.features: dict[str, Any] = features
        self.fps = float(fps)
        self.ours = (root / "meta" / "llara").is_dir()

    def episodes(self) -> list[LeRobotEpisode]:
        """Every episode, by index."""
        try:
            return self._episodes_v3() if self.version == "v3.0" else self._episodes_v21()
        except (OSError, ValueError, KeyError, TypeError, pa.ArrowException) as exc:
            raise LeRobotFormatError(f"its episodes metadata cannot be read ({type(exc).__name__}: {exc})") from None

    def _episodes_v3(self) -> list[LeRobotEpisode]:
        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        if not files:
            raise LeRobotFormatError("no meta/episodes/*/*.parquet")
        videos = [k for k, f in self.features.items() if isinstance(f, dict) and f.get("dtype") == "video"]
        out = []
        for file in files:
            columns = [c for c in pq.read_schema(file).names if not c.startswith("stats/")]
            for row in pq.read_table(file, columns=columns).to_pylist():
                data = str(self.info["data_path"]).format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
                located = {}
                for key in videos:
                    path = str(self.info["video_path"]).format(
                        video_key=key, chunk_index=row[f"videos/{key}/chunk_index"], file_index=row[f"videos/{key}/file_index"]
                    )
                    located[key] = (path, float(row[f"videos/{key}/from_timestamp"]))
                tasks = row.get("tasks") or [""]
                rows = (int(row["dataset_from_index"]), int(row["dataset_to_index"]))
                out.append(LeRobotEpisode(int(row["episode_index"]), int(row["length"]), str(tasks[0]), data, rows, located))
        return sorted(out, key=lambda e: e.index)

    def _episodes_v21(self) -> list[LeRobotEpisode]:
        chunks = int(self.info.get("chunks_size", lr.CHUNKS_SIZE))
        videos = [k for k, f in self.features.items() if isinstance(f, dict) and f.get("dtype") == "video"]
        out = []
        for line in (self.root / lr.V21_EPISODES_PATH).read_text().splitlines():
            if not line.strip():
                continue
            row = json.loads(line)
            index = int(row["episode_index"])
            where = {"episode_chunk": index // chunks, "episode_index": index}
            data = str(self.info.get("data_path", lr.V21_DATA_PATH)).format(**where)
            video_path = str(self.info.get("video_path") or lr.V21_VIDEO_PATH)
            located = {key: (video_path.format(video_key=key, **where), 0.0) for key in videos}
            tasks = row.get("tasks") or [""]
            out.append(LeRobotEpisode(index, int(row["length"]), str(tasks[0]), data, None, located))
        return sorted(out, key=lambda e: e.index)

    def rows(self, episode: LeRobotEpisode, columns: list[str]) -> dict[str, list[Any]]:
        """The episode's frames, in frame order, as columns."""
        table = pq.read_table(self.root / episode.data, columns=[*columns, "episode_index", "frame_index"])
        table = table.filter(pa_ds.field("episode_index") == episode.index).sort_by("frame_index")
        if table.num_rows != episode.length:
            raise ValueError(f"{table.num_rows} rows in {episode.data} for its {episode.length} frames")
        return {c: table.column(c).to_pylist() for c in columns}

    def images(self, episode: LeRobotEpisode, key: str, frames: list[int]) -> list[np.ndarray]:
        """RGB frames `frames` of camera feature `key`."""
        feature = self.features.get(key)
        if not isinstance(feature, dict) or feature.get("dtype") not in ("video", "image"):
            raise ValueError(f"no image or video feature {key!r}; the dataset has: {', '.join(self.camera_keys()) or 'none'}")
        if feature["dtype"] == "image":
            column = self.rows(episode, [key])[key]
            return [_decode(column[i]["bytes"]) for i in frames]
        path, start = episode.videos[key]
        reader = VideoReader(self.root / path)
        try:
            decoded = reader.frames(start, episode.length, self.fps)
        finally:
            reader.close()
        return [decoded[i] for i in frames]

    def camera_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if isinstance(f, dict) and f.get("dtype") in ("video", "image")]


def _decode(data: bytes, mode: str = "RGB") -> np.ndarray:
    with Image.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert(mode) if mode == "RGB" else image)


def open_dataset(root: str | Path) -> LeRobotDataset:
    """The dataset at `root`; raises LeRobotFormatError with the reason."""
    path = Path(root)
    if not path.is_dir():
        raise LeRobotFormatError("no such folder" if not path.exists() else "not a folder")
    return LeRobotDataset(path)


def capabilities(root: str | Path, mapping: str | None) -> tuple[str, ...]:
    """What the episodes of this input hold (`datasets.spec.NEEDS`): an export of ours holds
    everything its warehouse had; another robot's data has actions, and boxes if mapped."""
    if mapping is None:
        return ("actions", "boxes", "workspace")
    return ("actions", "boxes") if load_mapping(Path(mapping)).boxes is not None else ("actions",)


# --- our own export -------------------------------------------------------------------


def _sidecar(dataset: LeRobotDataset, indices: Iterable[int]) -> dict[int, dict[str, Any]]:
    files = sorted((dataset.root / "meta" / "llara").glob("*/*.parquet"))
    table = pa_ds.dataset(files, format="parquet").to_table(filter=pa_ds.field("episode_index").isin(list(indices)))
    return {row["episode_index"]: row for row in table.to_pylist()}


def _view(rgb: np.ndarray | bytes, mask: bytes) -> View:
    segm = _decode(mask, "L")
    return View(_decode(rgb) if isinstance(rgb, bytes) else rgb, np.asarray(segm, np.uint8))


def _own_episode(dataset: LeRobotDataset, episode: LeRobotEpisode, side: dict[str, Any]) -> Episode:
    observations = side["observations"]
    if len(observations) != episode.length:
        raise ValueError(f"{episode.length} frames but meta/llara has {len(observations)} observations")
    frames = list(range(episode.length))
    pixels = {v["view"]: dataset.images(episode, lr.VIEWS[v["view"]], frames) for v in observations[0]["views"]}
    obs = [
        Observation(
            views={v["view"]: _view(pixels[v["view"]][t], v["mask"]) for v in o["views"]},
            poses={p["object_id"]: (tuple(p["position"]), tuple(p["rotation"])) for p in o["poses"]},
        )
        for t, o in enumerate(observations)
    ]
    assets = {
        a["name"]: PromptAsset(a["name"], a["kind"], {v["view"]: _view(v["image"], v["mask"]) for v in a["views"]}, list(a["object_ids"]))
        for a in side["prompt_assets"]
    }
    actions = [
        Action(a["step"], a["primitive"], tuple(a["pose0_position"]), tuple(a["pose0_rotation"]), tuple(a["pose1_position"]),
               tuple(a["pose1_rotation"]), a["moved_object_id"], _pair(a["pick_xy"]), _pair(a["place_xy"]))  # fmt: skip
        for a in side["actions"]
    ]
    return Episode(
        source=side["source"],
        task=side["task"],
        partition=side["partition"],
        seed=side["seed"],
        prompt=side["prompt"],
        objects=[ObjectInfo(**o) for o in side["objects"]],
        prompt_assets=assets,
        observations=obs,
        actions=actions,
        success=side["success"],
        end_effector=side["end_effector"],
        source_path=side["source_path"],
    )


def _pair(values: list[float] | None) -> tuple[float, float] | None:
    return None if values is None else (float(values[0]), float(values[1]))


# --- another robot's dataset ----------------------------------------------------------


@dataclass(frozen=True)
class _Box:
    key: tuple[int, int]  # (category id, track id)
    name: str
    bbox: dict[str, Any]


def load_boxes(path: Path) -> dict[tuple[int, int], list[_Box]]:
    """(episode_index, frame_index) -> the boxes of that frame, from a COCO-style file."""
    try:
        data = json.loads(path.read_bytes())
        categories = {int(c["id"]): str(c["name"]) for c in data["categories"]}
        frames = {int(i["id"]): (int(i["episode_index"]), int(i["frame_index"])) for i in data["images"]}
        out: dict[tuple[int, int], list[_Box]] = defaultdict(list)
        for ann in data["annotations"]:
            category = int(ann["category_id"])
            out[frames[int(ann["image_id"])]].append(_Box((category, int(ann.get("track_id", 0))), categories[category], ann))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise LeRobotFormatError(f"boxes file {path}: not COCO boxes with episode_index and frame_index ({type(exc).__name__}: {exc})") from None
    return out


def _steps_from_points(mapping: Mapping, rows: dict[str, list[Any]], size: tuple[int, int]) -> tuple[list[int], list[tuple[Any, ...]]]:
    points = mapping.points
    assert points is not None
    height, width = size
    values = rows[points.feature]
    steps = []
    for row in values:
        pick = (float(row[points.pick[0]]), float(row[points.pick[1]]))
        place = (float(row[points.place[0]]), float(row[points.place[1]]))
        if not points.normalised:
            pick, place = (pick[0] / width, pick[1] / height), (place[0] / width, place[1] / height)
        steps.append(((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), pick, place))
    frames = list(range(len(values)))
    return [*frames, frames[-1]], steps  # no observation after the last action: the last frame stands for it


def _steps_from_end_effector(mapping: Mapping, rows: dict[str, list[Any]], size: tuple[int, int]) -> tuple[list[int], list[tuple[Any, ...]]]:
    ee, model = mapping.end_effector, mapping.camera_model
    assert ee is not None and model is not None
    height, width = size
    position = np.asarray(rows[ee.feature], np.float64)[:, list(ee.position)]
    closed = ee.closed(np.asarray(rows[ee.gripper_feature], np.float64)[:, ee.gripper])
    steps, observed = [], [0]
    grasp: int | None = None
    for t in range(len(closed)):
        if closed[t] and (t == 0 or not closed[t - 1]):
            grasp = t
        elif not closed[t] and t > 0 and closed[t - 1] and grasp is not None:
            points = []
            for frame in (grasp, t):
                uv = model.project(position[frame])
                if uv is None or not (0 <= uv[0] < width and 0 <= uv[1] < height):
                    raise ValueError(f"the end effector at frame {frame} projects outside the {width}x{height} image")
                points.append((uv[0] / width, uv[1] / height))
            steps.append((tuple(position[grasp]), tuple(position[t]), points[0], points[1]))
            observed.append(t)
            grasp = None
    if not steps:
        raise ValueError("no pick and place: the gripper never closes and opens again")
    return [*observed[:-1], len(closed) - 1], steps


def _foreign_episode(
    dataset: LeRobotDataset, episode: LeRobotEpisode, mapping: Mapping, boxes: dict[tuple[int, int], list[_Box]]
) -> Episode:
    columns = [mapping.points.feature] if mapping.points else [mapping.end_effector.feature, mapping.end_effector.gripper_feature]  # type: ignore[union-attr]
    for column in columns:
        if column not in dataset.features:
            raise ValueError(f"no feature {column!r} in the dataset")
    rows = dataset.rows(episode, list(dict.fromkeys(columns)))
    first = dataset.images(episode, mapping.camera, [0])[0]
    size = first.shape[:2]
    frames, steps = (_steps_from_points if mapping.points else _steps_from_end_effector)(mapping, rows, size)
    images = dataset.images(episode, mapping.camera, frames)
    keys = sorted({b.key for f in frames for b in boxes.get((episode.index, f), [])})
    ids = {key: FIRST_OBJECT_ID + i for i, key in enumerate(keys)}
    names = {b.key: b.name for f in frames for b in boxes.get((episode.index, f), [])}
    observations = []
    for frame, rgb in zip(frames, images, strict=True):
        found = [(ids[b.key], b) for b in boxes.get((episode.index, frame), [])]
        try:
            pixel = [_pixel_box(oid, b.bbox, size[1], size[0]) for oid, b in found]
        except CocoError as exc:
            raise ValueError(f"frame {frame}: {exc}") from None
        observations.append(Observation(views={"front": View(rgb, _mask(size, pixel))}))
    identity = (0.0, 0.0, 0.0, 1.0)
    actions = [Action(k, "pick_place", pick, identity, place, identity, None, pick_xy, place_xy)
               for k, (pick, place, pick_xy, place_xy) in enumerate(steps)]  # fmt: skip
    return Episode(
        source=SOURCE,
        task=TASK,
        partition=IMPORT_PARTITION,
        seed=episode.index,
        prompt=mapping.instruction or episode.task,
        objects=[ObjectInfo(ids[k], names[k], names[k], "", "detected") for k in keys],
        prompt_assets={},
        observations=observations,
        actions=actions,
        success=True,
        source_path=f"{dataset.root}#episode_{episode.index:06d}",
    )


def _mask(size: tuple[int, int], boxes: list[PixelBox]) -> np.ndarray:
    return boxes_mask(size[0], size[1], boxes) if boxes else np.zeros(size, np.uint8)


# --- the unit of work -----------------------------------------------------------------


def iter_lerobot_episodes(root: str, mapping_path: str | None, indices: Iterable[int]) -> Iterator[ImportResult]:
    """One result per episode index: the episode, or why it cannot be used."""
    dataset = open_dataset(root)
    wanted = set(indices)
    episodes = [e for e in dataset.episodes() if e.index in wanted]
    mapping = None if mapping_path is None else load_mapping(Path(mapping_path))
    boxes = load_boxes(mapping.boxes) if mapping is not None and mapping.boxes is not None else {}
    side = _sidecar(dataset, wanted) if mapping is None else {}
    for episode in episodes:
        where = f"{dataset.root}#episode_{episode.index:06d}"
        try:
            if mapping is None:
                if episode.index not in side:
                    raise ValueError("meta/llara has no row for it")
                yield Imported(_own_episode(dataset, episode, side[episode.index]))
            else:
                yield Imported(_foreign_episode(dataset, episode, mapping, boxes))
        except (ValueError, KeyError, IndexError, TypeError, OSError, VideoError, pa.ArrowException) as exc:
            yield Rejected(where, str(exc) if isinstance(exc, ValueError | VideoError) else f"{type(exc).__name__}: {exc}")


def find_lerobot_episodes(root: str) -> tuple[list[int], list[Rejected]]:
    """The episode indices of the dataset at `root`, or a reject saying why it has none."""
    try:
        dataset = open_dataset(root)
        return [e.index for e in dataset.episodes()], []
    except LeRobotFormatError as exc:
        return [], [Rejected(str(root), str(exc))]


def import_lerobot(root: str, mapping: str | None, indices: Iterable[int], warehouse: Warehouse, run_id: str) -> ImportSummary:
    """Write the usable episodes to `<warehouse>/mcap/<task>/<episode_id>.mcap`, each under
    the id the annotate stage gives it (an export of ours: the id it had), and collect the
    rejects."""
    summary = ImportSummary()
    for result in iter_lerobot_episodes(root, mapping, indices):
        if isinstance(result, Rejected):
            summary.rejects.append(reject_row(result.source_path, result.reason, run_id))
            continue
        episode = result.episode
        key = episode.seed if episode.source == "sim" else str(episode.source_path)
        path = warehouse.mcap_path(episode.task, episode_id(episode.source, episode.task, episode.partition, key))
        try:
            write_episode(episode, path, durable=False)
        except ValueError as exc:
            summary.rejects.append(reject_row(result.source_path, f"cannot record the episode: {exc}", run_id))
            continue
        summary.mcap_paths.append(str(path))
    return summary
