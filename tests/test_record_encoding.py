"""Issue 17's encodings: our PNG encoder, masks as RawImage, PNG bytes passed through to the
frames table, and MCAP files of format 1 (masks as PNG) still read the same."""

from __future__ import annotations

import io
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.schema import build_file_descriptor_set
from PIL import Image

from llara_data.annotate.rows import episode_rows
from llara_data.record import read_episode, write_episode
from llara_data.record.encoded import EncodedView
from llara_data.record.png import encode_png, png_header
from tests.test_record import RERUN, assert_episodes_equal, make_episode


def _decode(data: bytes) -> tuple[str, np.ndarray]:
    with Image.open(io.BytesIO(data), formats=["PNG"]) as image:
        return image.mode, np.array(image)


@pytest.mark.parametrize("shape", [(128, 256, 3), (128, 256), (1, 1, 3), (7, 3)])
def test_png_round_trips_through_pillow(shape: tuple[int, ...]) -> None:
    array = np.random.default_rng(len(shape)).integers(0, 256, shape, dtype=np.uint8)
    data = encode_png(array)
    mode, decoded = _decode(data)
    assert mode == ("RGB" if len(shape) == 3 else "L") and np.array_equal(decoded, array)
    assert png_header(data) == (shape[1], shape[0], mode)
    assert encode_png(array.copy()) == data  # same pixels, same bytes


def test_png_refuses_what_it_cannot_encode_or_check() -> None:
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((4, 4, 4), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((4, 4), np.int32))
    with pytest.raises(ValueError, match="not a PNG"):
        png_header(b"GIF89a" + bytes(40))
    buffer = io.BytesIO()
    Image.fromarray(np.zeros((4, 4, 4), np.uint8)).save(buffer, format="PNG")  # RGBA
    with pytest.raises(ValueError, match="colour type 6"):
        png_header(buffer.getvalue())
    corrupt = bytearray(encode_png(np.zeros((4, 4), np.uint8)))
    corrupt[18] ^= 1  # inside IHDR: its CRC no longer matches
    with pytest.raises(ValueError, match="corrupt"):
        png_header(bytes(corrupt))


def test_masks_are_raw_and_images_pass_through(tmp_path: Path) -> None:
    episode = make_episode(2)
    path = write_episode(episode, tmp_path / "e.mcap")
    with open(path, "rb") as stream:
        schemas = {c.topic: s.name for s, c, _ in make_reader(stream).iter_messages()}
    assert schemas["/camera/front/segmentation"] == "foxglove.RawImage"
    assert schemas["/prompt/dragged_obj/top/segmentation"] == "foxglove.RawImage"
    assert schemas["/camera/front/image"] == "foxglove.CompressedImage"

    kept = read_episode(path, keep_encoded=True)
    assert_episodes_equal(episode, kept)  # `rgb` decodes on demand
    view = kept.observations[1].views["top"]
    assert isinstance(view, EncodedView) and view.data == encode_png(episode.observations[1].views["top"].rgb)
    assert view.format == "png"
    assert not isinstance(read_episode(path).observations[0].views["front"], EncodedView)

    # the frames table gets the same bytes either way
    decoded_rows = episode_rows(read_episode(path), "e", "e.mcap")
    kept_rows = episode_rows(read_episode(path, keep_encoded=True), "e", "e.mcap")
    assert decoded_rows == kept_rows

    rewritten = write_episode(kept, tmp_path / "again.mcap")  # an EncodedView is written as it is
    assert Path(rewritten).read_bytes() == Path(path).read_bytes()


def _as_format_1(src: Path, dst: Path) -> Path:
    """The file as format 1 wrote it: masks as greyscale PNG in foxglove.CompressedImage."""
    with open(src, "rb") as stream, open(dst, "wb") as out:
        writer = Writer(out)
        writer.start()
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for schema, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            data = message.data
            if schema.name == "foxglove.RawImage":
                raw = RawImage.FromString(data)
                mask = np.frombuffer(raw.data, np.uint8).reshape(raw.height, raw.width)
                buffer = io.BytesIO()
                Image.fromarray(mask).save(buffer, format="PNG", compress_level=1)
                image = CompressedImage(timestamp=Timestamp(seconds=raw.timestamp.seconds), frame_id=raw.frame_id)
                image.data, image.format = buffer.getvalue(), "png"
                data, name = image.SerializeToString(), "foxglove.CompressedImage"
                schema_data = build_file_descriptor_set(CompressedImage).SerializeToString()
            else:
                name, schema_data = schema.name, schema.data
                if channel.topic == "/episode":
                    data = json.dumps({**json.loads(data), "format_version": 1}).encode()
            if name not in schemas:
                schemas[name] = writer.register_schema(name, schema.encoding, schema_data)
            if channel.topic not in channels:
                channels[channel.topic] = writer.register_channel(channel.topic, channel.message_encoding, schemas[name])
            writer.add_message(channels[channel.topic], message.log_time, data, message.publish_time)
        writer.finish()
    return dst


