"""The face model encoder and decoder share: wireframe, feature groups, pose geometry.

``default_model()`` is the shipped wireframe (:mod:`codec.face.model`), ``load_wfm`` reads a
user-supplied Candide ``.wfm`` (:mod:`codec.face.wfm`), and :mod:`codec.face.geometry` holds the
rotation (eqs. 3.1-3.2) and orthographic projection (eq. 3.3).
"""

from codec.face.geometry import (
           View,
           fit_view,
           project,
           rotation_angles,
           rotation_matrix,
)
from codec.face.model import FEATURE_GROUPS, FaceModel, default_model, load_json
from codec.face.wfm import load_wfm

__all__ = ["FEATURE_GROUPS", "FaceModel", "View", "default_model", "fit_view", "load_json",
           "load_wfm", "project", "rotation_angles", "rotation_matrix"]
