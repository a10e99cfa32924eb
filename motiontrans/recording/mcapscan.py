"""A defensive, CRC-checking sequential MCAP scanner.

The ``mcap`` package's readers trust record lengths and raise assorted exceptions (or try to
allocate gigabytes) on damaged files. Recordings get truncated (a crash, a full disk) and damaged
(copies, flaky media), so this scanner reads the file through a bounds-checked memory map, checks
every CRC the file carries, recovers every intact chunk of a damaged or truncated file, and
reports problems as data (:class:`ScanIssue`) instead of raising.

Record layouts follow the MCAP specification (https://mcap.dev/spec).
"""

from __future__ import annotations

import mmap
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_ATTACHMENT = 0x09
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_DATA_END = 0x0F

# A chunk larger than this (uncompressed) is treated as damage rather than allocated.
MAX_CHUNK_BYTES = 1 << 32

# Issue codes produced here (the validator adds the semantic ones).
CODE_IO = "io_error"
CODE_NOT_MCAP = "not_mcap"
CODE_TRUNCATED = "truncated"
CODE_CORRUPT_CHUNK = "corrupt_chunk"
CODE_CORRUPT = "corrupt"


class MalformedError(Exception):
    """A record's content does not parse (internal to this module)."""


@dataclass(frozen=True)
class ScanIssue:
    code: str
    message: str


@dataclass(frozen=True)
class SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelRec:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class MessageRef:
    """Where a message's payload lies: in chunk ``chunk_offset`` (record offset in the file) at
    ``start:start+length`` of the uncompressed records, or, for ``chunk_offset == -1``, at file
    offset ``start``."""

    chunk_offset: int
    start: int
    length: int


@dataclass
class ScanResult:
    path: Path
    file_size: int = 0
    profile: str = ""
    library: str = ""
    schemas: dict[int, SchemaRec] = field(default_factory=dict)
    channels: dict[int, ChannelRec] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    statistics: dict[str, Any] | None = None
    footer_found: bool = False
    issues: list[ScanIssue] = field(default_factory=list)
    messages_recovered: int = 0
    channel_counts: dict[int, int] = field(default_factory=dict)
    bytes_unreadable: int = 0
    chunks: int = 0
    corrupt_chunks: int = 0

    def add(self, code: str, message: str) -> None:
        self.issues.append(ScanIssue(code, message))


class _Cursor:
    """Bounds-checked little-endian reads over ``buf[pos:end]``."""

    __slots__ = ("buf", "end", "pos")

    def __init__(self, buf: memoryview, pos: int, end: int) -> None:
        self.buf, self.pos, self.end = buf, pos, end

    def _take(self, n: int) -> int:
        if n < 0 or self.pos + n > self.end:
            raise MalformedError(f"field of {n} bytes overruns its record")
        start = self.pos
        self.pos += n
        return start

    def u16(self) -> int:
        return struct.unpack_from("<H", self.buf, self._take(2))[0]

    def u32(self) -> int:
        return struct.unpack_from("<I", self.buf, self._take(4))[0]

    def u64(self) -> int:
        return struct.unpack_from("<Q", self.buf, self._take(8))[0]

    def raw(self, n: int) -> memoryview:
        start = self._take(n)
        return self.buf[start : start + n]

    def string(self) -> str:
        try:
            return bytes(self.raw(self.u32())).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise MalformedError(f"string is not UTF-8: {exc}") from None


def _string_map(cur: _Cursor) -> dict[str, str]:
    length = cur.u32()
    start = cur._take(length)
    sub = _Cursor(cur.buf, start, start + length)
    out: dict[str, str] = {}
    while sub.pos < sub.end:
        key = sub.string()
        out[key] = sub.string()
    return out


def _parse_schema(cur: _Cursor) -> SchemaRec:
    sid = cur.u16()
    name = cur.string()
    encoding = cur.string()
    data = bytes(cur.raw(cur.u32()))
    return SchemaRec(sid, name, encoding, data)


def _parse_channel(cur: _Cursor) -> ChannelRec:
    cid = cur.u16()
    schema_id = cur.u16()
    topic = cur.string()
    encoding = cur.string()
    metadata = _string_map(cur)
    return ChannelRec(cid, schema_id, topic, encoding, metadata)


