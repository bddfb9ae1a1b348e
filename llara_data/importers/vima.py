"""Import VIMA-Data episodes (folders, task folders, or the dataset zip read in place).

One VIMA-Data episode is a folder `<task>/<episode>/` holding:

    obs.pkl          {"segm": {view: (T+1, H, W) uint8}, "ee": (T+1,) int}; segm ids are
                     those of `obj_id_to_info` for objects, 0 ground, 1 workspace, and the
                     ids in `robot_components` for the (hidden) robot
    action.pkl       pose0_position, pose1_position: (T, 2) or (T, 3) float, table frame;
                     pose0_rotation, pose1_rotation: (T, 4) quaternions xyzw
    trajectory.pkl   prompt (with "{placeholder}"s), prompt_assets, obj_id_to_info, seed,
                     success, end_effector_type ("suction", or "spatula" whose actions
                     are pushes), robot_components, ...
    rgb_<view>/<i>.jpg   the RGB frames, i = 0..T

`prompt_assets[name]` is {"rgb": {view: (3, H, W)}, "segm": {view: (H, W), "obj_info": ...},
"placeholder_type": "object" | "scene"}. An "object" image shows one object on white, its
mask 0 on the object and 255 elsewhere, `obj_info` one {obj_id, obj_name, obj_color}; a
"scene" mask has 0 ground, 1 workspace and its objects numbered from 2, `obj_info` a list.
Those ids are the image's own, so the importer maps each prompt object to the episode
object of the same shape and texture (the k-th alike object to the k-th), and gives the
objects a prompt shows that are not in the scene (demonstration objects, "gray" novel
objects) ids of their own with role "prompt". Object names are "texture shape", as VIMA
and LLaRA write them.

Imported episodes have source "vima", partition "train" (VIMA-Data is VIMA's training set,
not one of the L1-L4 evaluation levels), the task from the name of the episode's parent
folder, VIMA's seed, and `source_path`, which also keys the episode id: the resolved
episode folder, or `<resolved zip path>/<member folder>` for an episode inside a zip.
Object roles come from the placeholders that name them: dragged_obj*/swept_obj give
"dragged", base_obj*/bounds give "base", other scene objects are "unknown". Which object
each action moved is left to the annotator, which reads it from the masks.

Episodes are found by their files (obs.pkl, action.pkl or trajectory.pkl; a folder with
only some of them is found and rejected for the missing ones). A zip is never extracted:
`find_vima_episodes` reads its index once, and each episode's members are then read in
place at their offsets (stored or deflated, CRC-checked, by `zip_archive`), so workers
need no index.
"""

from __future__ import annotations

import io
import os
import zipfile
from collections import Counter, defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from numbers import Integral
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from llara_data.episode import SEG_GROUND, SEG_TABLE, VIEWS, Action, Episode, ObjectInfo, Observation, PromptAsset, View
from llara_data.importers.results import IMPORT_PARTITION, Imported, ImportResult, ImportSummary, Rejected, record_results
from llara_data.importers.safe_pickle import UnsafePickleError, safe_loads
from llara_data.importers.zip_archive import ZipEntry, ZipMemberError, list_members, read_member
from llara_data.record.encoded import EncodedView, UnreadableImage, verify_jpeg
from llara_data.record.layout import JPEG_FORMAT
from llara_data.warehouse.layout import Warehouse

SOURCE = "vima"
EPISODE_FILES = ("obs.pkl", "action.pkl", "trajectory.pkl")
END_EFFECTORS = {"suction": "pick_place", "spatula": "push"}  # end effector -> primitive
ROLE_PREFIXES = {"dragged_obj": "dragged", "swept_obj": "dragged", "base_obj": "base", "bounds": "base"}
# VIMA-Bench's tasks, the names of VIMA-Data's task folders; a folder of another name is
# no task (a typo, or a zip entry like `../../evil_task/`), and its episodes are rejected.
VIMA_TASKS = (
    "follow_motion",
    "follow_order",
    "manipulate_old_neighbor",
    "novel_adj",
    "novel_adj_and_noun",
    "novel_noun",
    "pick_in_order_then_restore",
    "rearrange",
    "rearrange_then_restore",
    "rotate",
    "same_shape",
    "same_texture",
    "scene_understanding",
    "sweep_without_exceeding",
    "sweep_without_touching",
    "twist",
    "visual_manipulation",
)
MAX_SEGMENT_ID = 255


