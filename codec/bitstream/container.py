"""Packet framing of .fcb streams: writing packets, reading them back with their CRC checked.

This layer knows the framing of :mod:`codec.bitstream.syntax` (type, length, payload, CRC) and
nothing of what payloads mean; :mod:`codec.bitstream.packets` turns payloads into values.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import BinaryIO, Iterator

from construct import ConstructError, VarInt

from codec.bitstream.syntax import MAX_PAYLOAD, SHORT_FRAME, SIGNATURE, PacketHead, PacketType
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


def crc_size(ptype: int) -> int:
    """Bytes of CRC that follow a packet of type ``ptype``: 1 for FRAME, 4 for the others."""
    return 1 if ptype == PacketType.FRAME else 4


def packet_crc(ptype: int, head_and_payload: bytes) -> int:
    """The CRC of a packet over its type, length and payload bytes."""
    return crc8(head_and_payload) if ptype == PacketType.FRAME else zlib.crc32(head_and_payload)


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


def _read_exact(stream: BinaryIO, n: int) -> bytes | None:
    data = stream.read(n)
    return data if len(data) == n else None


def read_packets(stream: BinaryIO, name: str, offset: int = len(SIGNATURE)) -> Iterator[RawPacket]:
    """Yield the packets of a stream whose signature has been read, in order.

    A packet whose CRC does not match is yielded with ``crc_ok`` False: the caller decides
    whether to conceal it or stop.  A stream cut inside a packet ends with a
    :class:`BitstreamError` naming the offset.
    """
    while True:
        first = stream.read(1)
        if not first:
            return
        ptype = first[0]
        length_bytes = b""
        while ptype < SHORT_FRAME:
            b = stream.read(1)
            if not b:
                raise BitstreamError(f"{name}: truncated packet at offset {offset}")
            length_bytes += b
            if not b[0] & 0x80:
                break
            if len(length_bytes) >= 4:
                raise BitstreamError(f"{name}: packet at offset {offset} has an oversized length field")
        if ptype >= SHORT_FRAME:
            ptype, length = PacketType.FRAME, first[0] & 0x7F
        else:
            try:
                length = VarInt.parse(length_bytes)
            except ConstructError:
                raise BitstreamError(f"{name}: bad length field at offset {offset}") from None
        if length > MAX_PAYLOAD:
            raise BitstreamError(f"{name}: packet at offset {offset} claims {length} bytes, over the {MAX_PAYLOAD} limit")
        payload = _read_exact(stream, length)
        crc_bytes = _read_exact(stream, crc_size(ptype)) if payload is not None else None
        if crc_bytes is None:
            raise BitstreamError(f"{name}: truncated packet at offset {offset}")
        body = first + length_bytes + payload
        ok = packet_crc(ptype, body) == int.from_bytes(crc_bytes, "little")
        packet = RawPacket(offset, ptype, payload, 1 + len(length_bytes), ok)
        yield packet
        offset += packet.size
