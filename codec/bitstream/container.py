"""Packet framing of .fcb streams: writing packets, reading them back with their CRC checked.

This layer knows the framing of :mod:`codec.bitstream.syntax` (type, length, payload, CRC) and
nothing of what payloads mean; :mod:`codec.bitstream.packets` turns payloads into values.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import BinaryIO, Iterator

from codec.bitstream.syntax import (
    MAX_PAYLOAD,
    SHORT_FRAME,
    SIGNATURE,
    PacketHead,
    PacketType,
)
from codec.errors import BitstreamError


def _crc8_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return table


_CRC8 = _crc8_table()


def crc8(data: bytes) -> int:
    """CRC-8 with polynomial x^8 + x^2 + x + 1 (0x07), initial value 0, no reflection."""
    crc = 0
    for byte in data:
        crc = _CRC8[crc ^ byte]
    return crc


#: The packet types framed with CRC-8: the small, frequent ones.
SHORT_CRC_TYPES = (PacketType.FRAME, PacketType.BASE)


def crc_size(ptype: int) -> int:
    """Bytes of CRC that follow a packet of type ``ptype``: 1 for FRAME and BASE, 4 for the others."""
    return 1 if ptype in SHORT_CRC_TYPES else 4


def packet_crc(ptype: int, head_and_payload: bytes) -> int:
    """The CRC of a packet over its type, length and payload bytes."""
    return crc8(head_and_payload) if ptype in SHORT_CRC_TYPES else zlib.crc32(head_and_payload)


def build_packet(ptype: int, payload: bytes) -> bytes:
    """The bytes of one packet: head, payload and CRC (a FRAME under 128 bytes takes the short head)."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds MAX_PAYLOAD")
    if ptype == PacketType.FRAME and len(payload) < SHORT_FRAME:
        head = PacketHead.build({"type": SHORT_FRAME | len(payload), "length": None})
    else:
        head = PacketHead.build({"type": int(ptype), "length": len(payload)})
    body = head + payload
    return body + packet_crc(ptype, body).to_bytes(crc_size(ptype), "little")


@dataclass
class RawPacket:
    """A packet as read: where it starts, its type, payload, and whether its CRC matched."""

    offset: int
    type: int
    payload: bytes
    head_size: int
    crc_ok: bool

    @property
    def size(self) -> int:
        """Total bytes of the packet: head, payload and CRC."""
        return self.head_size + len(self.payload) + crc_size(self.type)

    @property
    def type_name(self) -> str:
        try:
            return PacketType(self.type).name
        except ValueError:
            return f"UNKNOWN_{self.type:#04x}"


def read_signature(stream: BinaryIO, name: str) -> None:
    """Consume the stream signature, raising :class:`BitstreamError` if it is wrong."""
    sig = stream.read(len(SIGNATURE))
    if sig != SIGNATURE:
        raise BitstreamError(f"{name}: not a .fcb stream (bad signature)")


#: How far past a damaged packet a reader looks for the next intact packet, and the largest
#: packet it accepts there (bytes; spec §6 step 6).
RESYNC_WINDOW = 1 << 18
#: The packet types a reader resynchronises on.
RESYNC_TYPES = (PacketType.FRAME, PacketType.KEYFRAME, PacketType.BASE, PacketType.END)


class _Lookahead:
    """The unread bytes of a stream, read in chunks as far ahead as a caller needs."""

    def __init__(self, stream: BinaryIO, offset: int):
        self._stream, self.data, self.offset, self.eof = stream, bytearray(), offset, False

    def have(self, n: int) -> bool:
        """True when at least ``n`` bytes are buffered (reading more as needed)."""
        while len(self.data) < n and not self.eof:
            chunk = self._stream.read(max(65536, n - len(self.data)))
            if not chunk:
                self.eof = True
            self.data += chunk
        return len(self.data) >= n

    def consume(self, n: int) -> None:
        del self.data[:n]
        self.offset += n


