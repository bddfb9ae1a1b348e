"""A small, fast MCAP writer for one episode file, byte for byte what `mcap.writer.Writer`
writes with its defaults and zstd at level 1 (chunks of up to 1 MiB, message and chunk indexes,
statistics, summary offsets, CRCs, no data-section CRC); and a fast path for reading such
files back (`read_messages`), which leaves any file it does not fully trust to the library.

Why not that writer: it builds every record field by field through a BytesIO, so on our
episodes (some 40 messages, a dozen channels) it cost about as much as encoding the
images. This one packs each record with one `struct.pack` into one buffer and writes the
file once. It supports what our files use (schemas, channels, messages, metadata), and
`tests/test_mcap_file.py` checks its bytes against the library's writer.

Layout (MCAP spec): magic, Header, data section (Chunks, each followed by its
MessageIndex records, and Metadata records), DataEnd, summary section (Schema, Channel,
Statistics, ChunkIndex, MetadataIndex groups, then a SummaryOffset per group), Footer,
magic. Integers are little-endian; strings are a uint32 length and UTF-8 bytes.
"""

from __future__ import annotations

import struct
import zlib
from typing import IO

import zstandard
from mcap.opcode import Opcode
from mcap.records import Channel, Message, Schema

CHUNK_SIZE = 1024 * 1024  # a chunk is closed once its records pass this many bytes
COMPRESSION = "zstd"
# zstd's level 1: our chunks are raw masks around PNG frames, which it packs within 2% of the
# default level 3 at 60% of its time, and they decompress a quarter faster
ZSTD_LEVEL = 1
MAGIC = b"\x89MCAP0\r\n"


def _string(value: str) -> bytes:
    data = value.encode()
    return struct.pack("<I", len(data)) + data


def _string_map(values: dict[str, str]) -> bytes:
    entries = b"".join(_string(k) + _string(v) for k, v in values.items())
    return struct.pack("<I", len(entries)) + entries


def _record(opcode: int, content: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(content)) + content


