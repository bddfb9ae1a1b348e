"""The simulated tabletop: camera geometry, rendering, determinism, prompt images, the oracle."""

from __future__ import annotations

import hashlib
import multiprocessing
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from llara_data.annotate.boxes import pixel_extents
from llara_data.episode import FIRST_OBJECT_ID, Episode
from llara_data.sim.bullet import pybullet
from llara_data.sim.cameras import FRONT, TOP
from llara_data.sim.poses import yaw_quaternion
from llara_data.sim.shapes import get_shape
from llara_data.sim.workspace import draw_workspace
from llara_data.sim.world import TABLE_X, TABLE_Y, World
from llara_data.tasks import TASKS, TaskState, make_task
from llara_data.tasks.base import partition_textures
from llara_data.tasks.episode_loop import prompt_assets, simulate_episode

TASK = "visual_manipulation"
GRID = [(x, y) for x in np.linspace(0.28, 0.72, 5) for y in np.linspace(-0.46, 0.46, 7)]


def design_front(x: float, y: float) -> tuple[int, int]:
    """DESIGN.md's table-to-front-image mapping, as (column, row)."""
    return int((y + 0.5) * 251 + 3), int((x - 0.25) * 178 + 34)


def design_top(x: float, y: float) -> tuple[float, float]:
    """The top-view mapping measured on VIMA's frames, as (column, row)."""
    return 128 + y * 251, 64 + (x - 0.5) * 251


@pytest.mark.parametrize(("camera", "mapping"), [(FRONT, design_front), (TOP, design_top)])
def test_projection_matches_vima_mapping(camera, mapping) -> None:
    points = np.array([(x, y, 0.0) for x, y in GRID])
    projected = np.rint(camera.project(points))
    expected = np.array([mapping(x, y) for x, y in GRID])
    assert np.abs(projected - expected).max() <= 2


def test_unproject_inverts_project() -> None:
    points = np.array([(x, y, 0.03) for x, y in GRID])
    for camera in (FRONT, TOP):
        back = camera.unproject(camera.project(points), 0.03)
        assert np.abs(back - points).max() < 1e-6


@pytest.mark.parametrize(("camera", "mapping"), [(FRONT, design_front), (TOP, design_top)])
def test_rendered_markers_match_vima_mapping(camera, mapping) -> None:
    """Thin red squares on the table land where the VIMA mapping says, within 2 px."""
    with World() as world:
        c = world.client
        look = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=(0.006, 0.006, 0.0002), rgbaColor=(1, 0, 0, 1))
        for x, y in GRID:
            marker = c.createMultiBody(baseMass=0, baseVisualShapeIndex=look, basePosition=(x, y, 0.0002))
            rgb = world.render(camera.name).rgb.astype(int)
            c.removeBody(marker)
            rows, cols = np.nonzero((rgb[..., 0] > 150) & (rgb[..., 1] < 80))
            assert len(rows) > 0, (x, y)
            centroid = np.array([cols.mean(), rows.mean()])
            assert np.abs(centroid - np.array(mapping(x, y))).max() <= 2, (x, y, centroid)
            assert np.abs(centroid - camera.project([(x, y, 0.0)])[0]).max() <= 1, (x, y, centroid)


def test_object_mask_centroid_is_its_projected_centre() -> None:
    with World() as world:
        placed = [(world.add_object("small block", "red", (x, y)), x, y) for x, y in GRID[::4]]
        world.step_until_settled()
        for view, camera in (("front", FRONT), ("top", TOP)):
            segm = world.render(view).segm
            for oid, *_ in placed:
                rows, cols = np.nonzero(segm == oid)
                centre = camera.project([world.pose(oid)[0]])[0]
                assert np.abs(np.array([cols.mean(), rows.mean()]) - centre).max() <= 1, (view, oid)


def test_table_and_ground_look_like_vima() -> None:
    with World() as world:
        front = world.render("front")
    assert np.all(front.segm[40:120, 10:246] == 1)  # the table, id 1
    assert np.all(front.segm[:30] == 0)  # ground beyond it, id 0
    assert abs(int(front.rgb[80, 128, 0]) - 47) <= 3
    assert abs(int(front.rgb[10, 128, 0]) - 239) <= 6


