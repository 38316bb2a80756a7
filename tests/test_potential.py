"""Potential field: each step of §2.4.2 / Appendix C on small cases with known answers."""

import numpy as np
import pytest

from codec.errors import AnalysisError
from codec.snakes.edges import edge_map, edge_pixels, smooth, sobel_gradient
from codec.snakes.nearest_edge import NearestEdgeField, nearest_edge_field, subpixel_edges
from codec.snakes.potential import distance_to_edges, potential_field, sigmoid_q


def test_distance_of_single_edge_pixel_is_euclidean():
    edges = np.zeros((15, 21), np.uint8)
    edges[4, 13] = 255                                   # row 4, column 13: (x, y) = (13, 4)
    d = distance_to_edges(edges, "exact")
    yy, xx = np.mgrid[0:15, 0:21]
    np.testing.assert_allclose(d, np.hypot(xx - 13, yy - 4), atol=1e-4)


def test_distance_without_edges_is_an_error():
    with pytest.raises(AnalysisError, match="no edge"):
        distance_to_edges(np.zeros((5, 5), np.uint8))


def test_sigmoid_range_zero_and_slope():
    sigma, i_max = 3.0, 2.5
    d = np.linspace(0, 200, 2001)
    q = sigmoid_q(d, sigma, i_max)
    assert q[0] == 0.0
    assert np.all(np.diff(q) >= 0) and q.max() <= i_max and q[-1] == pytest.approx(i_max, rel=1e-6)
    assert np.all(sigmoid_q(-d, sigma, i_max) >= -i_max)
    eps = 1e-3
    slope = (sigmoid_q(eps, sigma, i_max) - sigmoid_q(-eps, sigma, i_max)) / (2 * eps)
    assert slope == pytest.approx(i_max / (2 * sigma), rel=1e-3)


def _step(vertical=True, n=32, at=15):
    img = np.full((n, n), 60, np.uint8)
    if vertical:
        img[:, at + 1:] = 180                            # edge between columns at and at+1
    else:
        img[at + 1:, :] = 180
    return img


def test_sobel_edges_sit_on_the_step_and_horizontal_ignores_vertical_edges():
    e = edge_map(smooth(_step(True), 1.0), "sobel")
    cols = np.unique(np.nonzero(e)[1])
    assert set(cols) <= {15, 16} and len(cols) == 1      # thinned: one column
    assert not edge_map(smooth(_step(True), 1.0), "horizontal").any()
    rows = np.unique(np.nonzero(edge_map(smooth(_step(False), 1.0), "horizontal"))[0])
    assert set(rows) <= {15, 16}


def test_canny_and_thick_threshold():
    img = smooth(_step(True), 1.5)
    assert np.unique(np.nonzero(edge_map(img, "canny"))[1]).size == 1
    assert np.unique(np.nonzero(edge_map(img, "sobel", threshold=0.2, thin=False))[1]).size > 1
    with pytest.raises(ValueError):
        edge_map(img, "laplace")


@pytest.mark.parametrize("up", [1, 4])
def test_forces_point_to_the_edge_and_potential_is_lowest_there(up):
    field = potential_field(_step(True), "sobel", upsample=up, q_sigma=3.0)
    xs = np.linspace(3, 28, 1001)
    pts = np.stack([xs, np.full_like(xs, 16.0)], axis=1)
    force, p = field.sample(pts)
    x_min = xs[np.argmin(p)]
    assert abs(x_min - 15.5) <= 0.5 / up + 1e-9          # edge located to half a grid pixel
    assert np.all(force[xs < 14.5, 0] > 0) and np.all(force[xs > 16.5, 0] < 0)
    assert np.allclose(force[:, 1], 0, atol=1e-6)
    assert p.min() >= 0 and p.max() <= 1.0


def test_region_of_interest_matches_the_full_frame_field():
    img = _step(True, n=40, at=20)
    full = potential_field(img, "sobel", upsample=2)
    part = potential_field(img, "sobel", upsample=2, roi=(10, 8, 20, 24))
    x0, y0, x1, y1 = part.bounds
    assert (x0, y0) == pytest.approx((9.75, 7.75)) and (x1, y1) == pytest.approx((29.25, 31.25))
    pts = np.array([[18.3, 20.0], [21.0, 15.5], [25.7, 19.2]])
    np.testing.assert_allclose(part.sample(pts)[1], full.sample(pts)[1], atol=1e-5)


def test_bad_image():
    with pytest.raises(AnalysisError):
        potential_field(np.zeros((0, 0), np.uint8))
    with pytest.raises(AnalysisError):
        potential_field(np.zeros((10, 10), np.uint8))      # flat: no edges


def test_chamfer_distance_is_appendix_c_approximation():
    edges = np.zeros((21, 21), np.uint8)
    edges[10, 10] = 255
    exact = distance_to_edges(edges, "exact")
    chamfer = distance_to_edges(edges, "chamfer")
    assert chamfer[10, 10] == 0 and chamfer[10, 11] == pytest.approx(0.955, abs=1e-3)
    np.testing.assert_allclose(chamfer, exact, rtol=0.06, atol=1e-6)
    with pytest.raises(ValueError):
        distance_to_edges(edges, "city-block")


def test_critical_gain_lands_a_point_on_the_edge_in_one_step():
    field = potential_field(_step(True, n=40, at=20), "sobel", upsample=4, q_sigma=10.0, force_sigma=1.0)
    start = np.array([[20.9, 20.0]])                   # 0.4 px right of the edge at x = 20.5
    force, _ = field.sample(start)
    assert abs(start[0, 0] + field.critical_gain * force[0, 0] - 20.5) < 0.15


