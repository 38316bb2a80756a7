"""Every bad input gives one line on stderr naming the file, exit status 2 and no output file."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import y4m_bytes

from codec.bitstream.container import build_packet, read_packets, read_signature
from codec.bitstream.syntax import PacketType
from codec.cli import decode_main, encode_main, inspect_main

BIN = Path(sys.executable).parent


def check_refused(capsys, status: int, name: str, message: str, output: Path) -> None:
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert name in lines[0] and message in lines[0], lines[0]
    assert "Traceback" not in err
    assert not output.exists()
    assert not any(p.name.endswith(".tmp") for p in output.parent.iterdir())


@pytest.mark.parametrize(
    "content, message",
    [
        (b"hello, this is not video\n", "bad magic"),
        (b"YUV4MPEG W16 H16 F25:1\n", "bad magic"),
        (b"", "empty input"),
        (y4m_bytes(16, 16, 1, "It C420jpeg"), "interlaced"),
        (y4m_bytes(16, 16, 1, "C420p10"), "more than 8 bits"),
        (y4m_bytes(16, 16, 1, "C411"), "unsupported colour space"),
        (b"YUV4MPEG2 W15 H16 F25:1\nFRAME\n", "odd"),
        (b"YUV4MPEG2 W65535 H65535 F25:1\nFRAME\n", "exceeds the limit of 4096x4096"),
        (b"YUV4MPEG2 W16 H16 F25:1\n", "no complete frame"),
    ],
)
def test_encoder_refuses_bad_input(tmp_path, capsys, content, message):
    src, out = tmp_path / "in.y4m", tmp_path / "out.fcb"
    src.write_bytes(content)
    check_refused(capsys, encode_main([str(src), str(out), "--quiet"]), "in.y4m", message, out)


def test_header_numbers_with_leading_zeros_are_read_and_long_values_quoted_short(tmp_path, capsys):
    src, out = tmp_path / "in.y4m", tmp_path / "out.fcb"
    src.write_bytes(y4m_bytes(32, 24, 2).replace(b"W32", b"W0000032", 1))
    assert encode_main([str(src), str(out), "--mode", "freeze", "--quiet"]) == 0
    out.unlink()
    src.write_bytes(b"YUV4MPEG2 W16 H16 F" + b"9" * 3000 + b":1\nFRAME\n")
    status = encode_main([str(src), str(out), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and "has a term over" in err and "(3002 characters)" in err
    assert len(err) < 200, err
    assert not out.exists()


def test_encoder_refuses_missing_input_and_unwritable_output(tmp_path, capsys, small_clip):
    out = tmp_path / "out.fcb"
    check_refused(capsys, encode_main([str(tmp_path / "none.y4m"), str(out)]), "none.y4m", "cannot open", out)
    bad = tmp_path / "no" / "such" / "dir" / "out.fcb"
    assert encode_main([str(small_clip), str(bad), "--mode", "freeze"]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_a_single_truncated_frame_is_no_input(tmp_path, capsys):
    src, out = tmp_path / "in.y4m", tmp_path / "out.fcb"
    src.write_bytes(y4m_bytes(16, 16, 1)[:-10])
    assert encode_main([str(src), str(out), "--mode", "freeze"]) == 2
    warning, error = capsys.readouterr().err.strip().splitlines()
    assert "warning" in warning and "truncated" in warning
    assert error == f"fc-encode: {src}: the input has no complete frame"
    assert not out.exists()


def test_truncated_last_frame_encodes_with_a_warning(tmp_path, capsys):
    src, out = tmp_path / "in.y4m", tmp_path / "out.fcb"
    src.write_bytes(y4m_bytes(16, 16, 3)[:-5])
    assert encode_main([str(src), str(out), "--mode", "freeze"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "truncated" in err and "2 frames" in err


@pytest.fixture
def good_stream(tmp_path, small_clip) -> Path:
    out = tmp_path / "good.fcb"
    assert encode_main([str(small_clip), str(out), "--mode", "freeze", "--frames-per-packet", "2", "--quiet"]) == 0
    return out


def damaged(path: Path, data: bytes) -> Path:
    bad = path.with_name("bad.fcb")
    bad.write_bytes(data)
    return bad


def test_decoder_refuses_undecodable_streams(tmp_path, capsys, good_stream):
    data = good_stream.read_bytes()
    key = 4 + 2 + data[5] + 4  # the KEYFRAME's offset: signature, HEADER (type, length, payload, CRC-32)
    cases = [
        (b"RIFF\x00\x00\x00\x00WEBP", "bad signature"),
        (b"", "bad signature"),
        (data[:20], "truncated packet at offset 4"),
        (data[:4], "no header packet"),
        (data[:10] + bytes([data[10] ^ 0xFF]) + data[11:], "header is damaged"),
        (data[:4] + build_packet(PacketType.HEADER, bytes([9, 0]) + data[8:key - 4]) + data[key:],
         "unsupported .fcb version 9.0"),
        (data[:60] + bytes([data[60] ^ 0x01]) + data[61:], f"KEYFRAME packet at offset {key} is damaged"),
        (data[:4] + build_packet(PacketType.FRAME, b"\x00") + data[4:], "not HEADER"),
        (data[:50], f"truncated packet at offset {key}"),
    ]
    for content, message in cases:
        bad = damaged(good_stream, content)
        out = tmp_path / "out.y4m"
        check_refused(capsys, decode_main([str(bad), "-o", str(out), "--quiet"]), "bad.fcb", message, out)


def test_damaged_frame_packet_is_concealed(tmp_path, capsys, good_stream):
    data = bytearray(good_stream.read_bytes())
    rows_end = len(data) - 7  # END packet: 7 bytes; the last FRAME packet's CRC sits before it
    data[rows_end - 3] ^= 0x40  # frame_lsb of the last group: frame 4 alone (2 frames a packet)
    bad = damaged(good_stream, bytes(data))
    out = tmp_path / "out.y4m"
    assert decode_main([str(bad), "-o", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "damaged FRAME packet" in err and "frame 4 missing at the end" in err
    assert out.read_bytes().count(b"FRAME\n") == 5


def test_truncated_after_keyframe_keeps_the_frames(tmp_path, capsys, good_stream):
    data = good_stream.read_bytes()
    # Cut the END packet, the last group (frame 4) and the group of frames 2-3 mid-packet.
    bad = damaged(good_stream, data[:-7 - 4 - 2])
    out = tmp_path / "out.y4m"
    assert decode_main([str(bad), "-o", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "truncated" in err
    assert out.read_bytes().count(b"FRAME\n") == 2


def test_a_stream_cut_before_its_first_frame_says_so(tmp_path, capsys, good_stream):
    """A stream that ends after its keyframe, with no FRAME packet, decodes to no frames and
    says where it ends in words (not "after frame -1")."""
    data = good_stream.read_bytes()
    stream = io.BytesIO(data)
    read_signature(stream, "good")
    first_frame = next(p for p in read_packets(stream, "good") if p.type_name == "FRAME")
    bad = damaged(good_stream, data[:first_frame.offset])
    out = tmp_path / "out.y4m"
    assert decode_main([str(bad), "-o", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "ends without an END packet (truncated?) before any frame" in err and "frame -1" not in err
    assert out.read_bytes().count(b"FRAME\n") == 0


def test_inspect_marks_damage(capsys, good_stream):
    data = bytearray(good_stream.read_bytes())
    data[-9] ^= 0x01
    bad = damaged(good_stream, bytes(data))
    assert inspect_main([str(bad)]) == 0
    out = capsys.readouterr().out
    assert '"crc_ok": false' in out
    # a cut stream: listed up to the cut, as the decoder decodes it, and exit 0 like fc-decode
    assert inspect_main([str(damaged(good_stream, bytes(data[:-3])))]) == 0
    assert '"type": "truncated"' in capsys.readouterr().out


def test_pipes_through_stdin_and_stdout(small_clip, tmp_path):
    """The console scripts in an ffmpeg-style pipe: Y4M on stdin, Y4M on stdout."""
    enc = subprocess.run(
        [str(BIN / "fc-encode"), "-", "-", "--mode", "freeze", "--quiet"], input=small_clip.read_bytes(),
        capture_output=True, check=True
    )
    assert enc.stdout[:4] == b"\x89FCB" and enc.stderr == b""
    dec = subprocess.run([str(BIN / "fc-decode"), "-", "-o", "-"], input=enc.stdout, capture_output=True, check=True)
    assert dec.stdout.startswith(b"YUV4MPEG2 W32 H24 F25:1 Ip A1:1 C420jpeg\n")
    assert dec.stdout.count(b"FRAME\n") == 5
    assert dec.stderr == b""  # no progress bar when stderr is not a terminal


def test_console_script_error_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.y4m"
    bad.write_bytes(b"nope")
    run = subprocess.run([str(BIN / "fc-encode"), str(bad), str(tmp_path / "o.fcb")], capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr == f"fc-encode: {bad}: not a YUV4MPEG2 stream (bad magic)\n"


def test_no_face_is_coded_as_the_scene(tmp_path, capsys, small_clip):
    out = tmp_path / "o.fcb"
    assert encode_main([str(small_clip), str(out), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert decode_main([str(out), "-o", str(tmp_path / "o.y4m"), "--quiet"]) == 0
    with pytest.raises(SystemExit):  # the option is gone: nothing falls back
        encode_main([str(small_clip), str(out), "--fallback", "freeze"])
    assert "unrecognized arguments: --fallback" in capsys.readouterr().err


def test_help_explains_every_command():
    for cmd in ("fc-encode", "fc-decode", "fc-report", "fc-inspect", "fc-synth"):
        run = subprocess.run([str(BIN / cmd), "--help"], capture_output=True, text=True, check=True)
        assert "usage:" in run.stdout and len(run.stdout) > 200


def test_outputs_get_ordinary_permissions(tmp_path, small_clip):
    out = tmp_path / "o.fcb"
    assert encode_main([str(small_clip), str(out), "--mode", "freeze", "--quiet"]) == 0
    import os

    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask
