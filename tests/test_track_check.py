"""Failure detection: the detector's second opinion on the track (with hysteresis), the trace's
record of what was tracked, the encoder's ``face`` choice, and a face that walks in (bowing)."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
from conftest import shared_variant

from codec.analysis.face_init import initial_points
from codec.analysis.face_tracker import FaceTracker
from codec.analysis.track_check import CHECK_PERIOD, CONFIRMATIONS, MAX_DISAGREEMENT, TrackCheck
from codec.bench.variants import side_by_side
from codec.encoder import encode
from codec.errors import AnalysisError
from codec.frame import Frame, StreamInfo


def akiyo(count=1):
    return shared_variant("akiyo_cif_60f", None, count)


def test_a_track_off_the_face_is_judged_wrong_after_confirmation():
    frames, _ = akiyo()
    y = frames[0].y
    points = initial_points(y).points5
    iod = np.linalg.norm(points[1] - points[0])
    off = points + [0.0, 2 * MAX_DISAGREEMENT * iod]       # slid down the face, onto the chin
    check = TrackCheck()
    verdicts = [check.observe(y, off) for _ in range(CHECK_PERIOD + CONFIRMATIONS - 1)]
    assert all(v is None for v in verdicts[:-1]) and verdicts[-1] is not None
    assert "detector" in verdicts[-1]


def test_one_bad_check_is_not_a_loss():
    frames, _ = akiyo()
    y = frames[0].y
    points = initial_points(y).points5
    off = points + [0.0, 2 * MAX_DISAGREEMENT * np.linalg.norm(points[1] - points[0])]
    check = TrackCheck()
    for _ in range(CHECK_PERIOD - 1):
        assert check.observe(y, off) is None                  # not checked between periods
    assert check.observe(y, off) is None and check.strikes == 1
    assert check.observe(y, points) is None and check.strikes == 0   # cleared by a good check


def test_trace_says_what_was_tracked(tmp_path):
    """Five frames of suzie, then grey: the grey frames have no face, so no points or box."""
    frames, _ = shared_variant("suzie_qcif_120f", None, 5)
    grey = Frame(np.full_like(frames[0].y, 128), frames[0].u.copy(), frames[0].v.copy())
    clip = frames + [grey] * 3
    info = StreamInfo(176, 144, Fraction(30))
    trace = tmp_path / "t.jsonl"
    encode(clip, tmp_path / "s.fcb", info=info, trace=trace)
    rows = [json.loads(line) for line in trace.read_text().splitlines()]
    assert [r["mode"] for r in rows] == ["face"] * 8
    for r in rows[:5]:
        x0, y0, x1, y1 = r["face_box"]
        pts = np.array(r["points5"])
        assert 0 <= x0 < pts[:, 0].min() and pts[:, 0].max() < x1 <= 176
        assert 0 <= y0 < pts[:, 1].min() and pts[:, 1].max() < y1 <= 144
    assert all(r["points5"] is None and r["face_box"] is None for r in rows[5:])


def test_encoder_codes_the_face_asked_for(tmp_path):
    """Suzie (the larger face) and akiyo at half size side by side; ``face=1`` codes akiyo."""
    suzie, ref_s = shared_variant("suzie_qcif_120f", None, 3)
    small, ref_a = shared_variant("akiyo_cif_60f", "half", 3)
    clip = side_by_side(suzie, small)
    info = StreamInfo(352, 144, Fraction(30))
    for face, ref in ((0, ref_s), (1, ref_a + [176, 0])):
        trace = tmp_path / f"{face}.jsonl"
        encode(clip, tmp_path / f"{face}.fcb", info=info, trace=trace, face=face)
        row = json.loads(trace.read_text().splitlines()[0])
        assert row["face"] == face
        pts = np.array(row["points5"])
        iod = np.linalg.norm(ref[0, 0] - ref[0, 1])
        assert np.linalg.norm(pts - ref[0], axis=1).mean() / iod < 0.10


def test_a_face_that_walks_in_is_tracked_once_found():
    """Bowing's first appearance (frames 50-134): as the encoder, start on the first frame with
    a face and restart when lost.  Measured: coverage 0.99, mean NME 0.10 over the whole clip."""
    frames, ref = shared_variant("bowing_cif_300f", None, 135)
    tracker, started, covered, errs = FaceTracker(), False, 0, []
    face_frames = [i for i in range(50, 135) if np.isfinite(ref[i]).all()]
    for i in range(50, 135):
        a = None
        try:
            if not started:
                tracker.start(frames[i])
                started = True
            a = tracker.track(frames[i])
            if a.lost:
                tracker.restart(frames[i])
                a = tracker.track(frames[i])
        except AnalysisError:
            pass
        if a is not None and not a.lost and i in face_frames:
            covered += 1
            errs.append(np.linalg.norm(a.points5 - ref[i], axis=1).mean() / np.linalg.norm(ref[i, 0] - ref[i, 1]))
    assert covered >= 0.9 * len(face_frames)
    assert np.mean(errs) < 0.15


def test_the_encoder_asks_the_detector_before_a_refit():
    """On the face it tracks the detector agrees; on a picture without the face it does not."""
    frames, _ = akiyo()
    tracker = FaceTracker()
    tracker.start(frames[0])
    tracker.track(frames[0])
    assert not tracker.detector_disagrees(frames[0])
    grey = Frame(np.full_like(frames[0].y, 128), frames[0].u, frames[0].v)
    assert tracker.detector_disagrees(grey)


def test_cli_face_beyond_the_faces_found_codes_the_scene(tmp_path):
    """``fc-encode --face 1`` on a clip with one face: no second face is ever found, so every
    frame is coded as the scene (nothing is refused, nobody is lost from the picture)."""
    import json

    from conftest import clip_path

    from codec.cli import encode_main

    out, trace = tmp_path / "o.fcb", tmp_path / "t.jsonl"
    argv = [str(clip_path("suzie_qcif_120f")), str(out), "--face", "1", "--quiet", "--trace", str(trace)]
    assert encode_main(argv) == 0
    rows = [json.loads(line) for line in trace.read_text().splitlines()]
    assert len(rows) == 120 and {r["mode"] for r in rows} == {"scene"}
    assert all(r["points5"] is None for r in rows)


def test_a_restart_among_two_people_keeps_to_the_one_followed():
    """suzie beside her mirror image: two faces of one size, whose order by size flips from
    frame to frame (frame 42).  Restarted every other frame, the tracker stays on the person it
    started on (ranked by size, 23 of 52 restarts measured on the other one)."""
    left, _ = shared_variant("suzie_qcif_120f", None, 60)
    right, _ = shared_variant("suzie_qcif_120f", "mirror", 60)
    clip = side_by_side(left, right)
    tracker = FaceTracker()
    tracker.start(clip[0])
    side = tracker.track(clip[0]).points5[:2].mean(0)[0] > 176
    restarted = 0
    for frame in clip[1::2]:
        try:
            tracker.restart(frame)
        except AnalysisError:  # a doubtful fit: the encoder tries the next frame
            continue
        restarted += 1
        assert (tracker.track(frame).points5[:2].mean(0)[0] > 176) == side
    assert restarted >= 20
