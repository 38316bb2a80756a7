"""The .fcb syntax: the single source of truth for the bitstream, in construct.

``spec/bitstream.md`` describes these definitions in prose and tables; ``tests/test_spec.py``
checks that its tables list exactly the fields defined here, in order, with the same types.
Multi-byte integers are little-endian.  ``varint`` is unsigned LEB128 (7 bits a byte, low
group first, high bit set on every byte but the last), as construct's ``VarInt``.

A stream is the 4-byte :data:`SIGNATURE` followed by packets.  Every packet is framed the same
way (:data:`PacketHead`, payload, CRC) so a reader can skip a type it does not know and detect
a damaged packet.
"""

from __future__ import annotations

import enum

from construct import (
    Array,
    Bytes,
    Construct,
    ConstructError,
    Enum,
    GreedyBytes,
    If,
    Int8ul,
    Int16sl,
    Int16ul,
    Int32ul,
    PascalString,
    Prefixed,
    Struct,
    VarInt,
    this,
)

from codec.bitstream.bits import AeFlag, AeSigned, ArithCoded, fixed
from codec.errors import BitstreamError

#: First four bytes of every .fcb stream.  The high first byte catches 7-bit transfers.
SIGNATURE = b"\x89FCB"

#: The version this implementation writes.  A reader accepts any minor version of its major.
VERSION_MAJOR = 6
VERSION_MINOR = 0
#: The major versions this implementation reads: 5.x and 4.x differ only in BASE packets'
#: sequence byte and image (spec §4.4, §7): in 5.x the count takes 7 bits and every image is
#: whole AV1 OBUs; in 4.x all 8 bits count and there are no recovery points.
READ_MAJORS = (4, 5, 6)

#: Largest payload a reader accepts, in bytes (checked before reading the payload).
MAX_PAYLOAD = 1 << 24


class PacketType(enum.IntEnum):
    """Packet type codes (the first byte of every packet)."""

    HEADER = 0x01
    KEYFRAME = 0x02
    FRAME = 0x03
    BASE = 0x04
    END = 0x0F


class Mode(enum.IntEnum):
    """What the frame packets of a stream carry."""

    FREEZE = 0  #: no parameters: every frame repeats the keyframe
    MODEL = 1  #: pose and contour parameters animate the face model


class ChromaSiting(enum.IntEnum):
    """The Y4M 4:2:0 chroma tag of the source, written back on decoding."""

    C420JPEG = 0
    C420PALDV = 1
    C420MPEG2 = 2
    C420 = 3


class ImageCodec(enum.IntEnum):
    """How the keyframe picture is coded."""

    AV1 = 2  #: an AV1 intra frame of the 4:2:0 planes (spec §4.1); 1 was version 1's WebP mosaic
    AV1_HALF = 3  #: the same at half the width and height, upsampled (spec §4.1.1)


#: A type byte with bit 7 set is a *short FRAME* head: a FRAME packet whose payload length is
#: the byte's low 7 bits, with no length field.  Frame packets are small and frequent; the
#: short form saves a byte on each.
SHORT_FRAME = 0x80

#: Framing of every packet: type, payload length, then ``length`` payload bytes and the CRC.
#: The CRC covers the head bytes and the payload: CRC-8 (polynomial 0x07, initial value 0, no
#: reflection, no final XOR) for FRAME packets, short or not, and BASE packets; CRC-32
#: (ISO-HDLC, as zlib.crc32) for every other type.
PacketHead = Struct(
    "type" / Int8ul,
    "length" / If(this.type < SHORT_FRAME, VarInt),
)

#: HEADER payload: stream parameters, the face model the stream needs, the quantiser steps.
HeaderPayload = Struct(
    "version_major" / Int8ul,
    "version_minor" / Int8ul,
    "width" / Int16ul,
    "height" / Int16ul,
    "fps_num" / Int32ul,
    "fps_den" / Int32ul,
    "aspect_num" / Int16ul,
    "aspect_den" / Int16ul,
    "chroma_siting" / Enum(Int8ul, ChromaSiting),
    "mode" / Enum(Int8ul, Mode),
    "model_id" / PascalString(Int8ul, "ascii"),
    "model_hash" / Bytes(8),
    "angle_step_urad" / Int16ul,
    "translation_step_mpx" / Int16ul,
    "contour_step_mpx" / Int16ul,
    "group_frames" / Int8ul,
    "level_interval" / Int8ul,
)

#: KEYFRAME payload: the picture every later frame is rendered from, and the face-model fit.
KeyframePayload = Struct(
    "frame_number" / VarInt,
    "image_codec" / Enum(Int8ul, ImageCodec),
    "image" / Prefixed(VarInt, GreedyBytes),
    "fit" / Prefixed(VarInt, GreedyBytes),
)

#: KEYFRAME ``fit`` in MODEL mode: where the face model lies in the keyframe.  The offsets are
#: one arithmetic code (spec §4.2); each moved vertex codes its offset's difference from the
#: previous vertex's (:func:`codec.bitstream.params.decode_fit` adds them up), and the context of
#: its ``moved`` flag is the previous vertex's.
FitPayload = Struct(
    "scale_q" / Int16ul,
    "roll_q" / Int16sl,
    "origin_x_q" / Int16sl,
    "origin_y_q" / Int16sl,
    "vertex_count" / Int16ul,
    "offsets" / ArithCoded(Array(this.vertex_count, Struct(
        "moved" / AeFlag("moved",
                         lambda this, history: "moved.after_moved" if history.get("moved") else "moved.after_still",
                         remember="moved"),
        "d" / If(this.moved, Array(2, AeSigned("offset", fixed("offset")))),
    ))),
)

