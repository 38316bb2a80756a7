"""The encoder's loop: every frame coded as the face, or, while there is none, as the scene.

A state machine of two states.  **Face**: the tracker measures the frame (the five feature
points, the pose of eq. 3.5, the contours) and the coder codes its parameters; a lost track, a
jump of the synthesis error or a drift (:mod:`codec.encoding.refit`) asks for a re-fit, and a
re-fit that finds the face again sends a new face keyframe.  After a re-fit, the next re-fit
waits while the picture strategy cannot pay for another keyframe
(:meth:`codec.encoding.appearance.AppearanceLayer.affords_key`: the last keyframe's loan still
being repaid), so a face the tracker loses again and again does not re-key every few frames.
Meanwhile a lost frame is coded with the last frame's levels (``held``), so the mesh stays where
it was and the base pictures show the scene as it is; but once the synthesis error jumps (the
render missed the face: it has gone) the scene is coded at once, or the last pose would be
animated over whatever came after it.

**Scene**: no face to animate (from the first frame on, or once a lost face is not found again);
the coder sends scene keyframes (an empty fit, spec §4.3) and FRAME packets without parameters,
and the loop looks for a face now and then (:mod:`codec.encoding.scene_policy`).  Freeze mode is
the scene state alone: no tracker, and a coder that never refreshes its scene.

:meth:`EncodeLoop.run` takes each frame in one place; :meth:`EncodeLoop.code` decides what
becomes of it.
"""

from __future__ import annotations

import warnings
from typing import Iterable

import numpy as np

from codec.analysis.overlay import draw_overlay
from codec.encoding.refit import MAX_DRIFT, SynthesisErrorWatch
from codec.encoding.scene_policy import ScenePolicy
from codec.encoding.trace import TraceWriter
from codec.errors import AnalysisError, CodecWarning, DoubtfulFitError, FewerFacesError
from codec.face.fit import TRACKED_GROUPS, KeyframeFit, contour_coefficients
from codec.face.model import FaceModel
from codec.files.y4m import Y4MWriter
from codec.frame import Frame

__all__ = ["EncodeLoop", "contour_only_fit", "find_face"]


def contour_only_fit(model: FaceModel, fit: KeyframeFit) -> KeyframeFit:
    """The fit with per-vertex offsets kept only on the tracked contour groups.

    The contour coefficients are measured against those vertices, so they must sit on the face;
    elsewhere the model's own shape serves, and the dropped offsets save 100-190 bytes a keyframe.
    """
    keep = np.zeros(len(fit.offsets), bool)
    for group in TRACKED_GROUPS:
        keep[model.groups[group]] = True
    return KeyframeFit(fit.scale, fit.roll, fit.origin, np.where(keep[:, None], fit.offsets, 0.0))


def find_face(tracker, frame: Frame, first: bool) -> tuple[KeyframeFit | None, bool]:
    """The face initialisation, the one place the encoder calls it: the fit to ``frame``
    (``tracker.start`` on the first frame, which honours ``--init``; ``restart`` later), or
    None when no face is found; and whether a face was found but its fit refused as doubtful
    (:class:`~codec.errors.DoubtfulFitError`: the next frame may give a better one)."""
    try:
        return (tracker.start(frame) if first else tracker.restart(frame)), False
    except DoubtfulFitError:
        return None, True
    except FewerFacesError as exc:  # the face asked for may come later: the scene is coded meanwhile
        warnings.warn(f"{exc}: coding the scene until it appears", CodecWarning, stacklevel=2)
        return None, False
    except AnalysisError:
        return None, False


