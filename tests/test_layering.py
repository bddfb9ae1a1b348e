"""The package's structure, as the README's architecture section states it.

The README's layer table is the one source of the layering; these tests parse it and hold
the code to it, so a change to the structure is a change to that table. The rules:

- Importing any `llara_data` module never imports Prefect (flows stay in `flows/`), and
  neither does importing the command line (`cli/`), which loads the flows only when a
  command runs them.
- Nothing in `llara_data` imports the flows or the command line, in any form: the library
  sits below both.
- No import cycle between the parts of the package (each `llara_data` sub-package or
  top-level module, and `flows/` as one part), counting the imports a module runs when it
  is imported: those at module level, including inside `try`/`if` blocks there. An import
  inside a function (a lazy import) runs only when called and so cannot make an import
  cycle; one under `if TYPE_CHECKING:` never runs. Both are left out of this check.
- Layering: a part imports only parts of a lower layer, and of those only the ones its row
  names, the foundation (layer 0) aside, which every part may import. Here every import
  counts, lazy and type-only ones included: a lazy import is still a dependency, and
  laziness is for start-up time (the CLI builds its parser without Prefect), not a way
  around the layering.
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "llara_data"
FLOWS = ROOT / "flows"
FLOWS_PACKAGE = "llara_data_flows"  # what `flows/` installs as
CLI = ROOT / "cli"
CLI_PACKAGE = "llara_data_cli"  # what `cli/` installs as
ABOVE_THE_LIBRARY = {FLOWS_PACKAGE: FLOWS, CLI_PACKAGE: CLI}
SECTION = "## Architecture"
EVERYTHING_BELOW = "everything below"


@dataclass(frozen=True)
class Row:
    """One line of the README's layer table."""

    layer: int
    part: str  # `sim/`, `episode.py`, `flows/`
    owns: str
    may_import: frozenset[str] | None  # None: every part of a lower layer


@dataclass(frozen=True)
class Import:
    """One import statement of one of our modules, resolved to the module it names."""

    source: str  # the importing module, e.g. "llara_data.stages.collect"
    target: str  # e.g. "llara_data.sim.world"
    lazy: bool  # inside a function
    type_only: bool  # under `if TYPE_CHECKING:`
    line: int


def _section(text: str) -> str:
    start = text.index(SECTION + "\n")
    end = text.find("\n## ", start + len(SECTION))
    return text[start : end if end != -1 else len(text)]