def _frame(buf: _Lookahead, at: int) -> tuple[int, int, int] | None:
    """(type, head size, payload length) of a packet head at ``at``; None if it cannot frame."""
    if not buf.have(at + 1):
        return None
    first = buf.data[at]
    if first >= SHORT_FRAME:
        return PacketType.FRAME, 1, first & 0x7F
    length, shift = 0, 0
    for i in range(4):
        if not buf.have(at + 2 + i):
            return None
        b = buf.data[at + 1 + i]
        length |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return (first, 2 + i, length) if length <= MAX_PAYLOAD else None
    return None


def _verified(buf: _Lookahead, at: int) -> int | None:
    """Size of the packet at ``at`` if it frames and its CRC matches, else None."""
    framed = _frame(buf, at)
    if framed is None:
        return None
    ptype, head, length = framed
    size = head + length + crc_size(ptype)
    if not buf.have(at + size):
        return None
    body = bytes(buf.data[at : at + head + length])
    crc = int.from_bytes(buf.data[at + head + length : at + size], "little")
    return size if packet_crc(ptype, body) == crc else None


def _resync(buf: _Lookahead, start: int) -> int | None:
    """The first offset from ``start`` to RESYNC_WINDOW where an intact FRAME, KEYFRAME, BASE or END
    packet of at most RESYNC_WINDOW bytes begins that is followed by another intact packet or by
    the end of the stream."""
    for at in range(start, RESYNC_WINDOW + 1):
        if not buf.have(at + 1):
            return None
        framed = _frame(buf, at)
        if framed is None or framed[0] not in RESYNC_TYPES:
            continue
        if framed[1] + framed[2] + crc_size(framed[0]) > RESYNC_WINDOW:
            continue
        size = _verified(buf, at)
        if size is not None and (_verified(buf, at + size) is not None or not buf.have(at + size + 1)):
            return at
    return None


def read_packets(stream: BinaryIO, name: str, offset: int = len(SIGNATURE)) -> Iterator[RawPacket]:
    """Yield the packets of a stream whose signature has been read, in order.

    A packet whose CRC does not match is yielded with ``crc_ok`` False and the reader
    resynchronises (spec §6 step 6): it continues after the damaged packet if an intact packet
    follows there, else at the first later offset where an intact packet begins that is followed
    by another intact packet or by the end of the stream.  A stream cut inside a packet, or
    damage with no intact pair of packets after it, ends with a :class:`BitstreamError`.
    """
    buf = _Lookahead(stream, offset)
    while buf.have(1):
        framed = _frame(buf, 0)
        if framed is None:
            problem = _unframed(buf)
            if problem == "truncated packet":
                raise BitstreamError(f"{name}: truncated packet at offset {buf.offset}")
            yield RawPacket(buf.offset, buf.data[0], b"", 1, False)
            resume = _resync(buf, 1)
            if resume is None:
                raise BitstreamError(f"{name}: {problem} at offset {buf.offset} and no intact packet after it")
            buf.consume(resume)
            continue
        ptype, head, length = framed
        size = head + length + crc_size(ptype)
        inside = buf.have(size)
        if inside and _verified(buf, 0) == size:
            yield RawPacket(buf.offset, ptype, bytes(buf.data[head : head + length]), head, True)
            buf.consume(size)
            continue
        # Damaged, or running past the end: its length may be damaged too (spec §6 step 6).
        if inside and (_verified(buf, size) is not None or not buf.have(size + 1)):
            resume = size
        else:
            resume = _resync(buf, 1)
            if resume is None and not inside:
                raise BitstreamError(f"{name}: truncated packet at offset {buf.offset}")
        yield RawPacket(buf.offset, ptype, bytes(buf.data[head : head + min(length, max(0, len(buf.data) - head))]),
                        head, False)
        if resume is None:
            raise BitstreamError(f"{name}: damaged packet at offset {buf.offset} and no intact packet after it")
        buf.consume(resume)


def _unframed(buf: _Lookahead) -> str:
    """Why the head at the start of ``buf`` cannot frame a packet."""
    n = len(buf.data)
    if buf.eof and all(b & 0x80 for b in buf.data[1:n]) and n <= 4:
        return "truncated packet"
    if n >= 5 and all(b & 0x80 for b in buf.data[1:5]):
        return "oversized length field in the packet"
    return f"packet length over the {MAX_PAYLOAD}-byte limit in the packet"