class VimaFormatError(ValueError):
    """An episode that does not have VIMA-Data's layout; the message is the reject reason."""


@dataclass(frozen=True, slots=True)
class VimaSource:
    """Where one episode lives: a folder on disk, or members of a zip.

    Small and picklable, so a flow can find episodes once and hand them to workers. A zip
    episode carries the location of each of its files, so a worker reads them with plain
    file reads and never parses the zip's index: for the full dataset (millions of members)
    that index costs every process that opens it about a minute and gigabytes of memory.
    """

    task: str
    source_path: str
    folder: str  # on disk: the episode folder; in a zip: the member folder
    zip_path: str | None = None
    members: dict[str, ZipEntry] = field(default_factory=dict)  # in a zip: file name in the episode -> entry

    def read(self, name: str) -> bytes:
        """The bytes of a file of this episode, e.g. "obs.pkl" or "rgb_front/0.jpg"."""
        if self.zip_path is None:
            try:
                return (Path(self.folder) / name).read_bytes()
            except FileNotFoundError:
                raise VimaFormatError(f"missing {name}") from None
            except OSError as exc:
                raise VimaFormatError(f"cannot read {name} ({type(exc).__name__}: {exc})") from None
        if name not in self.members:
            raise VimaFormatError(f"missing {name}")
        try:
            return read_member(self.zip_path, name, self.members[name])
        except ZipMemberError as exc:
            raise VimaFormatError(str(exc)) from None


def _source(
    task: str, source_path: str, folder: str, zip_path: str | None = None, members: dict[str, ZipEntry] | None = None
) -> VimaSource | Rejected:
    if task not in VIMA_TASKS:
        return Rejected(source_path, f"unknown task {task!r} (the parent folder's name is not one of VIMA-Bench's tasks)")
    return VimaSource(task, source_path, folder, zip_path, members or {})


def _find_in_zip(path: Path) -> Iterator[VimaSource | Rejected]:
    try:
        listing = list_members(path)
    except (OSError, zipfile.BadZipFile) as exc:
        yield Rejected(str(path), f"cannot read the zip file ({type(exc).__name__}: {exc})")
        return
    outside = listing.outside
    escaping = sorted({n.rpartition("/")[0] for n in outside if n.rpartition("/")[2] in EPISODE_FILES})
    for folder in escaping:  # an episode folder, by its files, whose names would leave the archive
        yield Rejected(f"{path}/{folder}", f"zip entries {folder + '/'!r} lie outside the archive; not read")
    strays = [n for n in outside if not any(n.startswith(folder + "/") for folder in escaping)]
    if strays:
        yield Rejected(str(path), f"{len(strays)} zip entries lie outside the archive and were not read, e.g. {strays[0]!r}")
    folders = {name.rpartition("/")[0] for name in listing.members if name.rpartition("/")[2] in EPISODE_FILES}
    members: dict[str, dict[str, ZipEntry]] = defaultdict(dict)
    for name, entry in listing.members.items():
        parent = name
        while parent:  # the nearest episode folder above the file, if any
            parent = parent.rpartition("/")[0]
            if parent in folders:
                members[parent][name[len(parent) + 1 :]] = entry
                break
    if not folders and not outside:
        yield Rejected(str(path), "no VIMA-Data episode in the zip (no folder with obs.pkl, action.pkl or trajectory.pkl)")
    for folder in sorted(folders):
        task = folder.rpartition("/")[0].rpartition("/")[2]
        yield _source(task, f"{path}/{folder}", folder, str(path), members[folder])


def _find_in_folder(path: Path) -> Iterator[VimaSource | Rejected]:
    found = False
    for root, dirs, files in os.walk(path):
        dirs.sort()
        if any(name in EPISODE_FILES for name in files):
            dirs.clear()  # rgb_front/ and rgb_top/ hold no episodes
            found = True
            folder = Path(root)
            yield _source(folder.parent.name, str(folder), str(folder))
    if not found:
        yield Rejected(str(path), "no VIMA-Data episode found (no folder with obs.pkl, action.pkl or trajectory.pkl)")