def test_squared_profile_force_is_the_vector_to_the_sub_pixel_edge():
    img = _step(True, n=40, at=20)                       # edge at x = 20.5
    field = nearest_edge_field(img, "sobel", roi=(5, 5, 30, 30))
    assert field.critical_gain == 1.0 and field.scale == 1
    xs = np.linspace(12.0, 29.0, 35)
    pts = np.stack([xs, np.full_like(xs, 20.0)], axis=1)
    force, p = field.sample(pts)
    np.testing.assert_allclose(pts[:, 0] + force[:, 0], 20.5, atol=0.05)   # lands on the edge
    np.testing.assert_allclose(force[:, 1], 0.0, atol=1e-5)
    on_pixels = xs == np.round(xs)                       # P = d²/2 is exact at pixel centres
    np.testing.assert_allclose(p[on_pixels], 0.5 * force[on_pixels, 0] ** 2, rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError):
        nearest_edge_field(img, upsample=0)
    with pytest.raises(AnalysisError):
        nearest_edge_field(np.zeros((10, 10), np.uint8))


@pytest.mark.parametrize("seed", range(5))
def test_nearest_edge_distance_equals_the_exact_distance_transform(seed):
    rng = np.random.default_rng(seed)
    edges = np.where(rng.random((17, 23)) < 0.03, 255, 0).astype(np.uint8)
    edges[rng.integers(17), rng.integers(23)] = 255                       # at least one
    ys, xs = np.nonzero(edges)
    field = NearestEdgeField(np.stack([xs, ys], axis=1), edges.shape, (0.0, 0.0), 1)
    d = np.sqrt(2.0 * field.potential)                                    # P = d² / 2
    np.testing.assert_allclose(d, distance_to_edges(edges, "exact"), atol=1e-3)
    yy, xx = np.mgrid[0:17, 0:23]
    landing = np.rint(np.stack([xx, yy], axis=-1) + field.fields[..., :2]).astype(int)
    assert edges[landing[..., 1], landing[..., 0]].all()                  # -∇P points at an edge pixel


def test_nearest_edge_field_sampling_in_frame_and_grid_coordinates():
    field = NearestEdgeField(np.array([[3.0, 4.0], [10.5, 2.0]]), (8, 16), (20.0, 30.0), 2)
    assert field.critical_gain == 1.0
    assert field.bounds == (20.0 - 0.25, 30.0 - 0.25, 20.0 - 0.5 + 15.5 / 2, 30.0 - 0.5 + 7.5 / 2)
    forces, p = field.sample(field.bounds[:2])          # grid (0, 0): nearest edge point (3, 4)
    np.testing.assert_allclose(forces, [[1.5, 2.0]])     # frame pixels: half the grid vector
    np.testing.assert_allclose(p, [0.5 * (1.5 ** 2 + 2.0 ** 2)])
    grid = np.array([[10.0, 0.0], [0.0, 7.0]], np.float32)
    forces, none = field.sample_grid(grid, potential=False)
    assert none is None
    np.testing.assert_allclose(forces, [[0.25, 1.0], [1.5, -1.5]])
    np.testing.assert_allclose(field.fields[7, 0], [1.5, -1.5, 0.5 * 4.5])
    with pytest.raises(AnalysisError, match="no edge"):
        NearestEdgeField(np.zeros((0, 2)), (8, 16), (0.0, 0.0), 1)


def test_sub_pixel_edges_of_a_disk_lie_on_its_boundary():
    yy, xx = np.mgrid[0:60, 0:60]
    r = np.hypot(xx - 30.3, yy - 29.6)
    img = (60 + 120 * np.clip(18.0 - r + 0.5, 0, 1)).astype(np.float32)    # anti-aliased disk, r = 18
    grad = sobel_gradient(smooth(img, 1.0))
    pts = subpixel_edges(edge_pixels(grad, "sobel", 0.25, None, True), grad)
    err = np.abs(np.hypot(pts[:, 0] - 30.3, pts[:, 1] - 29.6) - 18.0)
    assert len(pts) > 80 and err.mean() < 0.1 and err.max() < 0.3


@pytest.mark.parametrize("shape, upsample, sigma", [((20, 25), 2, 1.0), ((13, 17), 3, 2.0), ((90, 90), 1, 1.5)])
def test_smoothed_gradient_equals_opencv_upsampling_smoothing_and_sobel(shape, upsample, sigma):
    import cv2

    from codec.snakes.nearest_edge import _smoothed_gradient
    region = (np.random.default_rng(1).random(shape) * 255).astype(np.float32)
    big = cv2.resize(region, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC) if upsample > 1 else region
    expected = sobel_gradient(smooth(big, sigma))[:2]                            # (90, 90): this very path
    np.testing.assert_allclose(_smoothed_gradient(region, upsample, sigma)[:2], expected, atol=2e-3)


def test_suppressed_sub_pixel_edges_are_one_point_per_crossing():
    img = _step(True, n=40, at=20)                                        # edge at x = 20.5
    grad = sobel_gradient(smooth(img, 1.0))
    edges = edge_pixels(grad, "sobel", 0.25, None, False)                 # thick
    pts = subpixel_edges(edges, grad, suppress=True)
    assert (edges != 0).sum(axis=1).max() > 1 and len(pts) == 40
    np.testing.assert_allclose(pts[:, 0], 20.5, atol=0.05)
