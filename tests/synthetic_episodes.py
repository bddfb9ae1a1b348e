"""Synthetic VIMA-Data episodes in the dataset's own file layout, for tests and benchmarks
without the 660k-episode download.

The files are what VIMA-Data ships (layout: `llara_data.importers.vima`), down to the
VIMA-Bench objects its trajectory.pkl holds (an enum, a dataclass and `functools.partial`s
of replace functions): while writing, stand-in modules under VIMA-Bench's module names
are put in `sys.modules`, so pickle records the same globals as the real files, and they
are taken out again. The scene: one coloured rectangle per object on VIMA's grey table,
placed with the front and top cameras' pixel mappings, so each pick lies in its object's
box. Step t carries object 5 + t to a free spot and turns it; one base object stays put.
"""

from __future__ import annotations

import functools
import io
import math
import pickle
import sys
import types
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from llara_data.episode import FIRST_OBJECT_ID, IMAGE_HEIGHT, IMAGE_WIDTH, SEG_TABLE
from llara_data.text.coordinates import table_to_front_pixel

ENCYCLOPEDIA = "vima_bench.tasks.components.encyclopedia"
MAX_STEPS = 8
SHAPES = ("letter T", "heart", "ring", "triangle", "cross", "letter G", "pentagon", "flower", "letter M")
TEXTURES = ("red", "green", "yellow", "granite", "tiger", "rainbow", "red swirl", "green paisley", "yellow and green stripe")
BASE = ("bowl", "wooden")
COLOURS = np.array([[255, 87, 89], [89, 169, 79], [237, 201, 72], [160, 160, 160], [242, 142, 43], [176, 122, 161]], np.uint8)
# spots on the table (x, y in metres), far enough apart that no two rectangles touch
SPOTS = [(x, y) for x in (0.36, 0.5, 0.64) for y in np.linspace(-0.4, 0.4, 6)]
FRONT_HALF, TOP_HALF = (8, 6), (8, 8)  # half width, half height in pixels


class ProfilePedia:
    """Stand-in for VIMA-Bench's object-profile enum: pickled as a call with its value."""

    def __init__(self, value: int) -> None:
        self.value = value

    def __reduce__(self) -> tuple[Any, ...]:
        return ProfilePedia, (self.value,)


@dataclass
class SizeRange:
    """Stand-in for VIMA-Bench's size-range dataclass."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]


def container_replace_fn(*args: Any, **kwargs: Any) -> None:
    """Stand-in for a VIMA-Bench asset replace function (never called)."""


ProfilePedia.__module__ = f"{ENCYCLOPEDIA}.profiles"
SizeRange.__module__ = f"{ENCYCLOPEDIA}.definitions"
container_replace_fn.__module__ = f"{ENCYCLOPEDIA}.replace_fns"
_STAND_INS = (ProfilePedia, SizeRange, container_replace_fn)


@contextmanager
def vima_bench_stand_ins() -> Iterator[None]:
    """Make the stand-ins importable under VIMA-Bench's names, to write (or, trusting the
    file, read back) pickles that name them; `sys.modules` is restored afterwards."""
    names = {obj.__module__ for obj in _STAND_INS}
    for name in list(names):
        parts = name.split(".")
        names.update(".".join(parts[:i]) for i in range(1, len(parts)))
    saved = {name: sys.modules.get(name) for name in names}
    try:
        for name in names:
            sys.modules[name] = types.ModuleType(name)
        for obj in _STAND_INS:
            setattr(sys.modules[obj.__module__], obj.__qualname__, obj)
        yield
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module


def _front_rect(x: float, y: float) -> tuple[int, int, int, int]:
    col, row = table_to_front_pixel(x, y)
    return col - FRONT_HALF[0], row - FRONT_HALF[1], col + FRONT_HALF[0], row + FRONT_HALF[1]


def _top_rect(x: float, y: float) -> tuple[int, int, int, int]:
    row, col = int(64 + (x - 0.5) * 251), int(128 + y * 251)  # VIMA's top view, measured
    return col - TOP_HALF[0], row - TOP_HALF[1], col + TOP_HALF[0], row + TOP_HALF[1]


def _frame(placed: dict[int, tuple[float, float]], view: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(rgb, segm) of one view: light grey background, dark grey table, one rectangle per object."""
    segm = np.zeros((IMAGE_HEIGHT, IMAGE_WIDTH), np.uint8)
    rgb = np.full((IMAGE_HEIGHT, IMAGE_WIDTH, 3), 239, np.uint8)
    table = (slice(33, 124), slice(3, 254)) if view == "front" else (slice(1, 126), slice(3, 254))
    segm[table], rgb[table] = SEG_TABLE, 47
    for object_id, (x, y) in placed.items():
        x1, y1, x2, y2 = (_front_rect if view == "front" else _top_rect)(x, y)
        segm[y1 : y2 + 1, x1 : x2 + 1] = object_id
        rgb[y1 : y2 + 1, x1 : x2 + 1] = COLOURS[object_id % len(COLOURS)]
    noise = rng.integers(-6, 7, rgb.shape)
    return np.clip(rgb.astype(np.int16) + noise, 0, 255).astype(np.uint8), segm


