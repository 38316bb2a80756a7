"""The shipped face wireframe and its loader."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import landmarks

from codec.errors import ModelError
from codec.face.model import FEATURE_GROUPS, default_model, load_json

ROOT = Path(__file__).resolve().parents[1]
CONTOURS = ("right_eye", "left_eye", "outer_lips", "inner_lips", "face_outline")


def test_size_ids_and_hash():
    m = default_model()
    assert 100 <= len(m.vertices) <= 200
    assert m.model_id == "facecodec-mp-wire-1"
    assert len(m.content_hash) == 64
    assert m.content_hash == json.loads((ROOT / "codec/face/face_model.json").read_text())["hash"]


def test_clean_triangle_mesh():
    m = default_model()
    t = m.triangles
    assert np.all(t[:, 0] != t[:, 1]) and np.all(t[:, 1] != t[:, 2]) and np.all(t[:, 0] != t[:, 2])
    assert set(np.unique(t)) == set(range(len(m.vertices)))  # no stray vertex
    pairs = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, uses = np.unique(pairs, axis=0, return_counts=True)
    assert uses.max() == 2  # manifold
    a, b, c = (m.vertices[t[:, k], :2] for k in range(3))
    area = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    assert np.all(area > 0)  # consistent winding, no degenerate triangle
    # Disk with one hole (the mouth): V - E + F = 0; edges are the unique pairs.
    assert len(m.vertices) - len(m.edges) + len(t) == 0
    assert np.all(m.edges[:, 0] < m.edges[:, 1])


def test_groups_are_closed_ordered_contours():
    m = default_model()
    for name in CONTOURS + FEATURE_GROUPS:
        assert name in m.groups
    edges = {tuple(e) for e in m.edges}
    for name in ("inner_lips", "face_outline"):  # boundary contours follow mesh edges
        ids = m.groups[name]
        for i, j in zip(ids, np.roll(ids, -1)):
            assert (min(i, j), max(i, j)) in edges
    # Mouth corners are the ends of the outer lip contour; the nose is in front (z < 0).
    f = m.feature_points()
    assert f[2, 2] < f[[0, 1, 3, 4], 2].min()
    assert f[0, 0] < f[1, 0] and f[3, 0] < f[4, 0]  # subject's right = image left


def test_feature_points_match_reference_definition():
    """Model P1..P5 from MediaPipe indices, as ../shared/data/README.md defines keypoints5."""
    m = default_model()
    mp = {int(i): k for k, i in enumerate(m.mediapipe_index)}
    eye_r = [33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246]
    eye_l = [362, 382, 381, 380, 374, 373, 390, 249, 263, 466, 388, 387, 386, 385, 384, 398]
    v = m.vertices
    expect = np.stack([v[[mp[i] for i in eye_r]].mean(0), v[[mp[i] for i in eye_l]].mean(0),
                       v[mp[1]], v[mp[61]], v[mp[291]]])
    np.testing.assert_allclose(m.feature_points(), expect)
    np.testing.assert_allclose(m.feature_points().mean(0), 0.0, atol=1e-5)  # model centre


@pytest.mark.parametrize("clip", ["akiyo_cif_60f", "foreman_qcif_100f", "suzie_qcif_120f"])
def test_groups_reproduce_reference_keypoints(clip):
    """Group means of the reference landmarks (via mediapipe_index) are keypoints5, and a
    frontal affine fit of the mesh to the first frame's landmarks leaves small residuals."""
    m = default_model()
    ref = landmarks(clip)
    target = ref["landmarks"][0, :468].astype(np.float64)[m.mediapipe_index]
    points5 = np.stack([target[m.groups[g]].mean(0) for g in FEATURE_GROUPS])
    np.testing.assert_allclose(points5, ref["keypoints5"][0], atol=1e-3)
    A = np.column_stack([m.vertices[:, :2], np.ones(len(target))])
    coef, *_ = np.linalg.lstsq(A, target, rcond=None)
    rms = np.sqrt(np.mean(np.sum((A @ coef - target) ** 2, axis=1)))
    assert rms < 0.15 * np.linalg.norm(points5[0] - points5[1])


def test_load_json_rejects_damage(tmp_path):
    data = json.loads((ROOT / "codec/face/face_model.json").read_text())
    data["vertices"][0][0] += 1.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(ModelError, match="hash"):
        load_json(bad)
    bad.write_text("{not json")
    with pytest.raises(ModelError):
        load_json(bad)
    del data["triangles"]
    bad.write_text(json.dumps(data))
    with pytest.raises(ModelError):
        load_json(bad)

