"""MODEL-mode streams: parameter coding, the keyframe fit, and decoding through the face model.

The streams here are written from known parameters with ModelStreamEncoder (no tracking), on a
real keyframe whose fit comes from the reference landmarks of ../shared/data.
"""

from __future__ import annotations

import dataclasses
import io
import json

import numpy as np
import pytest
from conftest import clip_path, landmarks

from codec.bitstream.arith import EVEN, ArithmeticEncoder
from codec.bitstream.container import build_packet
from codec.bitstream.contexts import PROBABILITIES
from codec.bitstream.packets import FrameGroup
from codec.bitstream.param_trace import stream_trace
from codec.bitstream.params import (
    ParamDecoder,
    Quantiser,
    decode_fit,
    encode_fit,
    pack_group,
    params_bits,
    quantised_fit,
)
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import (
    COEFFS_PER_GROUP,
    CONTOUR_GROUPS,
    FIT_OFFSET_STEP,
    SIGNATURE,
    PacketType,
)
from codec.bitstream.writer import FcbWriter
from codec.decoder import Decoder
from codec.encoding.config import quantiser_for_quality
from codec.encoding.model_stream import ModelStreamEncoder
from codec.encoding.param_coding import ParamEncoder
from codec.errors import BitstreamError, DecodeWarning
from codec.face.fit import (
    TRACKED_GROUPS,
    KeyframeFit,
    contour_coefficients,
    contour_displacements,
    keyframe_mesh,
    keyframe_points,
    pose_points,
)
from codec.face.geometry import fit_view
from codec.face.model import default_model
from codec.files.y4m import Y4MReader
from codec.metrics import psnr
from codec.report.packet_listing import inspect_packets
from codec.report.report import stream_breakdown

MODEL = default_model()


def test_contour_constants_agree_with_the_syntax():
    assert len(TRACKED_GROUPS) == CONTOUR_GROUPS and COEFFS_PER_GROUP == 4


def test_parameter_coding_round_trip_with_intra_refresh():
    rng = np.random.default_rng(3)
    q = Quantiser(1000, 100, 200)
    enc, dec = ParamEncoder(q, intra_period=7), ParamDecoder()
    intras = []
    pose = np.zeros(5)
    for i in range(40):
        pose = pose + rng.normal(0, [0.01, 0.01, 0.005, 0.5, 0.5])
        coeffs = rng.normal(0, 0.5, (4, 4)) * (rng.random((4, 1)) < 0.5)
        fields, pose_hat, coeffs_hat = enc.encode(pose, coeffs)
        data = pack_group([fields], 1, 1)
        intras.append(fields["intra"])
        [levels] = dec.decode(data, 1, "t")
        assert levels.intra == fields["intra"]
        got_pose, got_coeffs = q.dequantise(levels.pose, levels.coeffs)
        assert np.array_equal(got_pose, pose_hat) and np.array_equal(got_coeffs, coeffs_hat)
        assert np.all(np.abs(pose_hat - pose) <= q.pose_steps / 2 + 1e-12)
        assert np.all(np.abs(coeffs_hat - coeffs) <= q.contour_step / 2 + 1e-12)
        split = params_bits(data, 1, "t")
        assert split["pose"] >= 0 and split["contours"] >= 0
        assert split["pose"] + split["contours"] == pytest.approx(8 * len(data))
    assert [i for i, flag in enumerate(intras) if flag] == [0, 7, 14, 21, 28, 35]


def test_hysteresis_holds_levels_against_jitter():
    q = Quantiser(1000, 100, 200)
    enc = ParamEncoder(q, intra_period=100, hysteresis=0.5)
    rng = np.random.default_rng(1)
    moves, errors = [], []
    for i in range(50):
        pose = np.array([0.02, 0.0, 0.0, 1.0, 0.0]) + rng.uniform(-0.0009, 0.0009, 5) * [1, 1, 1, 100, 100]
        fields, pose_hat, _ = enc.encode(pose, np.zeros((4, 4)))
        moves.append(np.abs(fields["pose"]))
        errors.append(np.abs(pose_hat - pose) / q.pose_steps)
    # Jitter under a step: an inter frame is all zeros, or moves its levels by two steps in all
    # where the first level sat near a half step.
    assert max(int(m.sum()) for m in moves[1:]) <= 2
    assert np.max(errors) <= 1.0 + 1e-9


