"""Writing a .fcb stream packet by packet, counting the bytes of each component."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from typing import BinaryIO

from codec.bitstream.container import build_packet
from codec.bitstream.packets import BasePicture, FrameGroup, Keyframe, StreamHeader, end_payload
from codec.bitstream.params import level_frames, pack_group
from codec.bitstream.syntax import MAX_GROUP_FRAMES, SIGNATURE, PacketType


class FcbWriter:
    """Writes the signature and packets of one stream to a binary stream, in order.

    Frames are grouped ``frames_per_packet`` to a FRAME packet (spec §5); a keyframe or the end
    of the stream closes the group early.  In a MODEL group the frames that carry levels must be
    those the header's level_interval names (:func:`codec.bitstream.params.level_frames`).
    ``bytes_by_component`` counts what was written under
    the names the report uses: ``header`` (signature and header packet), ``keyframe`` (picture
    and fit bytes), ``params`` (frame parameters: each packet's arithmetic code), ``base``
    (base-layer pictures, spec §4.4) and ``overhead`` (framing, CRCs, frame numbers and counts,
    end packet).
    """

    def __init__(self, stream: BinaryIO, frames_per_packet: int = 1):
        if not 1 <= frames_per_packet <= MAX_GROUP_FRAMES:
            raise ValueError(f"frames_per_packet {frames_per_packet} is outside 1-{MAX_GROUP_FRAMES}")
        self._stream = stream
        self.frames_per_packet = frames_per_packet
        self.bytes_by_component: Counter[str] = Counter()
        self.frames_written = 0
        self._group: list[dict | None] = []  # fields of the frames not yet written
        self._group_start = 0
        self._level_interval = 1

    def _packet(self, ptype: PacketType, payload: bytes) -> int:
        data = build_packet(ptype, payload)
        self._stream.write(data)
        return len(data)

    def header(self, header: StreamHeader) -> None:
        """Write the signature and the HEADER, with this writer's group length (spec §5.3)."""
        self._stream.write(SIGNATURE)
        self._level_interval = header.level_interval
        header = replace(header, group_frames=self.frames_per_packet)
        self.bytes_by_component["header"] += len(SIGNATURE) + self._packet(PacketType.HEADER, header.to_payload())

    def keyframe(self, keyframe: Keyframe) -> None:
        self.flush()
        size = self._packet(PacketType.KEYFRAME, keyframe.to_payload())
        content = len(keyframe.image) + len(keyframe.fit)
        self.bytes_by_component["keyframe"] += content
        self.bytes_by_component["overhead"] += size - content

    def base(self, picture: BasePicture) -> None:
        """Write a BASE packet now: before the FRAME packet of the group that will hold its frame
        (spec §4.4), so a group's base pictures precede it."""
        size = self._packet(PacketType.BASE, picture.to_payload())
        self.bytes_by_component["base"] += len(picture.image)
        self.bytes_by_component["overhead"] += size - len(picture.image)

    @property
    def group_length(self) -> int:
        """Frames in the group not yet written."""
        return len(self._group)

    def closes_group(self, frame_number: int) -> bool:
        """Whether :meth:`frame` of ``frame_number`` writes a FRAME packet: it completes the
        group, or does not follow the group's last frame."""
        if self._group and frame_number != self._group_start + len(self._group):
            return True
        return len(self._group) + 1 == self.frames_per_packet

    def frame(self, frame_number: int, fields: dict | str | None = None) -> None:
        """Add a frame to the current group: its number and, in MODEL mode, its parameters'
        fields (:func:`codec.bitstream.params.frame_fields`), or :data:`INTERPOLATED` for a frame
        between two that carry levels; None: no parameters.  A frame that does not follow the
        group's last one starts a new group."""
        if self._group and frame_number != self._group_start + len(self._group):
            self.flush()
        if not self._group:
            self._group_start = frame_number
        self._group.append(fields)
        self.frames_written += 1
        if len(self._group) == self.frames_per_packet:
            self.flush()

    def flush(self) -> None:
        """Write the frames grouped so far as one FRAME packet (nothing if there are none)."""
        if not self._group:
            return
        coded = [i for i, fields in enumerate(self._group) if isinstance(fields, dict)]
        model = any(fields is not None for fields in self._group)
        if model and coded != level_frames(len(self._group), self._level_interval):
            raise ValueError(f"frames {coded} of a group of {len(self._group)} carry levels, not those of "
                             f"level interval {self._level_interval}")
        params = pack_group([self._group[i] for i in coded], len(self._group), self.frames_per_packet)
        size = self._packet(PacketType.FRAME,
                            FrameGroup(self._group_start % 256, len(self._group), params).to_payload())
        self.bytes_by_component["params" if model else "overhead"] += len(params)  # else the group length alone
        self.bytes_by_component["overhead"] += size - len(params)
        self._group = []

    def end(self) -> None:
        self.flush()
        self.bytes_by_component["overhead"] += self._packet(PacketType.END, end_payload(self.frames_written))

    @property
    def total_bytes(self) -> int:
        return sum(self.bytes_by_component.values())