class EpisodeMcap:
    """The subset of `mcap.writer.Writer`'s interface that `mcap_writer` uses; the file is
    written to `stream` (which must be at offset 0) by `finish`."""

    def __init__(self, stream: IO[bytes]) -> None:
        self._stream = stream
        self._out = bytearray()
        self._schemas: list[bytes] = []  # Schema records, for the summary
        self._channels: list[bytes] = []  # Channel records, for the summary
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0
        self._chunk_index: dict[int, list[tuple[int, int]]] = {}  # channel -> (log time, offset in chunk)
        self._chunk_indexes: list[bytes] = []  # ChunkIndex records
        self._metadata_indexes: list[bytes] = []
        self._message_count = self._chunk_count = self._metadata_count = 0
        self._start_time = self._end_time = 0
        self._per_channel: dict[int, int] = {}

    def start(self, profile: str = "", library: str = "") -> None:
        self._out += MAGIC + _record(Opcode.HEADER, _string(profile) + _string(library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        record = _record(Opcode.SCHEMA, struct.pack("<H", schema_id) + _string(name) + _string(encoding) + _bytes4(data))
        self._schemas.append(record)
        self._chunk += record
        self._maybe_close_chunk()
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel_id = len(self._channels) + 1
        content = struct.pack("<HH", channel_id, schema_id) + _string(topic) + _string(message_encoding) + _string_map({})
        record = _record(Opcode.CHANNEL, content)
        self._channels.append(record)
        self._chunk += record
        self._maybe_close_chunk()
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        if self._message_count == 0:
            self._start_time = log_time
        self._start_time, self._end_time = min(self._start_time, log_time), max(self._end_time, log_time)
        self._per_channel[channel_id] = self._per_channel.get(channel_id, 0) + 1
        self._message_count += 1
        if self._chunk_messages == 0:
            self._chunk_start = log_time
        self._chunk_start, self._chunk_end = min(self._chunk_start, log_time), max(self._chunk_end, log_time)
        self._chunk_index.setdefault(channel_id, []).append((log_time, len(self._chunk)))
        self._chunk_messages += 1
        header = struct.pack("<BQHIQQ", Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        self._chunk += header
        self._chunk += data
        self._maybe_close_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A Metadata record in the data section, where it comes (the open chunk stays open)."""
        offset = len(self._out)
        record = _record(Opcode.METADATA, _string(name) + _string_map(data))
        self._out += record
        self._metadata_count += 1
        self._metadata_indexes.append(_record(Opcode.METADATA_INDEX, struct.pack("<QQ", offset, len(record)) + _string(name)))

    def finish(self) -> None:
        self._close_chunk()
        self._out += _record(Opcode.DATA_END, struct.pack("<I", 0))
        summary_start = len(self._out)
        summary = bytearray()
        offsets = []
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in self._per_channel.items())
        statistics = struct.pack(
            "<QHIIIIQQ",
            self._message_count,
            len(self._schemas),
            len(self._channels),
            0,  # attachments
            self._metadata_count,
            self._chunk_count,
            self._start_time,
            self._end_time,
        )
        groups = (
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [_record(Opcode.STATISTICS, statistics + _bytes4(counts))]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        )
        for opcode, records in groups:
            start = len(summary)
            for record in records:
                summary += record
            offsets.append(struct.pack("<BQQ", opcode, summary_start + start, len(summary) - start))
        summary_offset_start = summary_start + len(summary)
        for offset in offsets:
            summary += _record(Opcode.SUMMARY_OFFSET, offset)
        footer_start = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_start, zlib.crc32(summary))
        self._out += summary
        self._out += footer_start + struct.pack("<I", crc) + MAGIC
        self._stream.write(self._out)

    def _maybe_close_chunk(self) -> None:
        if len(self._chunk) > CHUNK_SIZE:
            self._close_chunk()

    def _close_chunk(self) -> None:
        """The open chunk (if it holds a message), compressed, then its message indexes."""
        if self._chunk_messages == 0:
            return
        self._chunk_count += 1
        data = bytes(self._chunk)
        compressed = zstandard.compress(data, ZSTD_LEVEL)
        content = struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(data), zlib.crc32(data))
        chunk = _record(Opcode.CHUNK, content + _string(COMPRESSION) + struct.pack("<Q", len(compressed)) + compressed)
        chunk_offset = len(self._out)
        self._out += chunk
        index_start = len(self._out)
        index_offsets = bytearray()
        for channel_id, entries in self._chunk_index.items():
            index_offsets += struct.pack("<HQ", channel_id, len(self._out))
            pairs = b"".join(struct.pack("<QQ", t, o) for t, o in entries)
            self._out += _record(Opcode.MESSAGE_INDEX, struct.pack("<H", channel_id) + _bytes4(pairs))
        index_length = len(self._out) - index_start
        self._chunk_indexes.append(
            _record(
                Opcode.CHUNK_INDEX,
                struct.pack("<QQQQ", self._chunk_start, self._chunk_end, chunk_offset, len(chunk))
                + _bytes4(bytes(index_offsets))
                + struct.pack("<Q", index_length)
                + _string(COMPRESSION)
                + struct.pack("<QQ", len(compressed), len(data)),
            )
        )
        self._chunk = bytearray()
        self._chunk_messages = self._chunk_start = self._chunk_end = 0
        self._chunk_index = {}


def _bytes4(data: bytes) -> bytes:
    """Bytes prefixed with their uint32 length (schema data, maps and arrays)."""
    return struct.pack("<I", len(data)) + data


_RECORD = struct.Struct("<BQ")
_FOOTER = struct.Struct("<BQQQI")
_MESSAGE = struct.Struct("<HIQQ")
_CHUNK = struct.Struct("<QQQI")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


class _Unexpected(Exception):
    """Something the fast path does not handle; the library reader decides instead."""


def _take_string(data: memoryview, at: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(data, at)
    end = at + 4 + n
    if end > len(data):
        raise _Unexpected
    return bytes(data[at + 4 : end]).decode(), end


def read_messages(data: bytes) -> list[tuple[Schema | None, Channel, Message]] | None:
    """Every message of an MCAP file in file order, with its schema and channel, as
    `SeekingReader.iter_messages(log_time_order=False)` gives them for the files we write;
    or None when the file is anything but a whole, CRC-clean, chunked file of known records
    (then the caller reads it with the library, which reports what is wrong).

    Why: the library parses every record field by field in Python, which made reading an
    episode back cost more than annotating it. Checked like the library with CRCs on: each
    chunk's CRC and the footer's summary CRC."""
    try:
        return _read_messages(memoryview(data))
    except (_Unexpected, struct.error, UnicodeDecodeError, zstandard.ZstdError):
        return None


def _read_messages(data: memoryview) -> list[tuple[Schema | None, Channel, Message]]:
    size = len(data)
    if size < 8 + _RECORD.size + 20 + 8 or bytes(data[:8]) != MAGIC or bytes(data[-8:]) != MAGIC:
        raise _Unexpected
    footer_at = size - 8 - _FOOTER.size
    opcode, length, summary_start, _, summary_crc = _FOOTER.unpack_from(data, footer_at)
    if opcode != Opcode.FOOTER or length != 20 or not 8 <= summary_start <= footer_at:
        raise _Unexpected
    if summary_crc and zlib.crc32(data[summary_start : footer_at + 25]) != summary_crc:
        raise _Unexpected
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    out: list[tuple[Schema | None, Channel, Message]] = []
    at = 8
    while True:  # the data section, up to DataEnd
        opcode, length = _RECORD.unpack_from(data, at)
        start, at = at + _RECORD.size, at + _RECORD.size + length
        if at > summary_start:
            raise _Unexpected
        if opcode == Opcode.DATA_END:
            break
        if opcode == Opcode.CHUNK:
            _read_chunk(data[start:at], schemas, channels, out)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            _read_definition(opcode, data[start:at], schemas, channels)
        elif opcode not in (Opcode.HEADER, Opcode.MESSAGE_INDEX, Opcode.METADATA):
            raise _Unexpected  # messages outside chunks, attachments, anything newer
    if at != summary_start:
        raise _Unexpected
    return out


def _read_definition(opcode: int, record: memoryview, schemas: dict[int, Schema], channels: dict[int, Channel]) -> None:
    (record_id,) = _U16.unpack_from(record, 0)
    if opcode == Opcode.SCHEMA:
        name, at = _take_string(record, 2)
        encoding, at = _take_string(record, at)
        (n,) = _U32.unpack_from(record, at)
        if at + 4 + n != len(record):
            raise _Unexpected
        schemas[record_id] = Schema(id=record_id, name=name, encoding=encoding, data=bytes(record[at + 4 :]))
        return
    (schema_id,) = _U16.unpack_from(record, 2)
    topic, at = _take_string(record, 4)
    encoding, at = _take_string(record, at)
    (n,) = _U32.unpack_from(record, at)
    if n or at + 4 != len(record) or (schema_id and schema_id not in schemas):
        raise _Unexpected  # channel metadata: none in our files
    channels[record_id] = Channel(id=record_id, schema_id=schema_id, topic=topic, message_encoding=encoding, metadata={})


def _read_chunk(
    record: memoryview,
    schemas: dict[int, Schema],
    channels: dict[int, Channel],
    out: list[tuple[Schema | None, Channel, Message]],
) -> None:
    _, _, uncompressed_size, crc = _CHUNK.unpack_from(record, 0)
    compression, at = _take_string(record, _CHUNK.size)
    (n,) = _U64.unpack_from(record, at)
    if at + 8 + n != len(record):
        raise _Unexpected
    payload = record[at + 8 :]
    if compression == COMPRESSION:
        chunk = zstandard.ZstdDecompressor().decompress(payload, max_output_size=uncompressed_size)
    elif compression == "":
        chunk = bytes(payload)
    else:
        raise _Unexpected
    if len(chunk) != uncompressed_size or (crc and zlib.crc32(chunk) != crc):
        raise _Unexpected
    view = memoryview(chunk)
    at = 0
    while at < len(chunk):
        opcode, length = _RECORD.unpack_from(view, at)
        start, at = at + _RECORD.size, at + _RECORD.size + length
        if at > len(chunk):
            raise _Unexpected
        if opcode == Opcode.MESSAGE:
            channel_id, sequence, log_time, publish_time = _MESSAGE.unpack_from(view, start)
            channel = channels.get(channel_id)
            if channel is None:
                raise _Unexpected
            message = Message(
                channel_id=channel_id,
                sequence=sequence,
                log_time=log_time,
                publish_time=publish_time,
                data=bytes(view[start + _MESSAGE.size : at]),
            )
            out.append((schemas.get(channel.schema_id), channel, message))
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            _read_definition(opcode, view[start:at], schemas, channels)
        else:
            raise _Unexpected
