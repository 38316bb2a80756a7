"""Access-unit sizes of the peers' raw elementary streams: H.264 and HEVC Annex B byte streams
and AV1 low-overhead OBU streams.

An H.264/HEVC access unit opens at the first NAL unit, after a picture's slices, that is a
parameter set, an SEI, an access-unit delimiter or another non-VCL unit that may only precede a
picture, or at a slice that is the first of its picture (``first_mb_in_slice == 0``, H.264
7.4.1.2.3; ``first_slice_segment_in_pic_flag``, HEVC 7.4.2.4.4). An AV1 temporal unit opens at
each temporal delimiter OBU (AV1 7.5). The first access unit holds the parameter sets or the
sequence header, so its size is what the keyframe costs.
"""

from __future__ import annotations

from codec.bench.peers import CompareError

__all__ = ["access_unit_sizes", "av1_shows_every_frame_at_once"]

#: H.264 NAL unit types that open an access unit after a picture (Table 7-1, 7.4.1.2.3): SEI,
#: SPS, PPS, access-unit delimiter, prefix NAL, subset SPS and types 16-18 (reserved for it).
H264_OPENING = frozenset((6, 7, 8, 9, 14, 15, 16, 17, 18))


def _hevc_opens(nal_type: int) -> bool:
    """HEVC NAL unit types that open an access unit (7.4.2.4.4): VPS, SPS, PPS, AUD, prefix SEI,
    and the reserved types 41-44 and 48-55."""
    return nal_type in (32, 33, 34, 35, 39) or 41 <= nal_type <= 44 or 48 <= nal_type <= 55


def _annexb_nals(data: bytes) -> list[tuple[int, int]]:
    """(start, header offset) of each NAL unit of an Annex B byte stream; start includes the
    start code and a leading zero byte (a NAL unit ends in a non-zero byte, its RBSP trailing
    bits, so a zero just before a start code is the next unit's ``zero_byte``)."""
    nals = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0:
        start = i - 1 if i > 0 and data[i - 1] == 0 else i
        nals.append((start, i + 3))
        i = data.find(b"\x00\x00\x01", i + 3)
    return nals


def _annexb_starts(data: bytes, fmt: str) -> list[int]:
    starts: list[int] = []
    have_vcl = False
    for start, h in _annexb_nals(data):
        if h >= len(data):
            continue
        if fmt == "h264":
            nal_type = data[h] & 0x1F
            vcl = 1 <= nal_type <= 5
            first = vcl and h + 1 < len(data) and data[h + 1] & 0x80  # first_mb_in_slice == 0
            opens = nal_type in H264_OPENING
        else:
            nal_type = (data[h] >> 1) & 0x3F
            vcl = nal_type <= 31
            first = vcl and h + 2 < len(data) and data[h + 2] & 0x80  # first_slice_segment_in_pic_flag
            opens = _hevc_opens(nal_type)
        if not starts or (have_vcl and (opens or first)):
            starts.append(start)
            have_vcl = False
        have_vcl = have_vcl or vcl
    return starts


def _obus(data: bytes):
    """(offset, obu_type) of each OBU of a low-overhead AV1 stream (AV1 5.3)."""
    pos = 0
    while pos < len(data):
        header = data[pos]
        obu_type, ext, has_size = (header >> 3) & 0xF, (header >> 2) & 1, (header >> 1) & 1
        if not has_size:
            raise CompareError("AV1 OBU without obu_size: not a low-overhead bitstream")
        p = pos + 1 + ext
        size, shift = 0, 0
        while True:  # obu_size, LEB128 (AV1 4.10.5)
            byte = data[p]
            size |= (byte & 0x7F) << shift
            p += 1
            shift += 7
            if not byte & 0x80:
                break
        yield pos, obu_type
        pos = p + size
    if pos != len(data):
        raise CompareError("AV1 stream ends inside an OBU")


def _obu_starts(data: bytes) -> list[int]:
    starts: list[int] = []
    for pos, obu_type in _obus(data):
        if obu_type == 2 or not starts:  # OBU_TEMPORAL_DELIMITER opens a temporal unit
            starts.append(pos)
    return starts


def av1_shows_every_frame_at_once(data: bytes) -> bool:
    """Whether every temporal unit of an AV1 stream holds exactly one frame OBU (obu_type 6, a
    frame header with its tile data) and no lone frame header (obu_type 3): no hidden frame
    coded ahead (an alt-ref) and no ``show_existing_frame`` of one, so coded order is display
    order, as a low-delay encoder must give it."""
    frames: list[int] = []
    for _, obu_type in _obus(data):
        if obu_type == 2 or not frames:
            frames.append(0)
        if obu_type == 3:
            return False
        frames[-1] += obu_type == 6
    return all(n == 1 for n in frames)


def access_unit_sizes(data: bytes, fmt: str) -> list[int]:
    """Byte sizes of the access units (``h264``, ``hevc``) or temporal units (AV1 ``obu``) of a
    raw elementary stream, in stream order; they sum to ``len(data)``."""
    if fmt in ("h264", "hevc"):
        starts = _annexb_starts(data, fmt)
    elif fmt == "obu":
        starts = _obu_starts(data)
    else:
        raise ValueError(f"unknown elementary stream format {fmt!r}")
    if not starts:
        return [len(data)] if data else []
    starts[0] = 0
    bounds = starts + [len(data)]
    return [b - a for a, b in zip(bounds, bounds[1:])]
