"""The face wireframe that encoder and decoder share.

Model coordinates are right-handed: x to the image right (the subject's left), y down, z away
from the camera, so an orthographic view along +z maps model (x, y) straight onto image (x, y)
pixels (y down).  The origin is the model centre, the centroid of the five feature points
(:meth:`FaceModel.feature_points`).  Units are those of the
source mesh (about 1 cm for the shipped model).

A model is identified in the bitstream by its id string and its content hash
(:func:`content_hash`, SHA-256 over the vertices, triangles, source indices and groups), so a
decoder can check that it holds the same model as the encoder.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from codec.errors import ModelError

#: Vertex groups whose means are the five feature points P1..P5 of Fig. 3.3, in this order.
FEATURE_GROUPS = ("right_eye", "left_eye", "nose_tip", "right_mouth_corner", "left_mouth_corner")

DEFAULT_MODEL_FILE = "face_model.json"


@dataclass(frozen=True, eq=False)
class FaceModel:
    """A triangle mesh with named vertex groups.

    Attributes
    ----------
    model_id : str
        Name carried in the bitstream header.
    vertices : ndarray, shape (N, 3), float64
        Vertex positions in model coordinates (see the module docstring).
    triangles : ndarray, shape (T, 3), int64
        Vertex indices of each triangle, counter-clockwise on screen (y down).
    mediapipe_index : ndarray, shape (N,), int64
        MediaPipe Face Mesh index each vertex came from (-1 where it has none).
    groups : dict of str to ndarray of int64
        Named vertex groups; contours (eyes, lips, outline) are ordered and closed.
    """

    model_id: str
    vertices: np.ndarray
    triangles: np.ndarray
    mediapipe_index: np.ndarray
    groups: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64)
        t = np.asarray(self.triangles, dtype=np.int64)
        mp = np.asarray(self.mediapipe_index, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise ModelError(f"face model {self.model_id!r}: vertices must be finite (N, 3)")
        if t.ndim != 2 or t.shape[1] != 3 or t.size == 0 or t.min() < 0 or t.max() >= len(v):
            raise ModelError(f"face model {self.model_id!r}: triangles must index the vertices")
        if mp.shape != (len(v),):
            raise ModelError(f"face model {self.model_id!r}: one source index per vertex needed")
        groups = {}
        for name, ids in self.groups.items():
            ids = np.asarray(ids, dtype=np.int64)
            if ids.ndim != 1 or ids.size == 0 or ids.min() < 0 or ids.max() >= len(v):
                raise ModelError(f"face model {self.model_id!r}: group {name!r} is malformed")
            groups[name] = ids
        for name, value in (("vertices", v), ("triangles", t), ("mediapipe_index", mp),
                            ("groups", groups)):
            object.__setattr__(self, name, value)

    @property
    def edges(self) -> np.ndarray:
        """Unique mesh edges (E, 2), each as (i, j) with i < j, sorted: the spring list."""
        return mesh_edges(self.triangles)

    @property
    def content_hash(self) -> str:
        """SHA-256 hex digest of the geometry and groups (see :func:`content_hash`)."""
        return content_hash(self)

    def feature_points(self) -> np.ndarray:
        """The five feature points P1..P5 (5, 3): means of :data:`FEATURE_GROUPS`."""
        missing = [g for g in FEATURE_GROUPS if g not in self.groups]
        if missing:
            raise ModelError(f"face model {self.model_id!r} lacks groups {missing}")
        return np.stack([self.vertices[self.groups[g]].mean(axis=0) for g in FEATURE_GROUPS])


def mesh_edges(triangles) -> np.ndarray:
    """Unique undirected edges of a triangle list.

    Parameters
    ----------
    triangles : array_like of int, shape (T, 3)
        Vertex indices of each triangle.

    Returns
    -------
    ndarray of int64, shape (E, 2)
        Each edge once as (i, j) with i < j, rows sorted.
    """
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    pairs = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def content_hash(model: FaceModel) -> str:
    """SHA-256 over vertices (float64 LE), triangles, source indices (int64 LE) and groups."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(model.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(model.triangles, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(model.mediapipe_index, dtype="<i8").tobytes())
    groups = {k: [int(i) for i in v] for k, v in sorted(model.groups.items())}
    h.update(json.dumps(groups, sort_keys=True, separators=(",", ":")).encode())
    return h.hexdigest()


def load_json(path: str | Path) -> FaceModel:
    """Load a face model JSON file (the format tools/make_face_model.py writes).

    Raises
    ------
    ModelError
        If the file is missing, not JSON, lacks a field, or its stored hash does not match.
    """
    try:
        data = json.loads(Path(path).read_text())
        model = FaceModel(model_id=str(data["id"]), vertices=data["vertices"],
                          triangles=data["triangles"], mediapipe_index=data["mediapipe_index"],
                          groups=data["groups"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ModelError(f"{path}: not a face model file ({exc})") from exc
    if data.get("hash") != model.content_hash:
        raise ModelError(f"{path}: content hash mismatch (file damaged or edited)")
    return model


@cache
def default_model() -> FaceModel:
    """The face model shipped in the package (``codec/face/face_model.json``)."""
    with resources.as_file(resources.files("codec.face") / DEFAULT_MODEL_FILE) as path:
        return load_json(path)
