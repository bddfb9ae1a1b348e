"""A run's configuration: defaults that give a small complete run, checked before any work.

`run_id` is derived from the fields that decide the rows (not the warehouse path, not the
number of workers), so the same configuration always produces the same rows and ids.
"""

from __future__ import annotations

import json
import os
import tomllib
import types
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import get_args, get_origin, get_type_hints

from llara_data.datasets import registry
from llara_data.datasets.subsets import SUBSETS
from llara_data.episode import PARTITIONS
from llara_data.ids import stable_id

# The default number of workers: the cores this process may run on (a container or
# `taskset` may allow fewer than the machine has).
CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
DEFAULT_WAREHOUSE = "warehouse/data"  # a local path or an fsspec URL (`llara_data.storage`)
MAX_WORKERS = 4 * CORES  # more worker processes only contend for the cores (and memory)
DEFAULT_TASKS = ("visual_manipulation",)
DEFAULT_DATASETS = registry.import_defaults("sim")  # the eleven of the paper
SHARD_SIZE = 64  # episodes per unit of work and per Parquet part file: fewer, larger files write faster
RUNNERS = ("local", "dask")
SOURCES = ("sim", "vima", "coco", "mcap", "warehouse")  # warehouse: redo stages over what it holds
WAREHOUSE_STAGES = ("annotate", "generate")  # stages that can be redone over a warehouse alone
IMPORT_SHARD_SIZE = 64  # imported episodes per unit of work
# Settings that change where or how fast a run goes, or what it audits, never its rows; and
# the code version, which the units' own keys follow (so a code change redoes only the
# units whose code changed, under the same run id).
HOW_NOT_WHAT = ("warehouse", "workers", "runner", "dask_address", "audit_episodes", "code_version")
# Settings added after run ids were first given out: they count only when set, so a
# configuration that leaves them unset keeps its run id (and its rows' run_id).
COUNT_WHEN_SET = ("subset",)


class ConfigError(ValueError):
    """A configuration a run cannot start from; the message tells the user what to fix."""


@dataclass(frozen=True)
class RunConfig:
    """Everything `llara-data run` needs."""

    source: str = "sim"  # "sim" simulates; "vima", "coco" and "mcap" import `inputs`; "warehouse" uses what it holds
    stage: str = "all"  # with source "warehouse": "annotate" or "generate", the one stage to redo
    inputs: tuple[str, ...] = ()  # import paths: VIMA folders or zips, or a COCO annotations file
    images: str | None = None  # the images folder of a COCO import
    tasks: tuple[str, ...] = DEFAULT_TASKS
    episodes_per_task: int = 4
    seed: int = 0
    partition: str = "L1"
    datasets: tuple[str, ...] = DEFAULT_DATASETS
    subset: str | None = None  # generate from a VIMA-0.8k/8k/80k-style subset of the episodes: "0.8k", "8k" or "80k"
    audit_episodes: int = 3
    box_convention: str = "llara"
    templates_dir: str | None = None
    warehouse: str = DEFAULT_WAREHOUSE
    workers: int = CORES
    runner: str = "local"  # "local" (worker processes, one per worker; threads alone for 1) or "dask"
    dask_address: str | None = None  # a running Dask scheduler, e.g. tcp://10.0.0.5:8786
    code_version: str = field(default="", compare=False)

    @property
    def run_id(self) -> str:
        """Content id of the fields that decide the rows (not where, how fast, or what is audited)."""
        decisive = {k: v for k, v in asdict(self).items() if k not in HOW_NOT_WHAT and not (k in COUNT_WHEN_SET and v is None)}
        decisive["datasets"] = registry.run_id_datasets(self.source, self.datasets)  # a new default dataset changes no id
        return stable_id("run", json.dumps(decisive, sort_keys=True, default=list))

    def to_json(self) -> str:
        """The configuration as recorded in `runs.config_json`."""
        return json.dumps(asdict(self), sort_keys=True, default=list)


