"""The encoder loop's state machine (:class:`codec.encoding.loop.EncodeLoop`) on a scripted
tracker and a coder that records what it is asked to send: after a re-fit whose keyframe is not
yet paid for (``affords_keyframe`` False), a face the tracker loses is held at its last pose
without another re-fit while its render still matches the frame (the base pictures show the scene
as it is), and coded as the scene the frame after its render jumps, not when the loan is repaid
(its last pose would be animated over whatever came after it)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import codec.encoding.loop as loop
from codec.encoding.refit import JUMP, WINDOW
from codec.encoding.scene_policy import ScenePolicy
from codec.errors import AnalysisError

FPS = 15.0
REFIT = 10  # the tracker loses the face here once, and the re-fit finds it


class ScriptedTracker:
    """Lost on frame REFIT until re-fitted, and on every frame in ``lost``; the face is found on
    the first frame and by the first restart only."""

    def __init__(self, lost: range):
        self.lost, self.restarts, self.refound = lost, [], False

    def start(self, frame):
        return "fit"

    def restart(self, frame):
        self.restarts.append(frame.number)
        if self.refound:
            raise AnalysisError("no face")
        self.refound = True
        return "fit"

    def track(self, frame):
        lost = frame.number in self.lost or (frame.number == REFIT and not self.refound)
        return SimpleNamespace(lost=lost, pose=np.zeros(5), contours=None)

    def drift(self) -> float:
        return 0.0

    def detector_disagrees(self, frame) -> bool:
        return False


class RecordingCoder:
    """Records (frame, what) for each packet asked for; never affords a second keyframe.  The
    synthesis error of each frame coded as the face is 1, or 2 JUMP from frame ``jump`` on."""

    model = None
    refreshes_scene = False

    def __init__(self, jump: int | None):
        self.sent, self.jump, self.errors = [], jump, []

    def keyframe(self, number, frame, fit):
        self.sent.append((number, "face keyframe"))
        return fit

    def scene_keyframe(self, number, frame):
        self.sent.append((number, "scene keyframe"))

    def scene_frame(self, number, frame):
        self.sent.append((number, "scene"))

    def frame(self, number, pose, coeffs, source=None, held=False):
        self.sent.append((number, "held" if held else "face"))
        self.errors.append(2 * JUMP if self.jump is not None and number >= self.jump else 1.0)

    def take_face_errors(self):
        errors, self.errors = self.errors, []
        return errors

    def affords_keyframe(self, number) -> bool:
        return False

    def wants_keyframe(self, number) -> bool:
        return False

    def finish(self):
        pass


def run_loop(monkeypatch, lost: range, frames: int, jump: int | None = None):
    monkeypatch.setattr(loop, "contour_only_fit", lambda model, fit: fit)
    monkeypatch.setattr(loop, "contour_coefficients", lambda *args: np.zeros(0))
    tracker, coder = ScriptedTracker(lost), RecordingCoder(jump)
    encode_loop = loop.EncodeLoop(coder, tracker, FPS)
    encode_loop.run((SimpleNamespace(number=n) for n in range(frames)), SimpleNamespace(update=lambda: None))
    first = {}
    for number, what in coder.sent:  # a keyframe's frame is also coded: keep what came first
        first.setdefault(number, what)
    return tracker, first


@pytest.mark.parametrize("frames", [lambda lost: lost - 1, lambda lost: 40])
def test_a_lost_face_whose_render_matches_is_held_while_the_refit_is_unpaid(monkeypatch, frames):
    """For a moment (fewer frames than LOST_SECONDS) or for good: no re-fit, no scene."""
    lost_for = frames(ScenePolicy(FPS).lost_frames)
    tracker, sent = run_loop(monkeypatch, range(30, 30 + lost_for), 80)
    assert tracker.restarts == [REFIT]
    assert sent[0] == sent[REFIT] == "face keyframe"
    assert {sent[n] for n in range(30, 30 + lost_for)} == {"held"}
    assert {sent[n] for n in range(30 + lost_for, 80)} == {"face"}


def test_a_face_that_has_gone_is_coded_as_the_scene_though_the_refit_is_unpaid(monkeypatch):
    """Lost from frame ``gone``, whose render jumps (the watch needs WINDOW frames to judge)."""
    gone = REFIT + WINDOW + 1
    tracker, sent = run_loop(monkeypatch, range(gone, 60), 60, jump=gone)
    switch = gone + 1  # the first frame after a render that missed the face
    assert [n for n in tracker.restarts if n <= switch] == [REFIT]  # no re-fit while the loan lasts
    assert sent[gone] == "held"
    assert sent[switch] == "scene keyframe"
    assert {sent[n] for n in range(switch + 1, 60)} == {"scene"}
