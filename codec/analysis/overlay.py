"""Draw what the tracker measured onto the input frame (thesis Figs 2.18-2.19).

:func:`draw_overlay` returns a new :class:`~codec.files.y4m.Frame`: the posed wireframe (thin, grey),
the snakes of the eyes and lips (white), and the five feature points (black-ringed white
crosses), drawn in luma; chroma is tinted so the snakes read as green and the feature points as
red in a colour player.  A lost frame is drawn with the snakes dashed.  Points are (x, y) frame
pixels; drawing is anti-aliased at 1/16 pixel (cv2 ``shift=4``) so sub-pixel positions show.
"""

from __future__ import annotations

import cv2
import numpy as np

from codec.face.fit import KeyframeFit, keyframe_mesh, pose_points
from codec.face.model import FaceModel
from codec.frame import Frame

__all__ = ["draw_overlay"]

_SHIFT = 4
_ONE = 1 << _SHIFT


def _fixed(pts: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(pts, np.float64) * _ONE).astype(np.int32)


def _poly(img, pts, value, closed=True, thickness=1, dashed=False):
    q = _fixed(pts)
    if not dashed:
        cv2.polylines(img, [q.reshape(-1, 1, 2)], closed, value, thickness, cv2.LINE_AA, _SHIFT)
        return
    n = len(q)
    for i in range(0, n if closed else n - 1, 2):
        cv2.line(img, tuple(q[i]), tuple(q[(i + 1) % n]), value, thickness, cv2.LINE_AA, _SHIFT)


def draw_overlay(frame: Frame, analysis, model: FaceModel, fit: KeyframeFit) -> Frame:
    """The frame with the posed wireframe, snakes and feature points drawn on it."""
    y, u, v = frame.y.copy(), frame.u.copy(), frame.v.copy()
    pts = pose_points(keyframe_mesh(model, fit), analysis.pose, fit.origin)
    if np.all(np.isfinite(pts)):
        q = _fixed(pts)
        for a, b in model.edges:
            cv2.line(y, tuple(q[a]), tuple(q[b]), 150, 1, cv2.LINE_AA, _SHIFT)
    half = lambda p: np.asarray(p, np.float64) / 2.0  # noqa: E731  chroma plane coordinates
    for g, c in analysis.contours.items():
        if np.all(np.isfinite(c)):
            _poly(y, c, 255, dashed=analysis.lost)
            _poly(u, half(c), 64, dashed=analysis.lost)        # green: low U and V
            _poly(v, half(c), 64, dashed=analysis.lost)
    r = 2.0
    for p in np.asarray(analysis.points5, np.float64):
        if not np.all(np.isfinite(p)):
            continue
        for d in ((r, 0), (0, r)):
            a, b = _fixed(p - d), _fixed(p + d)
            cv2.line(y, tuple(a), tuple(b), 0, 3, cv2.LINE_AA, _SHIFT)
            cv2.line(y, tuple(a), tuple(b), 255, 1, cv2.LINE_AA, _SHIFT)
        cv2.circle(v, tuple(_fixed(half(p))), 1 * _ONE, 240, -1, cv2.LINE_AA, _SHIFT)   # red: high V
    return Frame(y, u, v)
