"""Bad encoder input: each row gives the input, the mode, and the expected outcome —
exit status, a message on stderr, whether the output file exists — through codec.cli.encode_main.

tests/test_cli_errors.py and tests/test_y4m.py already cover bad magic, empty input, interlaced,
more than 8 bits, C411, odd and oversized frames, a header without frames and truncated frames;
this table covers what they do not: header values too large for the .fcb header, the face rows
(no face, a face that leaves and returns, a still frame, a frame of noise) and model mode on the
structural errors.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from conftest import clip_path, y4m_bytes

from codec.bitstream.param_trace import stream_trace
from codec.cli import decode_main, encode_main
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import Frame

HAS_TRACKER = importlib.util.find_spec("codec.analysis.face_tracker") is not None
needs_tracker = pytest.mark.skipif(not HAS_TRACKER, reason="model mode needs codec.analysis.face_tracker")


def run(capsys, tmp_path, content: bytes | None, *args, src=None):
    """encode_main on ``content`` (or the clip ``src``); returns (status, stderr lines, output path)."""
    if src is None:
        src = tmp_path / "in.y4m"
        src.write_bytes(content)
    out = tmp_path / "out.fcb"
    status = encode_main([str(src), str(out), *args])
    return status, capsys.readouterr().err.strip().splitlines(), out


def assert_refused(status, lines, out, message):
    assert status == 2
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in lines[0], lines
    assert not out.exists()
    assert not any(p.name.endswith(".tmp") for p in out.parent.iterdir())


# --------------------------------------------------------------------------- header values
@pytest.mark.parametrize("mode", ["freeze", pytest.param("model", marks=needs_tracker)])
@pytest.mark.parametrize("header, message", [
    ("F4294967296:1", "frame rate 4294967296:1 has a term over 4294967295"),
    ("F1:4294967296", "has a term over 4294967295"),
    ("F99999999999999999999999:1", "has a term over"),
    ("F25:1 A65536:1", "pixel aspect 65536:1 has a term over 65535"),
    ("F25:1 A1:99999999999", "has a term over 65535"),
    ("F25:1 A-1:1", "negative"),
    ("F-25:1", "not positive"),
    ("F25:0", "not positive"),
])
def test_header_values_the_fcb_header_cannot_hold_are_refused(tmp_path, capsys, header, message, mode):
    """Before the fix these raised construct's FormatFieldError: a traceback and exit status 1."""
    content = f"YUV4MPEG2 W16 H16 {header} C420jpeg\n".encode() + b"FRAME\n" + bytes(384)
    assert_refused(*run(capsys, tmp_path, content, "--mode", mode, "--quiet"), message)


@pytest.mark.parametrize("header, aspect", [("A131070:131070", (1, 1)), ("A0:0", (0, 0)), ("A65535:1", (65535, 1))])
def test_large_aspect_terms_that_reduce_are_kept(tmp_path, capsys, header, aspect):
    content = f"YUV4MPEG2 W16 H16 F25:1 {header} C420jpeg\n".encode() + b"FRAME\n" + bytes(384)
    status, _, out = run(capsys, tmp_path, content, "--mode", "freeze", "--quiet")
    assert status == 0 and tuple(stream_trace(out)["header"]["aspect"]) == aspect


def test_largest_frame_rate_terms_are_accepted(tmp_path, capsys):
    content = b"YUV4MPEG2 W16 H16 F4294967295:4294967294 C420jpeg\nFRAME\n" + bytes(384)
    status, _, out = run(capsys, tmp_path, content, "--mode", "freeze", "--quiet")
    assert status == 0 and stream_trace(out)["header"]["fps"] == [4294967295, 4294967294]


# --------------------------------------------------------------------------- model mode, structure
@needs_tracker
@pytest.mark.parametrize("content, message", [
    (b"not video at all\n", "bad magic"),
    (y4m_bytes(16, 16, 1, "It C420jpeg"), "interlaced"),
    (y4m_bytes(16, 16, 1, "C420p10"), "more than 8 bits"),
    (b"YUV4MPEG2 W16 H16 F25:1\n", "no complete frame"),
    (y4m_bytes(16, 16, 1)[:-10], "no complete frame"),
    (b"YUV4MPEG2 W4096 H4096 F25:1\nFRAME\n" + bytes(1000), "no complete frame"),
])
def test_model_mode_refuses_structural_errors_first(tmp_path, capsys, content, message):
    status, lines, out = run(capsys, tmp_path, content, "--mode", "model", "--quiet")
    lines = [line for line in lines if ": warning: " not in line]  # the truncation warning
    assert_refused(status, lines, out, message)


# --------------------------------------------------------------------------- face rows
QCIF = (176, 144)


