"""The concept tasks: novel_adj, novel_noun, novel_adj_and_noun, twist, same_texture and
same_shape. Their oracles solve them, also when every action goes through LLaRA text; the
scenes and prompts mean what the prompt says; success and failure judge poses as VIMA does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from llara_data.datasets.bc import PolicyState, name_reference, task_text
from llara_data.episode import Episode
from llara_data.policy.text_action import solved_through_text
from llara_data.sim.poses import quaternion_yaw, yaw_quaternion
from llara_data.sim.shapes import BASE, DRAGGED, get_shape, height_variant
from llara_data.sim.world import World
from llara_data.tasks import TASKS, TaskState, make_task
from llara_data.tasks.episode_loop import episode_rng, simulate_episode
from llara_data.tasks.novel_noun import ids_of

CONCEPT_TASKS = ("novel_adj", "novel_noun", "novel_adj_and_noun", "twist", "same_texture", "same_shape")
CASES = [(name, partition) for name in CONCEPT_TASKS for partition in TASKS[name].levels]
SEEDS = range(6)


def reset(name: str, world: World, seed: int = 0, partition: str = "L1") -> TaskState:
    partition = partition if partition in TASKS[name].levels else TASKS[name].levels[0]
    return make_task(name).reset(world, episode_rng(name, partition, seed), partition)


def look(state: TaskState, oid: int) -> tuple[str, str]:
    info = next(o for o in state.objects if o.object_id == oid)
    return info.shape, info.texture


def move(world: World, oid: int, xy: tuple[float, float], yaw: float | None = None) -> None:
    """Teleport an object (keeping its yaw unless given) and let it settle."""
    (_, _, z), orientation = world.pose(oid)
    world.set_pose(oid, (xy[0], xy[1], z + 0.05), orientation if yaw is None else yaw_quaternion(yaw))
    world.step_until_settled()


def centre(world: World, oid: int) -> tuple[float, float]:
    (x, y, _), _ = world.pose(oid)
    return x, y


# ----- registry and rollouts ----------------------------------------------------------------


def test_tasks_are_registered_at_their_levels() -> None:
    for name in CONCEPT_TASKS:
        assert name in TASKS
    for name in ("novel_adj_and_noun", "same_texture"):
        assert TASKS[name].levels == ("L4",)
    for name in ("novel_adj", "novel_noun", "twist", "same_shape"):
        assert TASKS[name].levels == ("L1", "L2", "L3")
    assert TASKS["twist"].max_steps == 4 and TASKS["same_shape"].max_steps == 4 and TASKS["novel_adj"].max_steps == 3


@pytest.mark.parametrize(("name", "partition"), CASES)
def test_oracle_solves_episodes_also_through_text(name: str, partition: str) -> None:
    oracle = sum(simulate_episode(name, seed, partition).success for seed in SEEDS)
    text = sum(solved_through_text(name, seed, partition) for seed in SEEDS)
    assert oracle >= 5 and text >= 5, (oracle, text)


@pytest.mark.parametrize("name", ["novel_adj", "twist"])
def test_episodes_are_reproducible(name: str) -> None:
    def digest(ep: Episode) -> tuple:
        images = [o.views[v].rgb.tobytes() for o in ep.observations for v in o.views]
        images += [a.views[v].rgb.tobytes() + a.views[v].segm.tobytes() for a in ep.prompt_assets.values() for v in a.views]
        return ep.prompt, [vars(o) for o in ep.objects], [vars(a) for a in ep.actions], images

    assert digest(simulate_episode(name, 3, "L2")) == digest(simulate_episode(name, 3, "L2"))


# ----- what the prompts and scenes mean ---------------------------------------------------------


def _relation(a: tuple[str, str], b: tuple[str, str]) -> tuple[str, bool]:
    """How look `a` differs from look `b`: ("height", a is the tall one) or ("colour", a is
    the dark one)."""
    if a[0] != b[0]:
        assert {a[0].split()[0], b[0].split()[0]} == {"tall", "short"} and a[0].split(maxsplit=1)[1] == b[0].split(maxsplit=1)[1]
        return "height", a[0].startswith("tall ")
    assert a[1].removeprefix("dark ") == b[1].removeprefix("dark ") and a[1] != b[1]
    return "colour", a[1].startswith("dark ")


@pytest.mark.parametrize("name", ["novel_adj", "novel_adj_and_noun"])
def test_adjective_picks_the_object_the_demonstrations_define(name: str) -> None:
    meanings = set()
    for seed in range(12):
        with World() as world:
            state = reset(name, world, seed)
            p = state.placeholders
            demos = {
                _relation(look(state, p[f"demo_blicker_obj_{i}"]), look(state, p[f"demo_less_blicker_obj_{i}"]))
                for i in (1, 2, 3)
            }
            assert len(demos) == 1
            (dragged,) = ids_of(state, DRAGGED)
            counterpart = ids_of(state, "distractor")[0]
            kind, more = _relation(look(state, dragged), look(state, counterpart))
            less = " less " in state.prompt
            assert demos == {(kind, more != less)}
            meanings.add((kind, more != less, less))
            # the {dragged_obj} image shows the shape, unscaled, in neutral grey: no hint
            neutral = look(state, p["dragged_obj"])
            assert neutral[1] == "granite" and neutral[0] in look(state, dragged)[0]
            assert p["dragged_obj"] not in world.objects and all(p[k] not in world.objects for k in p if k.startswith("demo"))
    assert len(meanings) >= 4  # heights and colours, "less" and not, all turn up


def test_noun_prompts_bind_words_to_images() -> None:
    with World() as world:
        state = reset("novel_noun", world, 1)
        words = state.prompt.split()
        dragged_noun = words[words.index("{dragged_obj_1}.") - 1]
        base_noun = words[words.index("{base_obj}.") - 1]
        assert state.prompt.endswith(f"Put a {dragged_noun} into a {base_noun}.") and dragged_noun != base_noun
        assert state.placeholders["dragged_obj_1"] == ids_of(state, DRAGGED)[0]
        (distractor,) = ids_of(state, "distractor")
        assert look(state, distractor)[0] not in {
            look(state, ids_of(state, DRAGGED)[0])[0],
            look(state, ids_of(state, BASE)[0])[0],
        }
    with World() as world:
        state = reset("novel_adj_and_noun", world, 2, "L4")
        assert "{dragged_obj}" in state.prompt and state.prompt.split()[-2] != "{dragged_obj}"
        assert len(ids_of(state, "distractor")) == 3  # the counterpart and two of other shapes


def test_same_profile_and_same_texture_scenes() -> None:
    for seed in range(5):
        with World() as world:
            state = reset("same_shape", world, seed, "L3")
            profile = get_shape(look(state, ids_of(state, BASE)[0])[0]).profile
            assert [get_shape(look(state, o)[0]).profile == profile for o in ids_of(state, DRAGGED)] == [True, True]
            assert [get_shape(look(state, o)[0]).profile != profile for o in ids_of(state, "distractor")] == [True]
        with World() as world:
            state = reset("same_texture", world, seed, "L4")
            texture = look(state, ids_of(state, BASE)[0])[1]
            assert [look(state, o)[1] for o in ids_of(state, DRAGGED)] == [texture, texture]
            assert look(state, ids_of(state, "distractor")[0])[1] != texture


def test_twist_examples_show_the_angle_and_the_targets_wear_the_texture() -> None:
    with World() as world:
        state = reset("twist", world, 4)
        for i in (1, 2, 3):
            ((oid, before),) = state.scenes[f"before_twist_{i}"].items()
            ((same, after),) = state.scenes[f"after_twist_{i}"].items()
            assert oid == same and oid not in world.objects and before[0] == after[0]
            turn = math.remainder(quaternion_yaw(after[1]) - quaternion_yaw(before[1]), 2 * math.pi)
            assert turn == pytest.approx(math.remainder(-math.radians(state.angle), 2 * math.pi), abs=1e-9)
        texture = state.prompt.split()[-2]
        assert all(look(state, o)[1] == texture for o in state.targets)
        assert all(look(state, o)[1] != texture for o in ids_of(state, "distractor"))
        assert 1 <= len(state.targets) <= 2 and len(ids_of(state, "distractor")) == 3 - len(state.targets)


@pytest.mark.parametrize("name", CONCEPT_TASKS)
def test_inbc_task_text_names_objects_and_scenes(name: str) -> None:
    ep = simulate_episode(name, 0, TASKS[name].levels[0])
    state = PolicyState(
        prompt=ep.prompt,
        objects={o.object_id: {"name": o.name} for o in ep.objects},
        prompt_assets={k: {"kind": a.kind, "object_ids": a.object_ids} for k, a in ep.prompt_assets.items()},
        reference_boxes={},
        history=[],
    )
    text = task_text(state, name_reference)
    assert "{" not in text and "}" not in text
    for placeholder, asset in ep.prompt_assets.items():
        assert asset.views["front"].segm.max() >= 5  # every image shows its object
        if asset.kind == "object":
            assert f"<p>{ep.object(asset.object_ids[0]).name}</p>" in text
        else:
            assert placeholder in text and "<p>" not in text
    if name.startswith("novel_adj"):
        assert "<p>granite " in text and " than <p>" in text


# ----- success and failure ------------------------------------------------------------------


@pytest.mark.parametrize("name", ["novel_noun", "novel_adj", "same_shape"])
def test_put_into_success_and_failure(name: str) -> None:
    task = make_task(name)
    with World() as world:
        state = reset(name, world, 5)
        base = ids_of(state, BASE)[0]
        targets = ids_of(state, DRAGGED)
        assert not task.success(world, state) and task.failure(world, state) is None
        bx, by = centre(world, base)
        move(world, targets[0], (bx + 0.13, by))  # beside the base: off target
        assert not task.success(world, state)
        for oid in targets:
            move(world, oid, (bx, by))
        assert task.success(world, state) and task.failure(world, state) is None
        distractor = ids_of(state, "distractor")[0]
        move(world, distractor, (bx + 0.03, by))
        assert "distractor" in task.failure(world, state)
        move(world, distractor, (0.3, 0.45))
        move(world, targets[0], (0.5, 0.9))
        assert "left the workspace" in task.failure(world, state)


def test_twist_success_needs_the_angle_modulo_symmetry_and_the_place() -> None:
    task = make_task("twist")
    with World() as world:
        state = reset("twist", world, 6)
        assert not task.success(world, state)
        for oid, (xy, yaw) in state.targets.items():
            move(world, oid, xy, yaw + math.radians(10))
        assert task.success(world, state)
        oid, (xy, yaw) = next(iter(state.targets.items()))
        move(world, oid, xy, yaw + 2 * math.pi - math.radians(12))  # a full turn counts for nothing
        assert task.success(world, state)
        move(world, oid, xy, yaw + math.radians(20))
        assert not task.success(world, state)
        move(world, oid, (xy[0] + 0.04, xy[1]), yaw)
        assert task.success(world, state)
        move(world, oid, (xy[0] + 0.07, xy[1]), yaw)
        assert not task.success(world, state)
        assert task.failure(world, state) is None
        move(world, ids_of(state, "distractor")[0], (xy[0] - 0.01, xy[1]))
        assert "onto a target" in task.failure(world, state)


def test_height_variants_are_dragged_shapes_stretched_upright() -> None:
    normal, tall, short = (
        get_shape(n) for n in ("letter A", height_variant("letter A", "tall"), height_variant("letter A", "short"))
    )
    assert tall.size[2] == pytest.approx(2.35 * normal.size[2]) and short.size[2] == pytest.approx(0.35 * normal.size[2])
    assert tall.size[:2] == normal.size[:2] and np.allclose(tall.footprint, normal.footprint)
    assert (tall.kind, tall.symmetry, tall.profile) == (normal.kind, normal.symmetry, normal.profile)
    with pytest.raises(ValueError):
        height_variant("bowl", "tall")
    with pytest.raises(ValueError):
        get_shape("tall nothing")
    with World() as world:
        oid = world.add_object(tall.name, "red", (0.5, 0.0), yaw=0.3)
        world.step_until_settled()
        assert world.pose(oid)[0][2] == pytest.approx(tall.size[2] / 2, abs=0.002)  # upright on the table