def find_vima_episodes(paths: Iterable[str | Path]) -> tuple[list[VimaSource], list[Rejected]]:
    """The episodes under `paths` (episode folders, task folders, dataset folders or zips),
    each once, in path order; and the paths that hold none or cannot be read.

    Finding reads only file names, not the pickles, so it is cheap next to loading.
    """
    sources: dict[str, VimaSource] = {}
    rejects: list[Rejected] = []
    for given in paths:
        path = Path(given).resolve()
        if path.is_dir():
            found: Iterable[VimaSource | Rejected] = _find_in_folder(path)
        elif path.is_file() and zipfile.is_zipfile(path):
            found = _find_in_zip(path)
        elif path.exists():
            found = [Rejected(str(path), "not a folder or a zip file")]
        else:
            found = [Rejected(str(path), "no such file or folder")]
        for item in found:
            if isinstance(item, Rejected):
                rejects.append(item)
            else:
                sources.setdefault(item.source_path, item)
    return list(sources.values()), rejects


def iter_vima_episodes(paths: Iterable[str | Path]) -> Iterator[ImportResult]:
    """Every episode under `paths`, loaded: first the paths that hold none, then one result
    per episode folder, an `Imported` episode or a `Rejected` one with its reason."""
    sources, rejects = find_vima_episodes(paths)
    yield from rejects
    for source in sources:
        yield load_vima_episode(source)


def import_vima(paths: Iterable[str | Path], warehouse: Warehouse, run_id: str) -> ImportSummary:
    """Import every episode under `paths` into `<warehouse>/mcap/<task>/<episode_id>.mcap`;
    returns the files written and the `rejects` rows (the caller writes those)."""
    return record_results(iter_vima_episodes(paths), warehouse, run_id)


def import_vima_sources(sources: Sequence[VimaSource], warehouse: Warehouse, run_id: str) -> ImportSummary:
    """`import_vima` for episodes already found: the unit of work a worker runs."""
    return record_results((load_vima_episode(s) for s in sources), warehouse, run_id)


def load_vima_episode(source: VimaSource) -> ImportResult:
    """The episode in one VIMA-Data folder, or why it cannot be used (never raises for bad data)."""
    try:
        return Imported(_EpisodeLoader(source).episode())
    except VimaFormatError as exc:
        return Rejected(source.source_path, str(exc))


# --- checking plain data from the pickles ------------------------------------------------


