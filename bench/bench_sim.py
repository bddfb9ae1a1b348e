"""Issue 3 benchmark: simulator episodes per second, and the share of time spent rendering.

An episode here is what the issue fixes: a fresh world reset with a base and three
textured dragged objects, both views rendered, then three suction pick-and-place steps
(each with a turn) with both views rendered after each. The oracle's own episode
(`simulate_episode("visual_manipulation", ...)`: prompt images, pick-point rendering,
one step) is timed too. Rendering is the time inside `rendering.render` (TinyRenderer
and the backdrop composite); everything else counts as outside it. What a process does
once (meshes, texture files, backdrops) is done before timing and reported apart.
Wall-clock and CPU time are both given: on a shared machine the CPU time is steadier.
Worlds reuse pooled pybullet clients; a longer run reports peak memory before and after
it, which stays flat only if reusing a client leaks nothing that adds up.

    python -m bench.bench_sim [--episodes 40] [--long-run 640] [--out FILE]

VIMA-Bench takes about 1-3 s an episode on the same two cores; the anchor is 1 s.
"""

from __future__ import annotations

import argparse
import resource
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bench.common import write_result
from llara_data.sim import rendering, world
from llara_data.sim.poses import IDENTITY, yaw_quaternion
from llara_data.sim.primitives import pick_place
from llara_data.sim.shapes import DRAGGED, SHAPES, shapes_of_kind
from llara_data.sim.textures import BASE_TRAIN, DRAGGED_TRAIN, TEXTURES, texture_file
from llara_data.tasks.episode_loop import simulate_episode

VIMA_SECONDS_PER_EPISODE = 1.0  # the anchor: VIMA-Bench's fastest episodes on these cores
TARGET_SPEEDUP = 20.0
TARGET_OUTSIDE_OVER_RENDER = 0.5


class RenderClock:
    """Wraps `rendering.render` to add up the time spent in it."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._render = rendering.render

    def __enter__(self) -> RenderClock:
        def timed(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202 - a transparent wrapper
            start = time.perf_counter()
            try:
                return self._render(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        rendering.render = timed
        return self

    def __exit__(self, *exc: object) -> None:
        rendering.render = self._render


def _pick(rng: np.random.Generator, options: tuple[str, ...] | list[str]) -> str:
    return options[int(rng.integers(len(options)))]


def pick_and_place_episode(seed: int) -> None:
    """Reset, observe, and three pick-and-place steps each followed by an observation."""
    rng = np.random.default_rng(seed)
    dragged = [s for s in shapes_of_kind(DRAGGED) if s != "small block"]
    with world.World() as w:
        w.add_object("bowl", _pick(rng, BASE_TRAIN), (0.5, -0.3))
        ids = [
            w.add_object(_pick(rng, dragged), _pick(rng, DRAGGED_TRAIN), (x, y), float(rng.uniform(0, 2 * np.pi)))
            for x, y in ((0.35, 0.05), (0.5, 0.3), (0.65, 0.05))
        ]
        w.step_until_settled()
        w.observe()
        for step, oid in enumerate(ids):
            (x, y, _), _ = w.pose(oid)
            top = float(w.aabb(oid)[1][2])
            target = (0.5, -0.3) if step == 0 else (float(rng.uniform(0.35, 0.65)), float(rng.uniform(-0.1, 0.4)))
            turn = yaw_quaternion(float(rng.uniform(-np.pi, np.pi)))
            pick_place(w, (x, y, top), IDENTITY, (*target, 0.0), turn)
            w.observe()


def warm_up() -> float:
    """Make what a process makes once (shape meshes, texture files, backdrops); seconds taken."""
    start = time.perf_counter()
    for name in SHAPES:
        world._mesh_arguments(name)
    for name, texture in TEXTURES.items():
        if texture.draw is not None:
            texture_file(name)
    pick_and_place_episode(10_000)
    simulate_episode("visual_manipulation", 10_000)
    return time.perf_counter() - start


def measure(run: Callable[[int], object], episodes: int) -> dict[str, float]:
    with RenderClock() as clock:
        start, cpu = time.perf_counter(), time.process_time()
        for seed in range(episodes):
            run(seed)
        total, cpu = time.perf_counter() - start, time.process_time() - cpu
    ms = 1000 * total / episodes
    render_ms = 1000 * clock.seconds / episodes
    outside_ms = ms - render_ms
    per_second = 1000 / ms
    return {
        "ms_per_episode": round(ms, 2),
        "cpu_ms_per_episode": round(1000 * cpu / episodes, 2),
        "render_ms_per_episode": round(render_ms, 2),
        "outside_render_ms_per_episode": round(outside_ms, 2),
        "render_share": round(render_ms / ms, 3),
        "outside_over_render": round(outside_ms / render_ms, 3),
        "episodes_per_second": round(per_second, 1),
        "speedup_vs_vima_anchor": round(per_second * VIMA_SECONDS_PER_EPISODE, 1),
    }


def peak_memory_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def long_run(episodes: int) -> dict[str, float]:
    """Peak memory before and after many episodes in one process (pooled clients reused)."""
    before = peak_memory_mb()
    for seed in range(episodes):
        pick_and_place_episode(20_000 + seed)
    return {"episodes": episodes, "peak_mb_before": round(before, 1), "peak_mb_after": round(peak_memory_mb(), 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--long-run", type=int, default=640)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    warm = warm_up()
    issue = measure(pick_and_place_episode, args.episodes)
    oracle = measure(lambda seed: simulate_episode("visual_manipulation", seed), args.episodes)
    result = {
        "episodes": args.episodes,
        "vima_anchor_seconds_per_episode": VIMA_SECONDS_PER_EPISODE,
        "warm_up_seconds": round(warm, 2),
        "reset_plus_3_pick_place": issue,
        "visual_manipulation_oracle": oracle,
        "memory": long_run(args.long_run),
        "targets": {
            "speedup_at_least": TARGET_SPEEDUP,
            "outside_over_render_at_most": TARGET_OUTSIDE_OVER_RENDER,
            "speedup_met": issue["speedup_vs_vima_anchor"] >= TARGET_SPEEDUP,
            "outside_over_render_met": issue["outside_over_render"] <= TARGET_OUTSIDE_OVER_RENDER,
        },
    }
    write_result("sim", result, args.out)


if __name__ == "__main__":
    main()
