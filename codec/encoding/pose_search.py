"""Analysis by synthesis: the encoder renders candidate poses as the decoder will, and codes
the one whose face matches the source frame best.

The pose network (eq. 3.5) turns five tracked points into a pose; on a face that barely turns,
its rotation estimate is mostly noise, and a wrong θx or θy warps the face visibly (on akiyo
the tracked pose alone is worse than showing the keyframe in 23 of 60 frames).  The encoder
holds the decoder's own synthesis — the same keyframe picture, fit, head rings and warp — so it
can measure each candidate's picture against the frame it is coding.  It poses the virtual
layer (the rest mesh moved by the coded contour coefficients) rather than the decoder's relaxed
skin: the two differ only around the eyes and lips, the face PSNR of the shared clips is the
same either way (within 0.05 dB), and the encoder need not run the spring mesh.  This is the
feedback loop of model-based coders since Forchheimer's group (Li, Roivainen and Forchheimer,
IEEE Trans. PAMI 15(6), 1993), here in a simple form: a descent on the quantiser's own lattice.

Per frame, three starts: the tracked pose's levels, the previous frame's coded levels, and those
carried forward by the tracker's motion since the previous frame (previous + tracked - the
previous frame's tracked levels), scored in one batch with the ten neighbours of the carried
start one quantiser step away (each of the five parameters up or down): the first move.  Each
further move, up to ``rounds`` in all, goes from the best so far to the best of its ten
neighbours while that lowers the cost.  The cost is the sum of squared luma differences between
the source frame and the decoder's picture inside the face's bounding box, plus :data:`LAMBDA`
times the box's area times the bits of the pose's inter code (the information content of its
arithmetic-coded bins, :func:`codec.bitstream.params.pose_inter_bits`) (J = D + λR, as in the
rate-distortion optimisation of block coders).  Inside that box the decoder's picture is the
warped keyframe alone (the feathered seam lies beyond the head rings), so the search samples
the warp without compositing; the box's triangle map is drawn once per frame, for the tracked
pose, and serves every candidate (the piecewise-affine warp is continuous across triangle
edges, so a pixel near one barely changes when the mesh moves by a step).  The ten neighbours
are evaluated in one batch: one call for their affine maps and one ``cv2.remap``.  Pictures are
reduced by an integer factor so that the search frame is at most :data:`SEARCH_WIDTH` pixels
wide.  The bitstream does not change: the decoder never knows a pose was searched.  Where only
every few frames carry levels (spec §5.1), the search runs on those, with the moves of the
frames between, and :meth:`PoseRefiner.measure` gives the error of each interpolated frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from codec.bitstream.params import pose_inter_bits
from codec.frame import Frame
from codec.synthesis.animator import FaceAnimator
from codec.synthesis.warp import inverse_affines, rasterise

#: Widest picture (pixels) the search works on; wider frames are reduced by an integer factor.
#: Measured on the shared clips: 88 and 176 give face-region PSNRs within 0.05 dB.
SEARCH_WIDTH = 88
#: Steps (in quantiser levels) a move may take on one parameter.
MOVES = (1, -1)
#: Lagrange multiplier of the search's rate term, in squared grey levels per pixel of the box
#: per bit of the coded pose: a move must buy that much error to spend a bit.  Large enough
#: that a still clip's pose does not drift by a step.
LAMBDA = 0.5
#: Most moves to a neighbouring pose per frame.
DEFAULT_ROUNDS = 2


def reduce(plane: np.ndarray, factor: int) -> np.ndarray:
    """A plane reduced by an integer factor (area average); the plane itself for factor 1."""
    if factor == 1:
        return plane
    h, w = plane.shape
    return cv2.resize(plane, (w // factor, h // factor), interpolation=cv2.INTER_AREA)


def to_reduced(points: np.ndarray, factor: int) -> np.ndarray:
    """Pixel coordinates (pixel centres at integers) in a picture reduced by ``factor``."""
    return (points + 0.5) / factor - 0.5


class PoseRefiner:
    """Chooses each frame's pose levels by synthesis, for one keyframe's animator.

    Parameters
    ----------
    animator : FaceAnimator
        The encoder's copy of the decoder's synthesis for the current keyframe.
    pose_steps : ndarray, shape (5,)
        Quantiser steps of (θx, θy, θz) in radians and (Tx, Ty) in pixels.
    rounds : int
        Most moves to a neighbouring pose per frame (0: only pick the best start).
    """

    def __init__(self, animator: FaceAnimator, pose_steps: np.ndarray, rounds: int = DEFAULT_ROUNDS):
        if rounds < 0:
            raise ValueError("rounds must be at least 0")
        self.animator, self.steps, self.rounds = animator, np.asarray(pose_steps, np.float64), rounds
        self.factor = max(1, -(-animator.renderer.y.shape[1] // SEARCH_WIDTH))
        self.retexture()
        self.n_face = len(animator.rest)
        self._last_tracked: np.ndarray | None = None

    def retexture(self) -> None:
        """Search against the animator's texture: the keyframe, or the base picture it was last
        given (:meth:`codec.synthesis.animator.FaceAnimator.retexture`)."""
        renderer = self.animator.renderer
        self.texture = reduce(renderer.y, self.factor)
        self.src = to_reduced(renderer.src, self.factor)
        self.triangles = renderer.triangles

    def _vertices(self, skin: np.ndarray, levels: np.ndarray) -> np.ndarray:
        """The mesh (..., M, 2) in search-picture pixels for pose levels (..., 5)."""
        return to_reduced(self.animator.place(skin, levels * self.steps), self.factor)

    def _box(self, vertices: np.ndarray) -> tuple[int, int, int, int]:
        """The face's bounding box (x0, y0, x1, y1) in the search picture, clipped to it."""
        h, w = self.texture.shape
        face = vertices[: self.n_face]
        x0, y0 = np.clip(np.floor(face.min(axis=0)).astype(int), 0, (w, h))
        x1, y1 = np.clip(np.ceil(face.max(axis=0)).astype(int) + 1, 0, (w, h))
        return int(x0), int(y0), int(x1), int(y1)

    def _triangle_map(self, vertices: np.ndarray, box) -> tuple[np.ndarray, np.ndarray]:
        """The triangles seen in ``box`` and the box's map of them (-1: none)."""
        _, valid = inverse_affines(self.src, vertices, self.triangles)
        index = rasterise(vertices, self.triangles, valid, box)
        seen, local = np.unique(index, return_inverse=True)
        local = local.reshape(index.shape).astype(np.int32)
        if seen[0] < 0:
            seen, local = seen[1:], local - 1
        return self.triangles[seen], local

    def errors(self, target, skin, levels, box, triangle_map) -> np.ndarray:
        """Squared luma error (B,) in ``box`` of B candidate pose levels (B, 5)."""
        x0, y0, x1, y1 = box
        triangles, local = triangle_map
        b = len(levels)
        maps, _ = inverse_affines(self.src, self._vertices(skin, levels), triangles)  # (B, T, 2, 3)
        # (B, 6, h, w): each candidate's map coefficients at every pixel of the box
        table = maps.reshape(b, len(triangles), 6).transpose(0, 2, 1).astype(np.float32)
        a = np.take(table, np.maximum(local, 0), axis=2)
        xs = np.arange(x0, x1, dtype=np.float32)[None, :]
        ys = np.arange(y0, y1, dtype=np.float32)[:, None]
        map_x = (a[:, 0] * xs + a[:, 1] * ys + a[:, 2]).reshape(-1, x1 - x0)
        map_y = (a[:, 3] * xs + a[:, 4] * ys + a[:, 5]).reshape(-1, x1 - x0)
        warped = cv2.remap(self.texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        picture = np.where(local >= 0, warped.reshape(b, y1 - y0, x1 - x0), self.texture[y0:y1, x0:x1])
        diff = (picture.astype(np.float32) - target[y0:y1, x0:x1]).reshape(b, -1)
        return np.einsum("bp,bp->b", diff, diff)

    def _scene(self, frame: Frame, skin: np.ndarray, levels: np.ndarray):
        """The search frame, the face's box and its triangle map for the pose ``levels``; None
        when the face has left the picture."""
        target = reduce(frame.y, self.factor).astype(np.float32)
        start = self._vertices(skin, levels)
        box = self._box(start)
        if box[2] - box[0] < 2 or box[3] - box[1] < 2:
            return None
        return target, box, self._triangle_map(start, box)

    def measure(self, frame: Frame, skin: np.ndarray, levels: np.ndarray) -> float | None:
        """The face error of a pose chosen elsewhere: ``levels`` (5,), which may be fractions (a
        frame interpolated between two that carry levels, spec §5.1); None when the face has
        left the picture."""
        scene = self._scene(frame, skin, levels)
        if scene is None:
            return None
        target, box, triangle_map = scene
        error = float(self.errors(target, skin, np.asarray(levels, np.float64)[None], box, triangle_map)[0])
        return float(np.sqrt(error / ((box[2] - box[0]) * (box[3] - box[1]))))

    def choose(self, frame: Frame, skin: np.ndarray, tracked: np.ndarray,
               previous: np.ndarray) -> tuple[np.ndarray, float | None]:
        """Pose levels (5,) for one frame, and their face error (rms luma error in the face's
        box of the reduced picture; None when the face has left the picture).

        Parameters
        ----------
        frame : Frame
            The source frame being coded.
        skin : ndarray, shape (N, 3)
            This frame's face mesh in model coordinates (:meth:`FaceAnimator.targets` of the
            coded coefficients).
        tracked, previous : ndarray, shape (5,), int
            Levels of the tracked pose and of the previous coded frame.  Call once per frame,
            in order: the refiner remembers the tracked levels to carry the previous pose.
        """
        tracked, previous = np.asarray(tracked, np.int64), np.asarray(previous, np.int64)
        motion = tracked - (tracked if self._last_tracked is None else self._last_tracked)
        self._last_tracked = tracked.copy()
        scene = self._scene(frame, skin, tracked)
        if scene is None:  # the face has left the picture
            return tracked, None
        target, box, triangle_map = scene
        lam = LAMBDA * (box[2] - box[0]) * (box[3] - box[1])

        def costs(levels: np.ndarray) -> np.ndarray:  # J = D + λR
            bits = pose_inter_bits(levels - previous)
            return self.errors(target, skin, levels, box, triangle_map) + lam * bits

        moves = np.concatenate([k * np.eye(5, dtype=np.int64) for k in MOVES])
        carried = previous + motion
        # One batch for the starts and the first move's neighbours of the carried pose
        # (usually the best start), then a batch per further move.
        first = np.concatenate([np.stack([tracked, previous, carried]),
                                carried + moves[: len(moves) * min(self.rounds, 1)]])
        cost = costs(first)
        best, best_cost = first[int(np.argmin(cost))], float(cost.min())
        for _ in range(self.rounds - 1):
            neighbours = best + moves
            cost = costs(neighbours)
            if cost.min() >= best_cost:
                break
            best, best_cost = neighbours[int(np.argmin(cost))], float(cost.min())
        rate = lam * float(pose_inter_bits(best - previous))
        return best, float(np.sqrt(max(best_cost - rate, 0.0) / ((box[2] - box[0]) * (box[3] - box[1]))))
