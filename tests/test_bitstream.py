"""Packet framing, CRCs and payload values of the .fcb container."""

from __future__ import annotations

import io
import zlib
from fractions import Fraction

import pytest

from codec.bitstream.container import build_packet, crc8, read_packets, read_signature
from codec.bitstream.packets import (
    MAX_ASPECT_TERM,
    MAX_RATE_TERM,
    FrameGroup,
    Keyframe,
    StreamHeader,
    codable_info,
    next_frame_number,
    siting_code,
    siting_tag,
)
from codec.bitstream.params import pack_group
from codec.bitstream.syntax import MAX_PAYLOAD, SIGNATURE, ChromaSiting, Mode, PacketType
from codec.errors import BitstreamError, Y4MError
from codec.files.y4m import CHROMA_420
from codec.frame import CHROMA_420_SITINGS, StreamInfo
from codec.synthesis.warp import CHROMA_SITING


def test_crc_check_values():
    assert crc8(b"123456789") == 0xF4  # CRC-8/SMBUS check value
    assert zlib.crc32(b"123456789") == 0xCBF43926


def test_packets_round_trip_and_detect_damage():
    data = build_packet(PacketType.FRAME, b"\x05abc") + build_packet(PacketType.END, b"\x06")
    packets = list(read_packets(io.BytesIO(data), "t", offset=0))
    assert [(p.type, p.payload, p.crc_ok) for p in packets] == [(3, b"\x05abc", True), (0x0F, b"\x06", True)]
    assert data[0] == 0x84  # short FRAME head: payload length 4
    assert packets[0].size == 1 + 4 + 1 and packets[1].offset == 6
    for bit in range(8 * len(data)):
        damaged = bytearray(data)
        damaged[bit // 8] ^= 1 << (bit % 8)
        try:
            got = list(read_packets(io.BytesIO(bytes(damaged)), "t", offset=0))
        except BitstreamError:
            continue  # a damaged length that runs past the end is reported as truncation
        assert not all(p.crc_ok for p in got) or [p.payload for p in got] != [b"\x05abc", b"\x06"]


def test_long_frame_payloads_take_an_explicit_length():
    payload = bytes(range(200))
    data = build_packet(PacketType.FRAME, payload)
    assert data[:3] == bytes([PacketType.FRAME, 0xC8, 0x01])
    (packet,) = read_packets(io.BytesIO(data), "t", offset=0)
    assert packet.type == PacketType.FRAME and packet.payload == payload and packet.crc_ok
    # A reader accepts the explicit form for a short payload too.
    explicit = bytes([PacketType.FRAME, 1, 7])
    explicit += bytes([crc8(explicit)])
    (packet,) = read_packets(io.BytesIO(explicit), "t", offset=0)
    assert packet.payload == b"\x07" and packet.crc_ok


def test_oversized_length_is_refused_before_reading():
    head = bytes([PacketType.KEYFRAME]) + bytes([0x80, 0x80, 0x80, 0x7F])  # 2^28 - 2^21
    with pytest.raises(BitstreamError, match="over the"):
        list(read_packets(io.BytesIO(head), "t"))
    with pytest.raises(BitstreamError, match="oversized length field"):
        list(read_packets(io.BytesIO(bytes([3, 0x80, 0x80, 0x80, 0x80, 0x01])), "t"))
    with pytest.raises(ValueError):
        build_packet(PacketType.KEYFRAME, bytes(MAX_PAYLOAD + 1))


def test_truncated_packet_names_its_offset():
    data = build_packet(PacketType.END, b"\x06")
    with pytest.raises(BitstreamError, match="truncated packet at offset 4"):
        list(read_packets(io.BytesIO(data[:-1]), "t"))


def test_signature():
    read_signature(io.BytesIO(SIGNATURE), "t")
    with pytest.raises(BitstreamError, match="bad signature"):
        read_signature(io.BytesIO(b"RIFF"), "t")


def header(**kw) -> StreamHeader:
    fields = dict(width=176, height=144, fps=Fraction(30000, 1001), aspect=(12, 11), chroma="420paldv",
                  mode=Mode.FREEZE)
    fields.update(kw)
    return StreamHeader(**fields)


def test_the_siting_tables_agree():
    """One table of 4:2:0 tags (codec.frame); the HEADER codes (the normative enum), the Y4M
    reader's tags and the renderer's positions all follow it."""
    assert [siting_tag(code) for code in ChromaSiting] == list(CHROMA_420_SITINGS) == list(CHROMA_420)
    assert [siting_code(tag) for tag in CHROMA_420_SITINGS] == list(ChromaSiting)
    assert [code.value for code in ChromaSiting] == list(range(len(ChromaSiting)))
    assert CHROMA_SITING.items() <= CHROMA_420_SITINGS.items() and {"420jpeg", "420mpeg2"} <= CHROMA_SITING.keys()
    for tag in CHROMA_420_SITINGS:
        h = header(chroma=tag)
        assert StreamHeader.from_payload(h.to_payload(), "t").chroma == tag
        assert h.to_payload()[18] == h.chroma_siting == siting_code(tag)


def test_the_header_limits_come_from_its_fields():
    """The bitstream owns the limits of what a HEADER holds (u32 rate terms, u16 aspect terms)."""
    assert (MAX_RATE_TERM, MAX_ASPECT_TERM) == (2**32 - 1, 2**16 - 1)
    info = StreamInfo(16, 16, Fraction(MAX_RATE_TERM, MAX_RATE_TERM - 1), (131070, 131070))
    assert codable_info(info, "t").aspect == (1, 1) and codable_info(info, "t").fps == info.fps
    kept = StreamInfo(16, 16, Fraction(25), (MAX_ASPECT_TERM, 1))
    assert codable_info(kept, "t") is kept
    header(**{"fps": info.fps, "aspect": codable_info(info, "t").aspect}).to_payload()
    with pytest.raises(Y4MError, match=r"^clip.y4m: frame rate 4294967296:1 has a term over 4294967295"):
        codable_info(StreamInfo(16, 16, Fraction(2**32)), "clip.y4m")
    with pytest.raises(Y4MError, match=r"pixel aspect 65537:2 has a term over 65535 \(the .fcb header's u16\)"):
        codable_info(StreamInfo(16, 16, Fraction(25), (65537, 2)), "clip.y4m")


def test_header_round_trip():
    h = header(model_id="fc-face-1", model_hash=bytes(range(8)), angle_step_urad=2000, contour_step_mpx=250)
    assert StreamHeader.from_payload(h.to_payload(), "t") == h


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda p: bytes([7, 0]) + p[2:], "unsupported .fcb version 7.0"),
        (lambda p: bytes([3, 0]) + p[2:], "unsupported .fcb version 3.0"),
        (lambda p: p[:-1] + bytes([0]), "level interval or group length of 0"),
        (lambda p: p[:-2] + bytes([0]) + p[-1:], "level interval or group length of 0"),
        (lambda p: p[:4] + (0).to_bytes(2, "little") + p[6:], "empty"),
        (lambda p: p[:4] + (177).to_bytes(2, "little") + p[6:], "odd"),
        (lambda p: p[:4] + (5000).to_bytes(2, "little") + p[6:], "limit"),
        (lambda p: p[:6] + bytes(4) + p[10:], "zero frame rate"),
        (lambda p: p[:18] + bytes([9]) + p[19:], "unknown chroma siting or mode"),
        (lambda p: p[:19] + bytes([7]) + p[20:], "unknown chroma siting or mode"),
        (lambda p: p[:10], "malformed stream header"),
    ],
)
def test_bad_headers_are_refused(change, message):
    with pytest.raises(BitstreamError, match=message):
        StreamHeader.from_payload(change(header().to_payload()), "t")


