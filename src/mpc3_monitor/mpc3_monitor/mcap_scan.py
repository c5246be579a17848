"""Read what is intact in an MCAP file that was never finished (no summary, no footer, maybe a torn record).

The file is read record by record from the start; the scan stops at the first record that is cut short or
fails its CRC. Chunks are decoded (none, lz4 or zstd) and their schemas, channels and messages kept.
"""

from __future__ import annotations

import struct
import sys
from binascii import crc32
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class Message:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class ScanResult:
    profile: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    complete: bool = False  # a footer was found: the file was closed properly
    valid_bytes: int = 0  # offset after the last intact record
    file_size: int = 0
    stop_reason: str = ""


class _Cursor:
    def __init__(self, data: bytes | memoryview, pos: int = 0):
        self.data = memoryview(data)
        self.pos = pos

    def take(self, n: int) -> memoryview:
        if self.pos + n > len(self.data):
            raise EOFError
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return struct.unpack("<H", self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.take(4))[0]

    def u64(self) -> int:
        return struct.unpack("<Q", self.take(8))[0]

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode()

    def bytes_(self) -> bytes:
        return bytes(self.take(self.u32()))

    def at_end(self) -> bool:
        return self.pos >= len(self.data)


def _records(cur: _Cursor) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, body, end offset) of each complete record; stops at the first one cut short."""
    while not cur.at_end():
        start = cur.pos
        try:
            op = cur.take(1)[0]
            body = cur.take(cur.u64())
        except EOFError:
            cur.pos = start
            return
        yield op, body, cur.pos


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        if sys.version_info >= (3, 14):
            from compression import zstd
        else:
            from backports import zstd
        return zstd.decompress(data)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _handle(op: int, body: memoryview, result: ScanResult) -> None:
    rec = _Cursor(body)
    if op == OP_SCHEMA:
        sid = rec.u16()
        result.schemas[sid] = Schema(sid, rec.string(), rec.string(), rec.bytes_())
    elif op == OP_CHANNEL:
        cid, sid, topic, enc = rec.u16(), rec.u16(), rec.string(), rec.string()
        meta_len = rec.u32()
        meta = _Cursor(rec.take(meta_len))
        metadata: dict[str, str] = {}
        while not meta.at_end():
            key = meta.string()
            metadata[key] = meta.string()
        result.channels[cid] = Channel(cid, sid, topic, enc, metadata)
    elif op == OP_MESSAGE:
        cid, seq, log_time, pub_time = rec.u16(), rec.u32(), rec.u64(), rec.u64()
        result.messages.append(Message(cid, seq, log_time, pub_time, bytes(body[rec.pos:])))


def _chunk_records(body: memoryview) -> list[tuple[int, memoryview]]:
    rec = _Cursor(body)
    rec.u64(), rec.u64()  # message start / end time
    size, crc = rec.u64(), rec.u32()
    compression = rec.string()
    payload = bytes(rec.take(rec.u64()))
    raw = _decompress(payload, compression, size)
    if len(raw) != size or (crc and crc32(raw) != crc):
        raise ValueError("chunk size or CRC mismatch")
    inner = _Cursor(raw)
    out = [(op, b) for op, b, _ in _records(inner)]
    if not inner.at_end():
        raise ValueError("torn record inside a chunk")
    return out


class NotMcapError(ValueError):
    """The file does not start with the MCAP magic: nothing in it can be recovered."""


def scan_mcap(path: str | Path) -> ScanResult:
    """Every intact schema, channel and message of `path`, in file order; NotMcapError for a file that is none."""
    data = Path(path).read_bytes()
    result = ScanResult(file_size=len(data))
    if data[:8] != MAGIC:
        raise NotMcapError(f"{path}: not an MCAP file (no MCAP magic in its first 8 of {len(data)} bytes)")
    cur = _Cursor(data, 8)
    for op, body, end in _records(cur):
        try:
            if op == OP_HEADER:
                result.profile = _Cursor(body).string()
            elif op == OP_CHUNK:
                staged = ScanResult()
                for inner_op, inner_body in _chunk_records(body):
                    _handle(inner_op, inner_body, staged)
                result.schemas.update(staged.schemas)
                result.channels.update(staged.channels)
                result.messages.extend(staged.messages)
            elif op == OP_FOOTER:
                result.complete = True
                result.valid_bytes = end
                result.stop_reason = "footer"
                return result
            else:
                _handle(op, body, result)
        except (EOFError, ValueError, UnicodeDecodeError) as exc:
            result.stop_reason = f"damaged record (opcode 0x{op:02x}) at offset {cur.pos - len(body) - 9}: {exc}"
            return result
        result.valid_bytes = end
    result.stop_reason = "end of data" if cur.at_end() else f"record cut short at offset {cur.pos}"
    return result
