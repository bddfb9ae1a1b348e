"""MCAP recording: lossless, deterministic, atomic, readable by Rerun, strict on bad input."""

from __future__ import annotations

import io
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.reader import make_reader
from mcap.writer import Writer
from PIL import Image

from llara_data.episode import Action, Episode, ObjectInfo, Observation, PromptAsset, View
from llara_data.record import McapEpisodeError, read_episode, read_episode_meta, write_episode

RERUN = Path(sys.executable).parent / "rerun"


def recorded(episode: Episode, path: Path) -> Path:
    """`write_episode`, its location as a Path (it returns a string: a path or a URL)."""
    return Path(write_episode(episode, path))


def _view(rng: np.random.Generator, ids: tuple[int, ...]) -> View:
    rgb = rng.integers(0, 256, (128, 256, 3), dtype=np.uint8)
    segm = np.zeros((128, 256), np.uint8)
    segm[33:124] = 1
    for object_id in ids:
        r, c = rng.integers(35, 100), rng.integers(0, 220)
        segm[r : r + 20, c : c + 30] = object_id
    return View(rgb=rgb, segm=segm)


def _pose(rng: np.random.Generator) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    yaw = float(rng.uniform(-math.pi, math.pi))
    position = (float(rng.uniform(0.25, 0.75)), float(rng.uniform(-0.5, 0.5)), 0.01)
    return position, (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def make_episode(n_actions: int = 1, seed: int = 0) -> Episode:
    """A small synthetic episode: 2 objects, `n_actions` actions, one prompt asset."""
    rng = np.random.default_rng(seed)
    ids = (5, 6)
    actions = []
    for step in range(n_actions):
        (p0, r0), (p1, r1) = _pose(rng), _pose(rng)
        actions.append(Action(step, "pick_place" if step == 0 else "push", p0, r0, p1, r1, 5 if step == 0 else None))
    asset_view = View(rng.integers(0, 256, (128, 256, 3), dtype=np.uint8), np.full((128, 256), 255, np.uint8))
    asset_view.segm[50:70, 100:130] = 0
    return Episode(
        source="sim",
        task="visual_manipulation",
        partition="L1",
        seed=seed,
        prompt="Put the {dragged_obj} into the {base_obj}.",
        objects=[
            ObjectInfo(5, "red letter T", "letter T", "red", "dragged"),
            ObjectInfo(6, "wooden bowl", "bowl", "wooden", "base"),
        ],
        prompt_assets={"dragged_obj": PromptAsset("dragged_obj", "object", {"front": asset_view, "top": asset_view}, [5])},
        observations=[
            Observation(
                views={"front": _view(rng, ids), "top": _view(rng, ids)},
                poses={object_id: _pose(rng) for object_id in ids},
            )
            for _ in range(n_actions + 1)
        ],
        actions=actions,
        success=True,
        source_path="/data/vima/visual_manipulation/000042",
    )


def assert_views_equal(a: dict[str, View], b: dict[str, View]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        for got, want in ((b[name].rgb, a[name].rgb), (b[name].segm, a[name].segm)):
            assert got.dtype == want.dtype and np.array_equal(got, want)


def assert_episodes_equal(a: Episode, b: Episode) -> None:
    """Field by field: dataclass == cannot compare the numpy arrays inside a View."""
    for name in ("source", "task", "partition", "seed", "prompt", "success", "end_effector", "source_path"):
        assert getattr(a, name) == getattr(b, name), name
    assert a.objects == b.objects
    assert a.actions == b.actions
    assert a.prompt_assets.keys() == b.prompt_assets.keys()
    for name, asset in a.prompt_assets.items():
        other = b.prompt_assets[name]
        assert (asset.name, asset.kind, asset.object_ids) == (other.name, other.kind, other.object_ids)
        assert_views_equal(asset.views, other.views)
    assert len(a.observations) == len(b.observations)
    for obs_a, obs_b in zip(a.observations, b.observations, strict=True):
        assert obs_a.poses == obs_b.poses
        assert_views_equal(obs_a.views, obs_b.views)


def rewrite(src: Path, dst: Path, edit: Callable[[str, int, bytes], bytes | None]) -> Path:
    """Copy an MCAP file message by message; `edit(topic, log_time, data)` returns the new
    data, or None to drop the message. Makes well-formed files with bad content."""
    with open(src, "rb") as stream, open(dst, "wb") as out:
        reader = make_reader(stream)
        writer = Writer(out)
        writer.start()
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            data = edit(channel.topic, message.log_time, message.data)
            if data is None:
                continue
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schemas[schema.id])
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        writer.finish()
    return dst


def messages(path: Path, topic: str) -> list[bytes]:
    with open(path, "rb") as stream:
        return [m.data for _, _, m in make_reader(stream).iter_messages(topics=[topic])]


def assert_one_line_error(path: Path, match: str) -> None:
    for keep in (False, True):
        with pytest.raises(McapEpisodeError, match=match) as info:
            read_episode(path, keep_encoded=keep)
        message = str(info.value)
        assert "\n" not in message and str(path) in message


def _jpeg_bytes(array: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(array).save(out, format="JPEG")
    return out.getvalue()


def _png_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="PNG")
    return buffer.getvalue()


@pytest.mark.parametrize("n_actions", [1, 2])
def test_round_trip(tmp_path: Path, n_actions: int) -> None:
    episode = make_episode(n_actions)
    path = write_episode(episode, tmp_path / "sub" / "episode.mcap")
    assert path == str(tmp_path / "sub" / "episode.mcap")
    back = read_episode(path)
    assert_episodes_equal(episode, back)
    assert all(isinstance(v, float) for v in back.actions[0].pose0_position)


def test_meta(tmp_path: Path) -> None:
    episode = make_episode(2)
    meta = read_episode_meta(recorded(episode, tmp_path / "e.mcap"))
    assert meta["objects"] == episode.objects
    assert meta["n_steps"] == 2 and meta["seed"] == 0 and meta["success"] is True
    assert meta["source_path"] == episode.source_path and meta["prompt"] == episode.prompt


def test_deterministic_bytes(tmp_path: Path) -> None:
    first = recorded(make_episode(2, seed=3), tmp_path / "a.mcap").read_bytes()
    second = recorded(make_episode(2, seed=3), tmp_path / "b.mcap").read_bytes()
    assert first == second
    assert first != recorded(make_episode(2, seed=4), tmp_path / "c.mcap").read_bytes()


def test_camera_geometry_matches_vima(tmp_path: Path) -> None:
    """Calibration and camera transforms project table points where VIMA's frames show them."""
    path = recorded(make_episode(), tmp_path / "e.mcap")
    poses = {t.child_frame_id: t for t in map(FrameTransform.FromString, messages(path, "/tf"))}
    assert {"camera_front", "camera_top", "object_5", "object_6"} <= poses.keys()

    def project(view: str, point: tuple[float, float, float]) -> tuple[float, float]:
        (calib_bytes,) = messages(path, f"/camera/{view}/calibration")
        calib = CameraCalibration.FromString(calib_bytes)
        assert (calib.width, calib.height, calib.frame_id) == (256, 128, f"camera_{view}")
        tf = poses[f"camera_{view}"]
        x, y, z, w = tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w
        rotation = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        origin = np.array([tf.translation.x, tf.translation.y, tf.translation.z])
        u, v, s = np.array(calib.P).reshape(3, 4) @ np.append(rotation.T @ (np.array(point) - origin), 1.0)
        return u / s, v / s

    for x, y in ((0.3, -0.4), (0.5, 0.0), (0.7, 0.3)):
        col, row = project("top", (x, y, 0.0))
        assert col == pytest.approx(128 + y * 251, abs=0.5) and row == pytest.approx(64 + (x - 0.5) * 251, abs=0.5)
        col, row = project("front", (x, y, 0.0))
        assert col == pytest.approx(128 + y * 251.4, abs=0.5) and row == pytest.approx(80 + (x - 0.5) * 178, abs=0.5)


@pytest.mark.skipif(not RERUN.exists(), reason="rerun CLI not installed next to this Python")
def test_rerun_reads_the_file(tmp_path: Path) -> None:
    path = recorded(make_episode(2), tmp_path / "e.mcap")
    run = lambda *args: subprocess.run([str(RERUN), *args], capture_output=True, text=True, timeout=120)  # noqa: E731
    check = run("mcap", "check", str(path))
    assert check.returncode == 0, check.stdout + check.stderr
    convert = run("mcap", "convert", str(path), "-o", str(tmp_path / "e.rrd"))
    assert convert.returncode == 0, convert.stderr
    verify = run("rrd", "verify", str(tmp_path / "e.rrd"))
    assert verify.returncode == 0, verify.stdout + verify.stderr


def test_missing_file(tmp_path: Path) -> None:
    assert_one_line_error(tmp_path / "nope.mcap", "file not found")
    with pytest.raises(McapEpisodeError, match="file not found"):
        read_episode_meta(tmp_path / "nope.mcap")


@pytest.mark.parametrize("keep", [0.5, 0.999])
def test_truncated(tmp_path: Path, keep: float) -> None:
    data = recorded(make_episode(), tmp_path / "e.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])
    assert_one_line_error(cut, "truncated")


def test_garbage(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    assert_one_line_error(junk, "not an MCAP file")
    good = recorded(make_episode(), tmp_path / "e.mcap").read_bytes()
    middle = len(good) // 2
    flipped = tmp_path / "flipped.mcap"
    flipped.write_bytes(good[:middle] + bytes(b ^ 0xFF for b in good[middle : middle + 64]) + good[middle + 64 :])
    assert_one_line_error(flipped, "corrupt")
    for name in (junk, flipped):
        with pytest.raises(McapEpisodeError):
            read_episode_meta(name)


def test_missing_episode_topic(tmp_path: Path) -> None:
    path = recorded(make_episode(), tmp_path / "e.mcap")
    bad = rewrite(path, tmp_path / "bad.mcap", lambda topic, t, data: None if topic == "/episode" else data)
    assert_one_line_error(bad, "missing required topic /episode")
    with pytest.raises(McapEpisodeError, match="missing required topic /episode"):
        read_episode_meta(bad)


def test_missing_front_image(tmp_path: Path) -> None:
    path = recorded(make_episode(), tmp_path / "e.mcap")
    bad = rewrite(path, tmp_path / "bad.mcap", lambda topic, t, data: None if topic == "/camera/front/image" else data)
    assert_one_line_error(bad, "missing required topic /camera/front/image")


def test_mismatched_mask_size(tmp_path: Path) -> None:
    path = recorded(make_episode(), tmp_path / "e.mcap")

    def shrink(topic: str, log_time: int, data: bytes) -> bytes:
        if topic != "/camera/top/segmentation" or log_time == 0:
            return data
        mask = RawImage.FromString(data)
        mask.width, mask.height, mask.step, mask.data = 128, 64, 128, np.ones((64, 128), np.uint8).tobytes()
        return mask.SerializeToString()

    bad = rewrite(path, tmp_path / "bad.mcap", shrink)
    assert_one_line_error(bad, r"segmentation size mismatch: /camera/top/segmentation at observation 1 is 128x64")


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (CompressedImage(format="png", data=b"not a png"), "not a readable PNG"),
        (CompressedImage(format="jpeg", data=b""), "not a readable JPEG"),
        (CompressedImage(format="webp", data=b"RIFF"), "image format is 'webp', expected png or jpeg"),
        (CompressedImage(format="jpeg", data=_jpeg_bytes(np.ones((128, 256), np.uint8))), "expected a RGB JPEG, got mode L"),
        (CompressedImage(format="png", data=_png_bytes(np.ones((128, 256), np.uint8))), "expected a RGB PNG, got mode L"),
    ],
)
def test_bad_image_payload(tmp_path: Path, payload: CompressedImage, match: str) -> None:
    path = recorded(make_episode(), tmp_path / "e.mcap")
    replacement = payload.SerializeToString()
    bad = rewrite(path, tmp_path / "bad.mcap", lambda topic, t, data: replacement if topic == "/camera/front/image" else data)
    assert_one_line_error(bad, match)


def test_inconsistent_observation_count(tmp_path: Path) -> None:
    path = recorded(make_episode(1), tmp_path / "e.mcap")
    no_last_step = rewrite(
        path, tmp_path / "short.mcap", lambda topic, t, data: None if topic.startswith("/camera/") and t > 0 else data
    )
    assert_one_line_error(no_last_step, "inconsistent observation count: 1 observations")
    no_top = rewrite(path, tmp_path / "top.mcap", lambda topic, t, data: None if topic == "/camera/top/image" and t > 0 else data)
    assert_one_line_error(no_top, "inconsistent observation count: /camera/top/image")
    no_action = rewrite(path, tmp_path / "act.mcap", lambda topic, t, data: None if topic == "/action" else data)
    assert_one_line_error(no_action, "n_steps=1")


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    episode = make_episode(2)
    episode.actions[1].pose1_position = (0.5, float("nan"), 0.0)
    with pytest.raises(ValueError, match="not finite"):
        recorded(episode, tmp_path / "e.mcap")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_existing_file(tmp_path: Path) -> None:
    path = recorded(make_episode(), tmp_path / "e.mcap")
    before = path.read_bytes()
    episode = make_episode()
    episode.observations[1].views["top"].segm = np.zeros((64, 128), np.uint8)
    with pytest.raises(ValueError, match="segmentation must be"):
        recorded(episode, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["e.mcap"]


def test_write_rejects_bad_episodes(tmp_path: Path) -> None:
    episode = make_episode()
    episode.observations.pop()
    with pytest.raises(ValueError, match="one more observation than actions"):
        recorded(episode, tmp_path / "e.mcap")
    episode = make_episode()
    episode.prompt_assets = {"bad/name": episode.prompt_assets["dragged_obj"]}
    with pytest.raises(ValueError, match="prompt asset name"):
        recorded(episode, tmp_path / "e.mcap")
    episode = make_episode()
    del episode.observations[1].views["top"]
    with pytest.raises(ValueError, match="observation 1 has views"):
        recorded(episode, tmp_path / "e.mcap")
    assert list(tmp_path.iterdir()) == []