def test_keyframe_and_frame_payloads():
    kf = Keyframe(0, b"RIFF....", b"fit")
    assert Keyframe.from_payload(kf.to_payload(), "t") == kf
    with pytest.raises(BitstreamError, match="unknown image codec"):
        Keyframe.from_payload(b"\x00\x07\x00\x00", "t")
    with pytest.raises(BitstreamError, match="malformed keyframe"):
        Keyframe.from_payload(b"\x00\x01\x09ab", "t")
    short = FrameGroup(7, 3, pack_group([], 3, 6))
    assert len(short.params) == 1 and FrameGroup.from_payload(short.to_payload(), "t", 6) == short
    assert FrameGroup.from_payload(b"\x07", "t", 6) == FrameGroup(7, 6, b"")  # a full group: no bytes
    with pytest.raises(BitstreamError, match="codes 0 frames"):
        FrameGroup.from_payload(FrameGroup(7, 0, pack_group([], 0, 6)).to_payload(), "t", 6)


@pytest.mark.parametrize(
    "previous, lsb, expected",
    [(-1, 0, 0), (0, 1, 1), (0, 3, 3), (254, 255, 255), (255, 0, 256), (300, 45, 301), (300, 44, 556)],
)
def test_frame_number_extension(previous, lsb, expected):
    assert next_frame_number(previous, lsb) == expected


