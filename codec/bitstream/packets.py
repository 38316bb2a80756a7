"""Typed values of the .fcb packets, built from and into the construct payloads of
:mod:`codec.bitstream.syntax`."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from construct import ConstructError

from codec.bitstream.syntax import (
    VERSION_MAJOR,
    VERSION_MINOR,
    ChromaSiting,
    EndPayload,
    FramePayload,
    HeaderPayload,
    ImageCodec,
    KeyframePayload,
    Mode,
)
from codec.errors import BitstreamError, Y4MError
from codec.frame import StreamInfo, check_dimensions

_SITING_TAGS = {
    ChromaSiting.C420JPEG: "420jpeg",
    ChromaSiting.C420PALDV: "420paldv",
    ChromaSiting.C420MPEG2: "420mpeg2",
    ChromaSiting.C420: "420",
}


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
    version: tuple[int, int] = (VERSION_MAJOR, VERSION_MINOR)

    @classmethod
    def for_stream(cls, info: StreamInfo, mode: Mode, **quantiser) -> "StreamHeader":
        return cls(info.width, info.height, info.fps, info.aspect, info.chroma, mode, **quantiser)

    def stream_info(self) -> StreamInfo:
        """The Y4M parameters a decoder writes back out."""
        return StreamInfo(self.width, self.height, self.fps, self.aspect, self.chroma)

    def to_payload(self) -> bytes:
        siting = {tag: code for code, tag in _SITING_TAGS.items()}[self.chroma]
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
                "chroma_siting": siting.name,
                "mode": self.mode.name,
                "model_id": self.model_id,
                "model_hash": self.model_hash,
                "angle_step_urad": self.angle_step_urad,
                "translation_step_mpx": self.translation_step_mpx,
                "contour_step_mpx": self.contour_step_mpx,
            }
        )

    @classmethod
    def from_payload(cls, payload: bytes, name: str) -> "StreamHeader":
        if len(payload) >= 2 and payload[0] != VERSION_MAJOR:
            raise BitstreamError(
                f"{name}: unsupported .fcb version {payload[0]}.{payload[1]} (this decoder reads {VERSION_MAJOR}.x)"
            )
        try:
            p = HeaderPayload.parse(payload)
        except ConstructError:
            raise BitstreamError(f"{name}: malformed stream header") from None
        if isinstance(p.chroma_siting, int) or isinstance(p.mode, int):
            raise BitstreamError(f"{name}: stream header has an unknown chroma siting or mode")
        try:
            check_dimensions(p.width, p.height, name)
        except Y4MError as exc:
            raise BitstreamError(str(exc)) from None
        if p.fps_num == 0 or p.fps_den == 0:
            raise BitstreamError(f"{name}: stream header has a zero frame rate")
        return cls(
            p.width,
            p.height,
            Fraction(p.fps_num, p.fps_den),
            (p.aspect_num, p.aspect_den),
            _SITING_TAGS[ChromaSiting[str(p.chroma_siting)]],
            Mode[str(p.mode)],
            p.model_id,
            bytes(p.model_hash),
            p.angle_step_urad,
            p.translation_step_mpx,
            p.contour_step_mpx,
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
    image_codec: ImageCodec = ImageCodec.WEBP

    def to_payload(self) -> bytes:
        return KeyframePayload.build(
            {"frame_number": self.frame_number, "image_codec": self.image_codec.name, "image": self.image, "fit": self.fit}
        )

    @classmethod
    def from_payload(cls, payload: bytes, name: str) -> "Keyframe":
        _, pos = _varint_end(payload, 0, name, "keyframe")  # frame_number
        image_bytes, pos = _varint_end(payload, pos + 1, name, "keyframe")  # after image_codec
        _varint_end(payload, pos + image_bytes, name, "keyframe")  # fit
        try:
            p = KeyframePayload.parse(payload)
        except ConstructError:
            raise BitstreamError(f"{name}: malformed keyframe packet") from None
        if isinstance(p.image_codec, int):
            raise BitstreamError(f"{name}: keyframe uses unknown image codec {int(p.image_codec)}")
        return cls(p.frame_number, bytes(p.image), bytes(p.fit), ImageCodec[str(p.image_codec)])


@dataclass
class FrameParams:
    """A FRAME packet: the low 8 bits of the frame number and the coded parameters."""

    frame_lsb: int
    params: bytes = b""

    def to_payload(self) -> bytes:
        return FramePayload.build({"frame_lsb": self.frame_lsb, "params": self.params})

    @classmethod
    def from_payload(cls, payload: bytes, name: str) -> "FrameParams":
        try:
            p = FramePayload.parse(payload)
        except ConstructError:
            raise BitstreamError(f"{name}: malformed frame packet") from None
        return cls(p.frame_lsb, bytes(p.params))


def end_payload(frame_count: int) -> bytes:
    return EndPayload.build({"frame_count": frame_count})


def parse_end(payload: bytes, name: str) -> int:
    _varint_end(payload, 0, name, "end")
    try:
        return EndPayload.parse(payload).frame_count
    except ConstructError:
        raise BitstreamError(f"{name}: malformed end packet") from None


def next_frame_number(previous: int, frame_lsb: int) -> int:
    """The smallest frame number after ``previous`` whose low 8 bits are ``frame_lsb``."""
    return previous + 1 + ((frame_lsb - (previous + 1)) % 256)
