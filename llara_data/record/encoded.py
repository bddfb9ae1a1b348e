"""Frames kept as the encoded bytes they arrived in: PNG as we write it, or JPEG as VIMA-Data
stores it. Annotation copies these bytes into the `frames` table and an importer hands a
source's JPEG to the MCAP writer unchanged, so an image is decoded only where its pixels
are really looked at (the audit, a contact sheet), and never re-encoded.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from llara_data.episode import View
from llara_data.record.layout import JPEG_FORMAT as JPEG
from llara_data.record.layout import PNG_FORMAT as PNG
from llara_data.record.png import png_header

EXTENSIONS = {PNG: "png", JPEG: "jpg"}  # format (foxglove.CompressedImage's name) -> file extension
_PIL_FORMATS = {PNG: "PNG", JPEG: "JPEG"}
_DECODE_ERRORS = (OSError, ValueError, SyntaxError, Image.DecompressionBombError)


class EncodedView(View):
    """A view whose RGB image is still encoded (`data` in `format`), with its mask; the
    pixels are decoded only if `rgb` is asked for."""

    def __init__(self, data: bytes, format: str, segm: np.ndarray, size: tuple[int, int], rgb: np.ndarray | None = None) -> None:
        self.data, self.format, self.segm, self.size = data, format, segm, size  # size: (height, width)
        self._rgb = rgb  # the pixels `data` encodes, when they are at hand already

    @property  # type: ignore[override]
    def rgb(self) -> np.ndarray:
        if self._rgb is None:
            self._rgb = decode(self.data, self.format, "RGB")
        return self._rgb


def image_format(view: View) -> str:
    """The format a view's image is recorded in: its own if it is still encoded, else PNG."""
    return view.format if isinstance(view, EncodedView) else PNG


def rgb_size(data: bytes, format: str) -> tuple[int, int] | None:
    """(height, width) of an 8-bit RGB image from its header alone, or None when the bytes
    are not one (another mode, or no readable header)."""
    if format == PNG:
        try:
            width, height, mode = png_header(data)
        except ValueError:
            return None
        return (height, width) if mode == "RGB" else None
    try:
        with Image.open(io.BytesIO(data), formats=[_PIL_FORMATS[format]]) as image:
            width, height = image.size
            return (height, width) if image.mode == "RGB" else None
    except _DECODE_ERRORS:
        return None


class UnreadableImage(ValueError):
    """Image bytes whose header reads but whose data does not decode."""


def verify_jpeg(image: Image.Image) -> None:
    """Decode an opened JPEG's whole entropy-coded stream at 1/8 scale, which reads every
    block, so a truncated or corrupt file fails here at a fifth of the cost of decoding it;
    raises UnreadableImage."""
    width, height = image.size
    try:
        image.draft("RGB", (max(1, width // 8), max(1, height // 8)))
        image.load()
    except _DECODE_ERRORS as exc:
        raise UnreadableImage(f"not a readable JPEG ({type(exc).__name__}: {exc})") from None


def decode(data: bytes, format: str, want: str) -> np.ndarray:
    """Decoded pixels of encoded bytes, which must be of mode `want` (RGB, or L for a mask)."""
    try:
        with Image.open(io.BytesIO(data), formats=[_PIL_FORMATS[format]]) as decoded:
            mode, pixels = decoded.mode, np.array(decoded)
    except _DECODE_ERRORS as exc:
        raise ValueError(f"image data is not a readable {format.upper()} ({type(exc).__name__})") from None
    if mode != want:
        raise ValueError(f"expected a {want} {format.upper()}, got mode {mode}")
    return pixels
