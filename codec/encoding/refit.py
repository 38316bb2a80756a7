"""When to re-fit: the face region's synthesis error, watched with hysteresis.

The pose search (:mod:`codec.encoding.pose_search`) renders, for every frame, what the decoder
will show and measures it against the source inside the face's box; its ``face_error`` is that
difference's RMS in grey levels.  The error grows slowly as the face turns away from the
keyframe's view; it *jumps* when the track is lost or the model misfits the face.  So the watch
compares each frame's error with the median of the previous :data:`WINDOW` frames' and asks for
a new keyframe (a re-fit) when it is over :data:`JUMP` times that on :data:`HOLD` frames in a
row: a blink or a flash does not re-key, and the window only counts once it is full, so the
error's early growth after a keyframe does not either.  The encoder then asks the face detector
for a second opinion (:meth:`codec.analysis.face_tracker.FaceTracker.detector_disagrees`) and
re-fits only where it puts the face elsewhere: a head turn can raise the error as much as a lost
track does.  A lighting change raises the error once and for good: it re-keys once, and the new
keyframe's window then holds the new level.

A second reason to re-fit is the face's *drift*
(:meth:`codec.analysis.face_tracker.FaceTracker.drift`): a face that has moved far from its
keyframe place uncovers background the keyframe does not hold, and the decoder can only stretch
the rings of background around the head over it.  The detector agrees with such a track, so a
jump re-fits where the face has drifted over :data:`MAX_DRIFT` as well as where the detector
disagrees (appearance mode, where the base pictures bring the uncovered background).  In model
mode a drift over :data:`MAX_DRIFT` re-fits by itself, jump or none (a person who walks slowly
never makes the error jump), with the hysteresis of scene keyframes: not sooner than the scene
policy's refresh time after the face keyframe, and not sooner than its face-check interval
after a re-fit that found no face.

And the watch says whether the render is *off* (:attr:`SynthesisErrorWatch.off`): the last
judged frame's error was a jump.  When the tracker has lost the face and the detector finds
none, an off render is the upright face animated over a person who has bowed or turned away:
the encoder codes the scene at once instead of waiting for the lost face to come back.
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["HOLD", "JUMP", "MAX_DRIFT", "WINDOW", "SynthesisErrorWatch"]

#: Frames of recent synthesis error the baseline is the median of: half a second at 30 fps,
#: long enough that one blink (100-150 ms, 3-5 frames) does not move a median.
WINDOW = 15
#: A jump: the error over this many times its recent median (on the shared clips it rises by at
#: most 1.6x its 15-frame median from frame to frame while the track holds).
JUMP = 2.0
#: ... on this many frames in a row (a blink or a flash is shorter: 100 ms at 30 fps).
HOLD = 3
#: A face drifted from its keyframe place: its eyes' midpoint over this many keyframe
#: inter-ocular distances (iod) away: the shared clips' faces stay within 1.05 iod, and the band
#: the decoder stretches between its head rings (:data:`codec.synthesis.animator.HEAD_RING_MOVING`,
#: ``HEAD_RING_STATIC``) is 2.3 iod wide beside the face, which 1.5 iod squeezes to a third.
MAX_DRIFT = 1.5


class SynthesisErrorWatch:
    """Follows one keyframe's synthesis errors; :meth:`observe` says when to re-fit."""

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        """Start over (a new keyframe)."""
        self.relearn()
        #: Whether the last frame the watch could judge had jumped: the render is off the face.
        self.off = False

    def relearn(self) -> None:
        """Learn the error's level anew, keeping :attr:`off` until a frame is judged (a re-fit
        was due and found no face: the new level is the one to watch, a lighting change's
        level included)."""
        self.recent: deque[float] = deque(maxlen=WINDOW)
        self.over = 0

    def observe(self, face_error: float | None) -> bool:
        """Count one frame's error (None: not measured); True when a re-fit is due."""
        if face_error is None:
            return False
        if len(self.recent) == WINDOW:
            self.off = face_error > JUMP * float(np.median(self.recent))
            if self.off:
                self.over += 1
                return self.over >= HOLD     # the jumped frames stay out of the baseline
        self.over = 0
        self.recent.append(face_error)
        return False
