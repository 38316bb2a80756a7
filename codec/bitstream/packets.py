"""Typed values of the .fcb packets, built from and into the construct payloads of
:mod:`codec.bitstream.syntax`."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from fractions import Fraction

from codec.bitstream.syntax import (
    MAX_GROUP_FRAMES,
    READ_MAJORS,
    VERSION_MAJOR,
    VERSION_MINOR,
    BasePayload,
    ChromaSiting,
    EndPayload,
    FramePayload,
    HeaderPayload,
    ImageCodec,
    KeyframePayload,
    Mode,
    ModelGroup,
    parse_payload,
)
from codec.errors import BitstreamError, Y4MError, quoted
from codec.frame import StreamInfo, check_dimensions

#: Largest frame-rate and pixel-aspect terms the HEADER holds: its fps (u32) and aspect (u16)
#: fields (spec §3).
MAX_RATE_TERM = (1 << 8 * HeaderPayload.fps_num.sizeof()) - 1
MAX_ASPECT_TERM = (1 << 8 * HeaderPayload.aspect_num.sizeof()) - 1


def codable_info(info: StreamInfo, source: str) -> StreamInfo:
    """``info`` as a HEADER holds it: a pixel aspect with a term over MAX_ASPECT_TERM reduced to
    lowest terms (131070:131070 is 1:1).

    Raises :class:`Y4MError` (the input is one the codec cannot code) for a frame rate with a
    term over MAX_RATE_TERM, or an aspect whose reduced terms are still too large; the encoder
    calls this before it analyses any frame.
    """
    fps, aspect = info.fps, info.aspect
    if max(fps.numerator, fps.denominator) > MAX_RATE_TERM:
        raise Y4MError(f"{source}: frame rate {quoted(f'{fps.numerator}:{fps.denominator}')} has a term over "
                       f"{MAX_RATE_TERM} (the .fcb header's u32)")
    if max(aspect) > MAX_ASPECT_TERM:
        common = math.gcd(*aspect) or 1
        reduced = (aspect[0] // common, aspect[1] // common)
        if max(reduced) > MAX_ASPECT_TERM:
            raise Y4MError(f"{source}: pixel aspect {quoted(f'{aspect[0]}:{aspect[1]}')} has a term over "
                           f"{MAX_ASPECT_TERM} (the .fcb header's u16)")
        return replace(info, aspect=reduced)
    return info


def siting_code(tag: str) -> ChromaSiting:
    """The HEADER chroma_siting code of a Y4M 4:2:0 tag (``420jpeg`` is ``C420JPEG``)."""
    return ChromaSiting["C" + tag.upper()]


def siting_tag(code: ChromaSiting) -> str:
    """The Y4M 4:2:0 tag (:data:`codec.frame.CHROMA_420_SITINGS`) of a chroma_siting code."""
    return code.name[1:].lower()


@dataclass
class StreamHeader:
    """The HEADER packet: stream parameters, face model, quantiser steps."""

    width: int
    height: int
    fps: Fraction
    aspect: tuple[int, int]
    chroma: str
    mode: Mode
    model_id: str = ""
    model_hash: bytes = bytes(8)
    angle_step_urad: int = 0
    translation_step_mpx: int = 0
    contour_step_mpx: int = 0
    #: Frames of a full FRAME group (spec §5.3); a shorter group codes its count
    group_frames: int = 1
    #: Frames per frame that carries levels in a FRAME group (spec §5.1): 1, every frame
    level_interval: int = 1
    version: tuple[int, int] = (VERSION_MAJOR, VERSION_MINOR)

    @classmethod
    def for_stream(cls, info: StreamInfo, mode: Mode, **quantiser) -> "StreamHeader":
        return cls(info.width, info.height, info.fps, info.aspect, info.chroma, mode, **quantiser)

    def stream_info(self) -> StreamInfo:
        """The Y4M parameters a decoder writes back out."""
        return StreamInfo(self.width, self.height, self.fps, self.aspect, self.chroma)

    @property
    def chroma_siting(self) -> ChromaSiting:
        """The chroma_siting code of the header's 4:2:0 tag."""
        return siting_code(self.chroma)

    def to_payload(self) -> bytes:
        return HeaderPayload.build(
            {
                "version_major": self.version[0],
                "version_minor": self.version[1],
                "width": self.width,
                "height": self.height,
                "fps_num": self.fps.numerator,
                "fps_den": self.fps.denominator,
                "aspect_num": self.aspect[0],
                "aspect_den": self.aspect[1],
                "chroma_siting": self.chroma_siting.name,
                "mode": self.mode.name,
                "model_id": self.model_id,
                "model_hash": self.model_hash,
                "angle_step_urad": self.angle_step_urad,
                "translation_step_mpx": self.translation_step_mpx,
                "contour_step_mpx": self.contour_step_mpx,
                "group_frames": self.group_frames,
                "level_interval": self.level_interval,
            }
        )

    def coding_fields(self) -> dict:
        """The fields that name the face model and the coding (JSON-ready), as the packet listing
        and the parameter trace show them."""
        return {
            "model_id": self.model_id,
            "model_hash": self.model_hash.hex(),
            "angle_step_urad": self.angle_step_urad,
            "translation_step_mpx": self.translation_step_mpx,
            "contour_step_mpx": self.contour_step_mpx,
            "group_frames": self.group_frames,
            "level_interval": self.level_interval,
        }

    @classmethod
    def from_payload(cls, payload: bytes, name: str) -> "StreamHeader":
        if len(payload) >= 2 and payload[0] not in READ_MAJORS:
            raise BitstreamError(
                f"{name}: unsupported .fcb version {payload[0]}.{payload[1]} "
                f"(this decoder reads {', '.join(f'{m}.x' for m in READ_MAJORS[:-1])} and {READ_MAJORS[-1]}.x)"
            )
        p = parse_payload(HeaderPayload, payload, name, "stream header")
        if isinstance(p.chroma_siting, int) or isinstance(p.mode, int):
            raise BitstreamError(f"{name}: stream header has an unknown chroma siting or mode")
        try:
            check_dimensions(p.width, p.height, name)
        except Y4MError as exc:
            raise BitstreamError(str(exc)) from None
        if p.fps_num == 0 or p.fps_den == 0:
            raise BitstreamError(f"{name}: stream header has a zero frame rate")
        if p.level_interval == 0 or p.group_frames == 0:
            raise BitstreamError(f"{name}: stream header has a level interval or group length of 0")
        return cls(
            p.width,
            p.height,
            Fraction(p.fps_num, p.fps_den),
            (p.aspect_num, p.aspect_den),
            siting_tag(ChromaSiting[str(p.chroma_siting)]),
            Mode[str(p.mode)],
            p.model_id,
            bytes(p.model_hash),
            p.angle_step_urad,
            p.translation_step_mpx,
            p.contour_step_mpx,
            p.group_frames,
            p.level_interval,
            (p.version_major, p.version_minor),
        )