def test_a_lost_packet_disturbs_only_until_the_next_intra():
    q = Quantiser(1000, 100, 200)
    enc, dec = ParamEncoder(q, intra_period=5), ParamDecoder()
    packets = [enc.encode(np.array([0.0, 0.0, 0.0, float(i), 0.0]), np.zeros((4, 4))) for i in range(12)]
    decoded = []
    for i, (data, pose_hat, _) in enumerate(packets):
        if i == 2:
            decoded.append(q.dequantise(*dec.levels)[0])  # lost: concealed, the previous levels kept
            continue
        [levels] = dec.decode(pack_group([data], 1, 1), 1, "t")
        decoded.append(q.dequantise(levels.pose, levels.coeffs)[0])
    errors = [abs(d[3] - p[1][3]) for d, p in zip(decoded, packets)]
    assert errors[:2] == [0, 0] and all(e > 0 for e in errors[2:5]) and errors[5:] == [0] * 7


def test_quantiser_for_quality_halves_steps_every_25_points():
    assert quantiser_for_quality(50) == Quantiser(12000, 750, 1500)
    assert quantiser_for_quality(75) == Quantiser(6000, 375, 750)
    assert quantiser_for_quality(0) == Quantiser(48000, 3000, 6000)
    with pytest.raises(ValueError):
        quantiser_for_quality(101)
    with pytest.raises(ValueError, match="must be positive"):  # a bad quantiser is the caller's error
        Quantiser(0, 100, 200)


def reference_fit(clip: str) -> tuple[Y4MReader, KeyframeFit]:
    """The face model fitted to frame 0 of a shared clip through its reference landmarks."""
    lm = landmarks(clip)
    pts = lm["landmarks"][0][MODEL.mediapipe_index].astype(np.float64)
    view = fit_view(pts, MODEL.vertices, np.zeros(3))
    rigid = KeyframeFit.rigid(MODEL, view.scale, 0.0, view.origin)
    return Y4MReader(clip_path(clip)), KeyframeFit(view.scale, 0.0, view.origin, pts - keyframe_points(MODEL, rigid))


def test_fit_round_trip_and_reference_fit_matches_landmarks():
    reader, fit = reference_fit("suzie_qcif_120f")
    q = quantised_fit(fit)
    assert abs(q.scale - fit.scale) <= 1 / 2048 and abs(q.roll - fit.roll) <= 1 / 8192
    assert np.abs(q.origin - fit.origin).max() <= 1 / 32
    assert np.abs(q.offsets - fit.offsets).max() <= FIT_OFFSET_STEP / 2 + 1e-12  # rounded to the step
    assert decode_fit(encode_fit(q), "t").offsets.tolist() == q.offsets.tolist()
    lm = landmarks("suzie_qcif_120f")["landmarks"][0][MODEL.mediapipe_index]
    # the step's rounding, and the scale's and origin's
    assert np.abs(keyframe_points(MODEL, q) - lm).max() < FIT_OFFSET_STEP / 2 + 0.05
    with pytest.raises(BitstreamError, match="malformed keyframe fit"):
        decode_fit(encode_fit(q)[:9], "t")  # the fixed fields cut short (the offsets' code never runs out)


def test_contour_coefficients_invert_the_displacements():
    _, fit = reference_fit("suzie_qcif_120f")
    coeffs = np.array([[0.3, -0.2, 0.5, 1.0], [0, 0, 0, -0.7], [0.1, 0.4, 1.5, 2.0], [0, 0, -0.5, 1.2]])
    pose = np.array([0.05, -0.1, 0.08, 2.0, -1.0])
    mesh = keyframe_mesh(MODEL, fit) + contour_displacements(MODEL, fit, coeffs)
    shown = pose_points(mesh, pose, fit.origin)
    contours = {g: shown[MODEL.groups[g]] for g in TRACKED_GROUPS}
    # Out-of-plane rotation foreshortens in-plane deltas: the inverse is exact up to that.
    assert np.allclose(contour_coefficients(MODEL, fit, pose, contours), coeffs, atol=0.02)
    assert np.allclose(contour_coefficients(MODEL, fit, np.array([0, 0, 0.08, 2.0, -1.0]),
                                            {g: pose_points(mesh, [0, 0, 0.08, 2.0, -1.0], fit.origin)[MODEL.groups[g]]
                                             for g in TRACKED_GROUPS}), coeffs, atol=1e-9)


