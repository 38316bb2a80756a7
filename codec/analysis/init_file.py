"""The init file (``--init FILE.json``): a keyframe's feature points given by hand.

A JSON object giving the keyframe's points by hand; only ``points5`` is required::

    {
      "points5": [[x, y], [x, y], [x, y], [x, y], [x, y]],
      "contours": {"right_eye": [[x, y], ...], "outer_lips": [[x, y], ...]}
    }

``points5``: the five feature points in the order of :data:`codec.face.model.FEATURE_GROUPS`
(right-eye centre, left-eye centre, nose tip, right mouth corner, left mouth corner; the
subject's right is the image left), frame pixels.  ``comment`` (optional): any string, ignored.
``contours`` (optional): for any of ``right_eye``, ``left_eye``, ``outer_lips``, ``inner_lips``
(:data:`codec.face.fit.TRACKED_GROUPS`), the contour vertex for vertex with
the face model's group (16 points for an eye, 20 for a lip contour), used as the initial snake
instead of the model's own contour.  Unknown keys are an error, so a typo is not ignored.
:func:`load_init` reads and validates the file; :func:`check_init` validates such a dict.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from codec.errors import AnalysisError
from codec.face.fit import TRACKED_GROUPS

__all__ = ["INIT_CONTOUR_GROUPS", "INIT_KEYS", "check_init", "load_init"]

#: Keys an init file may hold.
INIT_KEYS = ("points5", "contours", "comment")
#: Contour groups an init file may give: the tracked ones.
INIT_CONTOUR_GROUPS = TRACKED_GROUPS


def _points(value, shape, what: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise AnalysisError(f"init: {what} must be a list of [x, y] numbers") from None
    if p.shape != shape or not np.all(np.isfinite(p)):
        raise AnalysisError(f"init: {what} must be {shape[0]} finite [x, y] pairs, got shape {p.shape}")
    return p


def check_init(init: dict, group_sizes: dict[str, int] | None = None) -> dict:
    """Validate an init dict (see the module docstring); returns it with numpy arrays."""
    if not isinstance(init, dict):
        raise AnalysisError("init: expected a JSON object with a 'points5' list")
    unknown = sorted(set(init) - set(INIT_KEYS))
    if unknown:
        raise AnalysisError(f"init: unknown keys {unknown}; allowed: {list(INIT_KEYS)}")
    if "points5" not in init:
        raise AnalysisError("init: 'points5' (five [x, y] points) is required")
    out = {"points5": _points(init["points5"], (5, 2), "points5")}
    p = out["points5"]
    if np.hypot(*(p[1] - p[0])) < 2.0:
        raise AnalysisError("init: the two eye centres are less than 2 px apart")
    contours = init.get("contours", {})
    if not isinstance(contours, dict):
        raise AnalysisError("init: 'contours' must be an object of group -> points")
    out["contours"] = {}
    for g, pts in contours.items():
        if g not in INIT_CONTOUR_GROUPS:
            raise AnalysisError(f"init: contour group {g!r} is not one of {list(INIT_CONTOUR_GROUPS)}")
        n = (group_sizes or {}).get(g, len(pts) if isinstance(pts, list) else -1)
        out["contours"][g] = _points(pts, (n, 2), f"contour {g!r}")
    return out


def load_init(path) -> dict:
    """Read an init file (format in the module docstring); AnalysisError if it is malformed."""
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise AnalysisError(f"{path}: cannot read init file ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise AnalysisError(f"{path}: init file is not JSON ({exc})") from None
    try:
        return check_init(data)
    except AnalysisError as exc:
        raise AnalysisError(f"{path}: {exc}") from None