def decompress_chunk(compression: str, data: memoryview | bytes, uncompressed_size: int) -> bytes:
    """Decompress chunk records; raises MalformedError on any failure or size mismatch."""
    if uncompressed_size > MAX_CHUNK_BYTES:
        raise MalformedError(f"chunk claims {uncompressed_size} uncompressed bytes")
    try:
        if compression == "":
            out = bytes(data)
        elif compression == "zstd":
            import zstandard

            # A streaming decompressor sizes its output by the data, not by a (maybe damaged)
            # frame header, so damage cannot make it allocate huge buffers.
            out = zstandard.ZstdDecompressor().decompressobj().decompress(bytes(data))
        elif compression == "lz4":
            import lz4.frame

            out = lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=uncompressed_size + 1)
        else:
            raise MalformedError(f"unsupported chunk compression {compression!r}")
    except MalformedError:
        raise
    except Exception as exc:  # zstd/lz4 errors have no common base class
        raise MalformedError(f"{compression} decompression failed: {exc}") from None
    if len(out) != uncompressed_size:
        raise MalformedError(f"chunk decompressed to {len(out)} bytes, header says {uncompressed_size}")
    return out


@dataclass(frozen=True)
class _Chunk:
    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    records: memoryview


def _parse_chunk(cur: _Cursor) -> _Chunk:
    start_time, end_time, size, crc = cur.u64(), cur.u64(), cur.u64(), cur.u32()
    compression = cur.string()
    records = cur.raw(cur.u64())
    return _Chunk(start_time, end_time, size, crc, compression, records)


def chunk_records(buf: memoryview, chunk_offset: int) -> bytes:
    """Uncompressed, CRC-checked records of the chunk whose record starts at ``chunk_offset``."""
    cur = _Cursor(buf, chunk_offset, len(buf))
    if cur.raw(1)[0] != OP_CHUNK:
        raise MalformedError("no chunk record at the referenced offset")
    length = cur.u64()
    cur = _Cursor(buf, cur.pos, cur.pos + length)
    chunk = _parse_chunk(cur)
    data = decompress_chunk(chunk.compression, chunk.records, chunk.uncompressed_size)
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise MalformedError("chunk CRC mismatch")
    return data


# A message sink gets (channel, log_time, publish_time, sequence, payload, ref) per message.
MessageSink = Callable[[ChannelRec, int, int, int, memoryview, MessageRef], None]


