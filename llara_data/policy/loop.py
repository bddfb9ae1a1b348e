"""The closed loop: a policy as the acting step of the task layer's episode loop
(`tasks.episode_loop`, which collection runs with the oracle): ask the policy at each step
and act on its first action, until success, failure or the task's step limit.

At each step the query is the dataset's training query for the live state (`datasets.bc`
`PolicyState`, built here from the world as the tables would hold it): the current front
image, the prompt with its reference images named or boxed, and the history of the actions
sent so far. The answer's first action is mapped back to the table frame and executed. An
answer that does not parse is a failed step, kept verbatim (with `random_on_parse_failure`
a random action is executed instead, as the reference evaluation did). With `drop_prob` an
action is ignored with that probability (the paper's failed-grasp robustness test): the
robot does not know, so it stays in the history, and the step counts.

Every draw is seeded by (task, partition, seed) alone: the same episode evaluates the same
in any worker and any order. Evaluation seeds are offset by `EVAL_SEED_OFFSET` so that they
never meet the seeds training data is simulated from (0, 1, 2, ... by default).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from llara_data.annotate.rows import action_row
from llara_data.datasets.bc import PolicyState
from llara_data.episode import Action, Episode
from llara_data.ids import episode_id, stable_seed
from llara_data.policy.actions import Row, random_action
from llara_data.policy.interface import Detector, OracleHook, OracleStep, Policy, PolicyError, Query
from llara_data.policy.oracle import detected_boxes, oracle_boxes
from llara_data.policy.prompting import PRIMITIVES, Dialect, action_prompts
from llara_data.tasks import TaskState
from llara_data.tasks.episode_loop import Actor, Rollout, Turn, roll_out
from llara_data.text.parse import ParseError
from llara_data.text.templates import Templates

EVAL_SEED_OFFSET = 1_000_000_000  # evaluation seed = offset + --seed + episode index

EXECUTED, DROPPED, UNPARSED, RANDOM = "executed", "dropped", "unparsed", "random"


def eval_seeds(seed: int, episodes: int) -> list[int]:
    """The simulator seeds of an evaluation's episodes (the same for every task and partition)."""
    return [EVAL_SEED_OFFSET + seed + i for i in range(episodes)]


@dataclass(frozen=True)
class LoopOptions:
    """How each episode is run, beyond the policy and the query dialect."""

    drop_prob: float = 0.0
    random_on_parse_failure: bool = False
    action_prompt: str | None = None  # None, "random" (seeded draw per step) or a pool index
    box_convention: str = "llara"
    record: bool = False  # keep every observation for the recording


@dataclass(frozen=True)
class StepRecord:
    """One query, the policy's answer verbatim, and what became of it."""

    step: int
    query: str
    answer: str
    outcome: str  # executed, dropped (sent, ignored), unparsed (nothing sent) or random (sent instead)
    error: str | None  # why the answer did not parse (also on a random action that was dropped)
    action: Row | None  # what was sent (actions-table form), None when nothing was
    action_prompt_id: int | None
    seconds: float  # the policy's time to answer


@dataclass
class EpisodeResult:
    """One evaluated episode. `episode` holds the rollout when it was recorded: one
    observation per step (what the policy saw) plus the last, and the actions sent."""

    task: str
    partition: str
    seed: int
    episode_id: str
    success: bool
    failure: str | None
    max_steps: int
    trace: list[StepRecord] = field(default_factory=list)
    seconds: float = 0.0
    episode: Episode | None = None

    def count(self, outcome: str) -> int:
        """Steps with this outcome."""
        return sum(s.outcome == outcome for s in self.trace)


def object_rows(state: TaskState) -> dict[int, Row]:
    """The episode's objects as `objects`-table rows, by id."""
    return {
        o.object_id: {"object_id": o.object_id, "name": o.name, "shape": o.shape, "texture": o.texture, "role": o.role}
        for o in state.objects
    }


def _oracle_hook(run: Rollout, names: dict[int, str]) -> OracleHook:
    def hook() -> OracleStep | None:
        action = run.runner.oracle(run.world, run.state)
        if action is None:
            return None
        touched, _ = run.world.first_hit_below(action.pose0_position[0], action.pose0_position[1])
        return OracleStep(action, names.get(touched))

    return hook


