"""The face model encoder and decoder share: wireframe, feature groups, pose geometry.

``default_model()`` is the shipped wireframe (:mod:`codec.face.model`), :func:`mesh_edges` its
spring list, :mod:`codec.face.geometry` holds the rotation (eqs. 3.1-3.2), its derivatives and the
orthographic projection (eq. 3.3), and :mod:`codec.face.fit` the model fitted to a keyframe.
"""

from codec.face.geometry import View, fit_view, project, rotation_angles, rotation_jacobian, rotation_matrix
from codec.face.model import FEATURE_GROUPS, FaceModel, default_model, load_json, mesh_edges

__all__ = ["FEATURE_GROUPS", "FaceModel", "View", "default_model", "fit_view", "load_json",
           "mesh_edges", "project", "rotation_angles", "rotation_jacobian", "rotation_matrix"]
