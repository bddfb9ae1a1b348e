"""A run's configuration: defaults that give a small complete run, checked before any work.

`run_id` is derived from the fields that decide the rows (not the warehouse path, not the
number of workers), so the same configuration always produces the same rows and ids.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StrictInt, StrictStr, ValidationError

from llara_data.datasets import registry
from llara_data.datasets.subsets import SUBSETS
from llara_data.episode import PARTITIONS
from llara_data.ids import stable_id
from llara_data.version import code_version

# The default number of workers: the cores this process may run on (a container or
# `taskset` may allow fewer than the machine has).
CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
DEFAULT_WAREHOUSE = "warehouse/data"  # a local path or an fsspec URL (`llara_data.storage`)
MAX_WORKERS = 4 * CORES  # more worker processes only contend for the cores (and memory)
DEFAULT_TASKS = ("visual_manipulation",)
DEFAULT_DATASETS = registry.import_defaults("sim")  # the eleven of the paper
RUNNERS = ("local", "dask")
SOURCES = ("sim", "vima", "coco", "mcap", "lerobot", "warehouse")  # warehouse: redo stages over what it holds
WAREHOUSE_STAGES = ("annotate", "generate")  # stages that can be redone over a warehouse alone
BOX_CONVENTIONS = ("llara", "exact")
IMPORT_SHARD_SIZE = 64  # imported episodes per unit of work
# Settings that change where or how fast a run goes, or what it audits, never its rows; and
# the code version, which the units' own keys follow (so a code change redoes only the
# units whose code changed, under the same run id).
HOW_NOT_WHAT = ("warehouse", "workers", "runner", "dask_address", "audit_episodes", "code_version")
# Settings added after run ids were first given out: they count only when set, so a
# configuration that leaves them unset keeps its run id (and its rows' run_id).
COUNT_WHEN_SET = ("subset", "mapping")


class ConfigError(ValueError):
    """A configuration a run cannot start from; the message tells the user what to fix."""


def _path_text(value: object) -> object:
    """A library caller's Path is the path it names."""
    return os.fspath(value) if isinstance(value, os.PathLike) else value


def _names(value: object) -> object:
    """A list setting: a list or tuple (without repeats), or one string, comma-separated as
    on the command line (TOML `tasks = "rotate"`)."""
    if isinstance(value, str):
        return tuple(v.strip() for v in value.split(",") if v.strip())
    if isinstance(value, list | tuple):
        return tuple(dict.fromkeys(_path_text(v) for v in value))
    return value


def _paths(value: object) -> object:
    """Import paths: as `_names`, but one string is one path."""
    return (_path_text(value),) if isinstance(value, str | os.PathLike) else _names(value)


Text = Annotated[StrictStr, BeforeValidator(_path_text)]
Names = Annotated[tuple[StrictStr, ...], BeforeValidator(_names)]
Count = Annotated[StrictInt, Field(ge=0)]
Positive = Annotated[StrictInt, Field(ge=1)]