#: Fixed quantiser steps of the keyframe fit.
FIT_SCALE_STEP = 1 / 1024  #: px per model unit
FIT_ROLL_STEP = 1 / 4096  #: radians
FIT_ORIGIN_STEP = 1 / 16  #: px
#: px: half a pixel rounds the contour vertices' offsets by at most 1/4 px, under the tracker's
#: error (five-point NME 0.04-0.06 of the inter-ocular distance, 1-2 px at QCIF; docs/experiments.md).
FIT_OFFSET_STEP = 1 / 2

#: Pose parameters and tracked contour groups in every MODEL-mode FRAME packet.
POSE_PARAMS = 5
CONTOUR_GROUPS = 4
COEFFS_PER_GROUP = 4



def _by_frame_type(name: str):
    """The ``select`` of a field whose context is ``name.intra`` or ``name.inter`` by the frame's
    ``intra`` flag, from inside a contour group (spec §5.1)."""
    return lambda this, history: f"{name}.intra" if this._.intra else f"{name}.inter"


#: One frame's MODEL parameters: quantised pose and contour coefficients, absolute (``intra``)
#: or as residuals against the previous frame's values; arithmetic-coded flags and values whose
#: contexts are named in spec §5.1 (:mod:`codec.bitstream.contexts`).
ModelFrame = Struct(
    "intra" / AeFlag("intra", fixed("intra")),
    "pose" / Array(POSE_PARAMS, AeSigned(
        "pose", lambda this, history: "pose.intra" if this.intra else f"pose.inter.{this._index}")),
    "contours" / Array(CONTOUR_GROUPS, Struct(
        "changed" / AeFlag("changed", _by_frame_type("changed")),
        "coeffs" / If(this.changed, Array(COEFFS_PER_GROUP, AeSigned("coeff", _by_frame_type("coeff")))),
    )),
)

#: The start of every FRAME ``params`` code (spec §5.3): whether the group is shorter than the
#: header's group_frames and, if so, its frame count.  A full group costs a fraction of a bit.
GroupLength = Struct(
    "short" / AeFlag("short", fixed("short")),
    "frame_count" / If(this.short, AeSigned("count", fixed("count"))),
)

#: FRAME ``params``: the group's length, then, in MODEL mode after a face keyframe, the
#: :data:`ModelFrame` fields of the group's frames that carry levels
#: (:func:`codec.bitstream.params.level_frames`), one after another, as one arithmetic code.
#: Parse with ``ModelGroup.parse(data, coded_count=n)``; with n = 0 it reads the length alone.
ModelGroup = ArithCoded(Struct(
    "length" / GroupLength,
    "frames" / Array(lambda this: this._params.coded_count, ModelFrame),
))

#: FRAME payload: a group of consecutive frames, the first numbered by ``frame_lsb`` (spec §5);
#: ``params`` begins with the group's length (:data:`GroupLength`).
FramePayload = Struct(
    "frame_lsb" / Int8ul,
    "params" / GreedyBytes,
)

#: BASE payload: a picture of the appearance channel's base layer (spec §4.4), the
#: next frame of the AV1 sequence the last KEYFRAME's picture began, shown at ``frame_number``.
#: ``sequence``'s low 6 bits count the BASE packets since that KEYFRAME (modulo 64), so a decoder
#: knows when one is lost; bit 6 says the image is a *bare frame*, the payload of one AV1 frame
#: OBU whose header and size a decoder restores (:func:`codec.bitstream.picture.base_obus`);
#: bit 7 marks a recovery point, a picture predicted from the keyframe picture alone, where a
#: broken sequence begins again.  (Version 5: the low 7 bits count, modulo 128, and images are
#: whole OBUs; version 4: all 8 bits count, modulo 256, and there are no recovery points.)
#: The high bit of a BASE packet's sequence: a recovery point (from version 5 on).
RECOVERY_POINT = 0x80
#: Bit 6 of a BASE packet's sequence: its image is a bare frame (from version 6 on).
BARE_FRAME = 0x40
#: What the rest of a BASE packet's sequence counts modulo, by major version.
SEQUENCE_MODULI = {4: 0x100, 5: 0x80, 6: 0x40}
#: ... in the version this implementation writes.
SEQUENCE_MODULUS = SEQUENCE_MODULI[VERSION_MAJOR]
BasePayload = Struct(
    "frame_number" / VarInt,
    "sequence" / Int8ul,
    "image" / GreedyBytes,
)

#: Most frames one FRAME packet codes: the header's u8 group_frames (0 is refused), and the
#: most a short group may claim.
MAX_GROUP_FRAMES = 255

#: END payload: closes the stream.
EndPayload = Struct(
    "frame_count" / VarInt,
)

#: The payload structure of each known packet type.
PAYLOADS = {
    PacketType.HEADER: HeaderPayload,
    PacketType.KEYFRAME: KeyframePayload,
    PacketType.FRAME: FramePayload,
    PacketType.BASE: BasePayload,
    PacketType.END: EndPayload,
}


def parse_payload(definition: Construct, data: bytes, name: str, what: str, **context):
    """``definition.parse(data, **context)``; bytes that do not parse raise :class:`BitstreamError`
    "NAME: malformed WHAT" (spec §6 step 10)."""
    try:
        return definition.parse(data, **context)
    except ConstructError:
        raise BitstreamError(f"{name}: malformed {what}") from None