def _action_prompt(choice: str | None, pool: tuple[str, ...], *key: object) -> tuple[int | None, str | None]:
    """(index, sentence) of the pool: fixed, or drawn from the episode and step (`key`)."""
    if choice is None:
        return None, None
    index = stable_seed("action-prompt", *key) % len(pool) if choice == "random" else int(choice)
    return index, pool[index]


def _read(
    dialect: Dialect, answer: str, k: int, end_effector: str, options: LoopOptions, noise: np.random.Generator
) -> tuple[Action | None, str, str | None]:
    """(action to send, outcome, parse error) for one answer."""
    try:
        return dialect.parse(answer, k, end_effector), EXECUTED, None
    except ParseError as exc:
        if options.random_on_parse_failure:
            return random_action(k, PRIMITIVES[end_effector], noise), RANDOM, str(exc)
        return None, UNPARSED, str(exc)


@dataclass(frozen=True)
class _Asked:
    """One step's query and answer, and what became of the answer, before the loop has
    carried the action out."""

    query: str
    answer: str
    outcome: str
    error: str | None
    action_prompt_id: int | None
    seconds: float


def run_episode(
    policy: Policy,
    dialect: Dialect,
    task: str,
    partition: str,
    seed: int,
    options: LoopOptions = LoopOptions(),
    detector: Detector | None = None,
    templates: Templates | None = None,
) -> EpisodeResult:
    """Evaluate `policy` on one episode of `task` (simulator seed `seed`, not offset here).

    Raises ValueError for a task or partition that does not exist, PolicyError when the
    policy cannot answer at all.
    """
    start = time.perf_counter()
    pool = action_prompts(templates) if options.action_prompt is not None else ()
    noise = np.random.default_rng(stable_seed("eval", task, partition, seed))  # drops and random actions
    eid = episode_id("sim", task, partition, seed)
    asked: list[_Asked] = []

    def ask(run: Rollout) -> Actor:
        objects = object_rows(run.state)
        names = {oid: row["name"] for oid, row in objects.items()}
        references = {}
        if dialect.describe == "boxes" and detector:
            references = detected_boxes(detector, run.assets)
        elif dialect.describe == "boxes":
            references = oracle_boxes(run.assets, names, options.box_convention)
        asset_rows = {n: {"name": n, "kind": a.kind, "object_ids": sorted(a.object_ids)} for n, a in run.assets.items()}
        hook = _oracle_hook(run, names) if getattr(policy, "uses_oracle", False) else None

        def act(k: int) -> Turn:
            history = [action_row(a) for a in run.actions]
            policy_state = PolicyState(run.prompt, objects, asset_rows, references, history)
            prompt_id, prompt_text = _action_prompt(options.action_prompt, pool, task, partition, seed, k)
            text = dialect.query(policy_state, prompt_text)
            image = run.observations[-1].views["front"].rgb
            query = Query(text, image, dialect.dataset, task, partition, seed, k, hook)
            before = time.perf_counter()
            answer = policy.answer(query)
            seconds = time.perf_counter() - before
            if not isinstance(answer, str):
                raise PolicyError(f"the policy answered {type(answer).__name__}, not text")
            action, outcome, error = _read(dialect, answer, k, run.runner.end_effector, options, noise)
            if action is not None and noise.random() < options.drop_prob:
                outcome = DROPPED
            asked.append(_Asked(text, answer, outcome, error, prompt_id, seconds))
            return Turn(action, carried_out=outcome != DROPPED)

        return act

    run = roll_out(task, partition, seed, ask)
    trace = [
        StepRecord(k, a.query, a.answer, a.outcome, a.error, sent and action_row(sent), a.action_prompt_id, a.seconds)
        for k, (a, sent) in enumerate(zip(asked, run.sent, strict=True))
    ]
    result = EpisodeResult(task, partition, seed, eid, run.success, run.failure, run.runner.max_steps, trace)
    if options.record:
        result.episode = run.episode()
    result.seconds = time.perf_counter() - start
    return result