def test_format_1_files_still_read(tmp_path: Path) -> None:
    episode = make_episode(1)
    old = _as_format_1(Path(write_episode(episode, tmp_path / "new.mcap")), tmp_path / "old.mcap")
    with open(old, "rb") as stream:
        assert {s.name for s, c, _ in make_reader(stream).iter_messages() if "segmentation" in c.topic} == {
            "foxglove.CompressedImage"
        }
    assert_episodes_equal(episode, read_episode(old))
    assert_episodes_equal(episode, read_episode(old, keep_encoded=True))


def _as_jpeg(episode, quality: int = 90):
    """The episode with every observation image replaced by JPEG bytes, as a VIMA import keeps them."""
    for observation in episode.observations:
        for name, view in observation.views.items():
            out = io.BytesIO()
            Image.fromarray(view.rgb).save(out, format="JPEG", quality=quality)
            observation.views[name] = EncodedView(out.getvalue(), "jpeg", view.segm, view.segm.shape)
    return episode


def test_jpeg_frames_are_kept_as_they_came_and_named_for_what_they_are(tmp_path: Path) -> None:
    episode = _as_jpeg(make_episode(2))
    path = write_episode(episode, tmp_path / "e.mcap")
    with open(path, "rb") as stream:
        formats = {c.topic: CompressedImage.FromString(m.data).format for _, c, m in make_reader(stream).iter_messages()
                   if c.topic.endswith("/image")}  # fmt: skip
    assert formats["/camera/front/image"] == formats["/camera/top/image"] == "jpeg"
    assert formats["/prompt/dragged_obj/front/image"] == "png"

    kept = read_episode(path, keep_encoded=True)
    for ours, theirs in zip(kept.observations, episode.observations, strict=True):
        for name, view in ours.views.items():
            assert isinstance(view, EncodedView) and (view.format, view.data) == ("jpeg", theirs.views[name].data)
            decoded = np.asarray(Image.open(io.BytesIO(view.data)).convert("RGB"))
            assert np.array_equal(view.rgb, decoded)
    plain = read_episode(path).observations[1].views["front"]
    assert not isinstance(plain, EncodedView) and np.array_equal(plain.rgb, kept.observations[1].views["front"].rgb)

    rows = episode_rows(kept, "e", "e.mcap")
    assert rows["episodes"][0]["image_format"] == "jpeg"
    by_frame = {(r["frame"], r["view"]): r["image"] for r in rows["frames"]}
    assert by_frame["1", "front"] == {"bytes": episode.observations[1].views["front"].data, "path": "e/front/1.jpg"}
    assert by_frame["dragged_obj", "front"]["path"] == "e/front/dragged_obj.png"
    assert by_frame["dragged_obj", "front"]["bytes"][:8] == b"\x89PNG\r\n\x1a\n"
    assert Path(write_episode(kept, tmp_path / "again.mcap")).read_bytes() == Path(path).read_bytes()


def test_an_episode_records_one_frame_format_and_png_prompt_images(tmp_path: Path) -> None:
    mixed = _as_jpeg(make_episode(1))
    view = mixed.observations[0].views["top"]
    mixed.observations[0].views["top"] = type(view)(encode_png(view.rgb), "png", view.segm, view.size)
    with pytest.raises(ValueError, match=r"observation images mix formats \['jpeg', 'png'\]"):
        write_episode(mixed, tmp_path / "mixed.mcap")
    prompt = make_episode(1)
    asset = prompt.prompt_assets["dragged_obj"]
    asset.views["front"] = _as_jpeg(make_episode(0)).observations[0].views["front"]
    with pytest.raises(ValueError, match="a prompt image must be PNG, got jpeg"):
        write_episode(prompt, tmp_path / "prompt.mcap")
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed next to this Python")
def test_rerun_reads_jpeg_frames(tmp_path: Path) -> None:
    path = write_episode(_as_jpeg(make_episode(1)), tmp_path / "e.mcap")
    rrd = str(tmp_path / "e.rrd")
    for args in (("mcap", "check", path), ("mcap", "convert", path, "-o", rrd), ("rrd", "verify", rrd)):
        done = subprocess.run([str(RERUN), *args], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stdout + done.stderr