def model_stream(clip: str, poses, coeffs=None) -> tuple[bytes, Y4MReader]:
    reader, fit = reference_fit(clip)
    first = reader.read_frame()
    buf = io.BytesIO()
    writer = FcbWriter(buf)
    enc = ModelStreamEncoder(writer, reader.info, MODEL, quantiser_for_quality(50))
    enc.keyframe(0, first, fit)
    for i, pose in enumerate(poses):
        enc.frame(i, np.asarray(pose, float), np.zeros((4, 4)) if coeffs is None else coeffs[i])
    writer.end()
    return buf.getvalue(), reader


def face_box(clip: str) -> tuple[int, int, int, int]:
    lm = landmarks(clip)["landmarks"][:, :468]
    x0, y0 = np.floor(np.nanmin(lm, axis=(0, 1))).astype(int)
    x1, y1 = np.ceil(np.nanmax(lm, axis=(0, 1))).astype(int) + 1
    return x0, y0, x1, y1


@pytest.mark.parametrize("clip", ["suzie_qcif_120f", "akiyo_cif_60f"])
def test_rest_pose_stream_reproduces_the_keyframe(clip):
    data, _ = model_stream(clip, [np.zeros(5)] * 4)
    decoder = Decoder(io.BytesIO(data))
    frames = list(decoder)
    x0, y0, x1, y1 = face_box(clip)
    for f in frames:
        for got, want in zip(f.planes, decoder._keyframe.planes):
            assert psnr(got, want) >= 45
        assert psnr(f.y[y0:y1, x0:x1], decoder._keyframe.y[y0:y1, x0:x1]) >= 45


def test_translation_moves_the_face_by_that_many_pixels():
    data, _ = model_stream("suzie_qcif_120f", [np.zeros(5), [0, 0, 0, 3.0, -2.0]])
    decoder = Decoder(io.BytesIO(data))
    frames = list(decoder)
    key = decoder._keyframe.y
    _, fit = reference_fit("suzie_qcif_120f")
    cx, cy = np.rint(fit.origin).astype(int)
    inner = (slice(cy - 12, cy + 12), slice(cx - 12, cx + 12))
    shifted = (slice(cy - 14, cy + 10), slice(cx - 9, cx + 15))
    assert psnr(frames[1].y[shifted], key[inner]) >= 35
    assert psnr(frames[1].y[inner], key[inner]) < 30


def test_model_stream_breakdown_counts_pose_and_contour_bits(tmp_path):
    rng = np.random.default_rng(0)
    poses = np.cumsum(rng.normal(0, [0.005, 0.005, 0.003, 0.3, 0.3], (20, 5)), axis=0)
    coeffs = rng.normal(0, 0.4, (20, 4, 4))
    data, _ = model_stream("suzie_qcif_120f", poses, coeffs)
    path = tmp_path / "m.fcb"
    path.write_bytes(data)
    b = stream_breakdown(path).bytes_by_component
    assert b["pose"] > 0 and b["contours"] > 0
    assert sum(b.values()) == len(data)


def test_damaged_model_frame_is_concealed():
    data, _ = model_stream("suzie_qcif_120f", [[0, 0, 0, float(i), 0] for i in range(6)])
    third = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"][2]
    damaged = bytearray(data)
    damaged[third["offset"] + 3] ^= 0x10
    with pytest.warns(DecodeWarning) as caught:
        frames = list(Decoder(io.BytesIO(bytes(damaged))))
    assert any("damaged FRAME packet" in str(w.message) for w in caught)
    assert len(frames) == 6
    assert np.array_equal(frames[2].y, frames[1].y)


def test_stream_for_another_face_model_is_refused():
    data, _ = model_stream("suzie_qcif_120f", [np.zeros(5)])
    reader = FcbReader(io.BytesIO(data))
    header = dataclasses.replace(reader.header, model_id="someone-elses-face")
    rebuilt = SIGNATURE + build_packet(PacketType.HEADER, header.to_payload()) + data[reader.header_bytes:]
    with pytest.raises(BitstreamError, match="needs face model 'someone-elses-face'"):
        Decoder(io.BytesIO(rebuilt))


