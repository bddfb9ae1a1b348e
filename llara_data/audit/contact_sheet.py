"""A contact sheet of the simulator's visual vocabulary, for a person to look over.

    python -m llara_data.audit.contact_sheet docs/contact_sheet.png

It shows every shape (front view, each in one of several textures), every texture on a
shorter block and a ring, and one simulated episode: its prompt images and its front and
top frames before and after the oracle's action (so it lives above the task layer).
Crops come straight from the 128 x 256 camera images, enlarged without smoothing, so what
you see is what a model is trained on.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from llara_data.sim.shapes import SHAPES
from llara_data.sim.textures import TEXTURES
from llara_data.sim.world import World
from llara_data.tasks.episode_loop import simulate_episode

DRAGGED_CROP = (40, 64)  # rows x columns of the front image around each object
BASE_CROP = (72, 120)
TEXTURE_CROP = (30, 60)
LABEL_LINE = 12
BACKGROUND = (250, 250, 250)
EPISODE_TITLE = 'Episode: visual_manipulation seed 0, "Put the {dragged_obj} into the {base_obj}." (1x)'
SHAPE_COLOURS = ("red", "yellow", "green", "blue", "purple", "orange", "cyan", "pink")
SHAPE_TEXTURES = ("wooden", "blue and purple polka dot", "yellow and green stripe", "tiger", "granite", "red swirl", "tiles")


def _crop(image: np.ndarray, mask: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A `size` window of `image` centred on the mask's bounding box, kept inside the image."""
    rows, cols = np.nonzero(mask)
    h, w = size
    top = int(np.clip((rows.min() + rows.max()) // 2 - h // 2, 0, image.shape[0] - h))
    left = int(np.clip((cols.min() + cols.max()) // 2 - w // 2, 0, image.shape[1] - w))
    return image[top : top + h, left : left + w]


def _label(tile: np.ndarray, text: str, font: ImageFont.FreeTypeFont, zoom: int) -> Image.Image:
    """The tile enlarged `zoom` times without smoothing, its name below it (two lines at most)."""
    big = Image.fromarray(tile).resize((tile.shape[1] * zoom, tile.shape[0] * zoom), Image.NEAREST)
    out = Image.new("RGB", (big.width, big.height + 2 * LABEL_LINE), BACKGROUND)
    out.paste(big, (0, 0))
    words, lines = text.split(), [""]
    for word in words:
        if lines[-1] and font.getlength(f"{lines[-1]} {word}") > big.width - 4:
            lines.append(word)
        else:
            lines[-1] = f"{lines[-1]} {word}".strip()
    draw = ImageDraw.Draw(out)
    for k, line in enumerate(lines[:2]):
        draw.text((2, big.height + 1 + k * LABEL_LINE), line, fill=(20, 20, 20), font=font)
    return out


def _grid(title: str, tiles: Sequence[Image.Image], columns: int, font: ImageFont.FreeTypeFont) -> Image.Image:
    w = max(t.width for t in tiles)
    h = max(t.height for t in tiles)
    rows = -(-len(tiles) // columns)
    out = Image.new("RGB", (columns * (w + 4), 20 + rows * (h + 4)), BACKGROUND)
    draw = ImageDraw.Draw(out)
    draw.text((4, 3), title, fill=(0, 0, 0), font=font)
    for k, tile in enumerate(tiles):
        out.paste(tile, ((k % columns) * (w + 4), 20 + (k // columns) * (h + 4)))
    return out


def shape_tiles(font: ImageFont.FreeTypeFont, movable: bool) -> list[Image.Image]:
    """Each dragged shape turned slightly, in a flat colour and in a pattern; or each static
    shape in one texture. Alone on the table, front view."""
    tiles = []
    with World() as world:
        for k, (name, shape) in enumerate(SHAPES.items()):
            if (shape.mass > 0) != movable:
                continue
            looks = (SHAPE_COLOURS[k % len(SHAPE_COLOURS)], SHAPE_TEXTURES[k % len(SHAPE_TEXTURES)])
            crops = []
            for texture in looks if movable else looks[1:]:
                oid = world.add_object(name, texture, (0.5, 0.0), yaw=0.35 if movable else 0.0)
                view = world.render("front")
                crops.append(_crop(view.rgb, view.segm == oid, DRAGGED_CROP if movable else BASE_CROP))
                world.remove_object(oid)
            tiles.append(_label(np.hstack(crops), f"{name} ({', '.join(looks if movable else looks[1:])})", font, 2))
    return tiles


def texture_tiles(font: ImageFont.FreeTypeFont) -> list[Image.Image]:
    """Every texture on a shorter block and a ring, side by side, front view."""
    tiles = []
    with World() as world:
        for name in TEXTURES:
            block = world.add_object("shorter block", name, (0.5, -0.05), yaw=0.5)
            ring = world.add_object("ring", name, (0.5, 0.05))
            view = world.render("front")
            tile = _crop(view.rgb, (view.segm == block) | (view.segm == ring), TEXTURE_CROP)
            tiles.append(_label(tile, name, font, 2))
            world.remove_object(block)
            world.remove_object(ring)
    return tiles


def episode_tiles(font: ImageFont.FreeTypeFont, seed: int = 0) -> list[Image.Image]:
    """One visual_manipulation episode: its prompt images and its frames, both views."""
    episode = simulate_episode("visual_manipulation", seed)
    tiles = [
        _label(view.rgb, f"{{{name}}} {view_name}", font, 1)
        for name, asset in episode.prompt_assets.items()
        for view_name, view in asset.views.items()
    ]
    for step, obs in enumerate(episode.observations):
        tiles += [_label(view.rgb, f"step {step} {name}", font, 1) for name, view in obs.views.items()]
    return tiles


def contact_sheet() -> Image.Image:
    """The whole sheet: shapes, textures and an episode, stacked."""
    font = ImageFont.load_default(size=10)
    sections = [
        _grid("Dragged shapes (front view, turned 20 degrees, 2x)", shape_tiles(font, movable=True), 5, font),
        _grid("Bases and sweep props (front view, 2x)", shape_tiles(font, movable=False), 5, font),
        _grid("Textures (front view, shorter block and ring, 2x)", texture_tiles(font), 11, font),
        _grid(EPISODE_TITLE, episode_tiles(font), 4, font),
    ]
    width = max(s.width for s in sections)
    sheet = Image.new("RGB", (width, sum(s.height for s in sections)), BACKGROUND)
    y = 0
    for section in sections:
        sheet.paste(section, (0, y))
        y += section.height
    return sheet


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Draw a contact sheet of every shape and texture.")
    parser.add_argument("out", type=Path, help="PNG file to write")
    args = parser.parse_args(argv)
    sheet = contact_sheet().quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out, optimize=True)
    print(f"wrote {args.out} ({args.out.stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