def test_reader_resynchronises_after_a_damaged_length():
    frames = [build_packet(PacketType.FRAME, bytes([i, 0x5A, i])) for i in range(8)]
    data = b"".join(frames) + build_packet(PacketType.END, b"\x08")
    bad = bytearray(data)
    bad[len(frames[0]) * 2] = 0x80 | 60  # frame 2's short head now claims 60 bytes
    bad = bytes(bad[:30]) + b"\x99\x01\xff\x83garbage" + bytes(bad[30:])
    packets = list(read_packets(io.BytesIO(bad), "t", offset=0))
    good = [p.payload[0] for p in packets if p.crc_ok and p.type == PacketType.FRAME]
    assert good == [0, 1, 3, 4, 5, 6, 7][: len(good)] and good[-1] == 7
    assert [p.crc_ok for p in packets].count(False) >= 1 and packets[-1].type == PacketType.END


def test_damage_with_nothing_intact_after_it_is_a_truncation():
    data = build_packet(PacketType.FRAME, b"\x00\x01") + bytes([0x85, 1, 2])
    with pytest.raises(BitstreamError, match="truncated packet at offset 4"):
        list(read_packets(io.BytesIO(data), "t", offset=0))


def test_listing_numbers_freeze_frames_as_the_decoder_after_a_later_keyframe():
    """A FREEZE stream: frames 0-2, then a keyframe for frame 300 and its frame (low byte 44).
    The listing once updated its counter at a keyframe only in MODEL mode and listed frame 44;
    it now walks the stream as the decoder does: frame 300, with 3-299 concealed."""
    import numpy as np

    from codec.bitstream.param_trace import stream_trace
    from codec.bitstream.writer import FcbWriter
    from codec.decoder import Decoder
    from codec.encoding.pictures import encode_keyframe
    from codec.errors import DecodeWarning
    from codec.frame import Frame, StreamInfo
    from codec.report.packet_listing import inspect_packets

    grey = Frame(np.full((16, 16), 100, np.uint8), np.full((8, 8), 128, np.uint8), np.full((8, 8), 128, np.uint8))
    picture = encode_keyframe(grey)
    buf = io.BytesIO()
    writer = FcbWriter(buf)
    writer.header(StreamHeader.for_stream(StreamInfo(16, 16, Fraction(25)), Mode.FREEZE))
    writer.keyframe(Keyframe(0, picture))
    for number in range(3):
        writer.frame(number)
    writer.keyframe(Keyframe(300, picture))
    writer.frame(300)
    writer.end()
    data = buf.getvalue()
    listed = [r["frame"] for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"]
    assert listed == [0, 1, 2, 300]
    assert [f["frame"] for f in stream_trace(io.BytesIO(data))["frames"]] == listed
    with pytest.warns(DecodeWarning, match="frames 3-299 missing before a keyframe"):
        decoder = Decoder(io.BytesIO(data))
        assert sum(1 for _ in decoder) == 301 and list(decoder.concealed) == list(range(3, 300))
