"""A zip file read in place: its index once, then single members at their offsets.

Why not `zipfile.ZipFile.open`: it needs the archive's index, and for VIMA-Data's zip
(millions of members) parsing that index costs every process that opens it about a minute
and gigabytes of memory. So the index is read once (`list_members`), each member's
location travels as a small `ZipEntry`, and `read_member` reads one member with plain file
reads (stored or deflated, CRC-checked). Nothing is ever extracted to disk.
"""

from __future__ import annotations

import posixpath
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

# Where a zip member's bytes are: offset of its local header, compressed size, compression
# method and CRC-32, as the zip's central directory gives them.
ZipEntry = tuple[int, int, int, int]
LOCAL_HEADER = struct.Struct("<4s22sHH")  # signature, fixed fields, name length, extra length
LOCAL_HEADER_SIGNATURE = b"PK\x03\x04"


class ZipMemberError(ValueError):
    """A member that cannot be read, or whose bytes are corrupt; the message says which."""


@dataclass(frozen=True, slots=True)
class ZipListing:
    """A zip's files: by clean relative name, and the names that would lie outside it."""

    members: dict[str, ZipEntry]  # clean name -> where its bytes are
    outside: list[str]  # names as stored, absolute or climbing above the archive's root


def entry_name(name: str) -> str | None:
    """A zip entry's name as a clean relative path (`a/./b//c` is `a/b/c`, `a/../b` is `b`),
    or None for one that would lie outside the archive (absolute, or `../` above its root)."""
    name = name.replace("\\", "/")
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return None
    clean = posixpath.normpath(name)
    return None if clean == ".." or clean.startswith("../") else clean.removeprefix("./")


def list_members(path: str | Path) -> ZipListing:
    """The zip's files (folders left out), in the archive's order; raises OSError or
    zipfile.BadZipFile for a file that is not a readable zip."""
    with zipfile.ZipFile(path) as archive:
        infos = [i for i in archive.infolist() if not i.is_dir()]
    members: dict[str, ZipEntry] = {}
    outside: list[str] = []
    for info in infos:
        clean = entry_name(info.filename)
        if clean is None:
            outside.append(info.filename)
        else:
            members[clean] = (info.header_offset, info.compress_size, info.compress_type, info.CRC)
    return ZipListing(members, outside)


def read_member(zip_path: str | Path, name: str, entry: ZipEntry) -> bytes:
    """One member's bytes, read in place: its local header, then its (deflated or stored)
    data, checked against the CRC-32 of the central directory. `name` is for messages."""
    offset, size, method, crc = entry
    try:
        with open(zip_path, "rb") as archive:
            archive.seek(offset)
            signature, _, name_length, extra_length = LOCAL_HEADER.unpack(archive.read(LOCAL_HEADER.size))
            archive.seek(offset + LOCAL_HEADER.size + name_length + extra_length)
            data = archive.read(size)
    except (OSError, struct.error) as exc:
        raise ZipMemberError(f"cannot read {name} from the zip ({type(exc).__name__}: {exc})") from None
    if signature != LOCAL_HEADER_SIGNATURE or len(data) != size:
        raise ZipMemberError(f"{name}: corrupt or truncated zip member")
    if method == zipfile.ZIP_DEFLATED:
        try:
            data = zlib.decompress(data, -zlib.MAX_WBITS)
        except zlib.error as exc:
            raise ZipMemberError(f"{name}: corrupt zip member ({exc})") from None
    elif method != zipfile.ZIP_STORED:
        raise ZipMemberError(f"{name}: zip compression method {method} is not supported (only stored and deflated)")
    if zlib.crc32(data) != crc:
        raise ZipMemberError(f"{name}: corrupt zip member (CRC mismatch)")
    return data
