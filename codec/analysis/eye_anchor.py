"""The eye centres by dlib's 5-point model re-run on the tracked face: an anchor against drift.

The tracker follows the eyes with optical flow and pulls them towards the centre of the eye's
dark region (:func:`codec.analysis.face_init.eye_centres`); both are local, and a dark brow,
the lashes or a glasses frame can hold them.  The 5-point shape predictor that placed the
keyframe (:mod:`codec.analysis.face_detector`) reads the whole face: re-run every frame on a box
placed from the tracked eyes, it gives the eye centres (midpoints of its eye corners) with an
error that does not grow along the clip.  The tracker averages them in
(:mod:`codec.analysis.feature_points`).

The predictor is given what it was trained on: the box of dlib's face detector and an upright
face.  So the box is placed relative to the eyes as the detector places it (:data:`BOX_SIDE`,
:data:`BOX_DROP`), and the predictor runs on the face turned upright and scaled to 64 px
between the eyes (the canonical image of :class:`codec.analysis.face_init.Canonical`), which
makes it independent of the face's roll and size.

Points are float64 (M, 2) arrays of (x, y) frame pixels, pixel centres at integer coordinates,
eyes in the codec's order (the subject's right eye first).  One call costs about a millisecond.
"""

from __future__ import annotations

import numpy as np

from codec.analysis.face_detector import landmarks_in_box
from codec.analysis.face_init import CANON_IOD, Canonical

__all__ = ["BOX_DROP", "BOX_SIDE", "predicted_eyes"]

#: The detector's box relative to the eyes, in the eyes' inter-ocular distance (iod): a square
#: this wide ... (the mean of the per-clip means on every 10th frame of the shared clips and bowing)
BOX_SIDE = 2.6
#: ... centred this far below the eyes' midpoint (measured the same way), on the face's midline.
BOX_DROP = 0.58
#: The upright picture reaches this far beyond the box, iod, so that what the predictor reads
#: just outside its box is the picture and not a replicated border (set by hand: 8 pixels of
#: the 64 px canonical iod).
BOX_MARGIN = 0.125


def predicted_eyes(y: np.ndarray, eyes: np.ndarray) -> np.ndarray:
    """The 5-point model's eye centres (2, 2), frame pixels, for the face whose eyes lie near
    ``eyes`` (2, 2) in the luma plane ``y``."""
    half, drop, margin = (CANON_IOD * v for v in (BOX_SIDE / 2, BOX_DROP, BOX_MARGIN))
    upright = Canonical.from_eyes(y, eyes, (-half - margin, half + margin,
                                            drop - half - margin, drop + half + margin))
    picture = np.clip(np.rint(upright.image), 0, 255).astype(np.uint8)
    ox, oy = upright.origin
    box = (round(-half - ox), round(drop - half - oy), round(half - ox), round(drop + half - oy))
    found = landmarks_in_box(picture, box)
    return upright.to_frame(found.eyes + (ox, oy))