def grey_frame(value=128) -> Frame:
    w, h = QCIF
    grey = np.full((h // 2, w // 2), 128, np.uint8)
    return Frame(np.full((h, w), value, np.uint8), grey, grey.copy())


def noise_frame(seed) -> Frame:
    rng = np.random.default_rng(seed)
    w, h = QCIF
    return Frame(*(rng.integers(0, 256, s, dtype=np.uint8) for s in [(h, w), (h // 2, w // 2), (h // 2, w // 2)]))


def write_clip(path, frames, info):
    with open(path, "wb") as f:
        writer = Y4MWriter(f, info)
        for frame in frames:
            writer.write(frame)
    return path


@pytest.fixture(scope="module")
def suzie():
    with Y4MReader(clip_path("suzie_qcif_120f")) as reader:
        return reader.info, [reader.read_frame() for _ in range(40)]


def decoded_frames(capsys, tmp_path, stream) -> int:
    out = tmp_path / "dec.y4m"
    assert decode_main([str(stream), "-o", str(out), "--quiet"]) == 0
    capsys.readouterr()
    with Y4MReader(out) as reader:
        return sum(1 for _ in reader)


@needs_tracker
@pytest.mark.parametrize("kind", ["noise", "blank"])
def test_a_face_free_clip_is_coded_as_the_scene(tmp_path, capsys, suzie, kind):
    """No face in any frame: a MODEL stream of scene keyframes (empty fits, spec §4.3) whose
    frames carry no parameters; it decodes to the scene. (Version 1 refused such a clip.)"""
    info, _ = suzie
    frames = [noise_frame(i) for i in range(5)] if kind == "noise" else [grey_frame()] * 5
    src = write_clip(tmp_path / f"{kind}.y4m", frames, info)
    status, lines, out = run(capsys, tmp_path, None, "--mode", "model", "--quiet", src=src)
    assert status == 0 and lines == []
    trace = stream_trace(out)
    assert trace["header"]["mode"] == 1 and trace["frame_count"] == 5
    assert [k["frame"] for k in trace["keyframes"]] == [0] and trace["keyframes"][0]["fit"] is None
    assert all(f["pose"] is None for f in trace["frames"])
    assert decoded_frames(capsys, tmp_path, out) == 5


@needs_tracker
def test_a_face_that_leaves_and_returns_is_rekeyed(tmp_path, capsys, suzie):
    """Frames 10-19 grey (the face has left), then suzie again from frame 20: exit 0, every frame
    coded, and a second keyframe where the face is found again."""
    info, frames = suzie
    src = write_clip(tmp_path / "leaves.y4m", frames[:10] + [grey_frame()] * 10 + frames[20:40], info)
    status, lines, out = run(capsys, tmp_path, None, "--mode", "model", "--quiet", src=src)
    assert status == 0 and out.exists() and not [line for line in lines if "warning" not in line]
    trace = stream_trace(out)
    assert trace["frame_count"] == 40 and len(trace["frames"]) == 40
    faces = [k["frame"] for k in trace["keyframes"] if k["fit"] is not None]
    scenes = [k["frame"] for k in trace["keyframes"] if k["fit"] is None]
    assert faces[0] == 0 and len(faces) >= 2 and all(k >= 20 for k in faces[1:])
    assert all(10 <= k < 20 for k in scenes)  # the empty room, coded as the scene while the face is gone
    assert decoded_frames(capsys, tmp_path, out) == 40


@needs_tracker
def test_one_still_frame_repeated_codes_no_motion(tmp_path, capsys, suzie):
    info, frames = suzie
    src = write_clip(tmp_path / "still.y4m", [frames[0]] * 20, info)
    status, _, out = run(capsys, tmp_path, None, "--mode", "model", "--quiet", src=src)
    assert status == 0 and out.exists()
    trace = stream_trace(out)
    assert len(trace["keyframes"]) == 1 and len(trace["frames"]) == 20
    coded = [f for f in trace["frames"] if f["intra"] is not None]  # the others are interpolated between them
    assert len(coded) >= 20 // 3 and all(f["pose"] == [0] * 5 and f["contours"] == [[0] * 4] * 4 for f in coded)


@needs_tracker
def test_a_frame_of_noise_mid_clip_is_survived(tmp_path, capsys, suzie):
    info, frames = suzie
    src = write_clip(tmp_path / "noisy.y4m", frames[:10] + [noise_frame(0)] + frames[11:20], info)
    status, lines, out = run(capsys, tmp_path, None, "--mode", "model", "--quiet", src=src)
    assert status == 0 and out.exists()
    trace = stream_trace(out)
    assert trace["frame_count"] == 20 and len(trace["frames"]) == 20
    assert all(k["frame"] == 0 or k["frame"] >= 10 for k in trace["keyframes"])
    assert decoded_frames(capsys, tmp_path, out) == 20


# --------------------------------------------------------------------------- determinism
@pytest.mark.slow
@needs_tracker
@pytest.mark.parametrize("name", ["foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f"])
def test_model_encoding_is_deterministic(tmp_path, capsys, name):
    """The same clip and options give a byte-identical .fcb (freeze mode: tests/test_freeze.py)."""
    src = clip_path(name)
    outs = []
    for i in range(2):
        out = tmp_path / f"{i}.fcb"
        assert encode_main([str(src), str(out), "--mode", "model", "--intra-period", "10", "--quiet"]) == 0
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


@needs_tracker
def test_a_person_who_walks_in_appears_in_the_decoded_video(tmp_path):
    """bowing_cif_300f has no face in frame 0: the clip is coded from a scene keyframe (the empty
    room), switches to a face keyframe when the person is found, and the decoded video shows the
    person there: far closer to the source than the empty room is.  (Version 1 refused the clip,
    or with --fallback freeze coded the empty room throughout.)"""
    from codec import Decoder, encode
    from codec.metrics import psnr

    with Y4MReader(clip_path("bowing_cif_300f")) as reader:
        info, frames = reader.info, [f for _, f in zip(range(100), reader)]
    out = tmp_path / "bowing.fcb"
    encode(frames, out, info=info)
    trace = stream_trace(out)
    keys = trace["keyframes"]
    assert keys[0]["frame"] == 0 and keys[0]["fit"] is None
    faces = [k["frame"] for k in keys if k["fit"] is not None]
    assert faces and faces[0] < 80, faces  # the reference has a face from about frame 55
    decoded = list(Decoder(out))
    assert len(decoded) == 100
    for n in faces:
        assert psnr(decoded[n].y, frames[n].y) > psnr(frames[0].y, frames[n].y) + 6, n
