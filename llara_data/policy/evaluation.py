"""An evaluation run: its configuration, its units of work (one per task and partition),
and the commit of its results.

`evaluate` is the whole run in one process (notebooks, benchmarks); the Prefect flow
(`flows/evaluate.py`) runs the same units as tasks on a worker pool and calls `finish`.
Results become visible together: both tables are written as one attempt and committed by
one manifest rename (`warehouse.manifest`), so an interrupted evaluation leaves nothing.
Each run gets its own `run_id` and its own files: evaluations accumulate, and one policy
can be compared with another episode by episode (the same `episode_id` in both).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path
from typing import Any

from llara_data.config import CORES, DEFAULT_WAREHOUSE, ConfigError
from llara_data.episode import PARTITIONS
from llara_data.ids import stable_id
from llara_data.policy.interface import Detector, Policy
from llara_data.policy.loop import EVAL_SEED_OFFSET, EpisodeResult, LoopOptions, eval_seeds, run_episode
from llara_data.policy.plugins import PolicySpec, load_detector
from llara_data.policy.prompting import Dialect, action_prompts, dialect
from llara_data.policy.results import SuccessTable, episode_row, write_recording
from llara_data.tasks import TASKS
from llara_data.text.templates import TemplateError, Templates
from llara_data.version import code_version
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import writer_lock
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.views import publish_views

EVAL_TABLES = ("eval_runs", "eval_episodes")
ALL = "all"


@dataclass(frozen=True)
class EvalConfig:
    """Everything `llara-data eval` needs; `validate` expands "all" and checks it."""

    policy: PolicySpec = field(default_factory=lambda: PolicySpec("oracle-text"))
    tasks: tuple[str, ...] = (ALL,)
    partitions: tuple[str, ...] = ("L1", "L2", "L3")
    episodes: int = 20  # per task and partition, as the paper's 20 seeds
    seed: int = 0  # simulator seeds are EVAL_SEED_OFFSET + seed + i
    dataset: str = "inbc"
    describe: str | None = None  # "names" or "boxes"; None: the dataset's own
    detector: str | None = None  # module:attr describing reference images instead of the oracle
    drop_prob: float = 0.0
    random_on_parse_failure: bool = False
    action_prompt: str | None = None  # None, "random" or a pool index
    templates_dir: str | None = None
    box_convention: str = "llara"
    warehouse: str = DEFAULT_WAREHOUSE
    out: str | None = None  # the .rrd; default <warehouse>/audit/eval-<run_id>.rrd
    record: int = 3  # episodes per task and partition in the recording
    workers: int = CORES

    def units(self) -> list[tuple[str, str]]:
        """(task, partition) pairs to run: every task at every asked partition it exists in."""
        return [(t, p) for t in self.tasks for p in self.partitions if p in TASKS[t].levels]

    def templates(self) -> Templates:
        """The pools the training data was made with (the user's, else the shipped ones)."""
        return Templates(Path(self.templates_dir) if self.templates_dir else None)

    def dialect(self) -> Dialect:
        """How the policy is asked and its answers read."""
        return dialect(self.dataset, self.describe, self.templates())

    def options(self, record: bool) -> LoopOptions:
        """The loop's options for one episode."""
        return LoopOptions(self.drop_prob, self.random_on_parse_failure, self.action_prompt, self.box_convention, record)

    def describe_name(self) -> str:
        """How reference images are written: names, oracle-boxes or the detector's name."""
        if self.dialect().describe == "names":
            return "names"
        return self.detector or "oracle-boxes"

    def to_json(self) -> str:
        """The configuration as `eval_runs.config_json` records it (the policy without its key)."""
        settings = asdict(self) | {"policy": self.policy.settings(), "seed_offset": EVAL_SEED_OFFSET}
        return json.dumps(settings, sort_keys=True, default=list)


def validate(config: EvalConfig, check_policy: bool = True) -> EvalConfig:
    """The configuration with "all" expanded, checked (the policy is built once, unless
    `check_policy` is False); ConfigError says what to fix."""
    named = ALL not in config.tasks
    tasks = config.tasks if named else tuple(sorted(TASKS))
    partitions = tuple(dict.fromkeys(PARTITIONS if ALL in config.partitions else config.partitions))
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        raise ConfigError(f"unknown task(s) {', '.join(unknown)}; known: {', '.join(sorted(TASKS))}")
    if not tasks:
        raise ConfigError("no task to evaluate")
    bad = [p for p in partitions if p not in PARTITIONS]
    if bad or not partitions:
        raise ConfigError(f"unknown partition(s) {', '.join(bad) or '(none)'}; known: {', '.join(PARTITIONS)}, all")
    for t in tasks if named else ():
        if not any(p in TASKS[t].levels for p in partitions):
            raise ConfigError(f"task {t} exists in {', '.join(TASKS[t].levels)}, not in {', '.join(partitions)}")
    config = replace(config, tasks=tasks, partitions=partitions)
    if not config.units():
        raise ConfigError(f"no task exists in {', '.join(partitions)}")
    config = replace(config, tasks=tuple(dict.fromkeys(t for t, _ in config.units())))
    if config.episodes < 1:
        raise ConfigError(f"--episodes must be 1 or more, got {config.episodes}")
    if config.seed < 0:
        raise ConfigError(f"--seed must be 0 or more, got {config.seed}")
    if not 0.0 <= config.drop_prob <= 1.0:
        raise ConfigError(f"--drop-prob must be between 0 and 1, got {config.drop_prob}")
    if config.workers < 1:
        raise ConfigError(f"--workers must be 1 or more, got {config.workers}")
    if config.record < 0:
        raise ConfigError(f"--record must be 0 or more, got {config.record}")
    if config.templates_dir is not None and not Path(config.templates_dir).is_dir():
        raise ConfigError(f"--templates {config.templates_dir} is not a directory")
    if config.out is not None and Path(config.out).suffix != ".rrd":
        raise ConfigError(f"--out must name an .rrd file, got {config.out}")
    try:
        describe = config.dialect().describe
        if config.action_prompt is not None:
            _check_action_prompt(config)
        if config.detector is not None:
            if describe != "boxes":
                raise ConfigError(f"a detector describes reference images by boxes; {config.dataset} names them")
            load_detector(config.detector)
        if check_policy:
            config.policy.build()
    except (ValueError, TemplateError) as exc:  # ConfigError is one too
        raise ConfigError(str(exc)) from None
    return replace(config, describe=describe)


def _check_action_prompt(config: EvalConfig) -> None:
    if config.dataset not in ("inbc", "dinbc"):
        raise ConfigError(f"{config.dataset} queries have no instruction to add an action prompt to")
    pool = action_prompts(config.templates())
    if config.action_prompt != "random" and not (config.action_prompt.isdigit() and int(config.action_prompt) < len(pool)):
        raise ConfigError(f"--action-prompt takes random or an index 0..{len(pool) - 1}, got {config.action_prompt!r}")


@lru_cache(maxsize=4)
def _built(spec: PolicySpec) -> Policy:
    """One policy per spec and process: a model is loaded once, not once per unit."""
    return spec.build()


@lru_cache(maxsize=4)
def _detector(spec: str) -> Detector:
    """One detector per spec and process, as for policies."""
    return load_detector(spec)


def run_unit(config: EvalConfig, task: str, partition: str, policy: Policy | None = None) -> list[EpisodeResult]:
    """Every episode of one task and partition, in seed order; the first `record` of them
    keep their rollout for the recording."""
    policy = policy or _built(config.policy)
    detector = _detector(config.detector) if config.detector else None
    talk, templates = config.dialect(), config.templates()
    return [
        run_episode(policy, talk, task, partition, seed, config.options(i < config.record), detector, templates)
        for i, seed in enumerate(eval_seeds(config.seed, config.episodes))
    ]


@dataclass(frozen=True)
class EvalReport:
    """What an evaluation committed: enough for the CLI's output and the Prefect artifact."""

    run_id: str
    warehouse: str
    table: SuccessTable
    episodes: int
    solved: int
    unparsed_steps: int
    recording: str | None

    def markdown(self) -> str:
        """The success table and where everything went."""
        lines = [f"# llara-data eval `{self.run_id}`", "", self.table.markdown(), ""]
        lines.append(f"{self.solved}/{self.episodes} episodes solved; {self.unparsed_steps} unparsed answers.")
        lines.append(f"Rows: `eval_runs`, `eval_episodes` (run_id `{self.run_id}`) in `{self.warehouse}`.")
        if self.recording:
            lines.append(f"Recording: `{self.recording}` (open it: `rerun {self.recording}`).")
        return "\n".join(lines)


def run_row(
    config: EvalConfig,
    run_id: str,
    started: datetime,
    table: SuccessTable,
    results: Sequence[EpisodeResult],
    recording: str | None,
) -> dict[str, Any]:
    """The `eval_runs` row."""
    settings = config.policy.settings()
    return {
        "run_id": run_id,
        "started_at": started,
        "finished_at": datetime.now(UTC),
        "policy": config.policy.name,
        "model": settings.get("model"),
        "dataset": config.dataset,
        "described_by": config.describe_name(),
        "tasks": list(config.tasks),
        "partitions": list(config.partitions),
        "episodes": config.episodes,
        "seed": config.seed,
        "drop_prob": config.drop_prob,
        "random_on_parse_failure": config.random_on_parse_failure,
        "action_prompt": config.action_prompt,
        "n_episodes": len(results),
        "n_success": sum(r.success for r in results),
        "results_json": json.dumps(table.to_dict(), sort_keys=True),
        "recording": str(recording) if recording else None,
        "config_json": config.to_json(),
        "code_version": code_version(),
    }


def finish(config: EvalConfig, results: Sequence[EpisodeResult], started: datetime) -> EvalReport:
    """Write the recording, then commit both tables at once and republish the views. The
    caller holds the warehouse's writer lock."""
    warehouse = Warehouse.at(config.warehouse)
    run_id = stable_id("eval", config.to_json(), started.isoformat())
    table = SuccessTable.of(results, config.partitions)
    out = config.out or warehouse.audit_path(f"eval-{run_id}")
    recording = write_recording(results, out, run_id)
    attempt = Attempt.new(warehouse)
    write_rows(attempt, "eval_runs", [run_row(config, run_id, started, table, results, recording)], run_id)
    write_rows(attempt, "eval_episodes", [episode_row(run_id, r) for r in results], run_id)
    attempt.commit(EVAL_TABLES)
    publish_views(warehouse)
    return EvalReport(
        run_id,
        warehouse.root,
        table,
        len(results),
        sum(r.success for r in results),
        sum(r.count("unparsed") for r in results),
        recording,
    )


def evaluate(config: EvalConfig, policy: Policy | None = None, progress: Callable[[str], None] | None = None) -> EvalReport:
    """The whole evaluation in this process: validate, run every unit, commit. `policy`
    replaces the configured one (an object of your own, e.g. a model already loaded)."""
    if policy is not None:
        config = replace(config, policy=PolicySpec(f"{type(policy).__module__}:{type(policy).__qualname__}"))
    config = validate(config, check_policy=policy is None)
    started = datetime.now(UTC)
    with writer_lock(Warehouse.at(config.warehouse)):
        results: list[EpisodeResult] = []
        for task, partition in config.units():
            unit = run_unit(config, task, partition, policy)
            results += unit
            if progress:
                progress(unit_line(task, partition, unit))
        return finish(config, results, started)


def unit_line(task: str, partition: str, unit: Sequence[EpisodeResult]) -> str:
    """A progress line for one finished unit."""
    return f"  eval      {task} {partition}: {sum(r.success for r in unit)}/{len(unit)} solved"
