"""Animating the face model from decoded parameters (thesis ch. 4): the decoder's synthesis.

Each frame, the decoded contour coefficients move the eye and lip vertices of the virtual
layer; the two-layer spring mesh (§4.6.1) lets the skin relax around them; the pose rotates and
translates the deformed mesh, which is projected orthographically (eq. 3.3); and the keyframe
is texture-mapped from the keyframe mesh onto the result.  See :mod:`codec.face.fit` for the
geometry both sides share.
"""

from __future__ import annotations

import numpy as np

from codec.face.fit import TRACKED_GROUPS, KeyframeFit, contour_displacements, keyframe_mesh, keyframe_points, pose_points
from codec.face.model import FaceModel
from codec.synthesis.springs import SpringParams, TwoLayerMesh
from codec.synthesis.warp import FaceRenderer
from codec.y4m import Frame


class FaceAnimator:
    """Renders frames of one keyframe's face for (pose, contour coefficients).

    Parameters
    ----------
    keyframe : Frame
        The decoded keyframe picture: the texture.
    model : FaceModel
        The face model the stream names.
    fit : KeyframeFit
        Where the model lies in the keyframe (decoded from the KEYFRAME packet).
    chroma : str
        The stream's 4:2:0 siting tag (C420jpeg by default).
    springs : SpringParams
        Mesh constants (the defaults are the decoder's).
    """

    def __init__(self, keyframe: Frame, model: FaceModel, fit: KeyframeFit, chroma: str = "420jpeg",
                 springs: SpringParams = SpringParams()):
        self.model, self.fit = model, fit
        self.rest = keyframe_mesh(model, fit)
        self.mesh = TwoLayerMesh(self.rest, model.edges, springs)
        self.driven = np.zeros(len(self.rest), bool)
        for group in TRACKED_GROUPS:
            self.driven[model.groups[group]] = True
        siting = "420mpeg2" if chroma == "420mpeg2" else "420jpeg"
        self.renderer = FaceRenderer(keyframe.y, keyframe.u, keyframe.v, keyframe_points(model, fit), model.triangles, siting=siting)

    def vertices(self, pose: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
        """Image positions (N, 2) of the mesh for one frame (advances the spring mesh one frame)."""
        targets = self.rest + contour_displacements(self.model, self.fit, coeffs)
        skin = self.mesh.relax(targets, self.driven)
        return pose_points(skin, pose, self.fit.origin)

    def render(self, pose: np.ndarray, coeffs: np.ndarray) -> Frame:
        """The next frame's picture."""
        return Frame(*self.renderer.render(self.vertices(pose, coeffs)))
