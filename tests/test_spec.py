"""spec/bitstream.md against the construct definitions: the tables and the worked example."""

from __future__ import annotations

import re
from fractions import Fraction

import numpy as np
import pytest
from conftest import REPO
from construct import (
    Array,
    Bytes,
    Enum,
    FormatField,
    GreedyBytes,
    IfThenElse,
    Prefixed,
    StringEncoded,
    Struct,
    VarInt,
)

from codec.bitstream import syntax
from codec.bitstream.bits import AeFlag, AeSigned, ArithCoded
from codec.bitstream.contexts import PROBABILITIES
from codec.report.packet_listing import inspect_packets

SPEC = (REPO / "spec" / "bitstream.md").read_text()

#: Which syntax table of the spec describes which construct definition.
TABLES = {
    "2.1 Packet framing": syntax.PacketHead,
    "3. HEADER payload": syntax.HeaderPayload,
    "4. KEYFRAME payload": syntax.KeyframePayload,
    "5. FRAME payload": syntax.FramePayload,
    "5.2 END payload": syntax.EndPayload,
    "4.4 BASE payload: the appearance channel": syntax.BasePayload,
    "4.2 Keyframe fit (MODEL mode)": syntax.FitPayload,
    "5.1 MODEL parameters": syntax.ModelFrame,
    "5.3 FRAME group length": syntax.GroupLength,
}

FORMATS = {"<B": "u8", "<H": "u16", "<L": "u32", "<h": "i16"}


def spec_type(con) -> str:
    """The spec's type name of a construct field."""
    if isinstance(con, AeFlag):
        return f"af({con.kind})"
    if isinstance(con, AeSigned):
        return f"as({con.kind})"
    if isinstance(con, FormatField):
        return FORMATS[con.fmtstr]
    if isinstance(con, Enum):
        return spec_type(con.subcon)
    if con is VarInt:
        return "varint"
    if isinstance(con, StringEncoded) and isinstance(con.subcon, Prefixed):
        return {"<B": "string8"}[con.subcon.lengthfield.fmtstr]
    if isinstance(con, Prefixed) and con.lengthfield is VarInt and con.subcon is GreedyBytes:
        return "varbytes"
    if isinstance(con, Bytes):
        return f"bytes({con.length})"
    if con is GreedyBytes:
        return "rest"
    raise AssertionError(f"no spec type for {con!r}")


def spec_table(heading: str) -> list[tuple[str, str]]:
    """(field, type) rows of the first table after ``heading``."""
    start = re.search(rf"^#+ {re.escape(heading)}\s*$", SPEC, re.M)
    assert start, f"spec has no section '{heading}'"
    rows = []
    for line in SPEC[start.end():].splitlines():
        if line.startswith("#"):
            break
        if line.startswith("|") and not line.startswith("|---") and not line.startswith(("| field", "| code")):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows.append((cells[0], cells[1]))
        elif rows and not line.startswith("|"):
            break
    return rows


def count_name(count) -> str:
    return str(count) if isinstance(count, int) else re.sub(r"this\['(\w+)'\]", r"\1", str(count))


def flatten(con, prefix: str = "", condition: str = "") -> list[tuple[str, str]]:
    """(field, type) rows of a construct, nested arrays and structs written a[n].b."""
    while isinstance(con, ArithCoded):  # one arithmetic code of the elements
        con = con.subcon
    if isinstance(con, Struct):
        rows = []
        for sc in con.subcons:
            rows += flatten(sc.subcon, f"{prefix}.{sc.name}" if prefix else sc.name)
        return rows
    if isinstance(con, Array):
        return flatten(con.subcon, f"{prefix}[{count_name(con.count)}]", condition)
    if isinstance(con, IfThenElse):
        cond = re.sub(r"this\['(\w+)'\]", r"\1", str(con.condfunc))
        return flatten(con.thensubcon, prefix, f", if {cond}")
    return [(prefix, spec_type(con) + condition)]


@pytest.mark.parametrize("heading", sorted(TABLES))
def test_spec_table_matches_construct(heading):
    assert spec_table(heading) == flatten(TABLES[heading])


