"""Query template pools: JSON files under `llara_data/schemas/templates/` (package data, so a
plain install has them), replaceable by the user.

A pool file holds `{"dataset": ..., "placeholders": [...], "templates": [...]}`; templates
use `str.format` fields. The choice of template is a pure function of the run seed and the
sample id (its draw), so the same configuration always yields the same rows. A user's directory
replaces the shipped pools file by file: a pool it does not hold comes from the shipped set.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

DEFAULT_DIR = Path(str(resources.files("llara_data").joinpath("schemas", "templates")))


class TemplateError(ValueError):
    """A pool file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Pool:
    """One dataset's templates."""

    dataset: str
    templates: tuple[str, ...]

    def pick(self, draw: int) -> tuple[int, str]:
        """The (index, template) a sample's draw (`datasets.samples.Context.draw`) selects."""
        index = draw % len(self.templates)
        return index, self.templates[index]


def load_pool(dataset: str, directory: Path | None = None) -> Pool:
    """Read and check `<directory>/<dataset>.json`."""
    path = (directory or DEFAULT_DIR) / f"{dataset}.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise TemplateError(f"template pool not found: {path}") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise TemplateError(f"template pool {path} is not valid JSON: {exc}") from None
    templates = data.get("templates") if isinstance(data, dict) else None
    if not templates or not all(isinstance(t, str) and t for t in templates):
        raise TemplateError(f"template pool {path} needs a non-empty list of strings under 'templates'")
    fields = {name: "" for name in data.get("placeholders", [])}
    for template in templates:
        try:
            template.format(**fields)
        except (KeyError, IndexError, ValueError) as exc:
            raise TemplateError(f"template pool {path}: bad template {template[:40]!r}: {exc}") from None
    return Pool(dataset, tuple(templates))


@dataclass(frozen=True)
class Templates:
    """The pools a run uses, loaded once each: the user's directory first, then the shipped one."""

    directory: Path | None = None
    _loaded: dict[str, Pool] = field(default_factory=dict, compare=False, repr=False)

    def loaded(self) -> list[str]:
        """The names of the pools asked for so far, sorted: what a generator depends on."""
        return sorted(self._loaded)

    def pool(self, name: str) -> Pool:
        """The pool `name`, from `<directory>/<name>.json` when that file exists."""
        if name not in self._loaded:
            own = self.directory is not None and (self.directory / f"{name}.json").exists()
            self._loaded[name] = load_pool(name, self.directory if own else None)
        return self._loaded[name]
