"""The encoder's pose search by synthesis (codec.encoding.pose_search).

The search must find a pose the decoder's own renderer produced, from a wrong start; keep a
still face still; and raise the face-region PSNR of a real clip over coding the tracked pose as
measured.
"""

from __future__ import annotations

import json
import warnings
from fractions import Fraction

import numpy as np
import pytest
from conftest import clip_path, shared_file
from test_model_stream import reference_fit
from test_synth_pose import TRAJECTORIES

from codec.bench.face_box import face_box_from_landmarks
from codec.decoder import Decoder
from codec.encoder import encode
from codec.encoding.config import quantiser_for_quality
from codec.encoding.pose_search import DEFAULT_ROUNDS, PoseRefiner, reduce, to_reduced
from codec.face.model import default_model
from codec.files.y4m import Y4MReader
from codec.frame import Frame, StreamInfo
from codec.metrics import psnr
from codec.report import synth
from codec.synthesis.animator import FaceAnimator

MODEL = default_model()
#: The parameter quality these tests code at: steps of 12 mrad, 0.75 px, 1.5 px, fine enough that
#: the search's gain over the tracked pose is larger than one quantiser step.
SEARCH_QUALITY = 50
STEPS = quantiser_for_quality(SEARCH_QUALITY).pose_steps


def suzie_animator() -> tuple[FaceAnimator, Frame]:
    reader, fit = reference_fit("suzie_qcif_120f")
    first = reader.read_frame()
    return FaceAnimator(first, MODEL, fit), first


def test_reduced_coordinates_keep_pixel_centres():
    assert np.allclose(to_reduced(np.array([[0.5, 1.5], [3.5, 7.5]]), 2), [[0.0, 0.5], [1.5, 3.5]])
    plane = np.arange(16, dtype=np.uint8).reshape(4, 4)
    assert reduce(plane, 1) is plane and reduce(plane, 2).shape == (2, 2)


def test_search_recovers_a_pose_the_renderer_drew():
    animator, _ = suzie_animator()
    skin = animator.targets(np.zeros((4, 4)))
    truth = np.array([2, -1, 1, 3, -2])  # levels: 24, -12, 12 mrad and 2.25, -1.5 px
    frame = Frame(*animator.renderer.render(animator.place(skin, truth * STEPS)))
    refiner = PoseRefiner(animator, STEPS, rounds=6)
    start = truth + np.array([0, 0, -1, -2, 1])
    found, _ = refiner.choose(frame, skin, start, np.zeros(5, np.int64))
    # Translations exactly; a 12 mrad tilt moves this 30-px face by a fifth of a search pixel,
    # so rotations may end a step away.
    assert np.array_equal(found[3:], truth[3:]) and np.abs(found[:3] - truth[:3]).max() <= 1
    drawn = [Frame(*animator.renderer.render(animator.place(skin, lv * STEPS))) for lv in (found, start)]
    assert psnr(drawn[0].y, frame.y) > psnr(drawn[1].y, frame.y) + 3


def test_measuring_a_pose_gives_the_error_the_search_reports():
    """The error of an interpolated frame (spec §5.1) is measured as the search measures its
    choice: the same pose gives the same error, and a pose half way to the drawn one lies
    between the errors of its ends."""
    animator, _ = suzie_animator()
    skin = animator.targets(np.zeros((4, 4)))
    truth = np.array([0, 0, 0, 4, 0])  # 3 px to the right
    frame = Frame(*animator.renderer.render(animator.place(skin, truth * STEPS)))
    refiner = PoseRefiner(animator, STEPS, rounds=0)
    chosen, searched = refiner.choose(frame, skin, truth, truth)  # from the truth with no move: its own error
    assert np.array_equal(chosen, truth) and refiner.measure(frame, skin, chosen) == pytest.approx(searched, abs=1e-3)
    errors = [refiner.measure(frame, skin, levels) for levels in (truth, truth / 2, np.zeros(5))]
    assert errors[0] < errors[1] < errors[2]


def test_search_keeps_a_still_face_still():
    animator, first = suzie_animator()
    skin = animator.targets(np.zeros((4, 4)))
    refiner = PoseRefiner(animator, STEPS)
    zero = np.zeros(5, np.int64)
    assert np.array_equal(refiner.choose(first, skin, zero, zero)[0], zero)


def test_a_face_outside_the_picture_keeps_the_tracked_pose():
    animator, first = suzie_animator()
    skin = animator.targets(np.zeros((4, 4)))
    away = np.array([0, 0, 0, 400, 0])  # 300 px to the right of a 176-px frame
    levels, error = PoseRefiner(animator, STEPS).choose(first, skin, away, np.zeros(5, np.int64))
    assert np.array_equal(levels, away) and error is None


def test_search_rounds_must_not_be_negative():
    animator, _ = suzie_animator()
    with pytest.raises(ValueError):
        PoseRefiner(animator, STEPS, rounds=-1)


def test_search_raises_face_psnr_on_a_real_clip(tmp_path):
    """Suzie, 40 frames: the searched stream's face region is closer to the source than the
    stream that codes the tracked pose as measured, at about the same parameter rate."""
    clip = "suzie_qcif_120f"
    reader = Y4MReader(clip_path(clip))
    frames = [f for _, f in zip(range(40), reader)]
    box = face_box_from_landmarks(shared_file(f"{clip}.landmarks.npz"), 176, 144, 40)
    x0, y0, x1, y1 = box
    results = {}
    for rounds in (None, DEFAULT_ROUNDS):
        out = tmp_path / f"{rounds}.fcb"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            summary = encode(frames, out, info=reader.info, mode="model", search_rounds=rounds)
            decoded = list(Decoder(out))
        face = np.mean([psnr(d.y[y0:y1, x0:x1], s.y[y0:y1, x0:x1]) for d, s in zip(decoded, frames)])
        results[rounds] = (face, summary.total_bytes)
    assert results[DEFAULT_ROUNDS][0] >= results[None][0] + 0.2
    assert results[DEFAULT_ROUNDS][1] <= results[None][1] * 1.1


def test_search_brings_the_coded_pose_closer_to_the_truth_on_a_synthetic_clip(tmp_path):
    """fc-synth renders a known head motion; the search, which sees only pixels, codes a pose
    nearer the truth than the tracked pose it starts from (on every rotation axis taken
    together, and never worse by more than a quantiser step on one)."""
    clip, trajectory = TRAJECTORIES["foreman"]
    texture = synth.load_texture(clip_path(clip), 0)
    _, poses, coeffs = synth.parse_trajectory(trajectory)
    frames = [f for f, _ in synth.synthesise(texture, synth.fit_texture(texture), poses, coeffs)]
    info = StreamInfo(frames[0].y.shape[1], frames[0].y.shape[0], Fraction(25))
    errors = {}
    for rounds in (None, DEFAULT_ROUNDS):
        trace = tmp_path / f"{rounds}.jsonl"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            encode(frames, tmp_path / "s.fcb", info=info, mode="model", trace=trace, search_rounds=rounds,
                   quality=SEARCH_QUALITY)
        coded = np.array([json.loads(line)["pose_coded"] for line in trace.read_text().splitlines()])
        errors[rounds] = np.abs(coded - poses).mean(axis=0)[:3]
    assert errors[DEFAULT_ROUNDS].sum() < errors[None].sum()
    assert np.all(errors[DEFAULT_ROUNDS] <= errors[None] + STEPS[:3])