def _get(mapping: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    """`mapping[key]`, checked to be a `kind`."""
    if not isinstance(mapping, dict):
        raise VimaFormatError(f"{where}: expected a dict, got {type(mapping).__name__}")
    if key not in mapping:
        raise VimaFormatError(f"{where}: no {key!r}")
    value = mapping[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (Integral in kinds and isinstance(value, bool)):
        expected = " or ".join(k.__name__ for k in kinds)
        raise VimaFormatError(f"{where}: {key!r} is {type(value).__name__}, not {expected}")
    return value


def _array(value: Any, where: str, ndim: int, dtype: type | None = None) -> np.ndarray:
    """A numpy array of `ndim` dimensions (and `dtype`), as the pickles store them."""
    if not isinstance(value, np.ndarray) or value.ndim != ndim or (dtype is not None and value.dtype != dtype):
        got = f"{value.dtype} {value.shape}" if isinstance(value, np.ndarray) else type(value).__name__
        want = f"{ndim}-D {dtype.__name__} array" if dtype else f"{ndim}-D array"
        raise VimaFormatError(f"{where}: expected a {want}, got {got}")
    return value


def _segment_id(value: Any, where: str) -> int:
    if not isinstance(value, Integral) or isinstance(value, bool) or not 0 <= int(value) <= MAX_SEGMENT_ID:
        raise VimaFormatError(f"{where}: object id {value!r} is not a mask value 0..{MAX_SEGMENT_ID}")
    return int(value)


def _ordered_views(views: Iterable[str]) -> list[str]:
    """Front and top first, as the rest of the pipeline lists them, then any others."""
    names = list(views)
    return [v for v in VIEWS if v in names] + sorted(v for v in names if v not in VIEWS)


def _channels_last(image: np.ndarray) -> np.ndarray:
    """A (3, H, W) image as (H, W, 3), one plane at a time: eight times faster than a
    contiguous copy of the transposed view, which walks the bytes with a stride of three."""
    out = np.empty((*image.shape[1:], 3), np.uint8)
    for channel in range(3):
        out[..., channel] = image[channel]
    return out


class _PromptObjects:
    """Ids for the objects prompt images show: the k-th object of a (shape, texture) in one
    image is the k-th such episode object; beyond those, new "prompt" objects."""

    def __init__(self, objects: list[ObjectInfo], next_id: int) -> None:
        self.ids: dict[tuple[str, str], list[int]] = defaultdict(list)
        for obj in objects:
            self.ids[(obj.shape, obj.texture)].append(obj.object_id)
        self.added: list[ObjectInfo] = []
        self.next_id = next_id

    def ids_for(self, keys: list[tuple[str, str]]) -> list[int]:
        """One distinct id per object shown in one image."""
        seen: Counter[tuple[str, str]] = Counter()
        out = []
        for key in keys:
            index, seen[key] = seen[key], seen[key] + 1
            ids = self.ids[key]
            if index == len(ids):
                if self.next_id > MAX_SEGMENT_ID:
                    raise VimaFormatError("trajectory.pkl: too many objects for uint8 masks")
                shape, texture = key
                self.added.append(ObjectInfo(self.next_id, f"{texture} {shape}", shape, texture, "prompt"))
                ids.append(self.next_id)
                self.next_id += 1
            out.append(ids[index])
        return out


class _EpisodeLoader:
    """Reads and checks one episode's files, then assembles the `Episode`."""

    def __init__(self, source: VimaSource) -> None:
        self.source = source

    def pickle(self, name: str) -> Any:
        data = self.source.read(name)
        try:
            return safe_loads(data)
        except UnsafePickleError as exc:
            raise VimaFormatError(f"{name}: unsafe pickle, not loaded: {exc}") from None
        except Exception as exc:  # noqa: BLE001 - corrupt bytes can fail anywhere in numpy or pickle; only data code runs
            raise VimaFormatError(f"{name}: truncated or corrupt pickle ({type(exc).__name__}: {exc})") from None

    def image(self, name: str, shape: tuple[int, int]) -> tuple[bytes, np.ndarray | None]:
        """A frame's bytes, which must be a readable JPEG or PNG of its mask's size, and its
        RGB pixels, or None for an RGB JPEG whose data was checked and can be kept as it is
        (opened once: header, then data)."""
        data = self.source.read(name)
        rgb = None
        try:
            with Image.open(io.BytesIO(data), formats=["JPEG", "PNG"]) as image:
                width, height = image.size
                if (height, width) == shape and image.format == "JPEG" and image.mode == "RGB":
                    verify_jpeg(image)
                elif (height, width) == shape:
                    rgb = np.asarray(image.convert("RGB"))
        except UnreadableImage as exc:
            raise VimaFormatError(f"{name}: {exc}") from None
        except (OSError, ValueError, Image.DecompressionBombError) as exc:
            raise VimaFormatError(f"{name}: not a readable JPEG or PNG image ({type(exc).__name__})") from None
        if (height, width) != shape:
            raise VimaFormatError(f"{name} is {width}x{height} pixels but its mask is {shape[1]}x{shape[0]}")
        return data, rgb

    def observations(self, segm: dict[str, np.ndarray], n_frames: int) -> list[Observation]:
        """The frames with their masks. VIMA-Data's RGB JPEGs are kept as they are (decoding
        and re-encoding them as PNG cost more than the rest of the import); an episode with
        any frame in another form (a PNG, a greyscale JPEG) has all its frames decoded, since
        one episode's frames share one format."""
        frames = {
            (t, view): self.image(f"rgb_{view}/{t}.jpg", masks.shape[1:]) for t in range(n_frames) for view, masks in segm.items()
        }
        keep = all(rgb is None for _, rgb in frames.values())
        observations = []
        for t in range(n_frames):
            views: dict[str, View] = {}
            for view, masks in segm.items():
                data, rgb = frames[t, view]
                frame = EncodedView(data, JPEG_FORMAT, masks[t], masks[t].shape)
                views[view] = frame if keep else View(frame.rgb if rgb is None else rgb, masks[t])
            observations.append(Observation(views=views))
        return observations

    def episode(self) -> Episode:
        obs, action, trajectory = (self.pickle(name) for name in EPISODE_FILES)
        segm = self.masks(obs)
        actions = self.actions(action, trajectory, n_frames=len(next(iter(segm.values()))))
        objects = self.objects(trajectory)
        robot = _get(trajectory, "robot_components", (list, tuple), "trajectory.pkl") if "robot_components" in trajectory else []
        used = [o.object_id for o in objects] + [_segment_id(i, "trajectory.pkl robot_components") for i in robot]
        used += [int(masks.max()) for masks in segm.values()]
        prompt_objects = _PromptObjects(objects, max(used, default=SEG_TABLE) + 1)
        assets = self.prompt_assets(trajectory, prompt_objects)
        self.assign_roles(objects, assets)
        observations = self.observations(segm, len(actions) + 1)
        return Episode(
            source=SOURCE,
            task=self.source.task,
            partition=IMPORT_PARTITION,
            seed=int(_get(trajectory, "seed", Integral, "trajectory.pkl")),
            prompt=_get(trajectory, "prompt", str, "trajectory.pkl"),
            objects=objects + prompt_objects.added,
            prompt_assets=assets,
            observations=observations,
            actions=actions,
            success=bool(_get(trajectory, "success", (bool, np.bool_), "trajectory.pkl")),
            end_effector=_get(trajectory, "end_effector_type", str, "trajectory.pkl"),
            source_path=self.source.source_path,
        )

    def masks(self, obs: Any) -> dict[str, np.ndarray]:
        """view -> (T+1, H, W) uint8 masks; every view has the same number of frames."""
        by_view = _get(obs, "segm", dict, "obs.pkl")
        if "front" not in by_view:
            raise VimaFormatError("obs.pkl: no front segmentation")
        segm = {view: _array(by_view[view], f"obs.pkl segm[{view!r}]", 3, np.uint8) for view in _ordered_views(by_view)}
        shapes = {view: masks.shape for view, masks in segm.items()}
        if len({shape[0] for shape in shapes.values()}) != 1 or not all(all(shape) for shape in shapes.values()):
            raise VimaFormatError(f"obs.pkl: views differ in frame count, or are empty: {shapes}")
        return segm

    def actions(self, action: Any, trajectory: Any, n_frames: int) -> list[Action]:
        end_effector = _get(trajectory, "end_effector_type", str, "trajectory.pkl")
        if end_effector not in END_EFFECTORS:
            raise VimaFormatError(f"trajectory.pkl: unknown end_effector_type {end_effector!r}")
        poses = {}
        for key, widths in (
            ("pose0_position", (2, 3)),
            ("pose1_position", (2, 3)),
            ("pose0_rotation", (4,)),
            ("pose1_rotation", (4,)),
        ):
            values = _array(_get(action, key, np.ndarray, "action.pkl"), f"action.pkl {key}", 2)
            if values.shape[1] not in widths or not np.issubdtype(values.dtype, np.floating) or not np.isfinite(values).all():
                shape = f"(T, {' or '.join(map(str, widths))})"
                raise VimaFormatError(
                    f"action.pkl {key}: expected finite floats of shape {shape}, got {values.dtype} {values.shape}"
                )
            poses[key] = values.astype(np.float64)
        n_actions = {len(v) for v in poses.values()}
        if n_actions != {n_frames - 1}:
            raise VimaFormatError(
                f"action.pkl has {sorted(n_actions)} actions for {n_frames} frames in obs.pkl; expected one fewer"
            )

        def xyz(position: np.ndarray) -> tuple[float, float, float]:
            x, y, *z = (float(v) for v in position)  # 2-D positions lie on the table: z = 0
            return x, y, z[0] if z else 0.0

        def xyzw(rotation: np.ndarray) -> tuple[float, float, float, float]:
            qx, qy, qz, qw = (float(v) for v in rotation)
            return qx, qy, qz, qw

        return [
            Action(
                step=t,
                primitive=END_EFFECTORS[end_effector],
                pose0_position=xyz(poses["pose0_position"][t]),
                pose0_rotation=xyzw(poses["pose0_rotation"][t]),
                pose1_position=xyz(poses["pose1_position"][t]),
                pose1_rotation=xyzw(poses["pose1_rotation"][t]),
            )
            for t in range(n_frames - 1)
        ]

    def objects(self, trajectory: Any) -> list[ObjectInfo]:
        """The scene's objects from obj_id_to_info, by mask id; roles are set later."""
        info = _get(trajectory, "obj_id_to_info", dict, "trajectory.pkl")
        objects = []
        for key in sorted(info, key=lambda k: _segment_id(k, "trajectory.pkl obj_id_to_info")):
            where = f"trajectory.pkl obj_id_to_info[{key}]"
            if int(key) <= SEG_TABLE:
                raise VimaFormatError(f"{where}: object id {key} is the ground's or the table's")
            shape, texture = _get(info[key], "obj_name", str, where), _get(info[key], "texture_name", str, where)
            objects.append(ObjectInfo(int(key), f"{texture} {shape}", shape, texture, "unknown"))
        if not objects:
            raise VimaFormatError("trajectory.pkl: obj_id_to_info lists no objects")
        return objects

    def prompt_assets(self, trajectory: Any, prompt_objects: _PromptObjects) -> dict[str, PromptAsset]:
        assets = {}
        for name, asset in _get(trajectory, "prompt_assets", dict, "trajectory.pkl").items():
            where = f"trajectory.pkl prompt_assets[{name!r}]"
            if not isinstance(name, str):
                raise VimaFormatError(f"{where}: a placeholder name must be a string")
            kind = _get(asset, "placeholder_type", str, where)
            if kind not in ("object", "scene"):
                raise VimaFormatError(f"{where}: unknown placeholder_type {kind!r}")
            rgb, segm = _get(asset, "rgb", dict, where), _get(asset, "segm", dict, where)
            info = _get(segm, "obj_info", (dict, list), where)
            entries = [info] if isinstance(info, dict) else info
            keys = [(_get(e, "obj_name", str, where), _get(e, "obj_color", str, where)) for e in entries]
            ids = prompt_objects.ids_for(keys)
            # the image's own ids -> episode ids; everything else is ground (or, in a scene, the table)
            lut = np.full(MAX_SEGMENT_ID + 1, SEG_GROUND, np.uint8)
            if kind == "scene":
                lut[SEG_TABLE] = SEG_TABLE
            for entry, object_id in zip(entries, ids, strict=True):
                lut[_segment_id(_get(entry, "obj_id", Integral, where), where)] = object_id
            views = {}
            for view in _ordered_views(v for v in rgb if v in segm):
                image = _array(rgb[view], f"{where} rgb[{view!r}]", 3, np.uint8)
                mask = _array(segm[view], f"{where} segm[{view!r}]", 2, np.uint8)
                if image.shape != (3, *mask.shape):
                    raise VimaFormatError(f"{where}: {view} image {image.shape} does not match its mask {mask.shape}")
                views[view] = View(_channels_last(image), lut[mask])
            if not views:
                raise VimaFormatError(f"{where}: no view with both an image and a mask")
            assets[name] = PromptAsset(name, kind, views, sorted(set(ids)))
        return assets

    @staticmethod
    def assign_roles(objects: list[ObjectInfo], assets: dict[str, PromptAsset]) -> None:
        """Dragged and base objects as the prompt's object placeholders name them."""
        by_id = {o.object_id: o for o in objects}
        for name, asset in assets.items():
            role = next((r for prefix, r in ROLE_PREFIXES.items() if name.startswith(prefix)), None)
            if role and asset.kind == "object":
                for object_id in asset.object_ids:
                    if object_id in by_id and by_id[object_id].role == "unknown":
                        by_id[object_id].role = role
