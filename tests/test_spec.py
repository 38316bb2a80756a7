"""spec/bitstream.md against the construct definitions: the tables and the worked example."""

from __future__ import annotations

import re
from fractions import Fraction

import numpy as np
import pytest
from conftest import REPO
from construct import (
    Aligned,
    Array,
    Bytes,
    Enum,
    Flag,
    FormatField,
    GreedyBytes,
    IfThenElse,
    Prefixed,
    Restreamed,
    StringEncoded,
    Struct,
    VarInt,
)

from codec.bitstream import syntax
from codec.bitstream.bits import SeBits
from codec.eval.packet_listing import inspect_packets

SPEC = (REPO / "spec" / "bitstream.md").read_text()

#: Which syntax table of the spec describes which construct definition.
TABLES = {
    "2.1 Packet framing": syntax.PacketHead,
    "3. HEADER payload": syntax.HeaderPayload,
    "4. KEYFRAME payload": syntax.KeyframePayload,
    "5. FRAME payload": syntax.FramePayload,
    "5.2 END payload": syntax.EndPayload,
    "4.2 Keyframe fit (MODEL mode)": syntax.FitPayload,
    "5.1 MODEL parameters": syntax.ModelParams,
}

FORMATS = {"<B": "u8", "<H": "u16", "<L": "u32", "<h": "i16"}


def spec_type(con) -> str:
    """The spec's type name of a construct field."""
    if con is SeBits:
        return "se(v)"
    if con is Flag:
        return "u(1)"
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
    while isinstance(con, (Restreamed, Aligned)):  # bit-level wrapping: Bitwise and byte alignment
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
    assert len(data) == 122
    path = tmp_path / "example.fcb"
    path.write_bytes(data)
    rows = list(inspect_packets(path))
    assert [(r["offset"], r["type"], r["size"], r["crc_ok"]) for r in rows] == [
        (4, "header", 41, True),
        (45, "keyframe", 64, True),
        (109, "frame", 3, True),
        (112, "frame", 3, True),
        (115, "end", 7, True),
    ]
    assert rows[0]["width"] == rows[0]["height"] == 16 and rows[0]["fps"] == "25/1" and rows[0]["aspect"] == "1:1"
    assert rows[1]["image_bytes"] == 54 and rows[4]["frame_count"] == 2


def test_worked_example_is_what_the_encoder_writes(tmp_path):
    from codec import Frame, StreamInfo, encode

    grey = Frame(np.full((16, 16), 128, np.uint8), np.full((8, 8), 128, np.uint8), np.full((8, 8), 128, np.uint8))
    out = tmp_path / "tiny.fcb"
    encode([grey, grey], out, info=StreamInfo(16, 16, Fraction(25), (1, 1), "420jpeg"), mode="freeze", keyframe_quality=60)
    assert out.read_bytes() == spec_hex_dump()


def test_a_colour_keyframe_picture_is_taken_to_grey_as_section_4_1_says():
    """§4.1: grey = (4899 R + 9617 G + 1868 B + 8192) >> 14 of libwebp's RGB decoding.  A WebP of
    unequal R, G and B (a writer need not send grey) shows the rule; it is not the channel mean."""
    import cv2

    from codec.bitstream.picture import decode_keyframe

    rng = np.random.default_rng(5)
    bgr = rng.integers(0, 256, (24, 16, 3), dtype=np.uint8)  # the mosaic of a 16x16 frame
    ok, webp = cv2.imencode(".webp", bgr, [cv2.IMWRITE_WEBP_QUALITY, 90])
    assert ok
    b, g, r = (c.astype(np.int64) for c in np.moveaxis(cv2.imdecode(webp, cv2.IMREAD_COLOR), 2, 0))
    grey = (4899 * r + 9617 * g + 1868 * b + 8192) >> 14
    frame = decode_keyframe(webp.tobytes(), 16, 16)
    assert np.array_equal(np.concatenate([frame.y, np.concatenate([frame.u, frame.v], axis=1)]), grey)
    assert not np.array_equal(grey, (r + g + b + 1) // 3)