#: Longest varint a reader accepts (spec §1: values below 2^28), in payloads as in packet heads.
MAX_VARINT_BYTES = 4


def _varint_end(payload: bytes, pos: int, name: str, what: str) -> tuple[int, int]:
    """(value, end) of the varint at ``pos``, refusing one longer than MAX_VARINT_BYTES.

    construct's VarInt reads any length, so the payload varints are checked here first."""
    value = 0
    for i in range(MAX_VARINT_BYTES):
        if pos + i >= len(payload):
            raise BitstreamError(f"{name}: malformed {what} packet")
        value |= (payload[pos + i] & 0x7F) << (7 * i)
        if not payload[pos + i] & 0x80:
            return value, pos + i + 1
    raise BitstreamError(f"{name}: {what} packet has a varint longer than {MAX_VARINT_BYTES} bytes")


@dataclass
class Keyframe:
    """The KEYFRAME packet: the coded picture and the face-model fit (empty: none)."""

    frame_number: int
    image: bytes
    fit: bytes = b""
    image_codec: ImageCodec = ImageCodec.AV1

    def to_payload(self) -> bytes:
        return KeyframePayload.build(
            {"frame_number": self.frame_number, "image_codec": self.image_codec.name, "image": self.image,
             "fit": self.fit}
        )

    @classmethod
    def from_payload(cls, payload: bytes, name: str) -> "Keyframe":
        _, pos = _varint_end(payload, 0, name, "keyframe")  # frame_number
        image_bytes, pos = _varint_end(payload, pos + 1, name, "keyframe")  # after image_codec
        _varint_end(payload, pos + image_bytes, name, "keyframe")  # fit
        p = parse_payload(KeyframePayload, payload, name, "keyframe packet")
        if isinstance(p.image_codec, int):
            raise BitstreamError(f"{name}: keyframe uses unknown image codec {int(p.image_codec)}")
        return cls(p.frame_number, bytes(p.image), bytes(p.fit), ImageCodec[str(p.image_codec)])


@dataclass
class FrameGroup:
    """A FRAME packet: the low 8 bits of its first frame's number, how many consecutive frames
    it codes, and its params: one arithmetic code of the group's length and, in MODEL mode,
    the frames' parameters (spec §5, §5.3; :func:`codec.bitstream.params.pack_group`)."""

    frame_lsb: int
    frame_count: int = 1
    params: bytes = b""

    def to_payload(self) -> bytes:
        return FramePayload.build({"frame_lsb": self.frame_lsb, "params": self.params})

    @classmethod
    def from_payload(cls, payload: bytes, name: str, group_frames: int) -> "FrameGroup":
        """Parse a FRAME payload of a stream whose header says ``group_frames``."""
        p = parse_payload(FramePayload, payload, name, "frame packet")
        length = parse_payload(ModelGroup, bytes(p.params), name, "frame packet", coded_count=0).length
        count = length.frame_count if length.short else group_frames
        if not 1 <= count <= MAX_GROUP_FRAMES:
            raise BitstreamError(f"{name}: frame packet codes {count} frames (1 to {MAX_GROUP_FRAMES})")
        return cls(p.frame_lsb, count, bytes(p.params))


@dataclass
class BasePicture:
    """A BASE packet (spec §4.4): the base-layer picture shown at ``frame_number``, the
    ``sequence``-th since the last KEYFRAME (modulo 256), as AV1 OBUs."""

    frame_number: int
    sequence: int
    image: bytes

    def to_payload(self) -> bytes:
        return BasePayload.build({"frame_number": self.frame_number, "sequence": self.sequence % 256,
                                  "image": self.image})

    @classmethod
    def from_payload(cls, payload: bytes, name: str) -> "BasePicture":
        _varint_end(payload, 0, name, "base")
        p = parse_payload(BasePayload, payload, name, "base packet")
        return cls(p.frame_number, p.sequence, bytes(p.image))


def end_payload(frame_count: int) -> bytes:
    return EndPayload.build({"frame_count": frame_count})


def parse_end(payload: bytes, name: str) -> int:
    _varint_end(payload, 0, name, "end")
    return parse_payload(EndPayload, payload, name, "end packet").frame_count


def next_frame_number(previous: int, frame_lsb: int) -> int:
    """The smallest frame number after ``previous`` whose low 8 bits are ``frame_lsb``."""
    return previous + 1 + ((frame_lsb - (previous + 1)) % 256)