class EncodeLoop:
    """Codes a clip frame by frame with ``coder`` (a :class:`codec.encoding.model_stream.ModelStreamEncoder`,
    or a :class:`codec.encoding.freeze_stream.FreezeStreamEncoder` with no ``tracker``).

    ``trace`` and ``overlay`` receive what ``fc-encode --trace`` and ``--overlay`` write.
    ``keyframes`` counts the keyframes sent, face and scene.
    """

    def __init__(self, coder, tracker, fps: float, trace: TraceWriter | None = None,
                 overlay: Y4MWriter | None = None):
        self.coder, self.tracker, self.trace, self.overlay = coder, tracker, trace, overlay
        self.policy, self.watch = ScenePolicy(fps), SynthesisErrorWatch()
        self.keyframes = 0
        self.fit: KeyframeFit | None = None  # the face keyframe's fit in the face state; None: the scene
        self.refitted = False  # the last keyframe was a re-fit (face state to face state)
        self.doubtful = False  # the last face found was refused as doubtful: look again next frame
        self.lost_for = 0  # frames the tracker has been lost for
        self.refit_due = False  # the last frame's synthesis error or drift asks for a re-fit
        # model mode re-fits a drifted face without a jump (codec.encoding.refit), not before this
        # frame: the scene policy's refresh time after a face keyframe, its face-check interval
        # after a re-fit that found no face
        self.drift_retry = 0

    def run(self, frames: Iterable[Frame], progress) -> int:
        """Code every frame, then the held ones; returns the number of keyframes sent."""
        for number, frame in enumerate(frames):
            self.code(number, frame)
            progress.update()
        self.coder.finish()
        return self.keyframes

    def _find(self, frame: Frame, first: bool = False) -> KeyframeFit | None:
        if self.tracker is None:
            return None
        found, self.doubtful = find_face(self.tracker, frame, first)
        return found

    def _face_keyframe(self, number: int, frame: Frame, found: KeyframeFit, refit: bool = False) -> None:
        self.fit = self.coder.keyframe(number, frame, contour_only_fit(self.coder.model, found))
        self.keyframes, self.refitted = self.keyframes + 1, refit
        self.drift_retry = number + self.policy.refresh_frames
        self.watch.reset()

    def _scene_frame(self, number: int, frame: Frame, keyframe: bool) -> None:
        if keyframe:
            self.policy.keyframe(number, self.coder.scene_keyframe(number, frame))
            self.keyframes, self.refitted = self.keyframes + 1, False
        self.coder.scene_frame(number, frame)
        if self.trace is not None:
            self.trace.scene(number, keyframe)
        if self.overlay is not None:
            self.overlay.write(frame)

    def code(self, number: int, frame: Frame) -> None:
        """Code frame ``number``: as the face while one is tracked, else as the scene."""
        keyframe = number == 0
        if keyframe:
            found = self._find(frame, first=True)
            if found is not None:
                self._face_keyframe(number, frame, found)
        elif self.fit is None and (self.doubtful or self.policy.face_check_due(number)):
            found = self._find(frame)  # scene coding looks for a face now and then
            if found is not None:
                self._face_keyframe(number, frame, found)
                keyframe = True
        if self.fit is None:
            if not keyframe and self.coder.refreshes_scene and self.policy.stale(number, frame):
                keyframe = True
            self._scene_frame(number, frame, keyframe)
            return
        analysis = self.tracker.track(frame)
        self.lost_for = self.lost_for + 1 if analysis.lost else 0
        if (analysis.lost or self.refit_due) and not keyframe:
            # a re-fit waits for the last one's loan, and so does the switch to the scene of a lost
            # face whose render still matches; one the last render missed goes to the scene at once
            may_refit = not self.refitted or self.coder.affords_keyframe(number)
            found = self._find(frame) if may_refit else None
            if found is not None:
                self._face_keyframe(number, frame, found, refit=True)
                keyframe, self.lost_for = True, 0
                analysis = self.tracker.track(frame)
            elif analysis.lost and ((may_refit and self.lost_for >= self.policy.lost_frames) or self.watch.off):
                # the face is gone, or the last render missed it: code the scene
                self.fit, self.lost_for = None, 0
                self._scene_frame(number, frame, True)
                return
            elif self.refit_due and may_refit:
                self.watch.relearn()  # a failed re-fit waits for another jump
                self.drift_retry = number + self.policy.check_frames
        self._face_frame(number, frame, analysis, keyframe)

    def _face_frame(self, number: int, frame: Frame, analysis, keyframe: bool) -> None:
        """Code a tracked frame's parameters and decide whether the next frame re-fits."""
        coeffs = contour_coefficients(self.coder.model, self.fit, analysis.pose, analysis.contours)
        if self.trace is not None:
            self.trace.face(number, analysis, keyframe, frame.y.shape)
        self.coder.frame(number, analysis.pose, coeffs, frame, held=analysis.lost)
        jumps = [self.watch.observe(error) for error in self.coder.take_face_errors()]  # the frames just given levels
        drifted = self.tracker.drift() > MAX_DRIFT
        if self.coder.refreshes_scene:
            self.refit_due = ((drifted and number >= self.drift_retry)
                              or (any(jumps) and self.tracker.detector_disagrees(frame)))
        else:  # appearance mode: base pictures bring what a drift uncovers
            self.refit_due = ((any(jumps) and (drifted or self.tracker.detector_disagrees(frame)))
                              or self.coder.wants_keyframe(number + 1))
        if self.overlay is not None:
            self.overlay.write(draw_overlay(frame, analysis, self.coder.model, self.fit))