def test_report_uses_the_streams_own_face_box(tmp_path):
    from codec.report.report import measure, stream_face_box

    data, reader = model_stream("suzie_qcif_120f", [np.zeros(5)] * 3)
    path = tmp_path / "s.fcb"
    path.write_bytes(data)
    _, fit = reference_fit("suzie_qcif_120f")
    points = keyframe_points(MODEL, quantised_fit(fit))
    x0, y0, x1, y1 = stream_face_box(path)
    assert x0 <= points[:, 0].min() < x0 + 1 and x1 - 1 <= points[:, 0].max() + 1 <= x1 + 1
    assert y0 <= points[:, 1].min() < y0 + 1 and 0 <= x0 < x1 <= 176 and 0 <= y0 < y1 <= 144
    clip = clip_path("suzie_qcif_120f")
    short = tmp_path / "ref.y4m"
    short.write_bytes(clip.read_bytes()[: clip.read_bytes().index(b"\n") + 1 + 3 * (6 + 176 * 144 * 3 // 2)])
    report = measure(short, path)
    assert report["face_box"] == [x0, y0, x1, y1] and report["face_box_source"] == "stream"
    assert report["face_psnr_y"] > 25  # rest pose: the (quality-5) keyframe against the first frames


# --------------------------------------------------------------------------- the listing follows the decoder
def listing_frames(data: bytes) -> list[int]:
    return [r["frame"] for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame" and not r.get("duplicate")]


def test_a_late_keyframe_is_taken_and_its_first_frames_packet_dropped_alike_everywhere():
    """Frames 0-5, then a keyframe numbered 3 and its frame: a keyframe after the last one's
    frame comes late (lost and sent again, spec §4): it is taken, and ``last`` stays at
    max(5, 3 - 1), so the FRAME packet with low byte 3 is for frames just passed (§5) and is
    dropped — by the decoder, the trace and the listing alike (the FRAME packet was once
    numbered 259, with 253 frames concealed before it)."""
    reader, fit = reference_fit("suzie_qcif_120f")
    first = reader.read_frame()
    buf = io.BytesIO()
    writer = FcbWriter(buf)
    enc = ModelStreamEncoder(writer, reader.info, MODEL, quantiser_for_quality(50))
    enc.keyframe(0, first, fit)
    for i in range(6):
        enc.frame(i, np.zeros(5), np.zeros((4, 4)))
    enc.keyframe(3, first, fit)
    enc.frame(3, np.zeros(5), np.zeros((4, 4)))
    writer.end()
    data = buf.getvalue()
    rows = list(inspect_packets(io.BytesIO(data)))
    keyframes = [(r["frame"], r.get("duplicate", False)) for r in rows if r["type"] == "keyframe"]
    assert keyframes == [(0, False), (3, False)]
    assert [r.get("duplicate", False) for r in rows if r["type"] == "frame"][-1]
    assert listing_frames(data) == [f["frame"] for f in stream_trace(io.BytesIO(data))["frames"]] == list(range(6))
    assert [k["frame"] for k in stream_trace(io.BytesIO(data))["keyframes"]] == [0, 3]
    with pytest.warns(DecodeWarning, match="came after its frame was shown"):
        decoder = Decoder(io.BytesIO(data))
        # the END packet counts the 7 frames the writer was given: the seventh is concealed
        assert sum(1 for _ in decoder) == 7 and list(decoder.concealed) == [6]


def test_listing_refuses_a_fit_the_decoder_refuses():
    """A keyframe fit of 179 vertices for the 180-vertex model: the decoder refuses the stream,
    and so does the listing now (it once listed the fit)."""
    reader, fit = reference_fit("suzie_qcif_120f")
    short_fit = KeyframeFit(fit.scale, fit.roll, fit.origin, fit.offsets[:-1])
    buf = io.BytesIO()
    writer = FcbWriter(buf)
    enc = ModelStreamEncoder(writer, reader.info, MODEL, quantiser_for_quality(50))
    enc.keyframe(0, reader.read_frame(), short_fit)
    enc.frame(0, np.zeros(5), np.zeros((4, 4)))
    writer.end()
    message = "keyframe fit has 179 vertices, the model 180"
    with pytest.raises(BitstreamError, match=message):
        list(Decoder(io.BytesIO(buf.getvalue())))
    with pytest.raises(BitstreamError, match=message):
        list(inspect_packets(io.BytesIO(buf.getvalue())))


def test_listing_shows_parameters_the_decoder_conceals(tmp_path, capsys):
    """Frame 2's params are 16 bytes of ones (every bin decodes as 1: a magnitude prefix of more
    than 24 one bins):
    the decoder conceals that frame and holds the two after it, whose levels are predicted from
    its lost ones (spec §6 step 5), and the listing shows it as undecodable and goes on, exit 0
    (it once stopped with exit 2)."""
    from codec.cli import inspect_main

    data, _ = model_stream("suzie_qcif_120f", [[0, 0, 0, float(i), 0] for i in range(5)])
    third = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"][2]
    code = ArithmeticEncoder()  # a full group, then a pose value whose magnitude prefix runs on
    code.encode(0, PROBABILITIES["short"][0])
    code.encode(1, PROBABILITIES["intra"][0])
    code.encode(1, PROBABILITIES["pose.intra"][0])
    code.encode(0, EVEN)
    for j in range(30):
        code.encode(1, PROBABILITIES["pose.intra"][1 + min(j, 3)])
    bad = build_packet(PacketType.FRAME, FrameGroup(2, 1, code.finish()).to_payload())
    data = data[: third["offset"]] + bad + data[third["offset"] + third["size"]:]
    with pytest.warns(DecodeWarning, match="malformed frame parameters in frame 2"):
        decoder = Decoder(io.BytesIO(data))
        frames = list(decoder)
    assert len(frames) == 5 and list(decoder.concealed) == [2, 3, 4]
    assert all(frames[i] is frames[1] for i in (2, 3, 4))  # held: the last good picture
    path = tmp_path / "bad_params.fcb"
    path.write_bytes(data)
    assert inspect_main([str(path)]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    frame_rows = [r for r in rows if r["type"] == "frame"]
    assert [r["frame"] for r in frame_rows] == [0, 1, 2, 3, 4]
    assert frame_rows[2]["undecodable"] == "malformed frame parameters" and "pose" not in frame_rows[2]
    # Frame 3 is predicted from the levels the decoder kept: frame 1's, as the decoder does (§6 step 5).
    assert frame_rows[3]["intra"] == [False] and "undecodable" not in frame_rows[3]
    # one step: frame 3 - frame 2
    assert frame_rows[3]["pose"][0][3] - frame_rows[1]["pose"][0][3] == pytest.approx(0.75)


def test_report_measures_a_truncated_stream_as_the_decoder_shows_it(tmp_path, capsys):
    """A stream cut inside frame 12's packet (as ``head -c`` cuts it): fc-decode gives frames 0-11
    with a warning, and fc-report now reports those 12 frames, where it refused the stream
    ("truncated packet", exit 2)."""
    from codec.cli import decode_main, report_main

    data, _ = model_stream("suzie_qcif_120f", [[0, 0, 0, 0.1 * i, 0] for i in range(20)])
    cut = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"][12]["offset"] + 2
    stream = tmp_path / "cut.fcb"
    stream.write_bytes(data[:cut])
    assert decode_main([str(stream), "-o", str(tmp_path / "cut.y4m"), "--quiet"]) == 0
    assert "truncated packet" in capsys.readouterr().err
    with Y4MReader(tmp_path / "cut.y4m") as reader:
        decoded = sum(1 for _ in reader)
    assert decoded == 12
    assert report_main([str(clip_path("suzie_qcif_120f")), str(stream), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == report["frames_compared"] == len(report["per_frame"]) == decoded
    frame_packets = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"]
    assert report["bytes"]["total"] == frame_packets[12]["offset"]
    assert all(row["bits"] > 0 for row in report["per_frame"])


def test_a_zero_quantiser_step_is_refused_naming_the_file(tmp_path, capsys):
    from codec.cli import decode_main, inspect_main

    data, _ = model_stream("suzie_qcif_120f", [np.zeros(5)])
    reader = FcbReader(io.BytesIO(data))
    header = dataclasses.replace(reader.header, translation_step_mpx=0)
    stream = tmp_path / "zero_step.fcb"
    stream.write_bytes(SIGNATURE + build_packet(PacketType.HEADER, header.to_payload()) + data[reader.header_bytes:])
    for main, args in ((decode_main, ["-o", str(tmp_path / "out.y4m")]), (inspect_main, [])):
        assert main([str(stream), *args]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines[-1].endswith("zero_step.fcb: MODEL stream with a zero quantiser step")
        assert len(lines) == 1 and "Traceback" not in lines[0]
    assert not (tmp_path / "out.y4m").exists()
