"""Tests of the piecewise-affine warp and the compositing (codec/synthesis/warp.py)."""

import cv2
import numpy as np
import pytest

from codec.synthesis.warp import (
    CHROMA_SITING,
    FaceRenderer,
    chroma_shape,
    feather_alpha,
    inverse_affines,
    luma_to_chroma,
    warp_triangles,
)


def grid_mesh(x0, y0, x1, y1, nx, ny):
    """Vertices (nx * ny, 2) on a regular grid over [x0, x1] x [y0, y1], two triangles a cell."""
    xs, ys = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return np.stack([xs.ravel(), ys.ravel()], 1), np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def texture(h, w, seed=0, sigma=2.0):
    noise = np.random.default_rng(seed).integers(0, 256, (h, w)).astype(np.uint8)
    return cv2.normalize(cv2.GaussianBlur(noise, (0, 0), sigma), None, 0, 255, cv2.NORM_MINMAX)


def psnr(a, b):
    mse = np.mean((a.astype(np.float64) - b) ** 2)
    return np.inf if mse == 0 else 10 * np.log10(255**2 / mse)


def affine_points(m, points):
    return points @ m[:, :2].T + m[:, 2]


def test_identity_reproduces_image():
    """Source = destination gives back the image inside the mesh (>= 45 dB)."""
    image = texture(144, 176)
    vertices, triangles = grid_mesh(40.3, 30.7, 130.2, 110.9, 9, 8)
    warped, coverage = warp_triangles(image, vertices, vertices, triangles)
    assert coverage.sum() > 0.9 * 90 * 80
    assert psnr(warped[coverage], image[coverage]) >= 45


def test_global_affine_matches_warp_affine():
    """A global affine map applied through the mesh equals cv2.warpAffine inside the mesh."""
    image = texture(144, 176, seed=1)
    vertices, triangles = grid_mesh(40, 30, 130, 110, 8, 7)
    m = cv2.getRotationMatrix2D((85.0, 70.0), 12.0, 1.1)
    m[:, 2] += (3.3, -2.7)
    warped, coverage = warp_triangles(image, vertices, affine_points(m, vertices), triangles)
    reference = cv2.warpAffine(image, m, (176, 144), flags=cv2.INTER_LINEAR)
    inner = cv2.erode(coverage.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    assert inner.sum() > 0.9 * (90 * 80 * 1.1**2)
    difference = np.abs(warped.astype(int) - reference)[inner]
    assert difference.max() <= 2
    assert psnr(warped[inner], reference[inner]) >= 45


def test_inverse_affines_degenerate_and_nonfinite():
    src = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [5.0, 5.0]])
    dst = np.array([[1.0, 1.0], [11.0, 1.0], [1.0, 11.0], [np.nan, 0.0]])
    triangles = np.array([[0, 1, 2], [0, 1, 1], [0, 1, 3]])
    coeffs, valid = inverse_affines(src, dst, triangles)
    assert valid.tolist() == [True, False, False]
    np.testing.assert_allclose(coeffs[0], [[1, 0, -1], [0, 1, -1]], atol=1e-12)
    assert np.all(coeffs[~valid] == 0)


def test_turned_over_triangles_are_not_drawn():
    """A vertex pushed across its neighbours folds the mesh: the turned triangles are skipped, no hole."""
    image = texture(144, 176, seed=8)
    vertices, triangles = grid_mesh(40, 30, 130, 110, 7, 6)
    dst = vertices.copy()
    dst[8] = vertices[8] + 1.3 * (vertices[9] - vertices[8])  # beyond its right neighbour
    _, valid = inverse_affines(vertices, dst, triangles)
    assert 0 < (~valid).sum() < 6
    warped, coverage = warp_triangles(image, vertices, dst, triangles)
    inner = np.zeros_like(coverage)
    inner[32:108, 42:128] = True
    assert coverage[inner].all()
    without_turned = warp_triangles(image, vertices, dst, triangles[valid])[0]
    np.testing.assert_array_equal(warped, without_turned)


def test_degenerate_triangles_leave_no_hole():
    """Collapsing an interior vertex onto its neighbour degenerates triangles without NaN or holes."""
    image = texture(144, 176, seed=2)
    vertices, triangles = grid_mesh(40, 30, 130, 110, 7, 6)
    dst = vertices.copy()
    dst[8] = dst[9]  # interior vertex onto its right neighbour: its triangles fold or vanish
    warped, coverage = warp_triangles(image, vertices, dst, triangles)
    _, valid = inverse_affines(vertices, dst, triangles)
    assert not valid.all()
    hull = np.zeros_like(coverage, dtype=np.uint8)
    cv2.fillConvexPoly(hull, np.round(dst[[0, 6, 41, 35]]).astype(np.int32), 1)
    inner = cv2.erode(hull, np.ones((3, 3), np.uint8)) > 0
    assert coverage[inner].all()
    collapsed = np.zeros_like(dst)  # the whole mesh onto one point: nothing drawn
    warped, coverage = warp_triangles(image, vertices, collapsed, triangles)
    assert not coverage.any() and not warped.any()


def test_triangles_partly_outside_frame():
    """A mesh hanging over the frame's corner warps the part inside; sources beyond repeat the edge."""
    image = texture(144, 176, seed=3)
    vertices, triangles = grid_mesh(-40, -30, 60, 50, 8, 7)
    shift = np.array([7.0, 5.0])
    warped, coverage = warp_triangles(image, vertices, vertices + shift, triangles)
    assert coverage.shape == image.shape and coverage[5:55, 7:67].all() and not coverage[60:, :].any()
    inner = np.zeros_like(coverage)
    inner[5:54, 7:66] = True  # destination pixels whose source lies inside the image
    np.testing.assert_array_equal(warped[inner], image[0:49, 0:59].ravel())
    far = np.array([[-1e9, -1e9], [1e9, 0.0], [0.0, 1e9]])  # a huge triangle over the whole frame
    warped, coverage = warp_triangles(image, far, far, np.array([[0, 1, 2]]))
    assert coverage[:, :100].any()


