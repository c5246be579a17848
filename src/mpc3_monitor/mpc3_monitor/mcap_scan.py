"""Read what is intact in an MCAP file that was never finished (no summary, no footer, maybe a torn record).

The `mcap` library's StreamReader reads the file record by record from the start, chunks decoded and their CRCs
checked; it raises at the first record that is cut short or damaged, and everything read before that is kept.
(The library's indexed reader needs the summary that an unfinished file lacks.) A kill tears the file's end: a
record whose declared length runs past the end of the file is refused whole, chunk and all. rosbags writes its
chunks without CRCs, so a chunk damaged in place (not torn) cannot be told from a good one.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Channel, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader

MAGIC = b"\x89MCAP0\r\n"
# Reading stops at the first of these: the file ends inside a record (McapError's EndOfFile, or struct.error
# where a fixed field is cut), a record longer than the file (RecordLengthLimitExceeded), a chunk that fails its
# CRC (CRCValidationError, a ValueError) or fields that do not decode (UnicodeDecodeError, a ValueError).
_DAMAGE = (McapError, struct.error, ValueError)

__all__ = ["Channel", "Message", "NotMcapError", "ScanResult", "Schema", "scan_mcap"]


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


class NotMcapError(ValueError):
    """The file does not start with the MCAP magic: nothing in it can be recovered."""


def scan_mcap(path: str | Path) -> ScanResult:
    """Every intact schema, channel and message of `path`, in file order; NotMcapError for a file that is none."""
    path = Path(path)
    result = ScanResult(file_size=path.stat().st_size)
    with path.open("rb") as stream:
        if stream.read(len(MAGIC)) != MAGIC:
            raise NotMcapError(f"{path}: not an MCAP file (no MCAP magic in its first 8 of {result.file_size} "
                               "bytes)")
        stream.seek(0)
        result.valid_bytes = len(MAGIC)
        # record_size_limit: a torn length field must not make the reader allocate more than the file holds
        reader = StreamReader(stream, validate_crcs=True, record_size_limit=result.file_size)
        try:
            for record in reader.records:
                if isinstance(record, Message):
                    result.messages.append(record)
                elif isinstance(record, Channel):
                    result.channels[record.id] = record
                elif isinstance(record, Schema):
                    result.schemas[record.id] = record
                elif isinstance(record, Header):
                    result.profile = record.profile
                elif isinstance(record, Footer):
                    result.complete = True
                # a chunk's records come once the whole chunk was read and checked: the stream is past its end
                result.valid_bytes = stream.tell()
        except InvalidMagic:
            # the footer's trailing magic is missing or wrong: everything up to the footer was read
            result.stop_reason = "no MCAP magic after the footer"
            return result
        except _DAMAGE as exc:
            at_end = result.valid_bytes >= result.file_size
            result.stop_reason = ("end of data" if at_end else
                                  f"record cut short or damaged at offset {result.valid_bytes}"
                                  + (f": {exc}" if str(exc) else ""))
            return result
    result.stop_reason = "footer"
    return result