def _jpeg(rgb: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="JPEG", quality=95)
    return buffer.getvalue()


def _object_info(shape: str, texture: str, profile: int) -> dict[str, Any]:
    """An obj_id_to_info entry with the fields VIMA-Data has, VIMA-Bench objects included."""
    return {
        "obj_name": shape,
        "obj_assets": f"kitting/{shape.replace(' ', '_')}.urdf",
        "obj_size_range": SizeRange((0.08, 0.08, 0.02), (0.1, 0.1, 0.02)),
        "obj_from_template": True,
        "obj_replace_fn": functools.partial(container_replace_fn, fname=f"{shape}.obj"),
        "obj_pose_transform_fn": None,
        "obj_alias": None,
        "obj_novel_name": None,
        "obj_template_file": None,
        "obj_symmetry": 0.0,
        "obj_profile": ProfilePedia(profile),
        "texture_name": texture,
        "texture_color_value": None,
        "texture_texture_asset": None,
        "texture_alias": None,
        "texture_novel_name": None,
    }


def _object_asset(placed: tuple[float, float], texture_rgb: np.ndarray, shape: str, texture: str) -> dict[str, Any]:
    """A VIMA "object" prompt asset: the object alone on white, mask 0 on it and 255 elsewhere."""
    rgb, segm = {}, {}
    for view, rect in (("front", _front_rect(*placed)), ("top", _top_rect(*placed))):
        x1, y1, x2, y2 = rect
        image = np.full((3, IMAGE_HEIGHT, IMAGE_WIDTH), 255, np.uint8)
        image[:, y1 : y2 + 1, x1 : x2 + 1] = texture_rgb[:, None, None]
        mask = np.full((IMAGE_HEIGHT, IMAGE_WIDTH), 255, np.uint8)
        mask[y1 : y2 + 1, x1 : x2 + 1] = 0
        rgb[view], segm[view] = image, mask
    segm["obj_info"] = {"obj_id": 0, "obj_name": shape, "obj_color": texture}
    return {"rgb": rgb, "segm": segm, "placeholder_type": "object"}


def _scene_asset(placed: dict[int, tuple[float, float]], info: list[dict[str, Any]], rng: np.random.Generator) -> dict[str, Any]:
    """A VIMA "scene" prompt asset: its own ids from 2 (in `info` order), 1 the workspace."""
    local = {entry["obj_id"]: spot for entry, spot in zip(info, placed.values(), strict=True)}
    rgb, segm = {}, {}
    for view in ("front", "top"):
        image, mask = _frame(local, view, rng)
        rgb[view], segm[view] = np.ascontiguousarray(image.transpose(2, 0, 1)), mask
    segm["obj_info"] = info
    return {"rgb": rgb, "segm": segm, "placeholder_type": "scene"}


