"""The datasets a run can generate, collected from the `SPEC` (`spec.DatasetSpec`) each
module of this package declares: a new dataset is its module and its template pool, and
this registry finds it. Config, the command line, imports, `check`, mixtures and the audit
read the specs through here, so no list of datasets is written out anywhere else.

A generator name is a dataset (the `conversations.dataset` value) or one of its named
option sets, `dataset:variant` (the paper's ablations and baselines, e.g. `inbc:no-history`).
An option set writes its own part files (`part_name`), so a run may generate a dataset and
its variants side by side without one replacing the other.

`DATASETS`, `MAIN_DATASETS` and `AUX_DATASETS` describe the shipped datasets, fixed at
import; `GENERATORS` and the functions also see datasets added later with `register`
(a test's or a plugin's).
"""

from __future__ import annotations

import importlib
import pkgutil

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


def import_defaults(source: str) -> tuple[str, ...]:
    """The datasets a run from `source` ("sim", "vima", "coco", "mcap") generates when
    none are asked for."""
    return tuple(s.name for s in specs() if source in s.sources)


def audit_order() -> tuple[str, ...]:
    """The audit's dataset tabs, in order: the policy datasets first, then the others."""
    return tuple(s.name for s in sorted(_SPECS.values(), key=lambda s: (s.audit_rank, s.name)))


def eval_datasets() -> tuple[str, ...]:
    """The datasets whose query and answer format a policy can be scored through."""
    return tuple(s.name for s in specs() if s.evaluable)


def help_lines() -> list[str]:
    """One line per dataset for the command-line help: name, summary, option sets."""
    lines = []
    for s in specs():
        options = f" (also {', '.join(f'{s.name}:{v}' for v in s.variants)})" if s.variants else ""
        lines.append(f"  {s.name:<16} {s.summary}{options}")
    return lines


def datasets_help() -> str:
    """The help text of a run's --datasets flag."""
    defaults = import_defaults("sim")
    variants = [name for name in GENERATORS if ":" in name]
    return (
        f"comma-separated datasets (default all {len(defaults)}: {', '.join(defaults)}); "
        f"dataset:variant for the ablations: {', '.join(variants)}"
    )


def register(new: DatasetSpec) -> DatasetSpec:
    """Add a dataset declared outside this package (a test's, a plugin's); returns it."""
    _add(_SPECS, new)
    GENERATORS.clear()
    GENERATORS.update(_generators(_SPECS))
    return new


def unregister(name: str) -> None:
    """Remove a dataset `register` added."""
    del _SPECS[name]
    GENERATORS.clear()
    GENERATORS.update(_generators(_SPECS))


GENERATORS: dict[str, Generator] = _generators(_SPECS)
DATASETS: tuple[str, ...] = import_defaults("sim")  # a simulated run's datasets, the eleven of the paper
MAIN_DATASETS: tuple[str, ...] = tuple(s.name for s in specs() if s.role == "main")
AUX_DATASETS: tuple[str, ...] = tuple(s.name for s in specs() if s.role == "auxiliary")