def test_composited_frames_equal_full_renders() -> None:
    """Frames drawn over the cached backdrop match a render with the table drawn in them."""
    with World() as world:
        for k, (shape, texture) in enumerate([("bowl", "wooden"), ("letter G", "tiger"), ("block", "red")]):
            world.add_object(shape, texture, (0.35 + 0.15 * k, -0.3 + 0.3 * k), yaw=0.4 * k)
        world.step_until_settled()
        fast = {view: world.render(view) for view in ("front", "top")}
        draw_workspace(world.client)  # now every frame draws the ground and table itself
        for view, composite in fast.items():
            full = world.render(view)
            assert np.array_equal(full.segm, composite.segm)
            assert np.array_equal(full.rgb, composite.rgb), view


def test_scene_placeholders_become_scene_prompt_images() -> None:
    with World() as world:
        state = TaskState(rng=np.random.default_rng(0))
        a = world.add_object("letter A", "red", (0.4, 0.1))
        b = world.add_object("bowl", "wooden", (0.6, -0.2))
        goal = {a: ((0.55, 0.3, 0.016), yaw_quaternion(1.0)), b: world.pose(b)}
        state.placeholders = {"dragged_obj": a}
        state.scenes = {"scene": goal}
        assets = prompt_assets(world, state)
    assert assets["scene"].kind == "scene" and assets["scene"].object_ids == [a, b]
    assert set(np.unique(assets["scene"].views["top"].segm)) == {0, 1, a, b}
    assert assets["dragged_obj"].kind == "object"


def test_partitions() -> None:
    dragged, base = partition_textures("L1")
    assert "red" in dragged and "blue" in base
    assert partition_textures("L2") == (base, dragged)
    assert not set(partition_textures("L3")[0]) & (set(dragged) | set(base))
    with pytest.raises(ValueError, match="L1"):
        partition_textures("L9")


def test_reset_layouts_are_valid() -> None:
    task = make_task(TASK)
    for seed in range(25):
        with World() as world:
            state = task.reset(world, np.random.default_rng(seed), "L1")
            roles = [o.role for o in state.objects]
            assert roles.count("base") == 1 and roles.count("dragged") == 1
            assert 1 <= roles.count("distractor") <= 2
            assert len({o.name for o in state.objects}) == len(state.objects)
            top = world.render("top").segm
            for obj in state.objects:
                (x, y, _), _ = world.pose(obj.object_id)
                r = get_shape(obj.shape).footprint_radius
                assert TABLE_X[0] < x - r and x + r < TABLE_X[1]
                assert TABLE_Y[0] < y - r and y + r < TABLE_Y[1]
                rows, cols = np.nonzero(top == obj.object_id)
                assert rows.min() > 0 and rows.max() < 127 and cols.min() > 0 and cols.max() < 255
                assert obj.name == f"{obj.texture} {obj.shape}"


def episode_digest(episode: Episode) -> str:
    """A hash over every image, mask, pose and action of an episode."""
    h = hashlib.sha256()
    for obs in episode.observations:
        for view in sorted(obs.views):
            h.update(obs.views[view].rgb.tobytes())
            h.update(obs.views[view].segm.tobytes())
        h.update(repr(sorted(obs.poses.items())).encode())
    for name in sorted(episode.prompt_assets):
        for view in episode.prompt_assets[name].views.values():
            h.update(view.rgb.tobytes() + view.segm.tobytes())
    h.update(repr(episode.actions).encode() + repr(episode.objects).encode())
    return h.hexdigest()


def _digest_in_child(seed: int) -> str:
    return episode_digest(simulate_episode(TASK, seed))


def test_same_seed_gives_identical_episodes() -> None:
    first, again = simulate_episode(TASK, 7), simulate_episode(TASK, 7)
    assert episode_digest(first) == episode_digest(again)
    assert episode_digest(simulate_episode(TASK, 8)) != episode_digest(first)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        assert pool.map(_digest_in_child, [7, 7]) == [episode_digest(first)] * 2
    with ThreadPoolExecutor(3) as threads:
        assert list(threads.map(_digest_in_child, [7, 7, 7])) == [episode_digest(first)] * 3


def _digests_in_order(runs: list[tuple[str, int]]) -> dict[tuple[str, int], str]:
    return {(task, seed): episode_digest(simulate_episode(task, seed, make_task(task).levels[0])) for task, seed in runs}


def test_an_episode_does_not_depend_on_what_its_process_ran_before() -> None:
    """Clients are reused with their shapes and textures kept: a scene must not notice."""
    runs = [(task, 0) for task in sorted(TASKS)]
    shuffled = [(task, seed) for task in reversed(sorted(TASKS)) for seed in (1, 0)]
    with multiprocessing.get_context("spawn").Pool(1) as fresh, multiprocessing.get_context("spawn").Pool(1) as used:
        first, later = fresh.apply_async(_digests_in_order, (runs,)), used.apply_async(_digests_in_order, (shuffled,))
        first, later = first.get(), later.get()
    assert all(later[run] == digest for run, digest in first.items())


def test_oracle_succeeds_and_picks_on_the_dragged_object() -> None:
    for seed in range(10):
        episode = simulate_episode(TASK, seed)
        assert episode.success, seed
        assert len(episode.actions) == 1 and len(episode.observations) == 2
        action = episode.actions[0]
        dragged = next(o.object_id for o in episode.objects if o.role == "dragged")
        assert action.moved_object_id == dragged
        rows, cols = np.nonzero(episode.observations[0].views["front"].segm == dragged)
        px, py = design_front(action.pose0_position[0], action.pose0_position[1])
        assert cols.min() <= px <= cols.max() and rows.min() <= py <= rows.max(), seed


def test_episode_contents() -> None:
    episode = simulate_episode(TASK, 3, partition="L2")
    ids = [o.object_id for o in episode.objects]
    assert ids == list(range(5, 5 + len(ids)))
    assert (episode.source, episode.partition, episode.end_effector) == ("sim", "L2", "suction")
    assert episode.prompt == "Put the {dragged_obj} into the {base_obj}."
    for obs in episode.observations:
        assert sorted(obs.poses) == ids
        for view in obs.views.values():
            assert view.rgb.shape == (128, 256, 3) and view.rgb.dtype == np.uint8
            assert view.segm.shape == (128, 256) and view.segm.dtype == np.uint8
    _, base_textures = partition_textures("L2")
    assert next(o for o in episode.objects if o.role == "base").texture in base_textures
    assert set(episode.prompt_assets) == {"dragged_obj", "base_obj"}
    for asset in episode.prompt_assets.values():
        assert asset.kind == "object" and len(asset.object_ids) == 1
        for view in asset.views.values():
            assert set(np.unique(view.segm)) == {0, asset.object_ids[0]}


def test_unknown_task_or_partition_is_refused() -> None:
    with pytest.raises(ValueError, match="visual_manipulation"):
        simulate_episode("make_coffee", 0)
    with pytest.raises(ValueError, match="partition"):
        simulate_episode(TASK, 0, partition="L7")
    assert TASK in TASKS


def test_a_frame_drawn_in_its_objects_window_is_the_whole_render() -> None:
    """Every shape, textured and turned, at rest: the windowed frame's boxes are the whole
    render's, its mask and colours differ in a few rounded pixels at most (a depth tie, a
    texture sample on the next texel); a window too small for what it holds is drawn again
    whole."""
    from llara_data.sim import rendering
    from llara_data.sim.shapes import SHAPES
    from llara_data.sim.textures import TEXTURES

    rng = np.random.default_rng(0)
    names, textures = sorted(SHAPES), sorted(TEXTURES)
    differ = pixels = 0
    for start in range(0, len(names), 6):
        with World() as world:
            for shape in names[start : start + 6]:
                position = (rng.uniform(0.3, 0.7), rng.uniform(-0.4, 0.4))
                world.add_object(shape, textures[rng.integers(len(textures))], position, yaw=rng.uniform(0, np.pi))
            world.step_until_settled()
            for view in ("front", "top"):
                windowed = world.render(view)
                whole = rendering.render(world.client, view, world._segmentation, world.backdrop)
                assert pixel_extents(windowed.segm) == pixel_extents(whole.segm), view
                differ += int(((windowed.rgb != whole.rgb).any(axis=-1) | (windowed.segm != whole.segm)).sum())
                pixels += whole.segm.size
                rows, cols = np.nonzero(whole.segm >= FIRST_OBJECT_ID)
                r, c = int(rows[len(rows) // 2]), int(cols[len(cols) // 2])
                inside = rendering.Window(r, r + 1, c, c + 1)  # one pixel of an object: the object crosses its edges
                tiny = rendering.render(world.client, view, world._segmentation, world.backdrop, inside)
                assert np.array_equal(tiny.rgb, whole.rgb) and np.array_equal(tiny.segm, whole.segm)
    assert differ <= pixels * 1e-4, (differ, pixels)