def load_file(path: Path) -> dict[str, object]:
    """Settings from a TOML or JSON file, keyed like `RunConfig`'s fields."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc.strerror}") from None
    try:
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"config file {path} is not valid {path.suffix.lstrip('.') or 'TOML'}: {exc}") from None
    known = {f.name for f in fields(RunConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"config file {path}: unknown setting(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return data


def _is_a(value: object, hint: object) -> bool:
    """Whether a setting's value has its field's declared type (the few kinds RunConfig uses)."""
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)  # TOML `seed = true` is no seed
    if hint is type(None):
        return value is None
    if get_origin(hint) is tuple:
        return isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
    if isinstance(hint, types.UnionType):
        return any(_is_a(value, option) for option in get_args(hint))
    return isinstance(value, hint)  # type: ignore[arg-type]


def _kind(hint: object) -> str:
    """A field's type as an error message says it."""
    if isinstance(hint, types.UnionType):
        return " or ".join(_kind(option) for option in get_args(hint) if option is not type(None)) + " (or unset)"
    return {int: "an integer", str: "a string"}.get(hint, "a list of strings")  # type: ignore[call-overload]


_FLAGS = {"templates_dir": "templates", "audit_episodes": "audit", "dask_address": "address"}  # as the flags say it


def _typed(config: RunConfig) -> RunConfig:
    """The config with every field of its declared type, its lists without repeats; a list
    given as one string (TOML `tasks = "rotate"`) is comma-separated, as on the command line."""
    hints = get_type_hints(RunConfig)
    values: dict[str, object] = {}
    for f in fields(RunConfig):
        value = getattr(config, f.name)
        if isinstance(value, os.PathLike):  # a library caller's Path is the path it names
            value = os.fspath(value)
        elif isinstance(value, (list, tuple)):
            value = [os.fspath(v) if isinstance(v, os.PathLike) else v for v in value]
        if isinstance(value, str) and get_origin(hints[f.name]) is tuple:
            value = (value,) if f.name == "inputs" else tuple(v.strip() for v in value.split(",") if v.strip())
        if not _is_a(value, hints[f.name]):
            shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
            raise ConfigError(f"{_FLAGS.get(f.name, f.name.replace('_', '-'))} must be {_kind(hints[f.name])}, got {shown}")
        values[f.name] = tuple(dict.fromkeys(value)) if isinstance(value, (list, tuple)) else value
    return RunConfig(**values)  # type: ignore[arg-type]


def workers_notice(requested: object, config: RunConfig) -> str | None:
    """The line to print when `validate` lowered the workers asked for, else None."""
    if isinstance(requested, int) and not isinstance(requested, bool) and requested > config.workers:
        return f"llara-data: --workers {requested} capped at {config.workers} ({MAX_WORKERS // CORES} per core, {CORES} cores)"
    return None


def _validate_inputs(config: RunConfig) -> tuple[str, ...]:
    """Import paths, made absolute, after checking they exist."""
    if config.source not in SOURCES:
        raise ConfigError(f"unknown source {config.source!r}; use one of {', '.join(SOURCES)}")
    inputs = tuple(dict.fromkeys(str(Path(p).resolve()) for p in config.inputs))  # the same input once
    if config.source in ("sim", "warehouse"):
        if inputs:
            raise ConfigError("inputs are for imports (llara-data import vima|coco|mcap)")
        return inputs
    if not inputs:
        raise ConfigError(f"nothing to import: give the {config.source} paths")
    for path in inputs:
        if not Path(path).exists():
            raise ConfigError(f"no such file or folder: {path}")
    if config.source == "coco":
        if len(inputs) != 1 or not Path(inputs[0]).is_file():
            raise ConfigError("a COCO import takes one annotations JSON file")
        if not config.images or not Path(config.images).is_dir():
            raise ConfigError(f"the images folder of a COCO import must exist, got {config.images!r}")
    return inputs


