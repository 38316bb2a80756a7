"""One walk over the packets of a .fcb stream, in the order and with the frame numbers of the
decoding process (spec/bitstream.md §5 and §6).

:func:`walk_packets` turns the packets after the HEADER into typed events.  Every reader of a
stream walks it here — the decoder, the parameter trace, the packet listing (``fc-inspect``) and
the report's byte breakdown — so all of them number the frames alike, see the same gaps and stop
at the same place.  What each does with an event (decode a picture, list a row, count bytes) is
its own business; the walk parses the packet payloads (a malformed one raises
:class:`codec.errors.BitstreamError`, spec §6 step 10) and nothing inside ``fit`` or ``params``.

Events, in stream order:

* :class:`KeyframePacket`, :class:`FramePacket`, :class:`EndPacket`: an intact packet of that
  type, with the frames the stream shows missing before it (``missing``, a range: frames a
  decoder conceals, spec §6 steps 5, 5a and 7);
* :class:`BasePacket`: an intact BASE packet (spec §4.4): a base-layer picture for
  a frame a later FRAME packet codes; it changes no frame number;
* :class:`Duplicate`: an intact FRAME packet that repeats the group just numbered, or that
  is for frames among the last :data:`REPEAT_WINDOW` numbered (a retransmission that came late,
  §5): dropped;
* :class:`RepeatedKeyframe`: an intact KEYFRAME for a frame before the last KEYFRAME's, or
  with its payload (a retransmission, §4): dropped;
* :class:`Overclaim`: the next packet's ``missing`` frames would take the concealed frames past
  the bound of §6 step 11; a reader that outputs frames stops here (the walk goes on, for
  readers that list packets);
* :class:`Damaged`: a packet that is not intact (§6 steps 2 and 6);
* :class:`Skipped`: an intact packet of another type (a repeated HEADER, or a type this version
  does not define: §6 steps 3 and 9);
* :class:`Truncated`: the stream ends inside a packet, or damage has no intact packet after it
  (§6 step 8): the last event.

The walk ends after the END packet, or where the stream ends without one.  It holds a few
counters, whatever the stream's length: the gaps are ranges, produced lazily.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Union

from codec.bitstream.container import RawPacket
from codec.bitstream.packets import BasePicture, FrameGroup, Keyframe, next_frame_number, parse_end
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import PacketType
from codec.errors import BitstreamError

__all__ = [
    "KeyframePacket",
    "FramePacket",
    "EndPacket",
    "BasePacket",
    "Duplicate",
    "RepeatedKeyframe",
    "Overclaim",
    "Damaged",
    "Skipped",
    "Truncated",
    "Event",
    "walk_packets",
    "CONCEAL_ALLOWANCE",
    "CONCEAL_PER_FRAME",
    "conceal_bound",
    "REPEAT_WINDOW",
]

#: The bound on concealment of spec §6 step 11: a decoder conceals at most
#: CONCEAL_ALLOWANCE + CONCEAL_PER_FRAME x n frames in all, n the FRAME packets numbered so far.
#: 256 is one cycle of frame_lsb, the longest loss that FRAME packets alone can show (§5);
CONCEAL_ALLOWANCE = 256
#: 16 lets a sustained loss of 16 packets in 17 (94 %) of one-frame packets still be concealed,
#: while the frames a stream makes a decoder conceal stay proportional to the frames it codes.
CONCEAL_PER_FRAME = 16


#: A FRAME packet whose frame_lsb is that of one of the last this many frames numbered is for
#: frames already passed (spec §5): a retransmission that came late, within an RTT, far less than
#: this.  Read forward instead, it would leave a gap of more than 255 - REPEAT_WINDOW frames, and
#: a quarter of frame_lsb's cycle keeps gaps of up to 191 frames (6 s at 30 fps) detectable.
REPEAT_WINDOW = 64


def conceal_bound(coded: int) -> int:
    """The most frames a stream of ``coded`` numbered frames (in FRAME packets) may have
    concealed (§6 step 11)."""
    return CONCEAL_ALLOWANCE + CONCEAL_PER_FRAME * coded


@dataclass(frozen=True)
class KeyframePacket:
    """An intact KEYFRAME; ``missing`` are the frames before its frame_number that no packet
    showed (concealed after the keyframe is decoded, §6 step 5a)."""

    packet: RawPacket
    keyframe: Keyframe
    missing: range


@dataclass(frozen=True)
class FramePacket:
    """An intact FRAME: the full frame numbers of its group (§5), its ``params`` bytes, and the
    frames before it that were lost (``missing``)."""

    packet: RawPacket
    numbers: range
    params: bytes
    missing: range


@dataclass(frozen=True)
class EndPacket:
    """The intact END packet: the declared frame count, and the frames up to it that no packet
    showed (``missing``, §6 step 7)."""

    packet: RawPacket
    frame_count: int
    missing: range


@dataclass(frozen=True)
class BasePacket:
    """An intact BASE packet: a base-layer picture (spec §4.4)."""

    packet: RawPacket
    base: BasePicture


@dataclass(frozen=True)
class Duplicate:
    """An intact FRAME packet whose frame_lsb is that of the first frame of the group just
    numbered, or of one of the last REPEAT_WINDOW frames numbered: a retransmission of frames
    already passed (``numbers``, its group read back from the last frame), dropped (§5)."""

    packet: RawPacket
    numbers: range
    params: bytes


@dataclass(frozen=True)
class RepeatedKeyframe:
    """An intact KEYFRAME for a frame before the last KEYFRAME's, or with its payload: a
    retransmission, dropped (§4); it changes no frame number."""

    packet: RawPacket
    keyframe: Keyframe


@dataclass(frozen=True)
class Overclaim:
    """The packet that follows (``packet``) shows ``frames`` missing, more than the stream may
    make a decoder conceal: with ``coded`` FRAME packets numbered and ``concealed`` frames
    already missing, at most :attr:`bound` frames in all (§6 step 11)."""

    packet: RawPacket
    frames: range
    coded: int
    concealed: int

    @property
    def bound(self) -> int:
        return conceal_bound(self.coded)


@dataclass(frozen=True)
class Damaged:
    """A packet that is not intact: discarded (§6 step 6)."""

    packet: RawPacket


@dataclass(frozen=True)
class Skipped:
    """An intact packet that decoding skips: a later HEADER or a type this version does not define."""

    packet: RawPacket


@dataclass(frozen=True)
class Truncated:
    """The stream is cut inside a packet, or damaged with nothing intact after it; ``message``
    names the stream and the offset."""

    message: str


Event = Union[KeyframePacket, FramePacket, EndPacket, BasePacket, Duplicate, RepeatedKeyframe, Overclaim, Damaged,
              Skipped, Truncated]


def walk_packets(reader: FcbReader) -> Iterator[Event]:
    """The events of the packets after the HEADER of an opened stream (module docstring).

    The frame-number counter ``last`` of spec §5 starts at −1: a KEYFRAME sets it to
    max(last, frame_number − 1), a FRAME to the last frame number of its group; a FRAME whose
    frame_lsb is that of the first frame of the group numbered last (since the last KEYFRAME),
    or of one of the last REPEAT_WINDOW frames, is a duplicate and leaves it, and so does a
    repeated KEYFRAME.
    """
    name = reader.name
    last = -1
    group = range(0)  # the frames of the FRAME packet numbered last
    key: tuple[int, bytes] | None = None  # the last KEYFRAME's frame_number and payload
    coded = concealed = 0  # frames numbered in FRAME packets, and frames shown missing, so far
    packets = iter(reader)
    while True:
        try:
            packet = next(packets)
        except StopIteration:
            return
        except BitstreamError as exc:
            yield Truncated(str(exc))
            return
        if not packet.crc_ok:
            yield Damaged(packet)
            continue
        if packet.type == PacketType.KEYFRAME:
            keyframe = Keyframe.from_payload(packet.payload, name)
            # a writer's keyframes come in frame order: this one is a retransmission
            if key is not None and (keyframe.frame_number < key[0] or packet.payload == key[1]):
                yield RepeatedKeyframe(packet, keyframe)
                continue
            key = keyframe.frame_number, packet.payload
            event: Event = KeyframePacket(packet, keyframe, range(last + 1, keyframe.frame_number))
            last, group = max(last, keyframe.frame_number - 1), range(0)
        elif packet.type == PacketType.FRAME:
            frame = FrameGroup.from_payload(packet.payload, name, reader.header.group_frames)
            if group and frame.frame_lsb == group[0] % 256:
                yield Duplicate(packet, group, frame.params)
                continue
            passed = last - ((last - frame.frame_lsb) % 256)  # the last frame numbered with these low bits
            if passed >= 0 and passed > last - REPEAT_WINDOW:
                yield Duplicate(packet, range(passed, passed + frame.frame_count), frame.params)
                continue
            number = next_frame_number(last, frame.frame_lsb)
            group = range(number, number + frame.frame_count)
            event = FramePacket(packet, group, frame.params, range(last + 1, number))
            last, coded = group[-1], coded + len(group)
        elif packet.type == PacketType.BASE:
            yield BasePacket(packet, BasePicture.from_payload(packet.payload, name))
            continue
        elif packet.type == PacketType.END:
            frame_count = parse_end(packet.payload, name)
            event = EndPacket(packet, frame_count, range(last + 1, frame_count))
        else:
            yield Skipped(packet)
            continue
        if concealed + len(event.missing) > conceal_bound(coded):
            yield Overclaim(packet, event.missing, coded, concealed)
        else:
            concealed += len(event.missing)
        yield event
        if isinstance(event, EndPacket):
            return
