"""The datasets a run can generate, collected from the `SPEC` (`spec.DatasetSpec`) each
module of this package declares: a new dataset is its module and its template pool, and
this registry finds it. Config, the command line, imports, `check`, mixtures and the audit
read the specs through here, so no list of datasets is written out anywhere else.

A generator name is a dataset (the `conversations.dataset` value) or one of its named
option sets, `dataset:variant` (the paper's ablations and baselines, e.g. `inbc:no-history`).
An option set writes its own part files (`part_name`), so a run may generate a dataset and
its variants side by side without one replacing the other.

`DATASETS` and `MAIN_DATASETS` describe the shipped datasets, fixed at import;
`GENERATORS` and the functions also see datasets added later with `register` (a test's or
a plugin's).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterable

from llara_data.datasets.spec import DatasetSpec, Generator


def part_name(generator: str, part: str) -> str:
    """The part-file name of one shard's output: the shard for a dataset, the shard and
    the option set for `dataset:variant` (no dots, which part names reserve)."""
    _, _, variant = generator.partition(":")
    return f"{part}~{variant}" if variant else part


def shard_of(part: str) -> str:
    """The shard a conversations part file belongs to (inverse of `part_name`)."""
    return part.partition("~")[0]


def _discover() -> dict[str, DatasetSpec]:
    """Every `SPEC` among this package's modules, by name in rank order. A module of the
    package may import this one only to use it later (inside its functions): at its own
    import the registry may still be collecting."""
    package = importlib.import_module(__package__ or "llara_data.datasets")
    found = []
    for info in pkgutil.iter_modules(package.__path__):
        if f"{package.__name__}.{info.name}" != __name__:
            spec = getattr(importlib.import_module(f"{package.__name__}.{info.name}"), "SPEC", None)
            if isinstance(spec, DatasetSpec):
                found.append(spec)
    specs: dict[str, DatasetSpec] = {}
    for spec in sorted(found, key=lambda s: (s.rank, s.name)):
        _add(specs, spec)
    return specs


def _add(specs: dict[str, DatasetSpec], spec: DatasetSpec) -> None:
    if spec.name in specs:
        raise ValueError(f"dataset {spec.name!r} is declared twice")
    if not spec.name or any(c in spec.name for c in ":~./="):
        raise ValueError(f"dataset name {spec.name!r} must be non-empty, without : ~ . / or =")
    specs[spec.name] = spec


_SPECS = _discover()


def _generators(specs: dict[str, DatasetSpec]) -> dict[str, Generator]:
    """Every generator name: the datasets in rank order, then their option sets."""
    plain: dict[str, Generator] = {s.name: s.generate for s in specs.values()}
    return plain | {f"{s.name}:{v}": g for s in specs.values() for v, g in s.variants.items()}


def specs() -> tuple[DatasetSpec, ...]:
    """Every dataset's spec, in rank order (registered ones included)."""
    return tuple(sorted(_SPECS.values(), key=lambda s: (s.rank, s.name)))


def spec(generator: str) -> DatasetSpec:
    """The spec of a dataset or of a `dataset:variant` name; KeyError if none."""
    return _SPECS[generator.partition(":")[0]]


def generator(name: str) -> Generator:
    """The generator a generator name runs; KeyError if none."""
    dataset, _, variant = name.partition(":")
    found = _SPECS[dataset]
    return found.variants[variant] if variant else found.generate


def import_defaults(source: str, has: Iterable[str] | None = None) -> tuple[str, ...]:
    """The datasets a run from `source` ("sim", "vima", "coco", "mcap", "lerobot")
    generates when none are asked for; with `has` (what the input's episodes hold, of
    `spec.NEEDS`), only those whose needs it meets."""
    held = None if has is None else set(has)
    return tuple(s.name for s in specs() if source in s.sources and (held is None or set(s.needs) <= held))


def left_out(source: str, has: Iterable[str]) -> dict[str, tuple[str, ...]]:
    """The datasets of `source` an input holding only `has` cannot feed, with what each lacks."""
    held = set(has)
    return {s.name: tuple(n for n in s.needs if n not in held) for s in specs() if source in s.sources and not set(s.needs) <= held}


def audit_order() -> tuple[str, ...]:
    """The audit's dataset tabs, in order: the policy datasets first, then the others."""
    return tuple(s.name for s in sorted(_SPECS.values(), key=lambda s: (s.audit_rank, s.name)))


# The datasets there were when run ids were first given out (f8c9f05). A configuration that
# asks for its source's default datasets counts only these in its run id: a dataset that
# joins the defaults later is a change of code, which the units' keys follow, so the ids of
# configurations that did not ask for it, and the `run_id` their rows carry, stay as they were.
FIRST_DATASETS = frozenset(
    ("inbc", "dinbc", "dinbc_l", "loc", "det", "act", "fut", "spa", "temp", "rt2", "rt2_image")
    + ("coco_rotation", "coco_put_on_top")
)


def run_id_datasets(source: str, datasets: Iterable[str]) -> tuple[str, ...]:
    """The datasets a run id counts: those asked for, or of its source's defaults
    (`import_defaults`; a warehouse's stages default to a simulated run's) the FIRST_DATASETS."""
    asked = tuple(datasets)
    if asked != import_defaults("sim" if source == "warehouse" else source):
        return asked
    return tuple(name for name in asked if name in FIRST_DATASETS)


def eval_datasets() -> tuple[str, ...]:
    """The datasets whose query and answer format a policy can be scored through."""
    return tuple(s.name for s in specs() if s.evaluable)


def datasets_help() -> str:
    """The help text of a run's --datasets flag: its defaults, every other dataset, the option sets."""
    defaults = import_defaults("sim")
    others = [s.name for s in specs() if s.name not in defaults]
    variants = [name for name in GENERATORS if ":" in name]
    return (
        f"comma-separated datasets (default all {len(defaults)}: {', '.join(defaults)}; also {', '.join(others)}); "
        f"dataset:variant for the ablations: {', '.join(variants)}"
    )


def register(new: DatasetSpec) -> DatasetSpec:
    """Add a dataset declared outside this package (a test's, a plugin's); returns it."""
    _add(_SPECS, new)
    GENERATORS.clear()
    GENERATORS.update(_generators(_SPECS))
    return new


GENERATORS: dict[str, Generator] = _generators(_SPECS)
DATASETS: tuple[str, ...] = import_defaults("sim")  # a simulated run's datasets, the eleven of the paper
MAIN_DATASETS: tuple[str, ...] = tuple(s.name for s in specs() if s.role == "main")