def validate(config: RunConfig, known_tasks: dict[str, tuple[str, ...]], known_datasets: list[str]) -> RunConfig:
    """Check every field; returns the config with its sequences as tuples. `known_tasks`
    maps each task to the partitions it exists in; `all` means every task of the partition.
    Workers are capped at MAX_WORKERS (`workers_notice` says so)."""
    config = _typed(config)
    inputs = _validate_inputs(config)
    tasks = tuple(config.tasks) if config.source == "sim" else ()
    if tasks == ("all",):
        tasks = tuple(t for t, levels in sorted(known_tasks.items()) if config.partition in levels)
    if config.source == "sim" and not tasks:
        raise ConfigError("no task given; known tasks: " + ", ".join(sorted(known_tasks)))
    for task in tasks:
        if task not in known_tasks:
            raise ConfigError(f"unknown task {task!r}; known tasks: {', '.join(sorted(known_tasks))}")
        if config.partition in PARTITIONS and config.partition not in known_tasks[task]:
            raise ConfigError(f"task {task} exists in {', '.join(known_tasks[task])}, not in {config.partition}")
    datasets = tuple(config.datasets)
    for name in datasets:
        if name not in known_datasets:
            raise ConfigError(f"unknown dataset {name!r}; known datasets: {', '.join(known_datasets)}")
    for name in ("episodes_per_task", "workers"):
        value = getattr(config, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ConfigError(f"{name.replace('_', '-')} must be a positive integer, got {value!r}")
    if not isinstance(config.audit_episodes, int) or config.audit_episodes < 0:
        raise ConfigError(f"audit must be a non-negative integer, got {config.audit_episodes!r}")
    if not isinstance(config.seed, int) or config.seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {config.seed!r}")
    if (config.source == "warehouse") != (config.stage in WAREHOUSE_STAGES) or config.stage not in ("all", *WAREHOUSE_STAGES):
        raise ConfigError(f"stage {config.stage!r} does not go with source {config.source!r}")
    if config.templates_dir is not None and not Path(config.templates_dir).is_dir():
        raise ConfigError(f"templates folder {config.templates_dir} does not exist or is not a folder")
    if config.runner not in RUNNERS:
        raise ConfigError(f"unknown runner {config.runner!r}; use one of {', '.join(RUNNERS)}")
    if config.dask_address and config.runner != "dask":
        raise ConfigError("--address is for --runner dask")
    if config.box_convention not in ("llara", "exact"):
        raise ConfigError(f"unknown box convention {config.box_convention!r}; use llara or exact")
    if config.partition not in PARTITIONS:
        raise ConfigError(f"unknown partition {config.partition!r}; use one of {', '.join(PARTITIONS)}")
    if config.subset is not None and config.subset not in SUBSETS:
        raise ConfigError(f"unknown subset {config.subset!r}; use one of {', '.join(SUBSETS)}")
    images = str(Path(config.images).resolve()) if config.images else None
    workers = min(config.workers, MAX_WORKERS)
    checked = {"tasks": tasks, "datasets": datasets, "inputs": inputs, "images": images, "workers": workers}
    return RunConfig(**{**asdict(config), **checked})


@dataclass(frozen=True)
class Shard:
    """A unit of work: seeds of one task, named by position, not by content.

    Seeds are grouped by `seed // SHARD_SIZE`, so a later run that asks for more episodes
    rewrites the same part files with a superset instead of adding overlapping ones.
    """

    task: str
    partition: str
    index: int
    seeds: tuple[int, ...]

    @property
    def key(self) -> str:
        """The part-file name every table of this shard is written under."""
        return f"{self.task}-{self.partition}-{self.index:06d}"


def shards_of(task: str, partition: str, seeds: Iterable[int]) -> list[Shard]:
    """The seeds of one task grouped into their shards, in seed order."""
    by_index: dict[int, list[int]] = {}
    for seed in sorted(seeds):
        by_index.setdefault(seed // SHARD_SIZE, []).append(seed)
    return [Shard(task, partition, i, tuple(v)) for i, v in sorted(by_index.items())]
