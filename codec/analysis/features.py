"""Per-feature potential fields and snakes for the eyes and lips (thesis §2.7).

§2.7 found the Sobel operator best for the eye boundaries and the horizontal-edge operator best
for the lips; each tracked contour gets its own potential field (eq. 2.13-2.14) computed on an
upsampled region of interest around it, so that a 10 px QCIF eye is located to a fraction of a
pixel, and its own :class:`~codec.snakes.snake.Snake`.

Points are float64 (M, 2) arrays of (x, y) frame pixels.  Contours are those of the face model's
groups (:data:`codec.face.fit.TRACKED_GROUPS`), vertex for vertex, closed.

Correspondence: a free snake slides its points along the contour (and shrinks, §2.6), which
would break the vertex-for-vertex link with the model.  :meth:`FeatureSnakes.refine` therefore
keeps only the component of each point's motion along the start contour's normal, capped at
``max_move`` frame pixels: the snake decides *where the edge is*, the model keeps *which vertex
is which*.

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, §2.7.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codec.errors import AnalysisError
from codec.snakes.geometry import unit_normals
from codec.snakes.potential import PotentialField, potential_field
from codec.snakes.snake import Snake, SnakeParams

__all__ = ["EDGE_OPERATOR", "FeatureSnakes", "SnakeFit"]

#: Edge operator of each tracked group's potential field (§2.7).
#: Snake steps per frame and distance transform of the fields (see codec.snakes.potential).
SNAKE_STEPS = 8
DISTANCE = "chamfer"
#: Grid pixels between the eyes the fields are computed at (upsampling = round(GRID_IOD / iod)).
GRID_IOD = 70.0
#: Largest normal move of a contour point away from its start (the keyframe contour carried by
#: the face motion), fraction of the inter-ocular distance.  Kept small: more freedom moved the
#: contours further from the reference ones, as the edges the snakes find (lashes, lid shadow,
#: the mouth slit) are not where the reference draws the lids and lips.
MOVE_EYE = 0.03
MOVE_LIPS = 0.04
EDGE_OPERATOR = {"right_eye": "sobel", "left_eye": "sobel", "outer_lips": "horizontal", "inner_lips": "horizontal"}


@dataclass
class SnakeFit:
    """One refined contour: points (n, 2), mean potential P on them (eq. 2.21), iterations."""

    points: np.ndarray
    energy: float
    iterations: int


class FeatureSnakes:
    """Potential fields and snakes for the tracked groups of a face of a given size.

    Parameters
    ----------
    iod : float
        Inter-ocular distance of the face in frame pixels; margins, σ and the upsampling factor
        follow it (so QCIF and CIF faces are treated alike).
    groups : iterable of str
        Groups to handle (keys of :data:`EDGE_OPERATOR`).
    """

    def __init__(self, iod: float, groups=tuple(EDGE_OPERATOR)):
        if not (np.isfinite(iod) and iod > 2):
            raise AnalysisError(f"face too small to track: inter-ocular distance {iod:.1f} px")
        self.iod = float(iod)
        self.groups = tuple(groups)
        # ~70 grid pixels between the eyes: 3x at QCIF (iod ~27), 2x at CIF (iod ~34)
        self.upsample = int(np.clip(round(GRID_IOD / self.iod), 1, 6))
        u = self.iod / 27.0                                  # frame pixels per QCIF pixel
        self.margin = 0.18 * self.iod
        self.max_move = {"right_eye": MOVE_EYE * self.iod, "left_eye": MOVE_EYE * self.iod,
                         "outer_lips": MOVE_LIPS * self.iod, "inner_lips": MOVE_LIPS * self.iod}
        self.field_args = {
            "sobel": dict(edge="sobel", smooth_sigma=0.7 * u, threshold=0.3, q_sigma=2.0 * u, force_sigma=0.6 * u,
                          distance=DISTANCE),
            "horizontal": dict(edge="horizontal", smooth_sigma=0.8 * u, threshold=0.3, q_sigma=2.0 * u,
                               force_sigma=0.6 * u, distance=DISTANCE),
        }
        params = SnakeParams(alpha=0.05, beta=0.1, max_iter=SNAKE_STEPS, tol=0.03 * u, check_every=4,
                             max_step=0.5 * u, record_energy=False)
        self.snakes = {g: Snake(params) for g in self.groups}

    def field(self, y: np.ndarray, group: str, contour: np.ndarray) -> PotentialField:
        """The group's potential field on a region of interest around ``contour``."""
        x0, y0 = contour.min(axis=0) - self.margin
        x1, y1 = contour.max(axis=0) + self.margin
        roi = (int(np.floor(x0)), int(np.floor(y0)), int(np.ceil(x1 - x0)) + 1, int(np.ceil(y1 - y0)) + 1)
        return potential_field(y, **self.field_args[EDGE_OPERATOR[group]],
                               roi=roi, upsample=self.upsample)

    def refine(self, y: np.ndarray, group: str, start: np.ndarray, field: PotentialField | None = None) -> SnakeFit:
        """Fit the group's snake from ``start`` and keep the capped normal motion (see module doc).

        ``field`` may be given (e.g. shared by the two lip contours, see :meth:`refine_all`).
        Raises AnalysisError when the contour leaves the frame or the region has no edges.
        """
        start = np.asarray(start, dtype=np.float64)
        self._check_inside(y, group, start)
        fld = self.field(y, group, start) if field is None else field
        bx0, by0, bx1, by1 = fld.bounds
        begin = np.clip(start, (bx0, by0), (bx1, by1))
        res = self.snakes[group].fit(fld, begin)
        n = unit_normals(start, True)
        along = np.clip(((res.points - start) * n).sum(axis=1), -self.max_move[group], self.max_move[group])
        pts = start + along[:, None] * n
        _, pot = fld.sample(pts)
        return SnakeFit(points=pts, energy=float(pot.mean() / fld.i_max), iterations=res.iterations)

    @staticmethod
    def _check_inside(y, group, start):
        h, w = y.shape
        if (start.min(axis=0) < 1).any() or start[:, 0].max() > w - 2 or start[:, 1].max() > h - 2:
            raise AnalysisError(f"{group} contour leaves the frame")

    def refine_all(self, y: np.ndarray, starts: dict[str, np.ndarray]) -> dict[str, SnakeFit | None]:
        """Refine several contours; the lip contours share one horizontal-edge field.

        A contour that cannot be refined (it leaves the frame, no edges) maps to None.
        """
        out: dict[str, SnakeFit | None] = {}
        lips = [g for g in ("outer_lips", "inner_lips") if g in starts]
        shared = None
        if len(lips) == 2:
            try:
                both = np.vstack([np.asarray(starts[g], np.float64) for g in lips])
                self._check_inside(y, "lips", both)
                shared = self.field(y, lips[0], both)
            except AnalysisError:
                shared = None
        for g, start in starts.items():
            try:
                out[g] = self.refine(y, g, start, shared if g in lips else None)
            except AnalysisError:
                out[g] = None
        return out