class RunConfig(BaseModel):
    """Everything `llara-data run` needs: one schema for the command line, TOML and JSON
    files and a deployment's parameters (which Prefect's server checks against it)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    source: Literal[SOURCES] = "sim"  # "sim" simulates; "vima", "coco" and "mcap" import `inputs`; "warehouse" uses what it holds
    stage: Literal[("all", *WAREHOUSE_STAGES)] = "all"  # with source "warehouse": "annotate" or "generate", the one stage to redo
    inputs: Annotated[tuple[StrictStr, ...], BeforeValidator(_paths)] = ()  # import paths: VIMA folders or zips, or a COCO file
    images: Text | None = None  # the images folder of a COCO import
    mapping: Text | None = None  # the mapping file of a LeRobot import of another robot's dataset
    tasks: Names = DEFAULT_TASKS
    episodes_per_task: Positive = 4
    seed: Count = 0
    partition: Literal[PARTITIONS] = "L1"
    datasets: Names = DEFAULT_DATASETS
    subset: Literal[tuple(SUBSETS)] | None = None  # generate from a VIMA-0.8k/8k/80k-style subset of the episodes
    audit_episodes: Count = 3
    box_convention: Literal[BOX_CONVENTIONS] = "llara"
    templates_dir: Text | None = None
    warehouse: Text = DEFAULT_WAREHOUSE
    workers: Positive = CORES
    runner: Literal[RUNNERS] = "local"  # "local" (worker processes, one per worker; threads alone for 1) or "dask"
    dask_address: Text | None = None  # a running Dask scheduler, e.g. tcp://10.0.0.5:8786
    code_version: str = ""

    @classmethod
    def from_settings(cls, settings: dict[str, Any]) -> RunConfig:
        """The configuration of these settings (a file's, the flags'), or ConfigError naming
        the first setting that does not fit, in one line."""
        try:
            return cls(**settings)
        except ValidationError as exc:
            raise ConfigError(_problem(exc.errors()[0], settings)) from None

    @property
    def run_id(self) -> str:
        """Content id of the fields that decide the rows (not where, how fast, or what is audited)."""
        dumped = self.model_dump()
        decisive = {k: v for k, v in dumped.items() if k not in HOW_NOT_WHAT and not (k in COUNT_WHEN_SET and v is None)}
        decisive["datasets"] = registry.run_id_datasets(self.source, self.datasets)  # a new default dataset changes no id
        return stable_id("run", json.dumps(decisive, sort_keys=True, default=list))

    def to_json(self) -> str:
        """The configuration as recorded in `runs.config_json`."""
        return json.dumps(self.model_dump(), sort_keys=True, default=list)

    def replace(self, **changes: Any) -> RunConfig:
        """A copy with `changes`, checked like any configuration."""
        return RunConfig(**{**self.model_dump(), **changes})

    def with_code_version(self) -> RunConfig:
        """The configuration as a run records it: with the version of the code that runs it
        (a deployment's parameters leave it out)."""
        return self if self.code_version else self.replace(code_version=code_version())


_FLAGS = {"templates_dir": "templates", "audit_episodes": "audit", "dask_address": "address"}  # as the flags say it
_LABELS = {"box_convention": "box convention"}


def _flag(name: str) -> str:
    return _FLAGS.get(name, name.replace("_", "-"))


def _problem(error: dict[str, Any], settings: dict[str, Any]) -> str:
    """One line for the first thing pydantic found wrong, naming the setting as its flag does."""
    name = str(error["loc"][0]) if error["loc"] else "configuration"
    if error["type"] == "extra_forbidden":
        return f"unknown setting {name}; known: {', '.join(RunConfig.model_fields)}"
    value = settings.get(name, error.get("input"))
    shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
    if error["type"] == "literal_error":
        choices = ", ".join(map(str, _choices(RunConfig.model_fields[name].annotation)))
        return f"unknown {_LABELS.get(name, name)} {value!r}; use one of {choices}"
    if error["type"] == "greater_than_equal":
        least = error["ctx"]["ge"]
        return f"{_flag(name)} must be a {'positive' if least == 1 else 'non-negative'} integer, got {shown}"
    return f"{_flag(name)} must be {_kind(RunConfig.model_fields[name].annotation)}, got {shown}"


def _unwrapped(hint: object) -> object:
    return get_args(hint)[0] if get_origin(hint) is Annotated else hint


def _choices(hint: object) -> tuple[object, ...]:
    """The values a Literal setting takes (`None` aside)."""
    hint = _unwrapped(hint)
    if get_origin(hint) is Union:
        return tuple(c for option in get_args(hint) for c in _choices(option))
    return get_args(hint) if get_origin(hint) is Literal else ()


def _kind(hint: object) -> str:
    """A field's type as an error message says it."""
    hint = _unwrapped(hint)
    if get_origin(hint) is Union:
        options = [_kind(option) for option in get_args(hint) if option is not type(None)]
        return " or ".join(options) + " (or unset)"
    if get_origin(hint) is tuple:
        return "a list of strings"
    return {int: "an integer", str: "a string"}.get(hint, "a string")  # type: ignore[call-overload]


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
    known = set(RunConfig.model_fields)
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"config file {path}: unknown setting(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return data


def workers_notice(requested: object, config: RunConfig) -> str | None:
    """The line to print when `validate` lowered the workers asked for, else None."""
    if isinstance(requested, int) and not isinstance(requested, bool) and requested > config.workers:
        return f"llara-data: --workers {requested} capped at {config.workers} ({MAX_WORKERS // CORES} per core, {CORES} cores)"
    return None


def _validate_inputs(config: RunConfig) -> tuple[str, ...]:
    """Import paths, made absolute, after checking they exist."""
    inputs = tuple(dict.fromkeys(str(Path(p).resolve()) for p in config.inputs))  # the same input once
    if config.source in ("sim", "warehouse"):
        if inputs:
            raise ConfigError("inputs are for imports (llara-data import vima|coco|mcap|lerobot)")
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
    if config.source == "lerobot" and (len(inputs) != 1 or not Path(inputs[0]).is_dir()):
        raise ConfigError("a LeRobot import takes one dataset folder")
    if config.mapping is not None and (config.source != "lerobot" or not Path(config.mapping).is_file()):
        raise ConfigError(f"--mapping is a LeRobot import's mapping file, and must exist: {config.mapping}")
    return inputs


def validate(config: RunConfig, known_tasks: dict[str, tuple[str, ...]], known_datasets: list[str]) -> RunConfig:
    """Check what the schema cannot: that tasks, datasets, inputs and the templates folder
    exist, and the settings that go together; returns the config with `all` tasks expanded,
    inputs and images made absolute. `known_tasks` maps each task to the partitions it
    exists in; `all` means every task of the partition. Workers are capped at MAX_WORKERS
    (`workers_notice` says so)."""
    inputs = _validate_inputs(config)
    tasks = tuple(config.tasks) if config.source == "sim" else ()
    if tasks == ("all",):
        tasks = tuple(t for t, levels in sorted(known_tasks.items()) if config.partition in levels)
    if config.source == "sim" and not tasks:
        raise ConfigError("no task given; known tasks: " + ", ".join(sorted(known_tasks)))
    for task in tasks:
        if task not in known_tasks:
            raise ConfigError(f"unknown task {task!r}; known tasks: {', '.join(sorted(known_tasks))}")
        if config.partition not in known_tasks[task]:
            raise ConfigError(f"task {task} exists in {', '.join(known_tasks[task])}, not in {config.partition}")
    for name in config.datasets:
        if name not in known_datasets:
            raise ConfigError(f"unknown dataset {name!r}; known datasets: {', '.join(known_datasets)}")
    if (config.source == "warehouse") != (config.stage in WAREHOUSE_STAGES):
        raise ConfigError(f"stage {config.stage!r} does not go with source {config.source!r}")
    if config.templates_dir is not None and not Path(config.templates_dir).is_dir():
        raise ConfigError(f"templates folder {config.templates_dir} does not exist or is not a folder")
    if config.dask_address and config.runner != "dask":
        raise ConfigError("--address is for --runner dask")
    images = str(Path(config.images).resolve()) if config.images else None
    mapping = str(Path(config.mapping).resolve()) if config.mapping else None
    return config.replace(tasks=tasks, inputs=inputs, images=images, mapping=mapping, workers=min(config.workers, MAX_WORKERS))
