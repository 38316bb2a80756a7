"""The face tracker's rigid-motion step: depth on the keyframe mesh and the 3-D motion fit."""

import numpy as np

from codec.analysis import affine
from codec.analysis.rigid_motion import fit_motion3d, mesh_depth
from codec.face.geometry import rotation_matrix


def test_mesh_depth_is_linear_in_a_triangle_and_nan_off_the_mesh():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    z = np.array([0.0, 10.0, 20.0])
    tri = np.array([[0, 1, 2]])
    pts = np.array([[2.0, 3.0], [40.0, 40.0], [-1.0, -1.0]])
    depth = mesh_depth(xy, z, tri, pts, hole=2.0)
    assert depth[0] == np.float64(8.0)                     # 0 + 0.2 * 10 + 0.3 * 20
    assert np.isnan(depth[1])                              # far off the mesh
    w = 1.0 / (np.linalg.norm(xy - pts[2], axis=1) + 1e-6)    # beside vertex 0: inverse-distance
    np.testing.assert_allclose(depth[2], w @ z / w.sum())       # average of the nearest three


def test_motion3d_recovers_a_known_rotation():
    rng = np.random.default_rng(3)
    origin = np.array([80.0, 60.0])
    src = origin + rng.uniform(-25, 25, (30, 2))
    z = rng.uniform(-10, 10, 30)
    theta, scale, t = np.array([0.12, -0.18, 0.05]), 1.1, np.array([3.0, -2.0])
    X = np.column_stack([src - origin, z])
    dst = scale * X @ rotation_matrix(theta)[:2].T + t + origin
    turn = affine.similarity_matrix(scale, theta[2], np.zeros(2))       # the in-plane part as a start
    m = affine.similarity_matrix(scale, theta[2], origin + t - affine.apply(turn, origin[None])[0])
    motion3d, fitted = fit_motion3d(src, z, dst, m, origin, np.zeros(3))
    np.testing.assert_allclose(fitted, theta, atol=1e-6)
    np.testing.assert_allclose(np.column_stack([src - origin, z, np.ones(30)]) @ motion3d.T, dst, atol=1e-6)
