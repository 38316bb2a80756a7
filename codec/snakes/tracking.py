"""Tracking a contour across frames with the centre-of-gravity prediction of §2.7 (eq. 2.23-2.24).

Each frame's snake starts from the previous frame's result shifted by the predicted motion of its
centre of gravity, ``g_e(t + 1) = (g(t) - g(t - 1)) + g(t)``, so a feature moving a few pixels per
frame is not captured by the pupil or eyebrow edges on its way (§2.7).  Points are float64 (M, 2)
arrays of (x, y) in frame pixels.

A library entry point: the thesis experiments use it (tools/snake_experiments.py, experiment (e):
an eye moving under a brow, with and without the prediction).  The face tracker does not track
single contours this way: it applies the same constant-velocity prediction to the similarity of
the whole face region (:func:`codec.analysis.rigid_motion.follow_face`) and starts each contour
from the keyframe's shape under it.

Public API
----------
centre_of_gravity(points) -> (2,)                      eq. 2.23
predict_centre(g_now, g_prev) -> (2,)                  eq. 2.24
SnakeTracker(snake, initial)                           one contour, one :class:`Snake`
SnakeTracker.predict() -> (M, 2)                       start contour for the next frame
SnakeTracker.update(field) -> SnakeResult              fit in the next frame's potential field

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, §2.7.
.. [2] F. Leymarie and M. D. Levine, "Tracking deformable objects in the plane using an active
   contour model", IEEE Trans. Pattern Anal. Mach. Intell., 15(6):617-634, 1993.
"""

from __future__ import annotations

import numpy as np

from codec.snakes.geometry import check_points
from codec.snakes.nearest_edge import NearestEdgeField
from codec.snakes.potential import PotentialField
from codec.snakes.snake import Snake, SnakeResult

__all__ = ["SnakeTracker", "centre_of_gravity", "predict_centre"]


def centre_of_gravity(points: np.ndarray) -> np.ndarray:
    """Mean of the snake points, eq. 2.23."""
    return np.asarray(points, dtype=np.float64).mean(axis=0)


def predict_centre(g_now: np.ndarray, g_prev: np.ndarray | None) -> np.ndarray:
    """Estimated next centre of gravity, eq. 2.24 (first-order Taylor); ``g_now`` if no history."""
    g_now = np.asarray(g_now, dtype=np.float64)
    return g_now if g_prev is None else 2.0 * g_now - np.asarray(g_prev, dtype=np.float64)


class SnakeTracker:
    """Track one contour through a sequence: ``tracker.update(field_of_frame)`` per frame.

    Parameters
    ----------
    snake : Snake
        The snake (and parameters) fitted in every frame; its matrix inverse is reused.
    initial : (M, 2) array
        Start contour in the first frame.
    """

    def __init__(self, snake: Snake, initial: np.ndarray):
        self.snake = snake
        self.points = check_points(initial)
        self._g_prev: np.ndarray | None = None   # centre of the result before the last one
        self._fitted = False                      # whether self.points is a fit result

    def predict(self) -> np.ndarray:
        """The last contour shifted by the predicted motion of its centre of gravity."""
        g = centre_of_gravity(self.points)
        return self.points + (predict_centre(g, self._g_prev) - g)

    def update(self, field: PotentialField | NearestEdgeField) -> SnakeResult:
        """Fit the snake in ``field`` from :meth:`predict` and remember the result.

        The predicted contour is clamped to the field's area (a prediction may overshoot the frame
        border); the fit itself raises AnalysisError on bad points.
        """
        x0, y0, x1, y1 = field.bounds
        start = np.clip(self.predict(), (x0, y0), (x1, y1))
        result = self.snake.fit(field, start)
        self._g_prev = centre_of_gravity(self.points) if self._fitted else None
        self._fitted = True
        self.points = result.points
        return result
