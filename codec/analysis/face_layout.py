"""Which points and which contours the face tracker follows, named by the face model's groups.

The five feature points are in the order of :data:`codec.face.model.FEATURE_GROUPS` (right-eye
centre, left-eye centre, nose tip, right mouth corner, left mouth corner; the subject's right is
the image left); the tracked contours are the groups of :data:`codec.face.fit.TRACKED_GROUPS`,
vertex for vertex.  Points are float64 (M, 2) arrays of (x, y) frame pixels.

The model's groups name the mouth-corner vertices (``right_mouth_corner``,
``left_mouth_corner``), which are vertices of ``outer_lips``; ``inner_lips`` is ordered as
``outer_lips`` (tools/make_face_model.py), so its corners are at the same positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codec.analysis import affine
from codec.analysis.model_fit import similarity
from codec.errors import ModelError
from codec.face.model import FEATURE_GROUPS, FaceModel

__all__ = ["CONTOUR_DRIVERS", "EYES", "EYE_OF_CONTOUR", "INNER_CORNERS", "LEFT_CORNER", "LEFT_EYE",
           "MOUTH_CORNERS", "NOSE_TIP", "POINTS_FROM_3D", "RIGHT_CORNER", "RIGHT_EYE", "FaceLayout"]

RIGHT_EYE, LEFT_EYE, NOSE_TIP, RIGHT_CORNER, LEFT_CORNER = (
    FEATURE_GROUPS.index(g) for g in ("right_eye", "left_eye", "nose_tip", "right_mouth_corner",
                                      "left_mouth_corner"))
#: The two eye centres and the two mouth corners, as slices of the five points.
EYES = slice(RIGHT_EYE, LEFT_EYE + 1)
MOUTH_CORNERS = slice(RIGHT_CORNER, LEFT_CORNER + 1)
#: The eye point each eye contour is centred on (the reference eye centre is the contour's mean).
EYE_OF_CONTOUR = {"right_eye": RIGHT_EYE, "left_eye": LEFT_EYE}
#: The feature points whose local motion shifts each tracked contour.
CONTOUR_DRIVERS = {"right_eye": (RIGHT_EYE,), "left_eye": (LEFT_EYE,),
                   "outer_lips": (RIGHT_CORNER, LEFT_CORNER), "inner_lips": (RIGHT_CORNER, LEFT_CORNER)}
#: The points the pose network is given from the 3-D rigid prediction instead of their own
#: measurement (see :mod:`codec.analysis.face_tracker`, step 4): the nose tip and mouth corners.
POINTS_FROM_3D = (NOSE_TIP, RIGHT_CORNER, LEFT_CORNER)
#: The inner lip contour's corners start at this fraction of the mouth corners' distance from
#: their midpoint: a start shape set by hand, just inside the corners, that the snake refines
#: (in the face model itself the inner corners lie at 0.88 of the outer ones' distance).
INNER_CORNERS = 0.92


@dataclass(frozen=True)
class FaceLayout:
    """Where the mouth corners lie within the lip contours of a face model.

    Attributes
    ----------
    lip_corners : (int, int)
        Positions, within ``outer_lips`` and ``inner_lips``, of the right and left corner vertices.
    """

    lip_corners: tuple[int, int]

    @classmethod
    def of(cls, model: FaceModel) -> "FaceLayout":
        """The layout of ``model``; ModelError when its outer lips lack the corner vertices."""
        outer = [int(v) for v in model.groups["outer_lips"]]
        try:
            corners = tuple(outer.index(int(model.groups[g][0]))
                            for g in ("right_mouth_corner", "left_mouth_corner"))
        except (KeyError, ValueError):
            raise ModelError(f"face model {model.model_id!r}: the mouth-corner vertices are not on "
                             "its outer lip contour") from None
        return cls(lip_corners=corners)

    def start_shape(self, group: str, contour: np.ndarray, points5: np.ndarray) -> np.ndarray:
        """The model's contour of ``group`` (keyframe pixels) moved onto the feature points.

        An eye contour is shifted so that its mean is the eye point; a lip contour is moved by
        the similarity taking its corner vertices onto the mouth corners (the inner lips' onto
        the points :data:`INNER_CORNERS` of the way from the corners' midpoint to them).
        """
        if group in EYE_OF_CONTOUR:
            return contour + (points5[EYE_OF_CONTOUR[group]] - contour.mean(0))
        src = contour[list(self.lip_corners)]
        corners = points5[MOUTH_CORNERS]
        if group == "outer_lips":
            dst = corners
        else:
            mid = corners.mean(0)
            dst = mid + (corners - mid) * INNER_CORNERS
        s, ang, t = similarity(src, dst)
        return affine.apply(affine.similarity_matrix(s, ang, t), contour)

    def pin(self, contours: dict[str, np.ndarray], points5: np.ndarray) -> dict[str, np.ndarray]:
        """The contours made to agree with the points (a new dict).

        Eye contours are centred on the eye centres (the reference eye centre is the contour
        mean) and the outer lips' corner vertices put on the mouth corners; the inner lips' lie
        inside the mouth corners and stay where the snake put them.
        """
        out = dict(contours)
        for g, i in EYE_OF_CONTOUR.items():
            out[g] = contours[g] - contours[g].mean(0) + points5[i]
        lips = contours["outer_lips"].copy()
        lips[list(self.lip_corners)] = points5[MOUTH_CORNERS]
        out["outer_lips"] = lips
        return out
