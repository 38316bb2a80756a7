"""Optical flow for the face tracker: corner features, and points followed without drift.

Pyramidal Lucas-Kanade flow (``cv2.calcOpticalFlowPyrLK``) follows points from the previous
frame, which survives appearance changes but drifts; matching them straight against their
keyframe patches does not drift but fails when the appearance has changed.
:func:`follow_points` does both, each checked forward-backward.  A library helper where snakes
alone are weak: §2.7 notes that a snake loses an eye moving 6-7 px between frames, and Foreman
moves up to 23 px.

Points are (M, 2) float32 arrays of (x, y) frame pixels, as OpenCV takes them; planes are
(H, W) uint8 luma.  Window sizes and tolerances scale with the inter-ocular distance (iod).

References
----------
.. [1] B. D. Lucas and T. Kanade, "An iterative image registration technique with an application
   to stereo vision", Proc. 7th Int. Joint Conf. Artificial Intelligence (IJCAI), 674-679, 1981.
.. [2] J. Shi and C. Tomasi, "Good features to track", Proc. IEEE Conf. Computer Vision and
   Pattern Recognition (CVPR), 593-600, 1994.
.. [3] Z. Kalal, K. Mikolajczyk and J. Matas, "Forward-backward error: automatic detection of
   tracking failures", Proc. 20th Int. Conf. Pattern Recognition (ICPR), 2756-2759, 2010.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["CORNER_BLOCK", "CORNER_QUALITY", "CORNER_SPACING", "FB_TOLERANCE", "FB_TOLERANCE_MIN",
           "MAX_CORNERS", "MIN_WINDOW", "corner_features", "flow_settings", "follow_points",
           "forward_backward_tolerance"]

#: Corner features of the face region (``cv2.goodFeaturesToTrack``): at most this many (tuned on
#: the shared clips with tools/track_accuracy.py) ...
MAX_CORNERS = 80
#: ... of at least this fraction of the strongest corner's quality (OpenCV's tutorial value) ...
CORNER_QUALITY = 0.01
#: ... at least this far apart, iod, and 2 px (set by hand) ...
CORNER_SPACING = 0.08
#: ... with the corner measure summed over this block, pixels (set by hand; OpenCV's default is 3).
CORNER_BLOCK = 5
#: Smallest Lucas-Kanade window, pixels: a floor for faces smaller than the shared clips' (their
#: iod of 27 px and more gives windows of 11 px and more).
MIN_WINDOW = 7
#: A point passes the forward-backward check when it comes back within this distance, iod ...
FB_TOLERANCE = 0.04
#: ... and never less than this, pixels.
FB_TOLERANCE_MIN = 0.5


def corner_features(y: np.ndarray, box: tuple[int, int, int, int], iod: float) -> np.ndarray:
    """Corner features (C, 2) float32 inside the face box (x0, y0, x1, y1); C may be 0."""
    x0, y0, x1, y1 = box
    mask = np.zeros_like(y)
    mask[y0:y1, x0:x1] = 255
    a = cv2.goodFeaturesToTrack(y, maxCorners=MAX_CORNERS, qualityLevel=CORNER_QUALITY,
                                minDistance=max(2.0, CORNER_SPACING * iod), mask=mask, blockSize=CORNER_BLOCK)
    return np.zeros((0, 2), np.float32) if a is None else a.reshape(-1, 2)


def flow_settings(iod: float, window: float, levels: int, iterations: int, epsilon: float) -> dict:
    """``cv2.calcOpticalFlowPyrLK`` keywords: a ``window`` iod wide (odd, at least MIN_WINDOW
    pixels), ``levels`` pyramid levels, stopping after ``iterations`` or a step under ``epsilon``
    pixels, starting from the given guess."""
    side = int(max(MIN_WINDOW, round(window * iod)) | 1)
    return dict(winSize=(side, side), maxLevel=levels,
                criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, epsilon),
                flags=cv2.OPTFLOW_USE_INITIAL_FLOW)


def forward_backward_tolerance(iod: float) -> float:
    """Pixels within which a point followed there and back must return (:data:`FB_TOLERANCE`)."""
    return max(FB_TOLERANCE_MIN, FB_TOLERANCE * iod)


def follow_points(prev_y: np.ndarray, y: np.ndarray, key_y: np.ndarray, prev: np.ndarray, guess: np.ndarray,
                  ref: np.ndarray, flow: dict, tol: float,
                  pred: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Follow points from the previous frame, then pull them onto their keyframe match.

    Parameters
    ----------
    prev_y, y, key_y : (H, W) uint8
        The previous frame, this frame and the keyframe.
    prev : (M, 2) float32
        The points in the previous frame.
    guess : (M, 2) float32
        Where they are expected in this frame (the flow's start).
    ref : (M, 2) float32
        The same points in the keyframe.
    flow : dict
        Lucas-Kanade settings (:func:`flow_settings`); the checks run with fewer levels.
    tol : float
        Forward-backward tolerance, pixels (:func:`forward_backward_tolerance`).
    pred : (M, 2), optional
        A second start for the keyframe match (a prediction that recovers a point that drifted).

    Returns
    -------
    points : (M, 2) float32
        The keyframe match where one passes its forward-backward check against the keyframe
        (the best of the starts), else the frame-to-frame result.
    ok : (M,) bool
        Whether either followed point passed its check.
    """
    cur, st, _ = cv2.calcOpticalFlowPyrLK(prev_y, y, prev, guess.copy(), **flow)
    back, stb, _ = cv2.calcOpticalFlowPyrLK(y, prev_y, cur, prev.copy(), **dict(flow, maxLevel=1))
    ok = (st.ravel() == 1) & (stb.ravel() == 1) & (np.linalg.norm(back - prev, axis=1) < tol)
    out = cur.copy()
    starts = [cur] if pred is None else [cur, pred.astype(np.float32)]
    best = np.full(len(prev), np.inf)
    for s0 in starts:
        km, sk, _ = cv2.calcOpticalFlowPyrLK(key_y, y, ref, s0.copy(), **dict(flow, maxLevel=1))
        kb, skb, _ = cv2.calcOpticalFlowPyrLK(y, key_y, km, ref.copy(), **dict(flow, maxLevel=0))
        fb = np.linalg.norm(kb - ref, axis=1)
        good = (sk.ravel() == 1) & (skb.ravel() == 1) & (fb < tol) & (fb < best)
        out[good] = km[good]
        best[good] = fb[good]
        ok |= good
    return out.astype(np.float32), ok