def gaussian_blob(xx, yy, centre, sigma):
    return np.exp(-((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2) / (2 * sigma**2))


def colour_frame(h, w, centre, siting, sigma=5.0):
    """Y, U, V planes of a grey frame with a red blob, chroma sampled at its sited positions."""
    yy, xx = np.mgrid[0:h, 0:w]
    y = (90 + 120 * gaussian_blob(xx, yy, centre, sigma)).round().astype(np.uint8)
    ch, cw = chroma_shape(h, w)
    cy, cx = np.mgrid[0:ch, 0:cw]
    ox, oy = CHROMA_SITING[siting]
    blob = gaussian_blob(2 * cx + ox, 2 * cy + oy, centre, sigma)
    u, v = ((128 + s * blob).round().astype(np.uint8) for s in (-60, 100))
    return y, u, v


def centroid(plane, background):
    weight = np.abs(plane.astype(np.float64) - background)
    ys, xs = np.mgrid[0 : plane.shape[0], 0 : plane.shape[1]]
    return np.array([np.sum(weight * xs), np.sum(weight * ys)]) / weight.sum()


@pytest.mark.parametrize("size,siting", [((144, 176), "420jpeg"), ((143, 175), "420jpeg"),
                                         ((144, 176), "420mpeg2")])
def test_chroma_follows_luma(size, siting):
    """A coloured feature moves to the same place in Y and in U, V (odd sizes included).

    With C420jpeg chroma taken as sited at (2i, 2j) this map would put the chroma blob about
    0.4 luma pixels off.
    """
    h, w = size
    y, u, v = colour_frame(h, w, (80.0, 70.0), siting)
    vertices, triangles = grid_mesh(40, 30, 120, 110, 9, 9)
    m = cv2.getRotationMatrix2D((80.0, 70.0), 20.0, 1.4)
    m[:, 2] += (9.6, -6.3)
    renderer = FaceRenderer(y, u, v, vertices, triangles, feather=0.0, siting=siting)
    out_y, out_u, out_v = renderer.render(affine_points(m, vertices))
    assert out_y.shape == (h, w) and out_u.shape == out_v.shape == chroma_shape(h, w)
    expected = affine_points(m, np.array([[80.0, 70.0]]))[0]
    np.testing.assert_allclose(centroid(out_y, 90), expected, atol=0.1)
    for plane in (out_u, out_v):
        np.testing.assert_allclose(2 * centroid(plane, 128) + CHROMA_SITING[siting], expected, atol=0.15)
    np.testing.assert_allclose(luma_to_chroma([[0.5, 0.5], [2.5, 4.5]]), [[0, 0], [1, 2]])
    np.testing.assert_allclose(luma_to_chroma([[0.0, 0.5], [2.0, 4.5]], "420mpeg2"), [[0, 0], [1, 2]])


def test_render_identity_and_background():
    """Rendering the keyframe mesh reproduces the keyframe; pixels off the face are the background."""
    h, w = 143, 175
    y = texture(h, w, seed=5)
    u, v = texture(*chroma_shape(h, w), seed=6), texture(*chroma_shape(h, w), seed=7)
    vertices, triangles = grid_mesh(100, 80, 174, 142, 8, 7)  # touching the odd right and bottom edges
    renderer = FaceRenderer(y, u, v, vertices, triangles)
    for got, want in zip(renderer.render(vertices), (y, u, v)):
        assert psnr(got, want) >= 45
    moved = renderer.render(vertices + (-30.0, -20.0))
    np.testing.assert_array_equal(moved[0][:50, :60], y[:50, :60])
    np.testing.assert_array_equal(moved[1][:25, :30], u[:25, :30])
    gone = renderer.render(vertices + (500.0, 0.0))  # wholly outside the frame: the keyframe
    assert all(np.array_equal(got, want) for got, want in zip(gone, (y, u, v)))


def test_feather_alpha():
    """The seam weight is 1 deep inside, 0 wherever no triangle covers, and in between at the rim."""
    coverage = np.zeros((60, 80), dtype=bool)
    coverage[10:50, 20:70] = True
    alpha = feather_alpha(coverage, 4.0)
    assert alpha.dtype == np.float32 and np.all(alpha[~coverage] == 0)
    assert alpha[30, 45] == pytest.approx(1.0, abs=1e-3)
    assert 0 < alpha[30, 21] < alpha[30, 25] < alpha[30, 29] <= 1
    np.testing.assert_array_equal(feather_alpha(coverage, 0.0), coverage.astype(np.float32))


def test_renderer_drops_triangles_facing_away_in_keyframe():
    """A triangle wound against the keyframe mesh (hidden there) is not drawn over the face."""
    h, w = 144, 176
    y = texture(h, w, seed=9)
    u = v = np.full(chroma_shape(h, w), 128, np.uint8)
    vertices, triangles = grid_mesh(40, 30, 130, 110, 7, 6)
    hidden = np.array([[0, 41, 6]])  # spans the mesh, wound the other way
    renderer = FaceRenderer(y, u, v, vertices, np.concatenate([triangles, hidden]))
    np.testing.assert_array_equal(renderer.triangles, triangles)
    assert psnr(renderer.render(vertices)[0], y) >= 45