def test_spec_context_table_matches_the_coder():
    """§5.1's table of context probabilities is the one the coder uses."""
    start = SPEC.index("**Context probabilities.**")
    rows = re.findall(r"^\| `([\w.]+)` \| ([\d, ]+) \|$", SPEC[start:], re.M)
    assert {name: tuple(int(v) for v in probs.split(",")) for name, probs in rows} == PROBABILITIES


def test_packet_type_table_matches_enum():
    rows = spec_table("2.2 Packet types")
    assert ("0x80-0xFF", "FRAME") in rows and syntax.SHORT_FRAME == 0x80
    single = {(int(code, 16), name) for code, name in rows if "-" not in code}
    assert single == {(t.value, t.name) for t in syntax.PacketType}


def spec_hex_dump() -> bytes:
    block = SPEC[SPEC.index("## 8. Worked example"):]
    data = b""
    for line in re.findall(r"^[0-9a-f]{8}: (.*?)  ", block, re.M):
        data += bytes.fromhex(line.replace(" ", ""))
    return data


def test_worked_example_parses_as_stated(tmp_path):
    data = spec_hex_dump()
    assert len(data) == 94
    path = tmp_path / "example.fcb"
    path.write_bytes(data)
    rows = list(inspect_packets(path))
    assert [(r["offset"], r["type"], r["size"], r["crc_ok"]) for r in rows] == [
        (4, "header", 43, True),
        (47, "keyframe", 35, True),
        (82, "frame", 5, True),
        (87, "end", 7, True),
    ]
    assert rows[0]["width"] == rows[0]["height"] == 16 and rows[0]["fps"] == "25/1" and rows[0]["aspect"] == "1:1"
    assert rows[1]["image_bytes"] == 25 and rows[2]["frames"] == 2 and rows[3]["frame_count"] == 2


def test_worked_example_is_what_the_encoder_writes(tmp_path):
    from codec import Frame, StreamInfo, encode

    grey = Frame(np.full((16, 16), 128, np.uint8), np.full((8, 8), 128, np.uint8), np.full((8, 8), 128, np.uint8))
    out = tmp_path / "tiny.fcb"
    encode([grey, grey], out, info=StreamInfo(16, 16, Fraction(25), (1, 1), "420jpeg"), mode="freeze",
           keyframe_quality=60)
    assert out.read_bytes() == spec_hex_dump()


def test_the_keyframe_picture_is_the_av1_frame_planes_as_section_4_1_says():
    """§4.1: the decoded AV1 planes are the keyframe's planes, with no colour conversion: a
    lossless-quality picture of distinct Y, U and V comes back close to each plane, the chroma
    not mixed into luma (as a mosaic or an RGB round trip would)."""
    from codec.bitstream.picture import decode_keyframe
    from codec.encoding.pictures import encode_keyframe
    from codec.frame import Frame

    yy, xx = np.mgrid[0:32, 0:48]
    frame = Frame((2 * xx + yy).astype(np.uint8), np.full((16, 24), 40, np.uint8), np.full((16, 24), 220, np.uint8))
    data = encode_keyframe(frame, 100)
    assert data[:1] == b"\x0a"  # a sequence header OBU first: no temporal delimiter
    decoded = decode_keyframe(data, 48, 32)
    for got, want in zip(decoded.planes, frame.planes):
        assert np.abs(got.astype(int) - want).max() <= 2


def test_a_two_pixel_wide_picture_is_coded_four_wide():
    """§4.1: a 2x2 picture travels as a 4x2 AV1 frame (SVT-AV1 fails on some 2x2 frames)."""
    from codec.bitstream.picture import decode_keyframe
    from codec.encoding.pictures import encode_keyframe
    from codec.frame import Frame

    rng = np.random.default_rng(1)
    for _ in range(12):
        frame = Frame(*(rng.integers(0, 256, shape).astype(np.uint8) for shape in ((2, 2), (1, 1), (1, 1))))
        decoded = decode_keyframe(encode_keyframe(frame, 100), 2, 2)
        assert [p.shape for p in decoded.planes] == [(2, 2), (1, 1), (1, 1)]
