"""Files at local paths or at fsspec URLs, so a warehouse can live on any fsspec filesystem.

A location is a string. A plain path (or a `file://` URL, which becomes one) is local; a
URL whose scheme names an fsspec filesystem is remote: `s3://bucket/prefix` (with `s3fs`
installed), `gs://...`, `az://...`, `memory://...`. Filesystem options come from fsspec's
configuration (`FSSPEC_S3_ENDPOINT_URL=...` and the like, or its config files).

Writes are atomic either way, by different means. A local file is written under a hidden
temporary name in its directory, fsynced and renamed over the final one. An object store
has no rename but publishes an object whole once its upload completes, so a remote file
is made in memory and uploaded in one call to its final name: readers see the old object
or the new one, and a write that fails uploads nothing.
"""

from __future__ import annotations

import errno
import io
import os
import posixpath
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import fsspec
import pyarrow as pa
import pyarrow.parquet as pq
from fsspec.implementations.local import LocalFileSystem

_LOCAL = LocalFileSystem()


def _scheme(where: str) -> str | None:
    head, sep, _ = where.partition("://")
    return head.lower() if sep and head.replace("+", "").replace("-", "").isalnum() else None


def location(where: str | Path) -> str:
    """The canonical form of a location: an absolute local path, or a remote URL as its
    filesystem writes it (so that locations compare and join as strings)."""
    where = str(where)
    scheme = _scheme(where)
    if scheme in (None, "file", "local"):
        return os.path.abspath(where.split("://", 1)[1] if scheme else where)
    fs = filesystem(where)
    return fs.unstrip_protocol(fs._strip_protocol(where).rstrip("/"))


def is_remote(loc: str | Path) -> bool:
    return _scheme(str(loc)) not in (None, "file", "local")


def filesystem(loc: str | Path) -> fsspec.AbstractFileSystem:
    """The fsspec filesystem of a location; ValueError names a scheme fsspec cannot serve."""
    scheme = _scheme(str(loc))
    if scheme in (None, "file", "local"):
        return _LOCAL
    try:
        return fsspec.filesystem(scheme)
    except ValueError:
        raise ValueError(f"unknown filesystem {scheme}:// (fsspec knows no such protocol)") from None
    except ImportError as exc:
        raise ValueError(f"{scheme}:// needs a package that is not installed: {exc}".splitlines()[0]) from None


def _path(loc: str) -> str:
    """A location as its filesystem's own path (no protocol)."""
    return filesystem(loc)._strip_protocol(loc) if is_remote(loc) else loc


def join(loc: str, *parts: str) -> str:
    return posixpath.join(loc, *parts) if is_remote(loc) else os.path.join(loc, *parts)


def basename(loc: str) -> str:
    return posixpath.basename(loc.rstrip("/"))


def parent(loc: str) -> str:
    return posixpath.dirname(loc.rstrip("/")) if is_remote(loc) else os.path.dirname(loc)


def relative(loc: str, root: str) -> str:
    """`loc` relative to `root`, both canonical, with forward slashes."""
    return posixpath.relpath(loc, root) if is_remote(loc) else Path(loc).relative_to(root).as_posix()


def exists(loc: str) -> bool:
    return filesystem(loc).exists(_path(loc))


def is_file(loc: str) -> bool:
    return filesystem(loc).isfile(_path(loc))


def is_dir(loc: str) -> bool:
    return filesystem(loc).isdir(_path(loc))


def open_read(loc: str) -> IO[bytes]:
    """A seekable binary file; FileNotFoundError where there is none."""
    return filesystem(loc).open(_path(loc), "rb")


def read_bytes(loc: str) -> bytes:
    with open_read(loc) as handle:
        return handle.read()


def read_text(loc: str) -> str:
    return read_bytes(loc).decode()


def read_parquet(loc: str, schema: pa.Schema | None = None, columns: list[str] | None = None, **options: object) -> pa.Table:
    """One Parquet file as a table of `schema` (`options` as for `pyarrow.parquet.read_table`).

    A local file written with `schema` itself is read directly, without pyarrow's dataset
    layer, whose set-up costs a few times more than reading a shard's small file; any other
    file (one written before a column was added, say) goes through it, which fills what is
    missing with nulls."""
    if is_remote(loc):
        return pq.read_table(_path(loc), filesystem=filesystem(loc), schema=schema, columns=columns, **options)
    if schema is not None:
        with pq.ParquetFile(loc) as file:
            if file.schema_arrow.equals(schema):
                return file.read(columns=columns)
    return pq.read_table(loc, schema=schema, columns=columns, **options)


