"""Reading a .fcb stream: the signature and header first, then the packets that follow."""

from __future__ import annotations

import os
from typing import BinaryIO, Iterator

from codec.bitstream.container import RawPacket, read_packets, read_signature
from codec.bitstream.packets import StreamHeader
from codec.bitstream.syntax import SIGNATURE, PacketType
from codec.errors import BitstreamError
from codec.files.atomic import InputFile


class FcbReader(InputFile):
    """Opens a .fcb stream (a path, ``-`` for standard input, or a binary stream).

    The signature and the HEADER packet are read at once, so ``header`` is available and a
    stream that is not .fcb, damaged in its header, or of another major version fails here with
    a :class:`BitstreamError`.  Iterating yields the remaining packets as :class:`RawPacket`.
    """

    def __init__(self, source: str | os.PathLike | BinaryIO):
        super().__init__(source, BitstreamError)
        try:
            read_signature(self._stream, self.name)
            self._packets = read_packets(self._stream, self.name)
            try:
                first = next(self._packets)
            except StopIteration:
                raise BitstreamError(f"{self.name}: truncated stream: no header packet") from None
            if first.type != PacketType.HEADER:
                raise BitstreamError(f"{self.name}: the first packet is {first.type_name}, not HEADER")
            if not first.crc_ok:
                raise BitstreamError(f"{self.name}: the stream header is damaged (CRC mismatch)")
            self.header_packet = first
            self.header = StreamHeader.from_payload(first.payload, self.name)
        except BaseException:
            self.close()
            raise

    @property
    def header_bytes(self) -> int:
        """Bytes of the signature and the header packet."""
        return len(SIGNATURE) + self.header_packet.size

    def __iter__(self) -> Iterator[RawPacket]:
        return self._packets

