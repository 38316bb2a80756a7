"""Rotation matrices (eqs. 3.1-3.2), their derivatives and orthographic projection (eq. 3.3)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from codec.errors import ModelError
from codec.face.geometry import (
    View,
    fit_view,
    project,
    rotation_angles,
    rotation_jacobian,
    rotation_matrix,
)

angles = st.lists(st.floats(-1.4, 1.4), min_size=3, max_size=3)


@settings(max_examples=50, deadline=None)
@given(angles)
def test_orthonormal_det_one_and_inverse(theta):
    R = rotation_matrix(theta)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation_angles(R), theta, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(angles)
def test_rotation_jacobian_matches_finite_differences(theta):
    rel = np.random.default_rng(0).normal(size=(7, 3))
    scale, h = 2.5, 1e-6
    numeric = []
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        plus = scale * rel @ rotation_matrix(np.add(theta, step))[:2].T
        minus = scale * rel @ rotation_matrix(np.subtract(theta, step))[:2].T
        numeric.append(((plus - minus) / (2 * h)).ravel())
    np.testing.assert_allclose(rotation_jacobian(rel, theta, scale), np.stack(numeric, axis=1), atol=1e-6)


def test_known_quarter_turns():
    q = np.pi / 2
    np.testing.assert_allclose(rotation_matrix([q, 0, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(rotation_matrix([0, q, 0]) @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rotation_matrix([0, 0, q]) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_composition_order_is_rx_ry_rz():
    a, b, c = 0.3, -0.2, 0.5
    R = rotation_matrix([a, b, c])
    composed = rotation_matrix([a, 0, 0]) @ rotation_matrix([0, b, 0]) @ rotation_matrix([0, 0, c])
    np.testing.assert_allclose(R, composed, atol=1e-15)
    other = rotation_matrix([0, 0, c]) @ rotation_matrix([0, b, 0]) @ rotation_matrix([a, 0, 0])
    assert not np.allclose(R, other)


def test_batched_rotation():
    theta = np.random.default_rng(0).uniform(-1, 1, (4, 3))
    batch = rotation_matrix(theta)
    assert batch.shape == (4, 3, 3)
    np.testing.assert_allclose(batch[2], rotation_matrix(theta[2]))


def test_projection_of_known_points():
    view = View(scale=2.0, pivot=[0.0, 0.0, 1.0], origin=[10.0, 20.0])
    pts = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    np.testing.assert_allclose(project(pts, np.zeros(5), view), [[10, 20], [12, 20], [10, 20]])
    # Pivot fixed under rotation; a quarter turn about y brings depth into x (z away: +x).
    got = project(pts, [0.0, np.pi / 2, 0.0, 1.0, -1.0], view)
    np.testing.assert_allclose(got, [[11, 19], [11, 19], [13, 19]], atol=1e-12)
    # In-plane roll by +90 deg maps image +x onto image +y (y down).
    np.testing.assert_allclose(project(pts[1:2], [0, 0, np.pi / 2, 0, 0], view), [[10, 22]],
                               atol=1e-12)


def test_fit_view_recovers_scale_and_origin():
    pts = np.random.default_rng(1).normal(size=(5, 3))
    view = View(scale=3.5, pivot=np.zeros(3), origin=[40.0, 50.0])
    fitted = fit_view(project(pts, np.zeros(5), view), pts, np.zeros(3))
    assert fitted.scale == pytest.approx(3.5)
    np.testing.assert_allclose(fitted.origin, [40.0, 50.0])


def test_view_rejects_bad_scale():
    with pytest.raises(ModelError):
        View(scale=0.0, pivot=np.zeros(3), origin=np.zeros(2))
    with pytest.raises(ModelError):
        View(scale=1.0, pivot=[np.nan, 0, 0], origin=np.zeros(2))
