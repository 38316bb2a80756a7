"""The face tracker: keyframe initialisation, per-frame feature points, contours, pose, loss.

Points are float64 (M, 2) arrays of (x, y) frame pixels, pixel centres at integer coordinates;
the five feature points are in the order of :data:`codec.face.model.FEATURE_GROUPS` (right-eye
centre, left-eye centre, nose tip, right mouth corner, left mouth corner; the subject's right
is the image left).  Only the luma plane is analysed.  Sizes scale with the keyframe's
inter-ocular distance (iod), so QCIF and CIF faces are handled alike.

Keyframe (:meth:`FaceTracker.start`, :meth:`FaceTracker.restart`): the five points come from
:mod:`codec.analysis.face_init` (Haar cascades and image analysis) or from the user's init
file; the eye and lip snakes start from the model's contours placed on them and settle in
their potential fields; :func:`codec.analysis.model_fit.fit_keyframe` fits the model.

Per frame (:meth:`FaceTracker.track`):

1. **Rigid motion of the face region** (a library helper where snakes alone are weak: §2.7
   notes that a snake loses an eye moving 6-7 px between frames, and Foreman moves up to
   23 px).  Corner features of the keyframe's face region (``cv2.goodFeaturesToTrack``) are
   followed with pyramidal Lucas-Kanade flow (``cv2.calcOpticalFlowPyrLK``) from the previous
   frame, forward-backward checked, and each is then re-matched against its keyframe patch
   (drift-free) where that match passes its own forward-backward check; a similarity
   keyframe -> frame is fitted to them with RANSAC (``cv2.estimateAffinePartial2D``).  The
   start guess is the centre-of-gravity prediction of eq. 2.24 applied to the whole face
   region (constant velocity of the transform).  The same features (all that pass the
   forward-backward checks: RANSAC's similarity rejects exactly those whose parallax shows
   the turn), with their depth on the keyframe mesh (linear in its triangles; none off the
   mesh), also give the face's 3-D rigid motion (orthographic, Gauss-Newton from the
   similarity, one refit without the worst residuals); it predicts the five points.
2. **Feature points.**  Each point is followed the same way on its own patch (window 0.4 iod),
   its keyframe match tried from the frame-to-frame result and from the rigid prediction (which
   recovers a point that drifted), and accepted within a radius of the rigid prediction (eyes
   0.15 iod, nose 0.35, mouth corners 0.25).  Then the initialisation's own detectors are
   re-run near the points and averaged in where they agree, which stops slow drift: the eye
   centres (dark region, :func:`~codec.analysis.face_init.eye_centres`) with weight 0.5 within
   0.06 iod, the mouth corners (ends of the dark line between the lips,
   :func:`~codec.analysis.face_init.mouth_corners`) with weight 0.5 within 0.12 iod.  What
   each detector says on the keyframe itself is subtracted (its bias against the keyframe
   points), so a still face gives exactly the keyframe's points.
3. **Contours.**  Each tracked contour starts as the keyframe's snake start (the model contour
   placed on the keyframe's points) under the transform,
   shifted with its feature's local motion, and is refined by its snake in its own potential
   field (Sobel for the eyes, horizontal edges for the lips, §2.7) on an upsampled region
   (:mod:`codec.analysis.features`); the eye contours are centred on the eye points (the
   reference eye centre is the mean of the eyelid contour) and the lip corner vertices pinned
   to the mouth corners, so contours and points agree.
4. **Pose** from the five points by the network (:class:`~codec.analysis.pose.PoseEstimator`),
   relative to the keyframe.  The network models the model's feature vertices moving
   rigidly; of the measured points only the eye centres do.  The nose tip's patch changes
   as the head turns (its surroundings lie deeper), so its match lags the tip by about half
   of its parallax, the very signal of θx and θy (on fc-synth clips θy came out at 0.4-0.7 of
   the truth); the mouth corners move with speech.  So the network is given the measured eye
   centres and the 3-D prediction of the nose tip and mouth corners (``POSE_FROM_3D``); the
   reported points stay the measured ones.
5. **Loss** (``FrameAnalysis.lost``, with ``reason``): too few face features follow; the
   transform is implausible (scale outside 0.6-1.6, roll beyond 0.7 rad, face centre out of
   the frame); the face region no longer correlates with the previous frame's (NCC < 0.15:
   blank, covered, gone); a point left its keyframe layout by more than 0.6 iod (shape); the
   snakes' mean potential (eq. 2.21) is above 0.6 I_max, i.e. no feature edges (energy); or the
   pose is beyond 0.7 rad.  Once lost, the tracker stays lost (returning the last good
   measurement, flagged) until :meth:`FaceTracker.restart` succeeds.

Memory is bounded: the keyframe, the previous frame and a few small arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from codec.analysis.face_init import (
    check_init,
    eye_centres,
    initial_points,
    load_init,
    mouth_corners,
)
from codec.analysis.features import FeatureSnakes
from codec.analysis.model_fit import fit_keyframe, similarity
from codec.analysis.pose import PoseEstimator
from codec.errors import AnalysisError
from codec.face.fit import TRACKED_GROUPS, KeyframeFit, keyframe_mesh, keyframe_points
from codec.face.geometry import rotation_matrix
from codec.face.model import FaceModel, default_model
from codec.frame import Frame

__all__ = ["FaceTracker", "FrameAnalysis", "load_init"]

#: Which feature point drives each tracked contour's local shift.
_CONTOUR_DRIVER = {"right_eye": (0,), "left_eye": (1,), "outer_lips": (3, 4), "inner_lips": (3, 4)}


@dataclass
class FrameAnalysis:
    """What the tracker measured in one frame.

    Attributes
    ----------
    points5 : (5, 2)
        The five feature points (see the module docstring).
    pose : (5,)
        θx, θy, θz (radians), Tx, Ty (pixels) relative to the keyframe.
    contours : dict
        For each group of :data:`codec.face.fit.TRACKED_GROUPS`, the (n_g, 2) image contour,
        vertex for vertex with ``model.groups[g]``.
    lost : bool
        Tracking judged lost in this frame.
    reason : str
        Why it was judged lost ('' when not lost).
    quality : dict
        Diagnostics: ``inliers`` (features following the face), ``ncc`` (face vs keyframe),
        ``energy`` (mean snake potential per group, 0 on edges, 1 far from them), ``scale``.
    """

    points5: np.ndarray
    pose: np.ndarray
    contours: dict[str, np.ndarray]
    lost: bool
    reason: str = ""
    quality: dict = field(default_factory=dict)


def _to_affine(s: float, ang: float, t: np.ndarray) -> np.ndarray:
    c, sn = s * np.cos(ang), s * np.sin(ang)
    return np.array([[c, -sn, t[0]], [sn, c, t[1]]])


def _apply(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ m[:, :2].T + m[:, 2]


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ∘ b as 2x3 affines (apply b, then a)."""
    return np.hstack([a[:, :2] @ b[:, :2], (a[:, :2] @ b[:, 2] + a[:, 2])[:, None]])