def readme_layers() -> dict[str, Row]:
    """The layer table: `| layer | part | owns | may import |` rows, by part."""
    rows: dict[str, Row] = {}
    for line in _section((ROOT / "README.md").read_text()).splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[0].isdigit():
            continue
        layer, part, owns, may = cells
        (name,) = re.findall(r"^`([^`]+)`", part)
        allowed = None if may.startswith(EVERYTHING_BELOW) else frozenset(re.findall(r"`([^`]+)`", may))
        assert name not in rows, f"{name} has two rows in the README's layer table"
        rows[name] = Row(int(layer), name, owns, allowed)
    assert rows, f"no layer table in the README's {SECTION!r} section"
    return rows


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    for package, folder in ABOVE_THE_LIBRARY.items():
        if path.is_relative_to(folder):
            parts = [package, *path.relative_to(folder).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def our_modules() -> dict[str, Path]:
    """Every module of the library, of the flows and of the command line, by dotted name."""
    files = sorted(LIBRARY.rglob("*.py")) + sorted(FLOWS.rglob("*.py")) + sorted(CLI.rglob("*.py"))
    return {_module_name(path): path for path in files}


def part_of(module: str) -> str:
    """The row a module belongs to: `flows/` or `cli/` (each one part), a sub-package of the
    library (`sim/`) or a top-level module (`episode.py`); the library's own `__init__` is
    `__init__.py`."""
    parts = module.split(".")
    for package, folder in ABOVE_THE_LIBRARY.items():
        if parts[0] == package:
            return f"{folder.name}/"
    if len(parts) == 1:
        return "__init__.py"
    return f"{parts[1]}/" if (LIBRARY / parts[1]).is_dir() else f"{parts[1]}.py"


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> Iterator[Import]:
    """Every import of one of our modules that `module` makes, wherever it stands."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]

    def resolve(node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        base = package.split(".")[: len(package.split(".")) - node.level + 1]
        return ".".join(base + ([node.module] if node.module else []))

    def visit(nodes: list[ast.stmt], lazy: bool, type_only: bool) -> Iterator[Import]:
        for node in nodes:
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                named = resolve(node)
                # `from llara_data import storage` names the module llara_data.storage
                targets = [f"{named}.{a.name}" if f"{named}.{a.name}" in modules else named for a in node.names]
            else:
                targets = []
            for target in dict.fromkeys(targets):
                if target.split(".")[0] in ("llara_data", *ABOVE_THE_LIBRARY):
                    yield Import(module, target, lazy, type_only, node.lineno)
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                yield from visit(node.body, True, type_only)
            elif isinstance(node, ast.If) and _is_type_checking(node.test):
                yield from visit(node.body, lazy, True)
                yield from visit(node.orelse, lazy, type_only)
            else:
                for field in ("body", "orelse", "finalbody", "handlers", "cases"):  # class, if, try, with, for, match
                    children = getattr(node, field, None)
                    if isinstance(children, list):
                        kinds = ast.stmt | ast.excepthandler | ast.match_case
                        yield from visit([c for c in children if isinstance(c, kinds)], lazy, type_only)

    yield from visit(ast.parse(path.read_text(), str(path)).body, False, False)


def all_imports() -> list[Import]:
    modules = our_modules()
    return [imp for module, path in modules.items() for imp in imports_of(module, path, modules)]


def _where(imp: Import) -> str:
    kind = "lazy " if imp.lazy else "type-only " if imp.type_only else ""
    return f"{imp.source}:{imp.line} {kind}imports {imp.target}"


@pytest.mark.parametrize("package", ["llara_data", CLI_PACKAGE])
def test_importing_every_library_and_command_line_module_never_imports_prefect(package: str) -> None:
    """In a fresh interpreter, so that nothing another test imported counts."""
    script = f"""
import json, pkgutil, sys
import {package} as package
failed = []
names = [m.name for m in pkgutil.walk_packages(package.__path__, "{package}.", onerror=failed.append)]
for name in names:
    __import__(name)
assert not failed, failed
print(json.dumps([names, sorted(m for m in sys.modules if m == "prefect" or m.startswith("prefect."))]))
"""
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    imported, prefect = json.loads(result.stdout.splitlines()[-1])
    # every module was reached (a folder without __init__.py would not be)
    assert sorted(imported) == sorted(m for m in our_modules() if m.startswith(f"{package}."))
    assert prefect == [], f"importing {package} loaded Prefect: {prefect}"


def test_nothing_in_the_library_imports_the_flows_or_the_command_line() -> None:
    """Lazy, type-only and module-level imports alike: the library is below both."""
    upward = [
        _where(imp)
        for imp in all_imports()
        if imp.source.split(".")[0] == "llara_data" and imp.target.split(".")[0] in ABOVE_THE_LIBRARY
    ]
    assert not upward, "the library imports what sits above it:\n" + "\n".join(upward)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one part (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(edges.get(node, ())):
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            connect(node)
    return found


def test_no_import_cycle_between_parts_of_the_package() -> None:
    edges: dict[str, set[str]] = {}
    examples: dict[tuple[str, str], Import] = {}
    for imp in all_imports():
        source, target = part_of(imp.source), part_of(imp.target)
        if imp.lazy or imp.type_only or source == target or "__init__.py" in (source, target):
            continue
        edges.setdefault(source, set()).add(target)
        examples.setdefault((source, target), imp)
    problems = []
    for component in _cycles(edges):
        inside = sorted((a, b) for a in component for b in edges.get(a, ()) if b in component)
        problems.append(" <-> ".join(component) + ": " + "; ".join(_where(examples[e]) for e in inside))
    assert not problems, "import cycles (module-level imports):\n" + "\n".join(problems)


def test_the_readme_lists_every_part_and_only_real_ones() -> None:
    rows = readme_layers()
    real = {part_of(module) for module in our_modules()} - {"__init__.py"}
    real |= {f"{p.name}/" for p in LIBRARY.iterdir() if p.is_dir() and not p.name.startswith(("_", "."))}
    assert set(rows) == real, f"README lacks {sorted(real - set(rows))}; lists what is not there: {sorted(set(rows) - real)}"
    for row in rows.values():
        unknown = (row.may_import or frozenset()) - set(rows)
        assert not unknown, f"{row.part} may import {sorted(unknown)}, which the table does not list"
        upward = [p for p in row.may_import or () if rows[p].layer >= row.layer]
        assert not upward, f"{row.part} (layer {row.layer}) may import {upward}, not below it"
    for part, folder in (("flows/", FLOWS), ("cli/", CLI)):
        owns = rows[part].owns
        missing = [p.stem for p in folder.glob("*.py") if p.stem not in ("__init__", "__main__") and f"`{p.stem}`" not in owns]
        assert not missing, f"the README's {part} row does not describe {missing}"


def test_no_part_imports_one_above_it_or_one_its_row_does_not_name() -> None:
    rows = readme_layers()
    problems = []
    for imp in all_imports():
        source, target = part_of(imp.source), part_of(imp.target)
        if source == target or "__init__.py" in (source, target):
            continue
        if source not in rows or target not in rows:
            problems.append(f"{_where(imp)}: {source if source not in rows else target} has no row in the README")
            continue
        row, other = rows[source], rows[target]
        if other.layer >= row.layer:
            problems.append(f"{_where(imp)}: {source} (layer {row.layer}) imports {target} (layer {other.layer})")
        elif other.layer > 0 and row.may_import is not None and target not in row.may_import:
            problems.append(f"{_where(imp)}: {source}'s README row does not name {target}")
    assert not problems, "imports against the README's layering:\n" + "\n".join(sorted(set(problems)))


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from llara_data import storage\n", ["llara_data.storage"]),
        ("from .boxes import x\n", ["llara_data.annotate.boxes"]),
        ("def f():\n    from llara_data.sim import world\n", ["llara_data.sim.world"]),
        ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import llara_data.text\n", ["llara_data.text"]),
        ("try:\n    import llara_data_flows.pipeline\nexcept ImportError:\n    pass\n", ["llara_data_flows.pipeline"]),
    ],
)
def test_imports_are_found_wherever_they_stand(tmp_path: Path, source: str, expected: list[str]) -> None:
    """The checks above are only as good as the import finder: it sees every form."""
    path = tmp_path / "rows.py"
    path.write_text(source)
    modules = {"llara_data.storage": path, "llara_data.sim.world": path}
    found = list(imports_of("llara_data.annotate.rows", path, modules))
    assert [imp.target for imp in found] == expected
    assert [imp.lazy for imp in found] == ["def " in source]
    assert [imp.type_only for imp in found] == ["TYPE_CHECKING:" in source]
