"""Snake dynamics (eq. 2.15-2.22), geometry, tracking (eq. 2.23-2.24) and bad input."""

import numpy as np
import pytest

from codec.errors import AnalysisError
from codec.snakes.geometry import resample, segment_lengths, unit_normals
from codec.snakes.nearest_edge import nearest_edge_field
from codec.snakes.potential import potential_field
from codec.snakes.shapes import Shape, circle
from codec.snakes.snake import (
    AdaptiveWeights,
    Snake,
    SnakeParams,
    internal_energy,
    stiffness_matrix,
)
from codec.snakes.tracking import SnakeTracker, centre_of_gravity, predict_centre


@pytest.fixture(scope="module")
def disk():
    shape = Shape.disk(50.3, 49.6, 25.0)
    return shape, potential_field(shape.render(100, 100), "sobel", upsample=4)


# --- eq. 2.15-2.16: the matrix -----------------------------------------------------------------

def test_matrix_is_symmetric_pentadiagonal_and_cyclic_when_closed():
    m = 9
    alpha = np.linspace(0.1, 0.5, m)
    beta = np.linspace(0.3, 0.1, m)
    a = stiffness_matrix(alpha, beta, m, closed=True)
    np.testing.assert_allclose(a, a.T, atol=1e-15)
    i, j = np.nonzero(np.abs(a) > 1e-15)
    assert np.all(np.minimum(np.abs(i - j), m - np.abs(i - j)) <= 2)   # cyclic band of width 2
    assert a[0, m - 1] != 0 and a[0, m - 2] != 0                       # wrap-around corners
    np.testing.assert_allclose(a.sum(axis=1), 0, atol=1e-12)           # translation: no force
    assert np.linalg.eigvalsh(a).min() > -1e-12                        # positive semi-definite
    # interior row of eq. 2.15 with constant weights: β (1, -4, 6, -4, 1) + α (-1, 2, -1)
    c = stiffness_matrix(0.2, 0.1, m)
    np.testing.assert_allclose(c[4, 2:7], [0.1, -0.6, 1.0, -0.6, 0.1])


def test_open_matrix_has_no_wrap_and_free_ends():
    a = stiffness_matrix(0.2, 0.1, 8, closed=False)
    np.testing.assert_allclose(a, a.T)
    assert a[0, 7] == 0 and a[0, 6] == 0 and a[1, 7] == 0
    i, j = np.nonzero(a)
    assert np.all(np.abs(i - j) <= 2)
    np.testing.assert_allclose(a.sum(axis=1), 0, atol=1e-12)           # translation: no force
    line = np.stack([np.arange(8.0), 2 * np.arange(8.0)], 1)
    np.testing.assert_allclose((a @ line)[1:-1], 0, atol=1e-12)        # a straight line is at rest
    assert (a @ line)[0] @ (line[1] - line[0]) < 0                     # but tension pulls the ends in


# --- eq. 2.22: internal energy ------------------------------------------------------------------

def test_internal_energy_of_a_circle():
    m, r, alpha, beta = 30, 7.0, 0.02, 0.03
    pts = circle(0, 0, r, m)
    expect = alpha * (2 * r * np.sin(np.pi / m)) ** 2 + beta * (4 * r * np.sin(np.pi / m) ** 2) ** 2
    assert internal_energy(pts, alpha, beta) == pytest.approx(expect, rel=1e-12)
    a = stiffness_matrix(alpha, beta, m)
    assert (pts * (a @ pts)).sum() / m == pytest.approx(expect, rel=1e-12)
    force = -(a @ pts)                                                  # internal force shrinks it
    assert np.all((force * pts).sum(axis=1) < 0)


# --- eq. 2.20: balloon --------------------------------------------------------------------------

def test_normals_point_outward_whatever_the_order():
    pts = circle(10, 10, 5, 16)
    for p in (pts, pts[::-1]):
        n = unit_normals(p, closed=True)
        np.testing.assert_allclose(np.hypot(*n.T), 1)
        np.testing.assert_allclose(n, (p - 10) / 5, atol=0.02)