def _params(m: np.ndarray) -> tuple[float, float]:
    """(scale, rotation) of a similarity 2x3."""
    return float(np.hypot(m[0, 0], m[1, 0])), float(np.arctan2(m[1, 0], m[0, 0]))


class FaceTracker:
    """Track a face through a clip, one frame at a time (see the module docstring).

    Parameters
    ----------
    model : FaceModel, optional
        The face model (default: :func:`codec.face.model.default_model`).
    init : dict, optional
        User-given keyframe points (:func:`load_init` format); used by :meth:`start` instead of
        the automatic detection.  :meth:`restart` always detects automatically.
    """

    # Loss thresholds (see the module docstring).
    MIN_INLIERS = 8               # face features that must follow the face
    MIN_NCC = 0.15                # face region vs the previous frame's
    MAX_ANGLE = 0.7               # rad: face roll, and each pose angle
    SCALE_RANGE = (0.6, 1.6)      # face scale relative to the keyframe
    MAX_ENERGY = 0.6              # mean snake potential / I_max
    MAX_LAYOUT = 0.6              # iod: a point's move within the face
    # Tracking settings, tuned on the shared clips (fractions of the iod).
    RECOVER = True                # also match keyframe patches from the rigid prediction
    FEAT_WIN = 0.4                # LK window of the feature points
    MAX_ANCHORS = 80              # corner features of the face region
    LK_ITERS = 20                 # LK iterations per pyramid level, face features
    FACE_LEVELS = 3               # LK pyramid levels, face features
    FEAT_LEVELS = 2               # LK pyramid levels, feature points
    FACE_WIN = 0.45               # LK window of the face features
    EYE_GATE = 0.06               # eye re-detection accepted this near ...
    EYE_BLEND = 0.5               # ... and given this weight
    CORNER_GATE = 0.12            # mouth-corner detection accepted this near ...
    CORNER_BLEND = 0.5            # ... and given this weight
    RADIUS = (0.15, 0.15, 0.35, 0.25, 0.25)
    POSE3D = True                 # predict the points with the face features' 3-D motion
    POSE_FROM_3D = (2, 3, 4)         # points given to the pose network from that prediction   # per point: accepted distance from the rigid prediction

    def __init__(self, model: FaceModel | None = None, *, init: dict | None = None):
        self.model = model or default_model()
        sizes = {g: len(self.model.groups[g]) for g in TRACKED_GROUPS}
        self.init = None if init is None else check_init(init, sizes)
        self._key = None

    # ------------------------------------------------------------------ keyframe
    def start(self, frame: Frame) -> KeyframeFit:
        """Analyse the keyframe (frame 0) and fit the model to it.

        Raises AnalysisError when no face is found (or the init points are unusable).
        """
        y = self._luma(frame)
        if self.init is not None:
            pts = self.init["points5"].copy()
            given = self.init["contours"]
        else:
            try:
                pts = initial_points(y).points5
            except AnalysisError as exc:
                raise AnalysisError(f"{exc} in frame 0") from None
            given = {}
        return self._set_keyframe(y, pts, given)

    def restart(self, frame: Frame) -> KeyframeFit:
        """Re-initialise on ``frame`` (automatic detection); it becomes the new keyframe.

        Raises AnalysisError when no face is found in it (the tracker stays lost; try again on
        a later frame).
        """
        y = self._luma(frame)
        try:
            pts = initial_points(y).points5
        except AnalysisError as exc:
            raise AnalysisError(f"{exc} while restarting") from None
        return self._set_keyframe(y, pts, {})

    @staticmethod
    def _luma(frame) -> np.ndarray:
        y = getattr(frame, "y", frame)
        y = np.asarray(y)
        if y.ndim != 2 or y.dtype != np.uint8:
            raise AnalysisError(f"expected a frame with a uint8 luma plane, got {y.dtype} {y.shape}")
        return np.ascontiguousarray(y)

    def _set_keyframe(self, y: np.ndarray, pts: np.ndarray, given: dict) -> KeyframeFit:
        h, w = y.shape
        if (pts < 0).any() or (pts[:, 0] > w - 1).any() or (pts[:, 1] > h - 1).any():
            raise AnalysisError("initial feature points lie outside the frame")
        iod = float(np.hypot(*(pts[1] - pts[0])))
        model = self.model
        snakes = FeatureSnakes(iod)
        # Initial contours: the model's, placed by a similarity fit, each shifted onto its feature.
        rigid = fit_keyframe(model, pts, {})
        base = keyframe_points(model, rigid)
        contours, shapes = {}, {}
        for g in TRACKED_GROUPS:
            ids = model.groups[g]
            if g in given:
                contours[g] = shapes[g] = np.asarray(given[g], np.float64)
                continue
            c = base[ids]
            if g in ("right_eye", "left_eye"):
                c = c + (pts[0 if g == "right_eye" else 1] - c.mean(0))
            else:
                c = self._lips_on_corners(model, g, c, pts)
            shapes[g] = c
            try:
                contours[g] = snakes.refine(y, g, c).points
            except AnalysisError:
                contours[g] = c
        self._corner_idx = self._corners(model)
        self._pin(contours, pts)
        fit = fit_keyframe(model, pts, contours)
        anchors = self._anchors(y, pts, iod)
        # depth (pixels, about the model centre) of the anchors and the five points, from the fit
        mesh = keyframe_mesh(model, fit)
        depth = self._depths(mesh[:, :2] + fit.origin, mesh[:, 2], model.triangles, anchors, 0.15 * iod)
        depth[-5:] = fit.scale * model.feature_points()[:, 2]
        # what the per-frame re-detections say on the keyframe itself: their bias, removed later
        eye_det = eye_centres(y, pts[:2])
        mouth_det = mouth_corners(y, pts[:2])
        det_offset = np.zeros((5, 2))
        if eye_det is not None:
            det_offset[:2] = eye_det - pts[:2]
        if mouth_det is not None:
            det_offset[3:5] = mouth_det - pts[3:5]
        self._key = dict(y=y.copy(), pts=pts.copy(), contours={g: c.copy() for g, c in contours.items()},
                         shapes={g: c.copy() for g, c in shapes.items()}, det_offset=det_offset,
                         iod=iod, anchors=anchors, snakes=snakes, fit=fit, depth=depth,
                         estimator=PoseEstimator(pts, model), box=self._face_box(pts, iod, y.shape))
        self._prev_patch = self._template(y, self._key["box"])
        self._prev_y = y
        self._m = np.hstack([np.eye(2), np.zeros((2, 1))])       # keyframe -> current frame
        self._m_prev = self._m.copy()
        self._rot = np.zeros(3)                                  # keyframe -> current 3-D rotation
        self._m3 = None                                          # this frame's 3-D motion (2x4)
        self._pts = pts.copy()
        self._anc = anchors.copy()
        self._lost = False
        self._last: FrameAnalysis | None = None
        self._fresh = True
        win = int(max(7, round(self.FACE_WIN * iod)) | 1)
        self._lk_face = dict(winSize=(win, win), maxLevel=self.FACE_LEVELS,
                             criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, self.LK_ITERS, 0.03))
        fwin = int(max(7, round(self.FEAT_WIN * iod)) | 1)
        self._lk_feat = dict(winSize=(fwin, fwin), maxLevel=self.FEAT_LEVELS,
                             criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
                             flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        return fit

    @staticmethod
    def _corners(model) -> dict[str, tuple[int, int]]:
        """Positions, within each lip group, of the vertices that are the mouth-corner vertices."""
        out = {}
        corner_vertices = [int(model.groups[g][0]) for g in ("right_mouth_corner", "left_mouth_corner")
                           if g in model.groups]
        for g in ("outer_lips", "inner_lips"):
            ids = list(model.groups[g])
            pos = tuple(ids.index(v) for v in corner_vertices if v in ids)
            if len(pos) == 2:
                out[g] = pos
        return out

    def _pin(self, contours: dict, pts: np.ndarray) -> None:
        """Make contours agree with the points: eye contours centred on the eye centres (the
        reference's eye centre is the contour mean), lip corner vertices on the mouth corners."""
        for g, i in (("right_eye", 0), ("left_eye", 1)):
            contours[g] = contours[g] - contours[g].mean(0) + pts[i]
        for g, (a, b) in self._corner_idx.items():
            contours[g] = contours[g].copy()
            contours[g][a], contours[g][b] = pts[3], pts[4]

    @staticmethod
    def _lips_on_corners(model, g, c, pts):
        """Model lip contour moved by the similarity taking its corners onto the mouth corners."""
        ids = list(model.groups[g])
        mp = model.mediapipe_index[ids]
        corner_ids = {"outer_lips": (61, 291), "inner_lips": (78, 308)}[g]
        try:
            i0, i1 = (int(np.flatnonzero(mp == k)[0]) for k in corner_ids)
        except IndexError:
            return c
        src = c[[i0, i1]]
        if g == "outer_lips":
            dst = pts[[3, 4]]
        else:   # the inner corners lie just inside the outer ones
            mid = pts[[3, 4]].mean(0)
            dst = mid + (pts[[3, 4]] - mid) * 0.92
        s, ang, t = similarity(src, dst)
        return _apply(_to_affine(s, ang, t), c)

    @staticmethod
    def _face_box(pts, iod, shape):
        x0 = pts[:, 0].min() - 0.45 * iod
        x1 = pts[:, 0].max() + 0.45 * iod
        y0 = pts[:2, 1].min() - 0.45 * iod
        y1 = pts[3:, 1].max() + 0.35 * iod
        h, w = shape
        return (max(0, int(x0)), max(0, int(y0)), min(w, int(np.ceil(x1))), min(h, int(np.ceil(y1))))

    @staticmethod
    def _anchors(y, pts, iod):
        x0, y0, x1, y1 = FaceTracker._face_box(pts, iod, y.shape)
        mask = np.zeros_like(y)
        mask[y0:y1, x0:x1] = 255
        a = cv2.goodFeaturesToTrack(y, maxCorners=FaceTracker.MAX_ANCHORS, qualityLevel=0.01,
                                    minDistance=max(2.0, 0.08 * iod), mask=mask, blockSize=5)
        a = np.zeros((0, 2), np.float32) if a is None else a.reshape(-1, 2)
        return np.vstack([a, pts.astype(np.float32)]).astype(np.float32)

    @staticmethod
    def _depths(xy: np.ndarray, z: np.ndarray, triangles: np.ndarray, pts: np.ndarray, hole: float) -> np.ndarray:
        """Mesh depth at ``pts``: linear within the keyframe mesh triangle holding each point, NaN
        outside the mesh (hair, background); in its holes, or within ``hole`` pixels of a vertex,
        the nearest vertices' depth."""
        a, b, c = (xy[triangles[:, k]] for k in range(3))                 # (T, 2) each
        e1, e2 = b - a, c - a
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        ok = np.abs(det) > 1e-9
        d = pts.astype(np.float64)[:, None, :] - a[None]                   # (P, T, 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
            v = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
        inside = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
        zt = z[triangles]
        out = np.full(len(pts), np.nan)
        dist = np.linalg.norm(pts.astype(np.float64)[:, None, :] - xy[None], axis=2)   # (P, N)
        for i in range(len(pts)):
            j = np.flatnonzero(inside[i])
            if len(j):
                t = j[0]
                out[i] = zt[t, 0] + u[i, t] * (zt[t, 1] - zt[t, 0]) + v[i, t] * (zt[t, 2] - zt[t, 0])
            elif dist[i].min() < hole:
                # in a hole of the mesh (eye, mouth) or just beside it: the nearest vertices' depth
                near = np.argsort(dist[i])[:3]
                w = 1.0 / (dist[i, near] + 1e-6)
                out[i] = float(w @ z[near] / w.sum())
        return out

    def _pose3d(self, src: np.ndarray, z: np.ndarray, dst: np.ndarray, m: np.ndarray) -> np.ndarray | None:
        """Orthographic rigid motion keyframe -> frame of points with depth: the 2x4 map
        ``dst ≈ A @ (x - o, y - o, z, 1)`` with ``A = [s R[:2], t]``, fitted by Gauss-Newton from the
        similarity ``m`` and the last rotation; None when it is ill-posed.  ``o`` is the model centre."""
        o = self._key["fit"].origin
        X = np.column_stack([src - o, z])
        s, ang = _params(m)
        th = self._rot.copy()
        th[2] = ang
        t = _apply(m, o[None])[0] - o
        G = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]], [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                      [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], np.float64)
        for _ in range(8):
            R = rotation_matrix(th)
            rx = rotation_matrix([th[0], 0.0, 0.0])
            proj = X @ R[:2].T
            r = (dst - o - t - s * proj).ravel()
            cols = [s * (X @ d[:2].T).ravel() for d in (G[0] @ R, rx @ G[1] @ rx.T @ R, R @ G[2])]
            cols += [proj.ravel(), np.tile([1.0, 0.0], len(X)), np.tile([0.0, 1.0], len(X))]
            J = np.stack(cols, 1)
            JtJ = J.T @ J + np.diag([1e-3, 1e-3, 0, 0, 0, 0]) * len(X) * s * s * 100.0
            try:
                step = np.linalg.solve(JtJ, J.T @ r)
            except np.linalg.LinAlgError:
                return None
            th += step[:3]
            s += step[3]
            t = t + step[4:]
            if np.abs(step).max() < 1e-6:
                break
        if not np.all(np.isfinite(th)) or np.abs(th).max() > 1.0:
            return None
        self._rot_next = th
        return np.hstack([s * rotation_matrix(th)[:2], (t + o)[:, None]])

    @staticmethod
    def _template(y, box):
        x0, y0, x1, y1 = box
        t = y[y0:y1, x0:x1].astype(np.float32)
        return (t - t.mean()) / max(float(t.std()), 1e-3)

    # ------------------------------------------------------------------ per frame
    def track(self, frame: Frame) -> FrameAnalysis:
        """Measure one frame (call it on the keyframe too: pose ≈ 0 there)."""
        if self._key is None:
            raise AnalysisError("FaceTracker.track called before start()")
        y = self._luma(frame)
        key = self._key
        if y.shape != key["y"].shape:
            raise AnalysisError(f"frame size {y.shape[::-1]} differs from the keyframe's {key['y'].shape[::-1]}")
        if self._lost:
            return self._lost_result("lost earlier; waiting for restart")
        if self._fresh and np.array_equal(y, key["y"]):
            self._fresh = False
            return self._result(key["pts"].copy(), {g: c.copy() for g, c in key["contours"].items()},
                                dict(inliers=len(key["anchors"]), ncc=1.0, scale=1.0, energy={}))
        self._fresh = False
        m, inliers = self._rigid(y)
        if m is None:
            return self._declare_lost(f"only {inliers} face features followed")
        s, ang = _params(m)
        quality = dict(inliers=inliers, scale=s)
        if not (self.SCALE_RANGE[0] < s < self.SCALE_RANGE[1]) or abs(ang) > self.MAX_ANGLE:
            return self._declare_lost(f"implausible face motion (scale {s:.2f}, rotation {ang:.2f} rad)")
        pred = _apply(m, key["pts"])
        h, w = y.shape
        c = pred.mean(0)
        if not (0 <= c[0] < w and 0 <= c[1] < h):
            return self._declare_lost("face left the frame")
        patch = self._face_patch(y, m)
        ncc = self._ncc(patch)
        quality["ncc"] = ncc
        if ncc < self.MIN_NCC:
            return self._declare_lost(f"face no longer matches the keyframe (NCC {ncc:.2f})")
        pred3 = pred
        if self._m3 is not None:
            o = key["fit"].origin
            X = np.column_stack([key["pts"] - o, key["depth"][-5:], np.ones(5)])
            pred3 = X @ self._m3.T
        pts = self._refine_points(y, pred3, m)
        # shape: in the face's own frame the points keep roughly their keyframe layout
        layout = np.linalg.norm(_apply(cv2.invertAffineTransform(m), pts) - key["pts"], axis=1).max()
        if layout > self.MAX_LAYOUT * key["iod"]:
            return self._declare_lost(f"implausible feature layout (a point moved {layout:.1f} px in the face)")
        starts = {}
        for g in TRACKED_GROUPS:
            drv = list(_CONTOUR_DRIVER[g])
            starts[g] = _apply(m, key["shapes"][g]) + (pts[drv] - pred[drv]).mean(0)
        contours, energy = {}, {}
        for g, fitted in key["snakes"].refine_all(y, starts).items():
            if fitted is None:
                contours[g], energy[g] = starts[g], 1.0
            else:
                contours[g], energy[g] = fitted.points, fitted.energy
        quality["energy"] = energy
        if np.mean(list(energy.values())) > self.MAX_ENERGY:
            return self._declare_lost("snakes found no feature edges")
        self._pin(contours, pts)
        self._m_prev, self._m = self._m, m
        if self._m3 is not None:
            self._rot = self._rot_next
        self._anc = self._anc_next
        self._prev_y = y
        self._prev_patch = patch
        self._pts = pts
        res = self._result(pts, contours, quality, self._pose_pts)
        if np.abs(res.pose[:3]).max() > self.MAX_ANGLE:
            self._last = None
            return self._declare_lost(f"implausible pose {np.round(res.pose[:3], 2).tolist()} rad")
        return res

    def _result(self, pts, contours, quality, pose_pts=None) -> FrameAnalysis:
        pose = self._key["estimator"].estimate(pts if pose_pts is None else pose_pts)
        res = FrameAnalysis(points5=pts, pose=pose, contours=contours, lost=False, quality=quality)
        self._last = res
        return res

    def _declare_lost(self, reason: str) -> FrameAnalysis:
        self._lost = True
        return self._lost_result(reason)

    def _lost_result(self, reason: str) -> FrameAnalysis:
        last = self._last
        if last is None:
            key = self._key
            last = FrameAnalysis(key["pts"].copy(), np.zeros(5),
                                 {g: c.copy() for g, c in key["contours"].items()}, False)
        return FrameAnalysis(points5=last.points5.copy(), pose=last.pose.copy(),
                             contours={g: c.copy() for g, c in last.contours.items()}, lost=True, reason=reason,
                             quality={})

    def _follow(self, y: np.ndarray, prev: np.ndarray, guess: np.ndarray, ref: np.ndarray,
                lk: dict, tol: float, pred: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Follow points from the previous frame, then pull them onto the keyframe match.

        Frame to frame (pyramidal LK from ``guess``, forward-backward checked) the points
        survive appearance changes; matched directly against the keyframe patches at ``ref``
        they do not drift.  The keyframe match is tried from the frame-to-frame result and, if
        ``pred`` is given, from there too (which recovers a point that drifted); a keyframe
        match is taken when it passes the forward-backward check against the keyframe.
        Returns (points, ok mask).
        """
        key = self._key
        cur, st, _ = cv2.calcOpticalFlowPyrLK(self._prev_y, y, prev, guess.copy(), **lk)
        back, stb, _ = cv2.calcOpticalFlowPyrLK(y, self._prev_y, cur, prev.copy(), **dict(lk, maxLevel=1))
        ok = (st.ravel() == 1) & (stb.ravel() == 1) & (np.linalg.norm(back - prev, axis=1) < tol)
        out = cur.copy()
        starts = [cur] if pred is None else [cur, pred.astype(np.float32)]
        best = np.full(len(prev), np.inf)
        for s0 in starts:
            km, sk, _ = cv2.calcOpticalFlowPyrLK(key["y"], y, ref, s0.copy(), **dict(lk, maxLevel=1))
            kb, skb, _ = cv2.calcOpticalFlowPyrLK(y, key["y"], km, ref.copy(), **dict(lk, maxLevel=0))
            fb = np.linalg.norm(kb - ref, axis=1)
            good = (sk.ravel() == 1) & (skb.ravel() == 1) & (fb < tol) & (fb < best)
            out[good] = km[good]
            best[good] = fb[good]
            ok |= good
        return out.astype(np.float32), ok

    def _rigid(self, y: np.ndarray) -> tuple[np.ndarray | None, int]:
        """Similarity keyframe -> frame from the face features, or (None, count)."""
        key = self._key
        a0 = key["anchors"]
        # eq. 2.24 on the face region: constant-velocity guess of the transform
        step = _compose(self._m, np.vstack([cv2.invertAffineTransform(self._m_prev), [0, 0, 1]])[:2])
        guess = _apply(step, self._anc).astype(np.float32)
        lk = dict(self._lk_face, flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        cur, ok = self._follow(y, self._anc, guess, a0, lk, max(0.5, 0.04 * key["iod"]))
        if ok.sum() < self.MIN_INLIERS:
            return None, int(ok.sum())
        m, inl = cv2.estimateAffinePartial2D(a0[ok], cur[ok], method=cv2.RANSAC,
                                             ransacReprojThreshold=max(1.0, 0.06 * key["iod"]))
        n = 0 if inl is None else int(inl.sum())
        if m is None or n < self.MIN_INLIERS:
            return None, n
        # anchors that failed or disagree with the face motion are re-seeded from the transform
        good = np.zeros(len(a0), bool)
        good[np.flatnonzero(ok)[inl.ravel() == 1]] = True
        self._anc_next = np.where(good[:, None], cur, _apply(m, a0)).astype(np.float32)
        # the same features with their mesh depth: the rotation out of the image plane
        z = key["depth"]
        # (all that passed the forward-backward checks: the similarity's RANSAC rejects the ones
        # whose parallax is the very signal), robustly: a refit without the worst residuals
        use = ok & np.isfinite(z)
        use[-5:] = False                 # the feature points themselves are measured separately
        self._m3 = None
        if self.POSE3D and use.sum() >= self.MIN_INLIERS:
            src, dst = a0.astype(np.float64), cur.astype(np.float64)
            o = key["fit"].origin
            for _ in range(2):
                m3 = self._pose3d(src[use], z[use], dst[use], m)
                if m3 is None:
                    break
                res = np.linalg.norm(np.column_stack([src - o, z, np.ones(len(z))]) @ m3.T - dst, axis=1)
                keep = use & (res < max(1.0, 0.05 * key["iod"], 2.5 * np.median(res[use])))
                if keep.sum() < self.MIN_INLIERS or keep.sum() == use.sum():
                    break
                use = keep
            self._m3 = m3
        return m, n

    def _refine_points(self, y: np.ndarray, pred: np.ndarray, m: np.ndarray) -> np.ndarray:
        """Feature points: each followed on its own patch, kept near the rigid prediction."""
        key = self._key
        prev = self._pts.astype(np.float32)
        # guess: last position moved with the face (the rigid step of this frame)
        step = _compose(m, np.vstack([cv2.invertAffineTransform(self._m), [0, 0, 1]])[:2])
        guess = _apply(step, prev).astype(np.float32)
        cur, ok = self._follow(y, prev, guess, key["pts"].astype(np.float32), self._lk_feat,
                               max(0.5, 0.04 * key["iod"]), pred=pred if self.RECOVER else None)
        radius = key["iod"] * np.array(self.RADIUS)
        out = pred.copy()
        for i in range(5):
            if ok[i] and np.hypot(*(cur[i] - pred[i])) < radius[i]:
                out[i] = cur[i]
            else:   # keep the point's last offset from the rigid prediction
                out[i] = pred[i] + np.clip(self._pts[i] - _apply(self._m, key["pts"][i:i + 1])[0],
                                           -radius[i], radius[i])
        if self.EYE_BLEND > 0:
            det = eye_centres(y, out[:2])
            if det is not None:
                det = det - key["det_offset"][:2]
                near = np.linalg.norm(det - out[:2], axis=1) < self.EYE_GATE * key["iod"]
                out[:2][near] += self.EYE_BLEND * (det[near] - out[:2][near])
        if self.CORNER_BLEND > 0:
            # the mouth corners are the ends of the dark line between the lips (face_init):
            # where that detection agrees with the followed corner, average the two
            det = mouth_corners(y, out[:2])
            if det is not None:
                det = det - key["det_offset"][3:5]
                near = np.linalg.norm(det - out[3:5], axis=1) < self.CORNER_GATE * key["iod"]
                out[3:5][near] += self.CORNER_BLEND * (det[near] - out[3:5][near])
        # The pose network's input: the nose tip's patch changes with the rotation (its
        # surroundings lie deeper), so its match lags the tip out of the image plane; the face
        # features' 3-D motion predicts the tip's projection better.
        self._pose_pts = out.copy()
        if self._m3 is not None:
            sel = list(self.POSE_FROM_3D)
            self._pose_pts[sel] = pred[sel]
        return out

    def _face_patch(self, y: np.ndarray, m: np.ndarray) -> np.ndarray | None:
        """The frame's face region warped back into keyframe geometry, standardised (or None)."""
        x0, y0, x1, y1 = self._key["box"]
        shift = np.array([[1, 0, x0], [0, 1, y0], [0, 0, 1]], np.float64)
        mm = _compose(m, shift[:2])
        patch = cv2.warpAffine(y, mm, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(np.float32)
        sd = float(patch.std())
        if sd < 2.0:
            return None
        return (patch - patch.mean()) / sd

    def _ncc(self, patch: np.ndarray | None) -> float:
        """Normalised cross-correlation of the face region with the previous frame's."""
        if patch is None:
            return 0.0
        return float((patch * self._prev_patch).mean())
