"""The encoder's answers to a face it can no longer animate well: one that drifts far from its
keyframe place (re-fit), and one that bows out of view (the scene, at once), on bowing_cif_300f
and on a shifted akiyo; and the hysteresis that keeps a lighting change from re-keying."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest
from conftest import clip_path, landmarks, shared_variant

from codec.analysis.face_tracker import FaceTracker
from codec.bench.variants import VARIANTS
from codec.encoder import encode
from codec.encoding.refit import MAX_DRIFT, WINDOW
from codec.encoding.scene_policy import ScenePolicy
from codec.files.y4m import Y4MReader
from codec.frame import StreamInfo


def test_drift_is_the_faces_move_from_its_keyframe_place_in_iod():
    frames, _ = shared_variant("akiyo_cif_60f", None, 1)
    frame = frames[0]
    tracker = FaceTracker()
    tracker.start(frame)
    points = tracker.track(frame).points5
    assert tracker.drift() == 0.0
    iod = np.linalg.norm(points[1] - points[0])
    shift = 8                               # px to the right: the whole picture moves
    moved = type(frame)(*(np.roll(p, s, axis=1) for p, s in ((frame.y, shift), (frame.u, shift // 2),
                                                             (frame.v, shift // 2))))
    analysis = tracker.track(moved)
    assert not analysis.lost
    assert abs(tracker.drift() - shift / iod) < 0.1


@pytest.mark.slow
def test_a_man_who_walks_in_and_bows_is_refitted_once_then_coded_as_the_scene_at_once(tmp_path):
    """Bowing's first appearance (reference face on frames 56-130): the face keyframe taken as he
    walks in is re-fitted once he has drifted across the room (at most 2 face keyframes, a
    watch window apart), and when he bows (the tracker loses his face, the detector finds none,
    the render is off) the scene is coded from that frame on, not LOST_SECONDS later: the upright
    face is no longer animated over the bowed head."""
    with Y4MReader(clip_path("bowing_cif_300f")) as reader:
        info, frames = reader.info, [f for _, f in zip(range(150), reader)]
    ref = landmarks("bowing_cif_300f")["keypoints5"][:150]
    trace = tmp_path / "bowing.jsonl"
    encode(frames, tmp_path / "bowing.fcb", info=info, trace=trace)
    rows = [json.loads(line) for line in trace.read_text().splitlines()]
    faces = [r["frame"] for r in rows if r["keyframe"] and r["mode"] == "face"]
    assert 1 <= len(faces) <= 2, faces
    assert len(faces) == 1 or faces[1] - faces[0] > WINDOW
    last_face = max(i for i in range(150) if np.isfinite(ref[i]).all())
    first_lost = next(r["frame"] for r in rows if r["frame"] > faces[-1] and r["lost"])
    scene = next(r["frame"] for r in rows if r["frame"] > faces[-1] and r["mode"] == "scene")
    assert rows[scene]["keyframe"]
    assert scene < first_lost + ScenePolicy(float(info.fps)).lost_frames - 1, (first_lost, scene)
    assert scene <= last_face + 3
    face_frames = [i for i in range(150) if np.isfinite(ref[i]).all()]
    coded = sum(rows[i]["points5"] is not None for i in face_frames)
    assert coded >= 0.9 * len(face_frames)


@pytest.mark.slow
def test_in_model_mode_a_man_who_drifts_slowly_is_refitted_without_a_jump(tmp_path):
    """Model mode has no base pictures to bring what a moving person uncovers: bowing's man, who
    keeps moving after his keyframe (no jump of the synthesis error), is re-fitted once he has
    drifted MAX_DRIFT from his keyframe place, as soon as the scene policy's refresh time after
    the keyframe allows; so a frame is animated from farther only within that time (the head
    rings would shear his body), with at most 2 face keyframes in his first appearance."""
    with Y4MReader(clip_path("bowing_cif_300f")) as reader:
        info, frames = reader.info, [f for _, f in zip(range(130), reader)]
    trace = tmp_path / "bowing.jsonl"
    encode(frames, tmp_path / "bowing.fcb", info=info, mode="model", trace=trace)
    rows = [json.loads(line) for line in trace.read_text().splitlines()]
    faces = [r["frame"] for r in rows if r["keyframe"] and r["mode"] == "face"]
    assert 1 <= len(faces) <= 2, faces
    refresh = ScenePolicy(float(info.fps)).refresh_frames
    far, key, key_frame, last, steps = [], None, None, None, []
    for r in rows:
        if r["mode"] != "face" or r["points5"] is None:
            last = None
            continue
        eyes = np.array(r["points5"][:2])
        if r["keyframe"]:
            key, key_frame = eyes, r["frame"]
        iod = np.linalg.norm(key[1] - key[0])
        if last is not None:
            steps.append(np.linalg.norm(eyes.mean(0) - last.mean(0)) / iod)
        last = eyes
        far.append((np.linalg.norm(eyes.mean(0) - key.mean(0)) / iod, r["frame"] - key_frame))
    assert len(far) > 50 and max(d for d, _ in far) > MAX_DRIFT     # he does drift that far
    # the re-fit comes on the frame after the one that passes the threshold, once the refresh
    # time is over: one frame's move past it is the most the drift may exceed it by after that
    late = [d for d, since in far if since > refresh]
    assert late and max(late) <= MAX_DRIFT + max(steps), (max(late), max(steps))


@pytest.mark.slow
def test_a_lighting_change_keys_at_most_once_and_never_codes_the_scene(tmp_path):
    """akiyo lit up or dimmed from frame 30 on (the bright and dark variants' gains): the face is
    still there, so the encoder keeps the face model (measured: no new keyframe when lit up, one
    when dimmed) and never falls back to the scene."""
    frames, _ = shared_variant("akiyo_cif_60f", None)
    h, w = frames[0].y.shape
    for change in ("bright", "dark"):
        relit = frames[:30] + [VARIANTS[change].frame(f, w, h) for f in frames[30:]]
        trace = tmp_path / f"{change}.jsonl"
        encode(relit, tmp_path / f"{change}.fcb", info=StreamInfo(w, h, Fraction(30)), trace=trace)
        rows = [json.loads(line) for line in trace.read_text().splitlines()]
        assert all(r["mode"] == "face" for r in rows), change
        assert sum(r["keyframe"] for r in rows) <= 2, change
