"""Scanning MCAP files whose writer died: the whole records of a file without summary or footer.

:func:`complete_length` walks the record headers of a file to find where its whole records
end and whether it has its footer (a finished file); :func:`scan_mcap` reads those records
(schemas, channels, messages, metadata), checking chunk CRCs, for
:mod:`omni_humanoid_tools.bag.recovery`.
"""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from omni_humanoid_tools.errors import NotABagError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")


def complete_length(stream: IO[bytes], size: int) -> tuple[int, bool]:
    """Bytes of ``stream`` made of whole records, and whether a footer (file end) was found."""
    stream.seek(0)
    magic = stream.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        if len(magic) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(magic):
            return 0, False  # killed before the magic reached the file: nothing in it
        raise NotABagError("not an MCAP file (bad magic)")
    pos = len(MCAP_MAGIC)
    while True:
        head = stream.read(_RECORD_HEADER.size)
        if len(head) < _RECORD_HEADER.size:
            return pos, False
        opcode, length = _RECORD_HEADER.unpack(head)
        end = pos + _RECORD_HEADER.size + length
        if end > size:
            return pos, False
        if opcode == Opcode.FOOTER:
            stream.seek(end)
            complete = stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
            return (end + len(MCAP_MAGIC), True) if complete else (pos, False)
        pos = end
        stream.seek(pos)


class _Prefix(io.RawIOBase):
    """The first ``limit`` bytes of a binary file, as a readable stream."""

    def __init__(self, stream: IO[bytes], limit: int) -> None:
        super().__init__()
        self._stream = stream
        self._left = limit
        stream.seek(0)

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        view = memoryview(buffer).cast("B")
        wanted = min(len(view), self._left)
        if wanted <= 0:
            return 0
        data = self._stream.read(wanted)
        view[: len(data)] = data
        self._left -= len(data)
        return len(data)


@dataclass
class McapScan:
    """What :func:`scan_mcap` could read from an MCAP file, in file order."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    complete: bool = False  # the file has its footer
    readable_bytes: int = 0  # leading bytes holding whole, valid records
    file_bytes: int = 0
    problem: str = ""  # why reading stopped early, if it did


def scan_mcap(path: Path, *, keep_messages: bool = True) -> McapScan:
    """Read every whole record of ``path``, even if the file lacks its summary and footer.

    A torn last record (the writer was killed mid-write) is skipped; a chunk that fails its
    CRC ends the scan there. With ``keep_messages`` false the messages are read and checked
    but not kept (``messages`` stays empty): a check of the whole file in little memory.

    Raises:
        NotABagError: the file is missing or not MCAP.
    """
    scan = McapScan()
    try:
        stream = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise NotABagError(f"cannot open {path}: {exc}") from None
    with stream:
        scan.file_bytes = path.stat().st_size
        try:
            length, scan.complete = complete_length(stream, scan.file_bytes)
        except NotABagError:
            raise NotABagError(f"{path} is not an MCAP file (bad magic)") from None
        reader = StreamReader(io.BufferedReader(_Prefix(stream, length)), validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Message):
                    if keep_messages:
                        scan.messages.append(record)
                elif isinstance(record, Channel):
                    scan.channels[record.id] = record
                elif isinstance(record, Schema):
                    scan.schemas[record.id] = record
                elif isinstance(record, Metadata):
                    scan.metadata.append(record)
        except EndOfFile:
            pass
        except Exception as exc:  # McapError, struct.error, a decompressor's error, ...
            # whatever the mcap library raises on bad bytes: the records end there
            scan.problem = (f"stopped at a damaged record: {type(exc).__name__}: "
                            f"{' '.join(str(exc).split())[:200]}")
            scan.complete = False
        scan.readable_bytes = length
    return scan
