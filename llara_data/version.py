"""Code versions from the package's own source files, never from git.

A key that should change exactly when the code making a unit changes cannot be the git
commit: an uncommitted edit would reuse stale work, and a commit that touches only the
docs would redo everything. So each unit kind hashes the source files it runs:
`source_digest` follows the `llara_data` imports of its root modules (statically, read
from the files with `ast`, function-level imports included), adds the parent packages
every import runs, and hashes the bytes of every file reached. Registries that import
every member (the dataset registry) are barriers: their own file is hashed but their
imports are not followed, so a unit reaches only its own member (the caller names it as
a root). Any byte of a file reached counts, comments included: predictable beats clever.

`code_version` (recorded in `runs.code_version`) is the package version plus a digest of
every file of the installed package.
"""

from __future__ import annotations

import ast
import hashlib
from collections.abc import Iterable
from functools import cache, lru_cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGE = "llara_data"
SOURCE_ROOT = Path(__file__).resolve().parent  # where the package's files are read from
DIGEST_LENGTH = 16  # hex characters kept of a sha-256


def package_version() -> str:
    """The installed distribution's version, e.g. "0.1.0"."""
    try:
        return version("llara-data")
    except PackageNotFoundError:
        return "0+unknown"


@cache
def library_version(distribution: str) -> str:
    """An installed library's version ("absent" when it is not installed). Cached: reading
    a distribution's metadata costs about 1 ms, and every collected episode's key asks."""
    try:
        return version(distribution)
    except PackageNotFoundError:
        return "absent"


def code_version() -> str:
    """e.g. "0.1.0+src.3f2c1ab04d9e8a7b": the package version and a digest of all its files."""
    files = sorted(p for p in SOURCE_ROOT.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    return f"{package_version()}+src.{_digest_files(files)}"


def module_file(module: str) -> Path | None:
    """The file of a `llara_data` module or package, or None for a name that is not one
    (a function or class imported from a module)."""
    base = SOURCE_ROOT.joinpath(*module.split(".")[1:])
    for candidate in (base / "__init__.py", base.with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def source_digest(roots: Iterable[str], barriers: Iterable[str] = (), data: Iterable[str] = ()) -> str:
    """Digest of the root modules' files, of every `llara_data` module they import (and
    the packages above each), and of the `data` globs (relative to the package root)."""
    data_files = {path for pattern in data for path in SOURCE_ROOT.glob(pattern) if path.is_file()}
    return _digest_files(sorted(source_files(roots, barriers) | data_files))


def source_files(roots: Iterable[str], barriers: Iterable[str] = ()) -> set[Path]:
    """The files `source_digest` hashes for these roots (without data globs)."""
    stop = set(barriers)
    seen: dict[str, Path] = {}
    pending = list(roots)
    while pending:
        module = pending.pop()
        if module in seen or not (module == PACKAGE or module.startswith(PACKAGE + ".")):
            continue
        path = module_file(module)
        if path is None:
            continue
        seen[module] = path
        pending.append(module.rpartition(".")[0])  # importing a module runs its package first
        if module not in stop:
            stat = path.stat()
            pending.extend(_imports(str(path), module, path.name == "__init__.py", stat.st_mtime_ns, stat.st_size))
    return set(seen.values())


@lru_cache(maxsize=4096)
def _imports(path: str, module: str, is_package: bool, _mtime_ns: int, _size: int) -> tuple[str, ...]:
    """Module names a file imports (with `from m import n`, both m and m.n: n may be a
    submodule). Cached per file version (modification time and size)."""
    package = module if is_package else module.rpartition(".")[0]
    names: list[str] = []
    for node in ast.walk(ast.parse(Path(path).read_bytes(), filename=path)):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names += [base] + [f"{base}.{alias.name}" for alias in node.names]
    return tuple(names)


def _digest_files(paths: Iterable[Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.relative_to(SOURCE_ROOT).as_posix().encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()[:DIGEST_LENGTH]
