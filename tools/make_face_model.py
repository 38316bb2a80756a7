"""Regenerate codec/face/face_model.json from MediaPipe's canonical face model.

Usage::

    python tools/make_face_model.py [--obj ../shared/models/canonical_face_model.obj]
                                    [--out codec/face/face_model.json] [--fill 40]

The wireframe keeps the vertices the codec tracks (both eye contours, outer and inner lip
contours, nose tip, face outline, eyebrows, nose ridge) and adds ``--fill`` further vertices by
farthest-point sampling of the remaining canonical vertices, so cheeks and forehead are covered
at Candide density.  Triangles come from a Delaunay triangulation of the frontal (x, y)
projection; triangles outside the face outline and inside the mouth opening are dropped, so the
lips can part.  The script is deterministic: the same .obj gives a byte-identical file.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import cv2
import numpy as np

from codec.face.model import FEATURE_GROUPS, FaceModel, content_hash

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"

MODEL_ID = "facecodec-mp-wire-1"

# MediaPipe Face Mesh indices; contours are ordered and closed (last joins first).
GROUPS_MP = {
    # Subject's right eye (image left), the 16 points ../shared/data/README.md averages.
    "right_eye": [33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246],
    "left_eye": [362, 382, 381, 380, 374, 373, 390, 249, 263, 466, 388, 387, 386, 385, 384, 398],
    "outer_lips": [61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291,
                   409, 270, 269, 267, 0, 37, 39, 40, 185],
    "inner_lips": [78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308,
                   415, 310, 311, 312, 13, 82, 81, 80, 191],
    "nose_tip": [1],
    "right_mouth_corner": [61],
    "left_mouth_corner": [291],
    "face_outline": [10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379,
                     378, 400, 377, 152, 148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127,
                     162, 21, 54, 103, 67, 109],
    "right_brow": [46, 53, 52, 65, 55, 70, 63, 105, 66, 107],
    "left_brow": [276, 283, 282, 295, 285, 300, 293, 334, 296, 336],
    "nose_ridge": [168, 6, 197, 195, 5, 4, 2, 98, 327, 64, 294],
}
DESCRIPTION = {
    "right_eye": "subject's right eye contour (image left), ordered, closed",
    "left_eye": "subject's left eye contour (image right), ordered, closed",
    "outer_lips": "outer lip contour from the right mouth corner, lower lip first; closed",
    "inner_lips": "inner lip contour (mouth opening), ordered as outer_lips; closed",
    "nose_tip": "nose tip (feature point P3)",
    "right_mouth_corner": "right mouth corner (P4)",
    "left_mouth_corner": "left mouth corner (P5)",
    "face_outline": "face silhouette from the forehead top, ordered, closed",
    "right_brow": "right eyebrow",
    "left_brow": "left eyebrow",
    "nose_ridge": "nose bridge, ridge and wings",
}


def read_obj(path: Path) -> np.ndarray:
    """Return the (468, 3) vertex array of a Wavefront .obj file."""
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


def farthest_points(points: np.ndarray, chosen: list[int], count: int) -> list[int]:
    """Greedy farthest-point sampling of ``count`` more indices of ``points``."""
    dist = np.min(np.linalg.norm(points[:, None] - points[chosen][None], axis=2), axis=1)
    extra = []
    for _ in range(count):
        i = int(np.argmax(dist))
        extra.append(i)
        dist = np.minimum(dist, np.linalg.norm(points - points[i], axis=1))
    return extra


def delaunay(xy: np.ndarray) -> np.ndarray:
    """Delaunay triangles (T, 3) of 2-D points, as indices into ``xy``."""
    lo, hi = xy.min(0) - 1.0, xy.max(0) + 1.0
    sub = cv2.Subdiv2D((float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])))
    for p in xy:
        sub.insert((float(p[0]), float(p[1])))
    tris = []
    for t in sub.getTriangleList().reshape(-1, 3, 2):
        d = np.linalg.norm(xy[None] - t[:, None], axis=2)
        idx = d.argmin(1)
        if np.all(d[np.arange(3), idx] < 1e-4):
            tris.append(idx)
    return np.asarray(tris, dtype=np.int64)


def inside(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Boolean mask: which ``pts`` lie inside the closed polygon ``poly``."""
    contour = poly.astype(np.float32).reshape(-1, 1, 2)
    return np.array([cv2.pointPolygonTest(contour, (float(x), float(y)), False) > 0
                     for x, y in pts])


def build(obj: Path, fill: int) -> dict:
    """Build the wireframe as a JSON-ready dict."""
    canon = read_obj(obj)
    # Model axes: x to the image right, y down, z away from the camera (OpenCV camera axes).
    canon = canon * np.array([1.0, -1.0, -1.0])
    chosen: list[int] = []
    for ids in GROUPS_MP.values():
        chosen += [i for i in ids if i not in chosen]
    chosen += farthest_points(canon, chosen, fill)
    local = {mp: k for k, mp in enumerate(chosen)}
    groups = {name: [local[i] for i in ids] for name, ids in GROUPS_MP.items()}
    verts = canon[chosen]
    # Origin at the model centre: the centroid of the five feature points P1..P5.  About this
    # point the pose translation is the mean displacement of P1..P5, independent of rotation.
    centre = np.mean([verts[groups[g]].mean(0) for g in FEATURE_GROUPS], axis=0)
    verts = np.round(verts - centre, 6) + 0.0

    tris = delaunay(verts[:, :2])
    cent = verts[tris][:, :, :2].mean(1)
    keep = inside(verts[groups["face_outline"], :2], cent)
    keep &= ~inside(verts[groups["inner_lips"], :2], cent)
    tris = tris[keep]
    # Consistent winding: counter-clockwise as seen on screen (y down), i.e. positive area.
    a, b, c = (verts[tris[:, k], :2] for k in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    tris[cross < 0] = tris[cross < 0][:, [0, 2, 1]]
    tris = tris[np.lexsort(tris.T[::-1])]

    model = FaceModel(model_id=MODEL_ID, vertices=verts, triangles=tris,
                      mediapipe_index=np.asarray(chosen), groups=groups)
    return {
        "id": MODEL_ID,
        "hash": content_hash(model),
        "description": "facecodec face wireframe derived from MediaPipe's canonical face model; "
                       "regenerate with tools/make_face_model.py",
        "licence": "Apache-2.0, derived from MediaPipe canonical_face_model.obj; see "
                   "LICENSE.mediapipe-Apache-2.0.txt and NOTICE.txt beside this file",
        "axes": "x to the image right (subject's left), y down, z away from the camera; "
                "right-handed; origin at the model centre, the centroid of the five feature points",
        "units": "canonical-model units (about 1 cm)",
        "vertices": verts.tolist(),
        "mediapipe_index": [int(i) for i in chosen],
        "triangles": tris.tolist(),
        "groups": groups,
        "group_description": DESCRIPTION,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--obj", type=Path, default=SHARED / "models" / "canonical_face_model.obj")
    parser.add_argument("--out", type=Path, default=ROOT / "codec" / "face" / "face_model.json")
    parser.add_argument("--fill", type=int, default=40)
    args = parser.parse_args()
    data = build(args.obj, args.fill)
    text = json.dumps(data, indent=1)
    # One line per innermost list (a vertex, a triangle, a group) keeps the file readable.
    text = re.sub(r"\[\s+([^\[\]{}]+?)\s+\]", lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
    args.out.write_text(text + "\n")
    print(f"{args.out}: {len(data['vertices'])} vertices, {len(data['triangles'])} triangles, "
          f"hash {data['hash']}")


if __name__ == "__main__":
    main()