class Scanner:
    """One sequential pass over a file; call :meth:`scan` once."""

    def __init__(self, path: Path, sink: MessageSink) -> None:
        self.result = ScanResult(path=Path(path))
        self._sink = sink

    # -- entry point ---------------------------------------------------------------------------
    def scan(self) -> ScanResult:
        res = self.result
        try:
            with open(res.path, "rb") as fh:
                size = fh.seek(0, 2)
                res.file_size = size
                fh.seek(0)
                head = fh.read(len(MAGIC))
                if head != MAGIC:
                    if MAGIC.startswith(head):  # includes the empty file: cut off at the start
                        res.add(CODE_TRUNCATED, f"file is truncated: only {size} bytes, no MCAP records")
                    else:
                        res.add(CODE_NOT_MCAP, "not an MCAP file (no MCAP magic at the start)")
                    res.bytes_unreadable = size
                    return res
                with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                    view = memoryview(mm)
                    try:
                        self._scan(view)
                    finally:
                        view.release()
        except OSError as exc:
            res.add(CODE_IO, f"cannot read file: {exc.strerror or exc}")
        return res

    # -- records ---------------------------------------------------------------------------------
    def _scan(self, buf: memoryview) -> None:
        res = self.result
        size = len(buf)
        pos = len(MAGIC)
        good_end = pos  # end of the last record read intact
        data_end_seen = False
        summary_start = 0
        while True:
            if pos + 9 > size:
                self._truncated(buf, pos, good_end, "the file ends without an MCAP footer")
                return
            opcode = buf[pos]
            length = struct.unpack_from("<Q", buf, pos + 1)[0]
            body_start = pos + 9
            body_end = body_start + length
            if body_end > size:
                self._truncated(buf, pos, good_end, f"a record at byte {pos} runs past the end of the file")
                return
            cur = _Cursor(buf, body_start, body_end)
            try:
                if opcode == OP_HEADER:
                    res.profile, res.library = cur.string(), cur.string()
                elif opcode == OP_SCHEMA:
                    self._add_schema(_parse_schema(cur), pos)
                elif opcode == OP_CHANNEL:
                    self._add_channel(_parse_channel(cur), pos)
                elif opcode == OP_MESSAGE:
                    self._message(buf, cur, -1)
                elif opcode == OP_CHUNK:
                    self._chunk(buf, cur, pos, body_end)
                elif opcode == OP_METADATA:
                    name = cur.string()
                    res.metadata.append((name, _string_map(cur)))
                elif opcode == OP_ATTACHMENT:
                    self._attachment(buf, cur, body_start, pos)
                elif opcode == OP_STATISTICS:
                    res.statistics = self._statistics(cur)
                elif opcode == OP_DATA_END:
                    crc = cur.u32()
                    data_end_seen = True
                    summary_start = body_end
                    if crc != 0 and zlib.crc32(buf[:pos]) != crc:
                        res.add(CODE_CORRUPT, "data section CRC mismatch (bytes of the data section changed)")
                elif opcode == OP_FOOTER:
                    self._footer(buf, cur, pos, summary_start if data_end_seen else 0)
                    return
                # Index, summary-offset and unknown records are skipped, as the spec allows.
            except MalformedError as exc:
                res.add(CODE_CORRUPT, f"malformed record (opcode 0x{opcode:02x}) at byte {pos}: {exc}")
            pos = body_end
            good_end = pos

    def _truncated(self, buf: memoryview, pos: int, good_end: int, why: str) -> None:
        res = self.result
        size = len(buf)
        # A valid end magic with a broken record chain means damage inside, not a cut-off file.
        if size >= 2 * len(MAGIC) and bytes(buf[size - len(MAGIC) :]) == MAGIC:
            res.add(CODE_CORRUPT, f"record structure broken at byte {pos} ({why})")
        else:
            res.add(CODE_TRUNCATED, f"file is truncated: {why}")
        res.bytes_unreadable += size - good_end

    def _add_schema(self, schema: SchemaRec, pos: int) -> None:
        known = self.result.schemas.get(schema.id)
        if known is not None and known != schema:
            raise MalformedError(f"schema id {schema.id} redefined differently")
        if schema.id == 0:
            raise MalformedError("schema id 0 is reserved")
        self.result.schemas[schema.id] = schema

    def _add_channel(self, channel: ChannelRec, pos: int) -> None:
        known = self.result.channels.get(channel.id)
        if known is not None and known != channel:
            raise MalformedError(f"channel id {channel.id} redefined differently")
        if channel.schema_id != 0 and channel.schema_id not in self.result.schemas:
            raise MalformedError(f"channel {channel.topic!r} refers to unknown schema id {channel.schema_id}")
        self.result.channels[channel.id] = channel

    def _message(self, buf: memoryview, cur: _Cursor, chunk_offset: int) -> None:
        channel_id = cur.u16()
        sequence = cur.u32()
        log_time = cur.u64()
        publish_time = cur.u64()
        start = cur.pos
        channel = self.result.channels.get(channel_id)
        if channel is None:
            raise MalformedError(f"message on unknown channel id {channel_id}")
        ref = MessageRef(chunk_offset, start, cur.end - start)
        self.result.messages_recovered += 1
        self.result.channel_counts[channel_id] = self.result.channel_counts.get(channel_id, 0) + 1
        self._sink(channel, log_time, publish_time, sequence, buf[start : cur.end], ref)

    def _chunk(self, buf: memoryview, cur: _Cursor, pos: int, body_end: int) -> None:
        res = self.result
        res.chunks += 1
        try:
            chunk = _parse_chunk(cur)
            data = decompress_chunk(chunk.compression, chunk.records, chunk.uncompressed_size)
            if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
                raise MalformedError("CRC mismatch")
        except MalformedError as exc:
            res.corrupt_chunks += 1
            res.bytes_unreadable += body_end - pos
            res.add(CODE_CORRUPT_CHUNK, f"chunk at byte {pos} is corrupt ({exc}); its messages are lost")
            return
        inner = memoryview(data)
        # Parse all records first so that a damaged chunk never half-delivers its messages.
        records: list[tuple[int, _Cursor]] = []
        ipos = 0
        while ipos < len(inner):
            if ipos + 9 > len(inner):
                raise MalformedError("chunk records end inside a record header")
            opcode = inner[ipos]
            length = struct.unpack_from("<Q", inner, ipos + 1)[0]
            start, end = ipos + 9, ipos + 9 + length
            if end > len(inner):
                raise MalformedError("a record inside a chunk overruns the chunk")
            records.append((opcode, _Cursor(inner, start, end)))
            ipos = end
        for opcode, rec in records:
            if opcode == OP_SCHEMA:
                self._add_schema(_parse_schema(rec), pos)
            elif opcode == OP_CHANNEL:
                self._add_channel(_parse_channel(rec), pos)
            elif opcode == OP_MESSAGE:
                self._message(inner, rec, pos)

    def _attachment(self, buf: memoryview, cur: _Cursor, body_start: int, pos: int) -> None:
        cur.u64(), cur.u64()
        cur.string(), cur.string()
        cur.raw(cur.u64())
        crc_pos = cur.pos
        crc = cur.u32()
        if crc != 0 and zlib.crc32(buf[body_start:crc_pos]) != crc:
            self.result.add(CODE_CORRUPT, f"attachment at byte {pos}: CRC mismatch")

    def _statistics(self, cur: _Cursor) -> dict[str, Any]:
        stats: dict[str, Any] = {
            "message_count": cur.u64(),
            "schema_count": cur.u16(),
            "channel_count": cur.u32(),
            "attachment_count": cur.u32(),
            "metadata_count": cur.u32(),
            "chunk_count": cur.u32(),
            "message_start_time": cur.u64(),
            "message_end_time": cur.u64(),
        }
        length = cur.u32()
        start = cur._take(length)
        sub = _Cursor(cur.buf, start, start + length)
        counts: dict[int, int] = {}
        while sub.pos < sub.end:
            cid = sub.u16()
            counts[cid] = sub.u64()
        stats["channel_message_counts"] = counts
        return stats

    def _footer(self, buf: memoryview, cur: _Cursor, pos: int, summary_start_seen: int) -> None:
        res = self.result
        summary_start, _summary_offset_start, crc = cur.u64(), cur.u64(), cur.u32()
        end = cur.end
        if bytes(buf[end : end + len(MAGIC)]) != MAGIC:
            res.add(CODE_CORRUPT, "no MCAP magic after the footer")
        elif end + len(MAGIC) != len(buf):
            res.add(CODE_CORRUPT, f"{len(buf) - end - len(MAGIC)} bytes of garbage after the end magic")
        if summary_start and summary_start != summary_start_seen:
            res.add(CODE_CORRUPT, "footer summary offset does not match the file layout")
        elif crc != 0:
            crc_from = summary_start if summary_start else pos
            if zlib.crc32(buf[crc_from : pos + 1 + 8 + 8 + 8]) != crc:
                res.add(CODE_CORRUPT, "summary CRC mismatch (index or footer damaged)")
        res.footer_found = True
        stats = res.statistics
        lost_chunks = any(i.code == CODE_CORRUPT_CHUNK for i in res.issues)
        if stats is not None and not lost_chunks and stats["message_count"] != res.messages_recovered:
            res.add(
                CODE_CORRUPT,
                f"summary lists {stats['message_count']} messages, "
                f"the data section has {res.messages_recovered}",
            )


def scan(path: str | Path, sink: MessageSink) -> ScanResult:
    """Scan ``path``, handing every recovered message to ``sink``; never raises for file content."""
    return Scanner(Path(path), sink).scan()


class PayloadLoader:
    """Loads message payloads lazily by :class:`MessageRef`, caching the last chunk used."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fh: Any = None
        self._mm: mmap.mmap | None = None
        self._cached: tuple[int, bytes] | None = None

    def _buf(self) -> memoryview:
        if self._mm is None:
            self._fh = open(self.path, "rb")  # noqa: SIM115 - held open across load() calls
            self._mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        return memoryview(self._mm)

    def load(self, ref: MessageRef) -> bytes:
        buf = self._buf()
        try:
            if ref.chunk_offset < 0:
                return bytes(buf[ref.start : ref.start + ref.length])
            if self._cached is None or self._cached[0] != ref.chunk_offset:
                self._cached = (ref.chunk_offset, chunk_records(buf, ref.chunk_offset))
            return self._cached[1][ref.start : ref.start + ref.length]
        finally:
            buf.release()

    def close(self) -> None:
        self._cached = None
        if self._mm is not None:
            self._mm.close()
            self._mm = None
        if self._fh is not None:
            self._fh.close()
            self._fh = None