def write_synthetic_episode(folder: str | Path, seed: int, n_steps: int = 2) -> Path:
    """Write one episode folder (obs.pkl, action.pkl, trajectory.pkl, rgb_front/, rgb_top/).

    Objects 5 .. 4 + n_steps are dragged, one per step, and object 5 + n_steps is the base;
    the prompt names the first dragged object, the base and a scene that also shows one
    object that is not on the table. Returns the folder.
    """
    if not 1 <= n_steps <= MAX_STEPS:
        raise ValueError(f"n_steps must be 1..{MAX_STEPS}, got {n_steps}")
    folder = Path(folder)
    rng = np.random.default_rng(seed)
    spots = [SPOTS[i] for i in rng.permutation(len(SPOTS))]
    dragged = list(range(FIRST_OBJECT_ID, FIRST_OBJECT_ID + n_steps))
    base = FIRST_OBJECT_ID + n_steps
    start = {oid: spots[i] for i, oid in enumerate([*dragged, base])}
    goal = {oid: spots[n_steps + 1 + i] for i, oid in enumerate(dragged)}
    yaws = rng.integers(-90, 91, n_steps)

    names = {oid: (SHAPES[(seed + i) % len(SHAPES)], TEXTURES[(seed + 2 * i) % len(TEXTURES)]) for i, oid in enumerate(dragged)}
    names[base] = BASE
    frames = [
        {oid: (goal[oid] if oid in goal and k < t else start[oid]) for k, oid in enumerate([*dragged, base])}
        for t in range(n_steps + 1)
    ]
    views: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {v: [_frame(f, v, rng) for f in frames] for v in ("front", "top")}

    def quaternion(yaw_deg: float) -> list[float]:
        half = math.radians(yaw_deg) / 2
        return [0.0, 0.0, math.sin(half), math.cos(half)]

    action = {
        "pose0_position": np.array([start[oid] for oid in dragged], np.float32),
        "pose0_rotation": np.array([quaternion(0)] * n_steps, np.float32),
        "pose1_position": np.array([goal[oid] for oid in dragged], np.float32),
        "pose1_rotation": np.array([quaternion(float(a)) for a in yaws], np.float32),
    }
    obs = {"segm": {v: np.stack([s for _, s in frames_]) for v, frames_ in views.items()}, "ee": np.zeros(n_steps + 1, np.int64)}
    first, (base_shape, base_texture) = names[dragged[0]], names[base]
    scene_info = [
        {"obj_id": 2, "obj_name": first[0], "obj_color": first[1]},
        {"obj_id": 3, "obj_name": "square", "obj_color": "purple"},  # shown only in the prompt
    ]
    trajectory = {
        "end_effector_type": "suction",
        "n_objects": n_steps + 1,
        "difficulty": "easy",
        "views": ["front", "top"],
        "modalities": ["rgb", "segm"],
        "seed": seed,
        "action_bounds": {"low": np.array([0.25, -0.5], np.float32), "high": np.array([0.75, 0.5], np.float32)},
        "robot_components": [2, 3, 4],
        "obj_id_to_info": {oid: _object_info(*names[oid], profile=int(oid == base)) for oid in [*dragged, base]},
        "prompt": "Put the {dragged_obj} into the {base_obj} as in {scene}.",
        "prompt_assets": {
            "dragged_obj": _object_asset(start[dragged[0]], COLOURS[dragged[0] % len(COLOURS)], *first),
            "base_obj": _object_asset(start[base], COLOURS[base % len(COLOURS)], base_shape, base_texture),
            "scene": _scene_asset({dragged[0]: goal[dragged[0]], 0: spots[-1]}, scene_info, rng),
        },
        "steps": n_steps,
        "success": True,
        "failure": False,
    }
    for view, frames_ in views.items():
        (folder / f"rgb_{view}").mkdir(parents=True, exist_ok=True)
        for t, (rgb, _) in enumerate(frames_):
            (folder / f"rgb_{view}" / f"{t}.jpg").write_bytes(_jpeg(rgb))
    with vima_bench_stand_ins():
        for name, value in (("obs.pkl", obs), ("action.pkl", action), ("trajectory.pkl", trajectory)):
            (folder / name).write_bytes(pickle.dumps(value, protocol=4))
    return folder
