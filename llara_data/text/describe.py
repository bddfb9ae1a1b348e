"""Reference images in plain language, without coordinates (the dinbc_l dataset).

A `Describer` turns one reference image into text. The default, `BoxDescriber`, is
deterministic: it reads only the image's boxes and the objects' shape and texture, and
says what each object looks like (colour, pattern or material, shape), where it lies in
the image and where it lies relative to its neighbour. Another describer plugs in by
implementing the same protocol.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

Row = Mapping[str, Any]

COLOURS = frozenset({"blue", "red", "green", "orange", "yellow", "purple", "pink", "cyan", "olive", "white", "black", "gray"})
PATTERNS = ("polka dot", "stripe", "swirl", "paisley")
COUNTS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")
ORDINALS = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth", "tenth")
SAME_LEVEL = 0.05  # centres closer than this in y are "level", in x "aligned"


@dataclass(frozen=True)
class ReferenceImage:
    """One reference image of a prompt, as the tables know it."""

    name: str  # the prompt placeholder, e.g. "dragged_obj"
    kind: str  # "object" or "scene"
    boxes: Sequence[Row]  # its front-view boxes, object-id order
    objects: Mapping[int, Row]  # object_id -> objects row (name, shape, texture)


class Describer(Protocol):
    """Anything that writes a reference image as text."""

    def describe(self, image: ReferenceImage) -> str:
        """The image in words, with no coordinates."""
        ...


def looks(shape: str, texture: str) -> str:
    """An object's appearance: "a red letter V", "a letter V, green with a paisley pattern",
    "a bowl with a wooden texture"."""
    if texture in COLOURS or texture.removeprefix("dark ") in COLOURS:
        return f"a {texture} {shape}"
    for pattern in PATTERNS:
        if texture.endswith(" " + pattern):
            colour = texture.removesuffix(" " + pattern)
            return f"a {shape}, {colour} with a {pattern} pattern"
    return f"a {shape} with a {texture} texture"


def region(cx: float, cy: float) -> str:
    """Which ninth of the image a centre lies in: "in the centre", "on the left", "at the top right"."""
    column = "left" if cx < 1 / 3 else "right" if cx > 2 / 3 else ""
    row = "top" if cy < 1 / 3 else "bottom" if cy > 2 / 3 else ""
    if not row:
        return f"on the {column}" if column else "in the centre"
    return f"at the {row} {column}".strip()


def relative(b: Row, a: Row) -> str:
    """Where box `b` lies from box `a`, in words."""
    words = []
    if b["cy"] < a["cy"] - SAME_LEVEL:
        words.append("above")
    elif b["cy"] > a["cy"] + SAME_LEVEL:
        words.append("below")
    if b["cx"] > a["cx"] + SAME_LEVEL:
        words.append("to the right of")
    elif b["cx"] < a["cx"] - SAME_LEVEL:
        words.append("to the left of")
    return " and ".join(words) if words else "at the same place as"


class BoxDescriber:
    """The deterministic default: appearance from the objects table, layout from the boxes."""

    def describe(self, image: ReferenceImage) -> str:
        """Objects from left to right, each with where it is and where from the one before."""
        ordered = sorted(image.boxes, key=lambda b: (b["cx"], b["cy"], b["object_id"]))
        if not ordered:
            return "An empty table with no object on it."
        phrases = [self._looks(b, image) for b in ordered]
        if len(ordered) == 1:
            return f"{phrases[0][0].upper()}{phrases[0][1:]}, {region(ordered[0]['cx'], ordered[0]['cy'])} of the image."
        count = COUNTS[len(ordered)] if len(ordered) < len(COUNTS) else str(len(ordered))
        sentences = [f"{count.capitalize()} objects, from left to right."]
        for i, (b, phrase) in enumerate(zip(ordered, phrases, strict=True)):
            ordinal = ORDINALS[i] if i < len(ORDINALS) else f"number {i + 1}"
            text = f"The {ordinal} is {phrase}, {region(b['cx'], b['cy'])}"
            if i:
                previous = ORDINALS[i - 1] if i - 1 < len(ORDINALS) else f"number {i}"
                text += f", {relative(b, ordered[i - 1])} the {previous}"
            sentences.append(text + ".")
        return " ".join(sentences)

    @staticmethod
    def _looks(b: Row, image: ReferenceImage) -> str:
        o = image.objects.get(b["object_id"])
        if o is None or not o.get("shape"):
            return f"a {b['name']}"
        return looks(o["shape"], o["texture"] or "")