def umask() -> int:
    """The process's umask, read without changing it where Linux shows it (setting it to
    read it back would race with other threads creating files)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode an ordinary new file gets (0644 under umask 022), so teammates can read a
    shared warehouse; `mkstemp` would leave 0600."""
    return 0o666 & ~umask()


@contextmanager
def open_atomic(loc: str, durable: bool = True) -> Iterator[IO[bytes]]:
    """A binary file to write that appears at `loc` whole, or not at all if the block raises.

    `durable=False` skips the two fsyncs (the file's and its directory's) for a caller that
    makes many files durable at once with `sync` before anything names them."""
    if is_remote(loc):  # buffered, then one upload: a failed block uploads nothing
        buffer = io.BytesIO()
        yield buffer
        filesystem(loc).pipe_file(_path(loc), buffer.getvalue())
        return
    directory = os.path.dirname(loc)
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{os.path.basename(loc)}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), file_mode())
            yield handle
            handle.flush()
            if durable:
                os.fsync(handle.fileno())
        os.replace(tmp, loc)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno is not None and exc.filename is None:
            raise OSError(exc.errno, exc.strerror, loc) from exc  # name the file: "no space left ... writing <loc>"
        raise
    if durable:
        _fsync_dir(directory)


def write_bytes(loc: str, data: bytes) -> None:
    with open_atomic(loc) as handle:
        handle.write(data)


# Filesystems whose exclusive create is one indivisible operation: S3 (s3fs sends a
# conditional put, If-None-Match: *, which the store refuses with 412 when the key exists)
# and memory:// (one process's dictionary). fsspec's generic `mode="create"` elsewhere
# checks, then writes.
_ATOMIC_CREATE = {"s3", "s3a", "memory"}
_CONFLICT_RETRIES = 5  # S3 answers 409 while a concurrent conditional write is in flight


def exclusive_create_is_atomic(loc: str) -> bool:
    """Whether `create_exclusive` at `loc` is atomic (local files: O_EXCL) or check-then-write."""
    return not is_remote(loc) or _scheme(loc) in _ATOMIC_CREATE


def create_exclusive(loc: str, data: bytes) -> bool:
    """Write `loc` only if nothing is there: True if this call made it, False if it existed.
    Of two callers at once exactly one gets True where `exclusive_create_is_atomic`."""
    if not is_remote(loc):
        os.makedirs(os.path.dirname(loc), exist_ok=True)
        try:
            fd = os.open(loc, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            return False
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        return True
    fs = filesystem(loc)
    for attempt in range(_CONFLICT_RETRIES):
        try:
            fs.pipe_file(_path(loc), data, mode="create")
            return True
        except FileExistsError:
            return False
        except OSError as exc:
            if exc.errno != errno.EBUSY or attempt == _CONFLICT_RETRIES - 1:
                raise
            time.sleep(0.1 * (attempt + 1))  # the other conditional write decides; then 412 or ours
    return False


def put(local_file: str | Path, loc: str) -> None:
    """Move a finished local file to `loc` (an upload, for a remote location)."""
    if is_remote(loc):
        filesystem(loc).put_file(str(local_file), _path(loc))
        Path(local_file).unlink()
        return
    os.makedirs(os.path.dirname(loc), exist_ok=True)
    try:
        os.chmod(local_file, file_mode())  # made in a private scratch directory, perhaps 0600
        os.replace(local_file, loc)
    except OSError:  # another device: copy next to the target, then rename
        with open(local_file, "rb") as source, open_atomic(loc) as target:
            shutil.copyfileobj(source, target)
        Path(local_file).unlink()


def remove(loc: str, missing_ok: bool = True) -> None:
    try:
        filesystem(loc).rm_file(_path(loc))
    except FileNotFoundError:
        if not missing_ok:
            raise


def find(loc: str) -> list[str]:
    """Every file under a directory, recursively, as sorted locations ([] if it is missing)."""
    fs = filesystem(loc)
    try:
        found = fs.find(_path(loc))
    except FileNotFoundError:
        return []
    return sorted(fs.unstrip_protocol(p) if is_remote(loc) else p for p in found)


def sync(loc: str) -> None:
    """Flush every local write to disk before what follows names it (no-op remotely,
    where an upload is durable once it returns)."""
    if not is_remote(loc):
        os.sync()


def _fsync_dir(directory: str) -> None:
    """Make a rename itself durable (POSIX); a no-op where directories cannot be opened."""
    try:
        dir_fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)
