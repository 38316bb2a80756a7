"""tools/make_variant.py: a variant of a shared clip written out as a clip with its landmarks.

What it writes must read back as the variant itself (the frames load_variant makes, the points
variant_points moves), and the tools that take a clip and its landmarks must take it: the face
box the peer comparison measures in lies inside the variant's frame, around its face.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import REPO, SHARED_DATA, landmarks, shared_variant

from codec.bench.face_box import face_box_from_landmarks, landmarks_beside
from codec.files.y4m import Y4MReader

if str(REPO / "tools") not in sys.path:
    sys.path.insert(0, str(REPO / "tools"))
import make_variant  # noqa: E402  (tools/make_variant.py)


def test_a_mirrored_half_size_suzie_reads_back_as_the_variant(tmp_path):
    frames, keypoints5 = shared_variant("suzie_qcif_120f", "half+mirror")
    path = make_variant.make_variant("suzie_qcif_120f", "half+mirror", SHARED_DATA, tmp_path)

    with Y4MReader(path) as reader:
        written = list(reader)
        assert (reader.info.width, reader.info.height) == (88, 72)
    assert len(written) == len(frames) == 120
    assert all(np.array_equal(a.y, b.y) and np.array_equal(a.v, b.v) for a, b in zip(written, frames))

    marks = landmarks_beside(path)
    assert marks is not None
    with np.load(marks) as got:
        assert (int(got["width"]), int(got["height"])) == (88, 72)
        np.testing.assert_allclose(got["keypoints5"], keypoints5, atol=1e-4)
        mesh = got["landmarks"]
    ref = landmarks("suzie_qcif_120f")["landmarks"]
    # halved (pixel centres: x' + 0.5 = (x + 0.5) / 2), then mirrored (x'' = 87 - x'); the mesh
    # keeps its point order
    half_x, half_y = (np.nanmean(ref[..., 0]) + 0.5) / 2 - 0.5, (np.nanmean(ref[..., 1]) + 0.5) / 2 - 0.5
    np.testing.assert_allclose(np.nanmean(mesh[..., 0]), 87 - half_x, atol=0.01)
    np.testing.assert_allclose(np.nanmean(mesh[..., 1]), half_y, atol=0.01)

    x0, y0, x1, y1 = face_box_from_landmarks(marks, 88, 72)
    eyes = keypoints5[:, :2].reshape(-1, 2)
    assert 0 <= x0 < eyes[:, 0].min() and eyes[:, 0].max() < x1 <= 88
    assert 0 <= y0 < eyes[:, 1].min() and eyes[:, 1].max() < y1 <= 72


def test_an_unknown_variant_is_refused_with_the_list(tmp_path, capsys):
    landmarks("suzie_qcif_120f")  # skips without the shared clips
    with pytest.raises(SystemExit) as stop:
        make_variant.main(["suzie_qcif_120f", "sideways", "--out", str(tmp_path)])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "unknown variant 'sideways'" in err and "mirror" in err
    assert not any(tmp_path.iterdir())