def test_balloon_pushes_outward(disk):
    shape, field = disk
    start = circle(shape.cx, shape.cy, 8.0, 40)
    params = SnakeParams(alpha=0.02, beta=0.02, balloon=0.3, k_ext=1.0, max_iter=15)
    res = Snake(params).fit(field, start)
    noballoon = Snake(SnakeParams(alpha=0.02, beta=0.02, max_iter=15)).fit(field, start)
    r_balloon = np.hypot(*(res.points - (shape.cx, shape.cy)).T)
    r_plain = np.hypot(*(noballoon.points - (shape.cx, shape.cy)).T)
    assert r_balloon.min() > r_plain.max() + 15 * 0.3 * 0.9           # k1 = 0.3 px per step outward


# --- convergence on synthetic objects ----------------------------------------------------------

def test_clean_disk_converges_sub_pixel(disk):
    shape, field = disk
    res = Snake(SnakeParams(alpha=0.02, beta=0.02, k_ext=2.0)).fit(field, circle(shape.cx, shape.cy, 40, 64))
    assert res.converged
    assert shape.distance(res.points).mean() < 0.5
    assert len(res.energy_total) == res.iterations + 1
    np.testing.assert_allclose(res.energy_total, res.energy_internal + res.energy_external)
    assert res.energy_total[-1] < 0.2 * res.energy_total[0]


def test_noisy_disk_converges():
    shape = Shape.disk(50.3, 49.6, 25.0)
    field = potential_field(shape.render(100, 100, noise_var=10, seed=1), "sobel", upsample=4,
                            smooth_sigma=1.5)
    res = Snake(SnakeParams(alpha=0.07, beta=0.08, k_ext=2.0)).fit(field, circle(shape.cx, shape.cy, 40, 64))
    assert shape.distance(res.points).mean() < 1.0


def test_open_contour_settles_on_a_horizontal_edge():
    img = np.full((40, 60), 60, np.uint8)
    img[20:, :] = 180                                                  # edge at y = 19.5
    field = potential_field(img, "horizontal", upsample=2)
    start = np.stack([np.linspace(10, 50, 20), np.full(20, 15.0)], axis=1)
    res = Snake(SnakeParams(alpha=0.01, beta=0.05, closed=False, k_ext=2.0)).fit(field, start)
    assert np.abs(res.points[:, 1] - 19.5).max() < 0.3
    assert np.all(np.diff(res.points[:, 0]) > 0)                       # stays an ordered line


def test_history_and_resampling_keep_even_spacing(disk):
    shape, field = disk
    start = circle(shape.cx, shape.cy, 40, 48)
    start[:10] = circle(shape.cx, shape.cy, 40, 480)[:10]              # bunch ten points up
    res = Snake(SnakeParams(resample_every=5, k_ext=2.0)).fit(field, start, history_every=50)
    l = segment_lengths(res.points, closed=True)
    assert l.std() < 0.1 * l.mean()
    assert len(res.history) >= 2 and np.array_equal(res.history[-1], res.points)


def test_resample_is_even():
    pts = np.array([[0, 0], [1, 0], [10, 0], [10, 10], [0, 10]], float)
    r = resample(pts, closed=True, m=8)
    np.testing.assert_allclose(segment_lengths(r, closed=True), 5.0)


def test_adaptive_weights_follow_eq_2_18_and_are_clipped():
    pts = np.array([[0, 0], [1, 0], [3, 0], [3, 3], [0, 3]], float)    # lengths 3, 1, 2, 3, 3
    w = AdaptiveWeights(k_alpha=0.1, k_beta=0.1, alpha_range=(-1, 1), beta_range=(0, 0.05))
    alpha, beta = w.weights(pts, closed=True)
    np.testing.assert_allclose(alpha, 0.1 * (np.array([3, 1, 2, 3, 3]) - 12 / 5))
    assert beta.min() >= 0 and beta.max() <= 0.05
    alpha, _ = AdaptiveWeights(alpha_range=(0, 0.2)).weights(pts, closed=True)
    assert alpha.min() == 0


def test_adaptive_snake_converges(disk):
    shape, field = disk
    params = SnakeParams(adaptive=AdaptiveWeights(k_alpha=0.05, k_beta=0.02, alpha_range=(0.005, 0.1),
                                                  beta_range=(0.005, 0.1)), k_ext=2.0)
    res = Snake(params).fit(field, circle(shape.cx, shape.cy, 40, 64))
    assert shape.distance(res.points).mean() < 0.5


