"""The face tracker: keyframe initialisation, per-frame feature points, contours, pose, loss.

Points are float64 (M, 2) arrays of (x, y) frame pixels, pixel centres at integer coordinates;
the five feature points are in the order of :data:`codec.face.model.FEATURE_GROUPS` (right-eye
centre, left-eye centre, nose tip, right mouth corner, left mouth corner; the subject's right
is the image left).  Only the luma plane is analysed.  Sizes scale with the keyframe's
inter-ocular distance (iod); a face smaller than the shared clips' is analysed on its region
enlarged (:mod:`codec.analysis.working_scale`), and everything returned is in frame pixels.
This module orchestrates; the state lives in immutable objects
(:mod:`codec.analysis.tracker_state`): a ``Keyframe`` per keyframe, a ``Motion`` per frame.

Keyframe (:meth:`FaceTracker.start`, :meth:`FaceTracker.restart`): the five points come from
:mod:`codec.analysis.face_init` or the user's init file; the eye and lip snakes start from the
model's contours placed on them (:mod:`codec.analysis.face_layout`) and settle;
:func:`codec.analysis.model_fit.fit_keyframe` fits the model.  A fit whose snakes' mean
potential (eq. 2.21) is above ``MAX_ENERGY`` is refused; a doubtful one (an eye's two measures
disagree, or the outer lips above ``LIPS_DOUBT``) is refused with
:class:`~codec.errors.DoubtfulFitError` up to ``DOUBT_PATIENCE`` times in a row, because a
keyframe's error stays with its whole track.

Per frame (:meth:`FaceTracker.track`):

1. **Rigid motion** (:mod:`codec.analysis.rigid_motion`): corner features of the face region
   give a similarity keyframe -> frame (RANSAC, started from eq. 2.24's prediction) and the 3-D
   rigid motion (orthographic, eq. 3.3) that predicts the five points.
2. **Feature points** (:mod:`codec.analysis.feature_points`): each followed on its own patch and
   averaged with the initialisation's detectors re-run near it.
3. **Contours**: each keyframe snake start, carried by the similarity and its feature's motion,
   is refined by its snake (§2.7, :mod:`codec.analysis.features`) and pinned to the points.
4. **Pose** by the network (:class:`~codec.analysis.pose.PoseEstimator`, eq. 3.5), relative to
   the keyframe, from the measured eye centres and the 3-D prediction of the nose tip and mouth
   corners (:data:`~codec.analysis.face_layout.POINTS_FROM_3D`): the nose tip's patch lags its
   parallax and the mouth corners move with speech.  The reported points stay the measured ones.
5. **Loss** (``FrameAnalysis.lost``, with ``reason``): too few face features; an implausible
   transform; the region unlike the previous frame's on two frames in a row; a point out of its
   keyframe layout; no edges under the snakes (eq. 2.21), or under one eye in the picture; an
   implausible pose; or the detector disagreeing (:mod:`codec.analysis.track_check`).  Once
   lost, the tracker returns the last good measurement, flagged, until a restart succeeds.

Memory is bounded: the keyframe, the previous frame and a few small arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from codec.analysis import affine
from codec.analysis.face_init import cr_at_luma, initial_points
from codec.analysis.face_layout import CONTOUR_DRIVERS, EYE_OF_CONTOUR, FaceLayout
from codec.analysis.face_region import face_box, ncc, region_template, warped_region
from codec.analysis.feature_points import anchor_bias, detector_bias, follow_feature_points, point_flow
from codec.analysis.features import FeatureSnakes
from codec.analysis.init_file import check_init, load_init
from codec.analysis.model_fit import fit_keyframe
from codec.analysis.optical_flow import corner_features
from codec.analysis.pose import PoseEstimator
from codec.analysis.rigid_motion import anchor_depth, anchor_flow, follow_face, predict_points
from codec.analysis.track_check import MAX_DISAGREEMENT, TrackCheck, detector_disagreement
from codec.analysis.tracker_state import Keyframe, Motion
from codec.analysis.working_scale import WorkingScale
from codec.errors import AnalysisError, DoubtfulFitError
from codec.face.fit import TRACKED_GROUPS, KeyframeFit, keyframe_points
from codec.face.model import FaceModel, default_model
from codec.frame import Frame

__all__ = ["FaceTracker", "FrameAnalysis", "load_init"]

# Loss thresholds (see the module docstring; set on the shared clips with tools/track_accuracy.py).
MIN_NCC = 0.15                # face region vs the previous frame's
MAX_ANGLE = 0.7               # rad: face roll, and each pose angle
SCALE_RANGE = (0.6, 1.6)      # face scale relative to the keyframe
MAX_ENERGY = 0.6              # mean snake potential / I_max
MAX_LAYOUT = 0.6              # iod: a point's move within the face
#: A keyframe fit is doubtful when its outer lips' snake settles above this share of I_max
#: (eq. 2.21; weak lip edges): the 90th percentile of 510 fits on the shared clips.
LIPS_DOUBT = 0.2
#: A doubtful fit is refused this many times in a row, then taken: 0.1 s at 30 fps, as long as
#: the blur of a step or of a head coming up.
DOUBT_PATIENCE = 3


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


class FaceTracker:
    """Track a face through a clip, one frame at a time (see the module docstring).

    Parameters
    ----------
    model : FaceModel, optional
        The face model (default: :func:`codec.face.model.default_model`).
    init : dict, optional
        User-given keyframe points (:func:`load_init` format); used by :meth:`start` instead of
        the automatic detection.  :meth:`restart` always detects automatically.
    face : int, optional
        Which detected face to track: 0 the largest (default), 1 the next largest, ...
    """

    def __init__(self, model: FaceModel | None = None, *, init: dict | None = None, face: int = 0):
        if face < 0:
            raise ValueError(f"face index {face} is negative")
        self.model = model or default_model()
        self.face = face
        sizes = {g: len(self.model.groups[g]) for g in TRACKED_GROUPS}
        self.init = None if init is None else check_init(init, sizes)
        self.layout = FaceLayout.of(self.model)
        self._key: Keyframe | None = None
        self._motion: Motion | None = None
        self._last: FrameAnalysis | None = None      # the last good measurement
        self._lost = False
        self._fresh = False                          # no frame tracked since the keyframe
        self._mismatch = False                       # the previous frame's face region did not match
        self._check = TrackCheck()                   # the detector's second opinion
        self._scale = WorkingScale()                 # frame <-> the picture a small face is analysed on
        self._frame_shape: tuple[int, int] | None = None
        self._doubts = 0                             # doubtful fits refused since the last keyframe
        self._crowd = False                          # a detection has found more than one face
        self._where: np.ndarray | None = None        # the tracked eyes' midpoint, frame pixels

    # ------------------------------------------------------------------ keyframe
    def start(self, frame: Frame) -> KeyframeFit:
        """Analyse the keyframe (frame 0) and fit the model to it.

        Raises AnalysisError when no face is found (or the init points are unusable).
        """
        y = self._luma(frame)
        cr = cr_at_luma(frame, y.shape)
        if self.init is not None:
            return self._keyframe_on(y, cr, self.init["points5"].copy(), self.init["contours"], doubt=False)
        return self._keyframe_on(y, cr, self._detect(y, cr, "in frame 0"), {}, doubt=True)

    def restart(self, frame: Frame) -> KeyframeFit:
        """Re-initialise on ``frame`` (automatic detection); it becomes the new keyframe.

        Raises AnalysisError when no face is found in it (the tracker stays lost; try again on
        a later frame).
        """
        y = self._luma(frame)
        cr = cr_at_luma(frame, y.shape)
        near = self._where if self._crowd else None
        return self._keyframe_on(y, cr, self._detect(y, cr, "while restarting", near), {}, doubt=True)

    def detector_disagrees(self, frame: Frame) -> bool:
        """Whether the face detector, run on ``frame``, puts the last tracked points elsewhere
        (:func:`codec.analysis.track_check.detector_disagreement` over ``MAX_DISAGREEMENT``, or
        no face near them): the encoder asks before it re-fits on a synthesis-error jump, so a
        head turn that the track follows does not cost a keyframe."""
        if self._last is None:
            return True
        d = detector_disagreement(*self._detector_view(self._luma(frame), self._last.points5))
        return d is None or d > MAX_DISAGREEMENT

    def _detector_view(self, frame_y: np.ndarray, points: np.ndarray, y: np.ndarray | None = None):
        """The picture and the tracked points (working pixels) in it that the detector's checks
        compare: the working picture where it is reduced (a large face; ``y`` if already made),
        else the frame (an enlarged picture adds nothing for the detector)."""
        if self._scale.reduces:
            return (self._scale.plane(frame_y) if y is None else y), points
        return frame_y, self._scale.to_frame(points)

    def drift(self) -> float:
        """How far the last tracked face lies from its keyframe place: the distance between
        the eyes' midpoints, in the keyframe's iod (0 before a frame is tracked).  The encoder
        re-fits a face that has drifted far (:data:`codec.encoding.refit.MAX_DRIFT`)."""
        if self._last is None or self._key is None:
            return 0.0
        moved = self._last.points5[:2].mean(0) - self._key.points[:2].mean(0)
        return float(np.hypot(*moved) / self._key.iod)

    def _detect(self, y: np.ndarray, cr: np.ndarray | None, when: str, near: np.ndarray | None = None) -> np.ndarray:
        """The five points of the face found in ``y`` (:func:`initial_points`, with the frame's
        Cr samples ``cr``, the face ``near`` the one tracked before where there are several); a
        fit whose eyes' measures disagree is refused as doubtful (:meth:`_doubt`)."""
        try:
            found = initial_points(y, self.face, cr, near)
        except AnalysisError as exc:
            raise type(exc)(f"{exc} {when}") from None
        self._crowd |= found.faces > 1  # once two people are seen, a frame may show one of them
        if not found.eyes_agree:
            self._doubt("an eye's detector and dark region disagree")
        return found.points5

    def _doubt(self, why: str) -> None:
        """Refuse a doubtful keyframe fit, unless DOUBT_PATIENCE fits in a row were refused."""
        if self._doubts < DOUBT_PATIENCE:
            self._doubts += 1
            raise DoubtfulFitError(f"the face fit is doubtful ({why}); a later frame may do better")

    @staticmethod
    def _luma(frame) -> np.ndarray:
        y = getattr(frame, "y", frame)
        y = np.asarray(y)
        if y.ndim != 2 or y.dtype != np.uint8:
            raise AnalysisError(f"expected a frame with a uint8 luma plane, got {y.dtype} {y.shape}")
        return np.ascontiguousarray(y)

    def _keyframe_on(self, y: np.ndarray, cr: np.ndarray | None, pts: np.ndarray, given: dict,
                     doubt: bool) -> KeyframeFit:
        """Make the frame luma ``y`` (Cr samples ``cr`` at its size, or None) with points ``pts``
        (and contours ``given``, frame pixels) the keyframe, analysed at the face's working
        scale; the fit in frame pixels.  ``doubt``: a doubtful fit may be refused (not for the
        user's own points)."""
        scale = WorkingScale.for_face(pts, y.shape)
        fit = self._set_keyframe(scale.plane(y), None if cr is None else scale.plane(cr), scale.to_working(pts),
                                 {g: scale.to_working(c) for g, c in given.items()}, doubt)
        self._scale, self._frame_shape = scale, y.shape
        self._where = pts[:2].mean(0)
        return scale.fit_to_frame(fit)

    def _set_keyframe(self, y: np.ndarray, cr: np.ndarray | None, pts: np.ndarray, given: dict,
                      doubt: bool) -> KeyframeFit:
        self._key = self._analyse_keyframe(y, cr, pts, given, doubt)
        self._motion = Motion.at_keyframe(self._key)
        self._last = None
        self._lost = False
        self._fresh = True
        self._mismatch = False
        self._check = TrackCheck()
        self._doubts = 0
        return self._key.fit

    def _analyse_keyframe(self, y: np.ndarray, cr: np.ndarray | None, pts: np.ndarray, given: dict,
                          doubt: bool) -> Keyframe:
        """Snakes, model fit, anchors and their depth on the keyframe ``y`` with points ``pts``;
        with ``doubt``, a fit whose outer lips find weak edges may be refused (:meth:`_doubt`)."""
        h, w = y.shape
        if (pts < 0).any() or (pts[:, 0] > w - 1).any() or (pts[:, 1] > h - 1).any():
            raise AnalysisError("initial feature points lie outside the frame")
        iod = float(np.hypot(*(pts[1] - pts[0])))
        model, layout = self.model, self.layout
        snakes = FeatureSnakes(iod)
        # Initial contours: the model's, placed by a similarity fit, each moved onto its feature.
        base = keyframe_points(model, fit_keyframe(model, pts, {}))
        contours, shapes, energy = {}, {}, {}
        for g in TRACKED_GROUPS:
            if g in given:
                contours[g] = shapes[g] = np.asarray(given[g], np.float64)
                continue
            shapes[g] = layout.start_shape(g, base[model.groups[g]], pts)
            try:
                fitted = snakes.refine(y, g, shapes[g])
            except AnalysisError:
                contours[g] = shapes[g]
                energy[g] = 1.0         # as in tracking: a snake that cannot run found no edge
            else:
                contours[g] = fitted.points
                energy[g] = fitted.energy
        mean = np.mean(list(energy.values())) if energy else 0.0
        if mean > MAX_ENERGY:
            raise AnalysisError(f"the face fit was rejected: its snakes found no feature edges "
                                f"(mean potential {mean:.2f} of I_max)")
        if doubt and energy.get("outer_lips", 0.0) > LIPS_DOUBT:
            self._doubt(f"the outer lips find weak edges, mean potential {energy['outer_lips']:.2f} of I_max")
        contours = layout.pin(contours, pts)
        fit = fit_keyframe(model, pts, contours)
        box = face_box(pts, iod, y.shape)
        anchors = np.vstack([corner_features(y, box, iod), pts.astype(np.float32)]).astype(np.float32)
        return Keyframe(y=y.copy(), points=pts.copy(), contours={g: c.copy() for g, c in contours.items()},
                        shapes={g: c.copy() for g, c in shapes.items()}, iod=iod, box=box,
                        template=region_template(y, box), anchors=anchors,
                        depth=anchor_depth(model, fit, anchors, iod), detector_bias=detector_bias(y, pts, cr),
                        anchor_bias=anchor_bias(y, pts),
                        fit=fit, layout=layout, snakes=snakes, estimator=PoseEstimator(pts, model),
                        face_flow=anchor_flow(iod), point_flow=point_flow(iod))

    # ------------------------------------------------------------------ per frame
    def track(self, frame: Frame) -> FrameAnalysis:
        """Measure one frame (call it on the keyframe too: pose ≈ 0 there); frame pixels."""
        if self._key is None:
            raise AnalysisError("FaceTracker.track called before start()")
        frame_y = self._luma(frame)
        if frame_y.shape != self._frame_shape:
            raise AnalysisError(f"frame size {frame_y.shape[::-1]} differs from the keyframe's "
                                f"{self._frame_shape[::-1]}")
        cr = cr_at_luma(frame, frame_y.shape)
        res, scale = self._track(frame_y, cr), self._scale
        if not scale.identity:
            res = FrameAnalysis(points5=scale.to_frame(res.points5), pose=scale.pose_to_frame(res.pose),
                                contours={g: scale.to_frame(c) for g, c in res.contours.items()}, lost=res.lost,
                                reason=res.reason, quality=res.quality)
        if not res.lost:
            self._where = res.points5[:2].mean(0)
        return res

    def _track(self, frame_y: np.ndarray, frame_cr: np.ndarray | None) -> FrameAnalysis:
        """:meth:`track` on the working picture of ``frame_y`` (and of its Cr samples); working
        pixels."""
        y = self._scale.plane(frame_y)
        cr = None if frame_cr is None else self._scale.plane(frame_cr)
        key, motion = self._key, self._motion
        if self._lost:
            return self._lost_result("lost earlier; waiting for restart")
        if self._fresh and np.array_equal(y, key.y):
            self._fresh = False
            self._last = self._result(key.points.copy(), {g: c.copy() for g, c in key.contours.items()},
                                      dict(inliers=len(key.anchors), ncc=1.0, scale=1.0, energy={}))
            return self._last
        self._fresh = False
        rigid = follow_face(key, motion, y)
        m = rigid.similarity
        if m is None:
            return self._declare_lost(f"only {rigid.inliers} face features followed")
        s, ang = affine.scale_and_angle(m)
        quality = dict(inliers=rigid.inliers, scale=s)
        if not (SCALE_RANGE[0] < s < SCALE_RANGE[1]) or abs(ang) > MAX_ANGLE:
            return self._declare_lost(f"implausible face motion (scale {s:.2f}, rotation {ang:.2f} rad)")
        pred = affine.apply(m, key.points)
        h, w = y.shape
        c = pred.mean(0)
        if not (0 <= c[0] < w and 0 <= c[1] < h):
            return self._declare_lost("face left the frame")
        patch = warped_region(y, m, key.box)
        quality["ncc"] = score = ncc(patch, motion.patch)
        mismatch = score < MIN_NCC
        if mismatch and (patch is None or self._mismatch):
            return self._declare_lost(f"face no longer matches the keyframe (NCC {score:.2f})")
        self._mismatch = mismatch       # one frame unlike the previous (a fast turn, blur) is no loss
        in_3d = rigid.motion3d is not None
        tracked = follow_feature_points(key, motion, y, predict_points(key, rigid.motion3d) if in_3d else pred,
                                        m, in_3d, cr)
        pts = tracked.points
        # shape: in the face's own frame the points keep roughly their keyframe layout
        layout = np.linalg.norm(affine.apply(cv2.invertAffineTransform(m), pts) - key.points, axis=1).max()
        if layout > MAX_LAYOUT * key.iod:
            return self._declare_lost(f"implausible feature layout (a point moved {layout:.1f} px in the face)")
        contours, energy = self._contours(y, m, pts, pred)
        quality["energy"] = energy
        if np.mean(list(energy.values())) > MAX_ENERGY:
            return self._declare_lost("snakes found no feature edges")
        # an eye in the picture with no edges under it is covered or turned away, and the pose
        # needs both; one at the picture's edge (its snake cannot run, energy 1) is predicted
        unseen = [g for g in EYE_OF_CONTOUR if MAX_ENERGY < energy[g] < 1.0]
        if unseen:
            return self._declare_lost(f"no edges under the {unseen[0].replace('_', ' ')} "
                                      f"(mean potential {energy[unseen[0]]:.2f} of I_max)")
        self._motion = Motion(y=y, patch=patch, similarity=m, previous_similarity=motion.similarity,
                              rotation=motion.rotation if rigid.rotation is None else rigid.rotation,
                              points=pts, anchors=rigid.anchors)
        res = self._result(pts, key.layout.pin(contours, pts), quality, tracked.pose_points)
        if np.abs(res.pose[:3]).max() > MAX_ANGLE:
            self._last = None
            return self._declare_lost(f"implausible pose {np.round(res.pose[:3], 2).tolist()} rad")
        self._last = res  # a frame the track check then refuses is lost where it was measured
        wrong = self._check.observe(*self._detector_view(frame_y, pts, y))
        if wrong is not None:
            return self._declare_lost(wrong)
        return res

    def _contours(self, y: np.ndarray, m: np.ndarray, pts: np.ndarray,
                  pred: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, float]]:
        """Step 3: each contour's snake from the keyframe's start shape carried by the similarity
        ``m`` and shifted by its feature points' motion ``pts - pred`` within the face; the
        contours and their mean potentials (1 where the snake could not run)."""
        key = self._key
        starts = {}
        for g in TRACKED_GROUPS:
            drv = list(CONTOUR_DRIVERS[g])
            starts[g] = affine.apply(m, key.shapes[g]) + (pts[drv] - pred[drv]).mean(0)
        contours, energy = {}, {}
        for g, fitted in key.snakes.refine_all(y, starts).items():
            if fitted is None:
                contours[g], energy[g] = starts[g], 1.0
            else:
                contours[g], energy[g] = fitted.points, fitted.energy
        return contours, energy

    def _result(self, pts, contours, quality, pose_pts=None) -> FrameAnalysis:
        """The measurement of a tracked frame: the pose network's pose of its points (eq. 3.5)."""
        pose = self._key.estimator.estimate(pts if pose_pts is None else pose_pts)
        return FrameAnalysis(points5=pts, pose=pose, contours=contours, lost=False, quality=quality)

    def _declare_lost(self, reason: str) -> FrameAnalysis:
        self._lost = True
        return self._lost_result(reason)

    def _lost_result(self, reason: str) -> FrameAnalysis:
        last = self._last
        if last is None:
            key = self._key
            last = FrameAnalysis(key.points.copy(), np.zeros(5), {g: c.copy() for g, c in key.contours.items()}, False)
        return FrameAnalysis(points5=last.points5.copy(), pose=last.pose.copy(),
                             contours={g: c.copy() for g, c in last.contours.items()}, lost=True, reason=reason,
                             quality={})
