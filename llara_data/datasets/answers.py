"""Checking an answer's boxes against the `boxes` rows, at the three decimals the text
carries: the pieces the datasets' checkers (`DatasetSpec.check`) share."""

from __future__ import annotations

from collections.abc import Sequence

from llara_data.datasets.inputs import Row
from llara_data.text.formats import num
from llara_data.text.parse import Located


def same(a: float, b: float) -> bool:
    """Equal as the answer text writes them."""
    return num(a) == num(b)


def box_matches(p: Located, b: Row) -> bool:
    """Whether a parsed `<p>name</p> at <b>...</b>` is box `b`."""
    return p.name == b["name"] and all(same(getattr(p, k), b[k]) for k in ("cx", "cy", "w", "h"))


def scene_problems(parsed: list[Located], boxes: Sequence[Row], frame: str) -> list[str]:
    """A parsed `<scene>` against one image's boxes, object by object in order."""
    if len(parsed) != len(boxes):
        return [f"scene of frame {frame} lists {len(parsed)} objects, boxes hold {len(boxes)}"]
    return [
        f"scene of frame {frame}: object {i + 1} {p.name!r} does not match its box"
        for i, (p, b) in enumerate(zip(parsed, boxes, strict=True))
        if not box_matches(p, b)
    ]


def centred(boxes: Sequence[Row], xy: tuple[float, float], name: str | None = None) -> list[Row]:
    """The boxes (of `name`, if given) whose centre is `xy` at the text's precision."""
    return [b for b in boxes if (name is None or b["name"] == name) and same(b["cx"], xy[0]) and same(b["cy"], xy[1])]
