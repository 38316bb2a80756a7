"""Writing a .fcb stream packet by packet, counting the bytes of each component."""

from __future__ import annotations

from collections import Counter
from typing import BinaryIO

from codec.bitstream.container import build_packet
from codec.bitstream.packets import FrameParams, Keyframe, StreamHeader, end_payload
from codec.bitstream.syntax import SIGNATURE, PacketType


class FcbWriter:
    """Writes the signature and packets of one stream to a binary stream, in order.

    ``bytes_by_component`` counts what was written under the names the report uses:
    ``header`` (signature and header packet), ``keyframe`` (picture and fit bytes),
    ``params`` (frame parameters) and ``overhead`` (framing, CRCs, frame numbers, end packet).
    """

    def __init__(self, stream: BinaryIO):
        self._stream = stream
        self.bytes_by_component: Counter[str] = Counter()
        self.frames_written = 0

    def _packet(self, ptype: PacketType, payload: bytes) -> int:
        data = build_packet(ptype, payload)
        self._stream.write(data)
        return len(data)

    def header(self, header: StreamHeader) -> None:
        self._stream.write(SIGNATURE)
        self.bytes_by_component["header"] += len(SIGNATURE) + self._packet(PacketType.HEADER, header.to_payload())

    def keyframe(self, keyframe: Keyframe) -> None:
        size = self._packet(PacketType.KEYFRAME, keyframe.to_payload())
        content = len(keyframe.image) + len(keyframe.fit)
        self.bytes_by_component["keyframe"] += content
        self.bytes_by_component["overhead"] += size - content

    def frame(self, frame_number: int, params: bytes = b"") -> None:
        size = self._packet(PacketType.FRAME, FrameParams(frame_number % 256, params).to_payload())
        self.bytes_by_component["params"] += len(params)
        self.bytes_by_component["overhead"] += size - len(params)
        self.frames_written += 1

    def end(self) -> None:
        self.bytes_by_component["overhead"] += self._packet(PacketType.END, end_payload(self.frames_written))

    @property
    def total_bytes(self) -> int:
        return sum(self.bytes_by_component.values())
