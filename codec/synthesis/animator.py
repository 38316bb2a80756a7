"""Animating the face model from decoded parameters (thesis ch. 4): the decoder's synthesis.

Each frame, the decoded contour coefficients move the eye and lip vertices of the virtual
layer; the two-layer spring mesh (§4.6.1) lets the skin relax around them; the pose rotates and
translates the deformed mesh, which is projected orthographically (eq. 3.3); and the keyframe
is texture-mapped from the keyframe mesh onto the result.  See :mod:`codec.face.fit` for the
geometry both sides share.
"""

from __future__ import annotations

import numpy as np

from codec.face.fit import (
    TRACKED_GROUPS,
    KeyframeFit,
    contour_displacements,
    keyframe_mesh,
    pose_points,
)
from codec.face.model import FaceModel
from codec.frame import Frame
from codec.synthesis.springs import SpringParams, TwoLayerMesh
from codec.synthesis.warp import FaceRenderer, signed_areas

#: Rings of extra vertices around the face outline, as multiples of the outline's distance from
#: the model centre: the inner ring moves with the head (hair, ears, jaw), the outer one stays
#: where it is in the keyframe (background), so the head's surroundings stretch smoothly
#: instead of tearing at the outline.  A moving ring at 1.6 carries the hair round the face with
#: the head, and a static ring far out stretches the background over a wide band, so no hard seam
#: shows (face PSNR measured with tools/clip_table.py).
HEAD_RING_MOVING = 1.6
HEAD_RING_STATIC = 3.5


def _band(inner: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """Triangles (2n, 3) joining two closed rings of vertex indices, vertex for vertex."""
    a, b = inner, outer
    a1, b1 = np.roll(a, -1), np.roll(b, -1)
    return np.concatenate([np.stack([a, a1, b1], 1), np.stack([a, b1, b], 1)])


def head_rings(model: FaceModel, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Ring vertices (2n, 3) appended to the keyframe mesh, all triangles, and the first static index.

    The moving ring keeps the outline's depth, so it turns with the head; the static ring's
    positions are never posed.
    """
    outline = model.groups["face_outline"]
    n, base = len(outline), len(rest)
    moving = rest[outline] * [HEAD_RING_MOVING, HEAD_RING_MOVING, 1.0]
    static = rest[outline] * [HEAD_RING_STATIC, HEAD_RING_STATIC, 1.0]
    ring1, ring2 = np.arange(base, base + n), np.arange(base + n, base + 2 * n)
    extra = np.concatenate([_band(outline, ring1), _band(ring1, ring2)])
    vertices = np.concatenate([rest, moving, static])
    # Give the new triangles the winding of the model's own.
    want = np.sign(np.median(signed_areas(vertices[:, :2], model.triangles)))
    flip = np.sign(signed_areas(vertices[:, :2], extra)) != want
    extra[flip] = extra[flip][:, [0, 2, 1]]
    return vertices, np.concatenate([model.triangles, extra]), base + n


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
        self.siting = "420mpeg2" if chroma == "420mpeg2" else "420jpeg"
        self.ringed, self.triangles, self.static_from = head_rings(model, self.rest)
        self.src = self.ringed[:, :2] + fit.origin
        self.renderer = FaceRenderer(keyframe.y, keyframe.u, keyframe.v, self.src, self.triangles, siting=self.siting)

    def targets(self, coeffs: np.ndarray) -> np.ndarray:
        """The virtual layer (N, 3) in model coordinates: the rest mesh with the eye and lip
        vertices moved by the contour coefficients (§4.6.1)."""
        return self.rest + contour_displacements(self.model, self.fit, coeffs)

    def deform(self, coeffs: np.ndarray) -> np.ndarray:
        """The skin layer (N, 3) after one frame of contour motion: the virtual layer pulls and
        the two-layer mesh relaxes (§4.6.1).  Advances the spring mesh one frame."""
        return self.mesh.relax(self.targets(coeffs), self.driven)

    def place(self, skin: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Image positions (..., M, 2) of the deformed mesh under ``pose`` (..., 5) (eq. 3.3):
        the model's N vertices, then the head rings; leading axes of ``pose`` are batch axes."""
        moving = self.ringed[len(skin):self.static_from]
        points = pose_points(np.concatenate([skin, moving]), pose, self.fit.origin)
        static = np.broadcast_to(self.src[self.static_from:], points.shape[:-2] + self.src[self.static_from:].shape)
        return np.concatenate([points, static], axis=-2)

    def vertices(self, pose: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
        """Image positions of the mesh for one frame (advances the spring mesh one frame)."""
        return self.place(self.deform(coeffs), pose)

    def draw(self, vertices: np.ndarray) -> Frame:
        """The picture of the mesh at ``vertices`` (from :meth:`vertices`): the texture warped
        from its mesh onto them and blended over its background."""
        return Frame(*self.renderer.render(vertices))

    def render(self, pose: np.ndarray, coeffs: np.ndarray) -> Frame:
        """The next frame's picture."""
        return self.draw(self.vertices(pose, coeffs))

    def retexture(self, picture: Frame, vertices: np.ndarray) -> None:
        """Texture-map ``picture`` from now on, the mesh lying at ``vertices`` in it.

        A base picture of the appearance channel (spec §4.4) is shown as it is for its own
        frame, whose mesh the parameters place at ``vertices``; the frames after it warp it from
        there (model-based frame interpolation), as they warped the keyframe from the keyframe
        mesh.  The static ring stays where it is in every picture, so the background behind the
        head is the latest picture's.  Triangles turned away from the camera in the picture
        carry no texture (:class:`codec.synthesis.warp.FaceRenderer`).
        """
        self.renderer = FaceRenderer(picture.y, picture.u, picture.v, vertices, self.triangles, siting=self.siting)
