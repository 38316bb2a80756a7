"""The streaming Y4M reader and writer: accepted formats, conversions and refusals."""

from __future__ import annotations

import io
import warnings

import numpy as np
import pytest
from conftest import CLIPS, clip_path, y4m_bytes

from codec.errors import Y4MError
from codec.files.y4m import Y4MReader, Y4MWarning, Y4MWriter
from codec.frame import MAX_SIDE, Frame, StreamInfo


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_reads_every_shared_clip(name):
    width, height, frames = CLIPS[name]
    with Y4MReader(clip_path(name)) as reader:
        count = 0
        for frame in reader:
            assert frame.y.shape == (height, width)
            assert frame.u.shape == frame.v.shape == (height // 2, width // 2)
            count += 1
    assert count == frames


def test_round_trip_keeps_pixels_and_header():
    data = y4m_bytes(32, 24, 3, "C420mpeg2")
    reader = Y4MReader(io.BytesIO(data))
    out = io.BytesIO()
    writer = Y4MWriter(out, reader.info)
    for frame in reader:
        writer.write(frame)
    assert writer.frames_written == 3
    assert reader.info.chroma == "420mpeg2" and reader.info.aspect == (1, 1)
    assert out.getvalue() == data


@pytest.mark.parametrize("tag", ["C420jpeg", "C420paldv", "C420mpeg2", "C420", ""])
def test_every_420_siting_is_accepted(tag):
    reader = Y4MReader(io.BytesIO(y4m_bytes(16, 16, 2, tag)))
    assert len(list(reader)) == 2
    assert reader.info.chroma == (tag[1:] if tag else "420jpeg")


def test_444_is_converted_with_a_warning():
    w, h = 16, 8
    data = y4m_bytes(w, h, 1, "C444", plane_sizes=[w * h] * 3)
    with pytest.warns(Y4MWarning, match="4:2:0"):
        reader = Y4MReader(io.BytesIO(data))
    frame = next(iter(reader))
    raw = np.frombuffer(data[data.index(b"FRAME\n") + 6 :], np.uint8)
    u444 = raw[w * h : 2 * w * h].reshape(h, w).astype(float)
    expected_u = u444.reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
    assert frame.u.shape == (h // 2, w // 2)
    assert np.abs(frame.u - expected_u).max() <= 1.0
    assert reader.info.chroma == "420jpeg"


def test_mono_gets_neutral_chroma():
    w, h = 16, 8
    with pytest.warns(Y4MWarning):
        reader = Y4MReader(io.BytesIO(y4m_bytes(w, h, 1, "Cmono", plane_sizes=[w * h])))
    frame = next(iter(reader))
    assert (frame.u == 128).all() and (frame.v == 128).all()


@pytest.mark.parametrize(
    "header, message",
    [
        (b"YUV4MPEG2 W16 H16 F25:1 It C420jpeg\n", "interlaced"),
        (b"YUV4MPEG2 W16 H16 F25:1 Ib C420jpeg\n", "interlaced"),
        (b"YUV4MPEG2 W16 H16 F25:1 Im C420jpeg\n", "interlaced"),
        (b"YUV4MPEG2 W16 H16 F25:1 Ip C420p10\n", "more than 8 bits"),
        (b"YUV4MPEG2 W16 H16 F25:1 Ip C444p12\n", "more than 8 bits"),
        (b"YUV4MPEG2 W16 H16 F25:1 Ip C411\n", "unsupported colour space"),
        (b"YUV4MPEG2 W17 H16 F25:1\n", "odd"),
        (b"YUV4MPEG2 W16 H15 F25:1\n", "odd"),
        (b"YUV4MPEG2 W0 H16 F25:1\n", "empty"),
        (b"YUV4MPEG2 W8192 H16 F25:1\n", f"limit of {MAX_SIDE}x{MAX_SIDE}"),
        (b"YUV4MPEG2 W99999999999999 H16 F25:1\n", "limit"),
        (b"YUV4MPEG2 H16 F25:1\n", "no frame size"),
        (b"YUV4MPEG2 W16 H16\n", "no frame rate"),
        (b"YUV4MPEG2 W16 H16 F0:1\n", "not positive"),
        (b"YUV4MPEG2 W16 H16 Fx\n", "bad frame rate"),
        (b"YUV4MPEG2 Wab H16 F25:1\n", "bad frame width"),
        (b"YUV4MPEG W16 H16 F25:1\n", "bad magic"),
        (b"\x89PNG\r\n\x1a\n", "bad magic"),
        (b"", "empty input"),
        (b"YUV4MPEG2 W16 H16 F25:1 X" + b"y" * 5000 + b"\n", "longer than"),
    ],
)
def test_bad_headers_are_refused(header, message):
    with pytest.raises(Y4MError, match=message):
        Y4MReader(io.BytesIO(header + b"FRAME\n" + bytes(384) if header else b""))


def test_truncated_last_frame_is_dropped_with_a_warning():
    data = y4m_bytes(16, 16, 3)
    with pytest.warns(Y4MWarning, match="truncated"):
        frames = list(Y4MReader(io.BytesIO(data[:-100])))
    assert len(frames) == 2


def test_a_cut_frame_header_is_a_truncation():
    data = y4m_bytes(16, 16, 2) + b"FRA"
    with pytest.warns(Y4MWarning, match="truncated"):
        assert len(list(Y4MReader(io.BytesIO(data)))) == 2


def test_garbage_between_frames_is_an_error():
    data = y4m_bytes(16, 16, 1) + b"JUNK\n"
    reader = Y4MReader(io.BytesIO(data))
    reader.read_frame()
    with pytest.raises(Y4MError, match="expected a FRAME header"):
        reader.read_frame()


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(Y4MError, match="cannot open"):
        Y4MReader(tmp_path / "nope.y4m")


def test_writer_refuses_mismatched_frame():
    writer = Y4MWriter(io.BytesIO(), StreamInfo(16, 16, 25))
    with pytest.raises(ValueError):
        writer.write(Frame(np.zeros((8, 8), np.uint8), np.zeros((4, 4), np.uint8), np.zeros((4, 4), np.uint8)))


def test_reader_holds_no_more_than_one_frame():
    # Reading a frame must not read ahead: the stream position sits at the next frame header.
    data = y4m_bytes(16, 16, 3)
    stream = io.BytesIO(data)
    reader = Y4MReader(stream)
    reader.read_frame()
    header_len = data.index(b"\n") + 1
    assert stream.tell() == header_len + 6 + 384
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(list(reader)) == 2
