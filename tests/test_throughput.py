"""Issue 17's shortcuts must not change a byte or a row: the frame a world renders again
while nothing moved, the per-process images of objects alone, the pixel-wise composition
of a frame, and the shards annotated while collection goes on."""

from __future__ import annotations

import random
from dataclasses import replace
from pathlib import Path

import numpy as np

from llara_data.config import RunConfig
from llara_data.episode import VIEWS, Episode
from llara_data.sim import rendering
from llara_data.sim.cameras import CAMERAS
from llara_data.sim.prompt_assets import Studio
from llara_data.sim.workspace import TABLE_CENTRE
from llara_data.sim.world import World
from llara_data.stages.waves import SHARD_SIZE, Collection, Tried
from llara_data.warehouse.layout import Warehouse
from tests.conftest import annotate_files


def _reference(world: World, view: str) -> tuple[np.ndarray, np.ndarray]:
    """A frame composed the plain way: every pixel decided over the whole image."""
    back = rendering.backdrop(view, world.backdrop)
    drawn, bodies = rendering._raw(world.client, CAMERAS[view])
    segmentation = world._segmentation
    rgb = np.where((bodies >= 0)[..., None], drawn, back.rgb)
    ids = np.vectorize(lambda b: segmentation.get(int(b), -1))(bodies)
    return rgb, np.where(ids >= 0, ids, back.segm).astype(np.uint8)


def test_a_frame_is_composed_as_over_the_whole_image_and_rendered_again_only_after_a_change() -> None:
    with World() as world:
        first = world.add_object("heart", "tiger", (0.45, -0.2), yaw=0.3)
        world.add_object("bowl", "red", (0.6, 0.25))
        frames = {view: world.render(view) for view in VIEWS}
        for view in VIEWS:
            rgb, segm = _reference(world, view)
            assert np.array_equal(frames[view].rgb, rgb) and np.array_equal(frames[view].segm, segm)
            again = world.render(view)  # nothing moved: the last frame, as a copy of its own
            assert np.array_equal(again.rgb, frames[view].rgb) and np.array_equal(again.segm, frames[view].segm)
            again.rgb[:] = 0
            assert np.array_equal(world.render(view).rgb, frames[view].rgb)
        (x, y, z), turn = world.pose(first)
        world.set_pose(first, (x + 0.1, y, z), turn)
        moved = world.render("top")
        assert not np.array_equal(moved.segm, frames["top"].segm)
        assert np.array_equal(moved.segm, _reference(world, "top")[1])
        world.remove_object(first)  # a removal re-renders too, even of the same poses
        assert not (world.render("top").segm == first).any()


def test_an_object_alone_is_the_image_of_it_rendered_alone() -> None:
    with Studio() as studio:
        for shape, texture, oid in (("letter R", "polka dot", 7), ("block", "red", 5), ("ring", "tiger", 9)):
            for _ in range(2):  # the second time from the process's cache
                views = studio.object_alone(shape, texture, oid)
                with World(with_table=False) as world:
                    world.add_object(shape, texture, TABLE_CENTRE, object_id=oid)
                    for view in VIEWS:
                        direct = world.render(view)
                        assert np.array_equal(views[view].rgb, direct.rgb)
                        assert np.array_equal(views[view].segm, direct.segm)


def test_settled_shards_are_the_final_ones_whatever_order_attempts_arrive_in() -> None:
    rng = random.Random(17)
    for trial in range(40):
        n, start = rng.randint(1, 90), rng.choice([0, 5, SHARD_SIZE - 1])
        config = RunConfig(tasks=("t",), episodes_per_task=n, seed=start)
        solved = {s: rng.random() < 0.8 for s in range(start, start + 4 * n + 16)}
        collection, settled = Collection.start(config), {}
        while wave := collection.next_wave():
            arrivals = [Tried("t", seed, f"{seed}.mcap", solved[seed], True) for shard in wave for seed in shard.seeds]
            rng.shuffle(arrivals)
            step = rng.randint(1, 70)
            for i in range(0, len(arrivals), step):
                collection.add(arrivals[i : i + step])
                for shard, paths in collection.settled("t"):
                    assert settled.setdefault(shard, paths) == paths
        final = dict(collection.shards())
        assert set(settled) == set(final), trial
        assert all(final[shard] == paths for shard, paths in settled.items())


def test_each_shard_is_annotated_before_the_next_one_is_collected(harness, tmp_path) -> None:
    """One worker: shards are handed out one at a time, so a shard's annotation, submitted
    once its seeds are settled, runs before the next shard's simulation, not after the wave."""
    from llara_data_flows.pipeline import run_pipeline

    warehouse = tmp_path / "wh"
    tasks = ("visual_manipulation", "rotate", "rearrange")
    run_pipeline(RunConfig(tasks=tasks, episodes_per_task=1, datasets=(), audit_episodes=0, warehouse=str(warehouse), workers=1))
    recorded = {task: min(p.stat().st_mtime_ns for p in (warehouse / "mcap" / task).glob("*.mcap")) for task in tasks}
    annotated = {task: min(p.stat().st_mtime_ns for p in (warehouse / "boxes").glob(f"part-{task}-*.parquet")) for task in tasks}
    order = sorted(tasks, key=recorded.get)
    assert all(annotated[done] < recorded[later] for done, later in zip(order, order[1:], strict=False))


def test_a_shard_that_grows_in_a_later_wave_is_annotated_again_from_its_files(harness, tmp_path, monkeypatch) -> None:
    """rotate's seed 1 fails, so a second wave adds seed 3 to the shard the first wave
    annotated early: that annotation is discarded and the shard is read back whole, giving
    the rows the annotate stage gives over the same files (and no row of the discarded one)."""
    from llara_data.ids import episode_id
    from llara_data.stages import collect as collect_stage
    from llara_data.stages.annotate import TABLES
    from llara_data.warehouse.parquet import read_table
    from llara_data_flows.pipeline import run_pipeline

    simulate = collect_stage.simulate_episode

    def seed_1_of_rotate_fails(task: str, seed: int, partition: str) -> Episode:
        episode = simulate(task, seed, partition)
        return replace(episode, success=False) if (task, seed) == ("rotate", 1) else episode

    monkeypatch.setattr(collect_stage, "simulate_episode", seed_1_of_rotate_fails)
    warehouse, again = tmp_path / "wh", tmp_path / "again"
    tasks = ("rotate", "visual_manipulation")
    config = RunConfig(tasks=tasks, episodes_per_task=3, datasets=(), audit_episodes=0, warehouse=str(warehouse), workers=1)
    summary = run_pipeline(config)
    assert (summary.episodes, summary.simulated, summary.annotated) == (7, 7, 2)
    episodes = read_table(Warehouse.at(warehouse), "episodes").to_pylist()
    assert sorted((e["task"], e["seed"], e["success"]) for e in episodes) == [
        *(("rotate", seed, seed != 1) for seed in range(4)),
        *(("visual_manipulation", seed, True) for seed in range(3)),
    ]
    for task in tasks:
        paths = sorted(str(p) for p in (warehouse / "mcap" / task).glob("*.mcap"))
        annotate_files(paths, Warehouse.at(again), f"{task}-L1-000000", summary.run_id)

    def rows(root: Path, table: str) -> list[dict]:
        kept = [{k: v for k, v in r.items() if k != "mcap_path"} for r in read_table(Warehouse.at(root), table).to_pylist()]
        return sorted(kept, key=repr)

    for table in TABLES:
        assert rows(warehouse, table) == rows(again, table), table

    # Again with seed 3's file gone: only the second wave simulates, and its early annotation
    # (seed 3 alone) is discarded, since the shard's files are as committed and its
    # annotation is kept; left in the attempt, it would have replaced the whole shard's rows.
    Path(Warehouse.at(warehouse).mcap_path("rotate", episode_id("sim", "rotate", "L1", 3))).unlink()
    rerun = run_pipeline(config)
    assert (rerun.simulated, rerun.annotated, rerun.skipped) == (1, 0, 2)
    for table in TABLES:
        assert rows(warehouse, table) == rows(again, table), table