# --- tracking, eq. 2.23-2.24 --------------------------------------------------------------------

def test_centre_of_gravity_prediction():
    assert np.allclose(centre_of_gravity(circle(3, 4, 2, 12)), (3, 4))
    assert np.allclose(predict_centre((5, 6), (2, 7)), (8, 5))
    assert np.allclose(predict_centre((5, 6), None), (5, 6))


def test_tracker_follows_a_moving_disk():
    # resampling keeps the points evenly spread, so their mean (eq. 2.23) is the object's centre
    snake = Snake(SnakeParams(alpha=0.02, beta=0.02, k_ext=2.0, resample_every=10))
    tracker = SnakeTracker(snake, circle(30, 40, 14, 40))
    for t in range(5):
        shape = Shape.disk(30 + 7 * t, 40.0, 10.0)                    # 7 px per frame
        res = tracker.update(potential_field(shape.render(100, 80), "sobel", upsample=2))
        assert shape.distance(res.points).mean() < 0.5
    assert np.allclose(centre_of_gravity(tracker.predict()), (30 + 7 * 5, 40), atol=0.5)


# --- bad input ---------------------------------------------------------------------------------

@pytest.mark.parametrize("points, message", [
    (np.zeros((0, 2)), "empty"),
    (np.array([[10.0, 10.0], [np.nan, 20.0], [30.0, 30.0]]), "not finite"),
    (np.array([[10.0, 10.0], [120.0, 20.0], [30.0, 30.0]]), "outside"),
    (np.array([[10.0, 10.0], [20.0, -3.0], [30.0, 30.0]]), "outside"),
    (np.array([[10.0, 10.0, 1.0]]), r"\(M, 2\)"),
    (np.array([[10.0, 10.0], [20.0, 20.0]]), "at least 3"),
])
def test_bad_contours_raise_analysis_error(disk, points, message):
    _, field = disk
    with pytest.raises(AnalysisError, match=message):
        Snake().fit(field, points)


def test_bad_weights_raise_analysis_error(disk):
    _, field = disk
    with pytest.raises(AnalysisError, match="alpha"):
        Snake(SnakeParams(alpha=np.ones(5))).fit(field, circle(50, 50, 20, 12))


def test_termination_ignores_sliding_along_the_contour():
    from codec.snakes.geometry import normal_motion
    pts = circle(0, 0, 10, 64)
    slid = circle(0, 0, 10, 64) @ np.array([[np.cos(0.02), np.sin(0.02)], [-np.sin(0.02), np.cos(0.02)]])
    assert normal_motion(pts, slid, closed=True).max() < 0.01      # moved 0.2 px along the circle
    assert normal_motion(pts, pts * 1.05, closed=True).min() == pytest.approx(0.5)


def test_eye_sized_ellipse_in_a_qcif_frame_region():
    eye = Shape.ellipse(60.3, 50.6, 5.0, 2.5)                          # ~10 x 5 px at QCIF
    frame = eye.render(176, 144, noise_var=10, seed=2)
    field = potential_field(frame, "sobel", roi=(48, 40, 26, 22), upsample=4, q_sigma=6.0,
                            force_sigma=0.25, smooth_sigma=0.8)
    start = Shape.ellipse(60.3, 50.6, 9.5, 7.0).boundary(32)
    res = Snake(SnakeParams(alpha=0.01, beta=0.01, tol=0.05)).fit(field, start)
    assert res.converged and eye.distance(res.points).mean() < 0.5


def test_squared_profile_fits_a_disk_in_a_few_iterations():
    shape = Shape.disk(50.3, 49.6, 25.0)
    field = nearest_edge_field(shape.render(100, 100), "sobel", roi=(7, 7, 87, 87))
    res = Snake(SnakeParams(alpha=0.02, beta=0.02, tol=0.05, check_every=2)).fit(field, circle(50.3, 49.6, 40, 64))
    assert res.converged and res.iterations <= 10
    assert shape.distance(res.points).mean() < 0.15
