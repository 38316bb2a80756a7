"""Piecewise-affine triangle warp of the keyframe texture, and compositing (decoder side).

The keyframe is texture-mapped onto the keyframe mesh; each frame, every triangle is warped
affinely from its keyframe (source) position to its current (destination) position and the
face is blended over the keyframe background with a feathered seam.  The warp is one dense
``cv2.remap`` per plane: a triangle-index map is rasterised at the destination
(``cv2.fillConvexPoly``, one call per triangle), each pixel takes the inverse affine map of
its triangle, and the source coordinates it gives are sampled bilinearly.

Conventions: points are float64 arrays (M, 2) holding (x, y) in pixels of the plane they
address, pixel centres at integer coordinates (OpenCV's convention).  Planes are (H, W) uint8,
or (H, W, C) uint8 to warp several planes of one size at once (U and V).  Chroma is 4:2:0;
a W x H frame has ceil(W/2) x ceil(H/2) chroma planes.  The default siting is the YUV4MPEG2
default, C420jpeg (centre, as in JPEG and MPEG-1): chroma sample (i, j) lies at luma
(2i + 0.5, 2j + 0.5), so luma point x maps to chroma (x - 0.5) / 2.  C420mpeg2 (chroma
co-sited with even luma columns, between rows) and C420 (read as the default) are available
too (:data:`codec.frame.CHROMA_420_SITINGS`).
"""

import cv2
import numpy as np

from codec.frame import CHROMA_420_SITINGS

_SHIFT = 4  # fractional bits of the vertex coordinates given to cv2.fillConvexPoly
_MIN_AREA2 = 1e-3  # |twice the area| (px^2) below which a destination triangle is degenerate
#: Luma position (x, y) of chroma sample (0, 0) for each YUV4MPEG2 4:2:0 siting tag the renderer
#: models: those of :data:`codec.frame.CHROMA_420_SITINGS` with one position for both planes.
CHROMA_SITING = {tag: origin for tag, origin in CHROMA_420_SITINGS.items() if origin is not None}


def chroma_shape(height: int, width: int) -> tuple[int, int]:
    """Shape (ceil(H/2), ceil(W/2)) of the 4:2:0 chroma planes of an H x W frame."""
    return (height + 1) // 2, (width + 1) // 2


def luma_to_chroma(points, siting: str = "420jpeg") -> np.ndarray:
    """Map luma pixel coordinates (M, 2) to 4:2:0 chroma pixel coordinates.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        (x, y) in luma pixels.
    siting : str
        A key of :data:`CHROMA_SITING` (the Y4M tag without its ``C``).
    """
    return (np.asarray(points, dtype=np.float64) - CHROMA_SITING[siting]) * 0.5


def signed_areas(points, triangles) -> np.ndarray:
    """Twice the signed area of each triangle (T,); the sign gives its winding on screen."""
    p = np.asarray(points, dtype=np.float64)[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]


def inverse_affines(src, dst, triangles):
    """Affine maps taking each destination triangle onto its source triangle.

    Parameters
    ----------
    src, dst : ndarray, shape (..., N, 2)
        Source (keyframe) and destination (current) vertex positions; leading axes are batch
        axes and broadcast (one keyframe mesh against several candidate meshes).
    triangles : ndarray, shape (T, 3), int
        Vertex indices of the triangles.

    Returns
    -------
    coeffs : ndarray, shape (..., T, 2, 3), float64
        ``[sx, sy] = coeffs[t] @ [dx, dy, 1]``; zero for invalid triangles.
    valid : ndarray, shape (..., T), bool
        Triangles to draw.  False where the destination triangle is degenerate
        (|area| < 5e-4 px^2), has a non-finite vertex, or is turned over (its winding differs
        from the source's): turned over, it faces away from the camera or lies in a fold, and
        the triangles in front of it cover its pixels (inside a mesh's outline, the
        triangles that kept their winding cover every point at least once).
    """
    s = np.asarray(src, dtype=np.float64)[..., triangles, :]  # (..., T, 3, 2)
    d = np.asarray(dst, dtype=np.float64)[..., triangles, :]
    e, f = d[..., 1:, :] - d[..., :1, :], s[..., 1:, :] - s[..., :1, :]  # edges from vertex 0
    dx1, dy1, dx2, dy2 = e[..., 0, 0], e[..., 0, 1], e[..., 1, 0], e[..., 1, 1]
    sx1, sy1, sx2, sy2 = f[..., 0, 0], f[..., 0, 1], f[..., 1, 0], f[..., 1, 1]
    area2, src_area2 = dx1 * dy2 - dy1 * dx2, sx1 * sy2 - sy1 * sx2
    valid = np.isfinite(area2) & (np.abs(area2) > _MIN_AREA2) & np.isfinite(src_area2)
    valid &= np.sign(area2) * np.sign(src_area2) >= 0  # keeps a source triangle of zero area
    inv = 1.0 / np.where(valid, area2, 1.0)
    # (source edges as columns) @ (inverse of the destination edge matrix), written out
    a, b = (sx1 * dy2 - sx2 * dy1) * inv, (sx2 * dx1 - sx1 * dx2) * inv
    c, g = (sy1 * dy2 - sy2 * dy1) * inv, (sy2 * dx1 - sy1 * dx2) * inv
    ox, oy, px, py = s[..., 0, 0], s[..., 0, 1], d[..., 0, 0], d[..., 0, 1]
    coeffs = np.stack([np.stack([a, b, ox - a * px - b * py], -1), np.stack([c, g, oy - c * px - g * py], -1)], -2)
    coeffs[~valid] = 0.0
    return coeffs, valid


def rasterise(dst, triangles, valid, box):
    """Triangle-index map of the destination mesh inside a box.

    Parameters
    ----------
    dst : ndarray, shape (N, 2)
        Destination vertex positions (plane pixels).
    triangles : ndarray, shape (T, 3), int
        Vertex indices.
    valid : ndarray, shape (T,), bool
        Triangles to draw.
    box : tuple of int
        (x0, y0, x1, y1), the half-open pixel box the map covers.

    Returns
    -------
    ndarray, shape (y1 - y0, x1 - x0), int32
        Index of the triangle covering each pixel, -1 where none; where drawn triangles
        overlap the higher index wins.
    """
    x0, y0, x1, y1 = box
    index = np.full((y1 - y0, x1 - x0), -1, dtype=np.int32)
    limit = 8.0 * max(index.shape)  # keeps far-off vertices inside fillConvexPoly's int range
    fixed = np.round(np.clip(dst - (x0, y0), -limit, limit) * (1 << _SHIFT)).astype(np.int32)
    drawn = np.flatnonzero(valid)
    for t, polygon in zip(drawn.tolist(), fixed[triangles[drawn]]):
        cv2.fillConvexPoly(index, polygon, t, cv2.LINE_8, _SHIFT)
    return index


def _mesh_box(dst, valid_vertices, shape):
    """Pixel box (x0, y0, x1, y1) holding the valid destination vertices, clipped to the plane."""
    h, w = shape[:2]
    if not valid_vertices.any():
        return 0, 0, 0, 0
    pts = dst[valid_vertices]
    x0, y0 = np.clip(np.floor(pts.min(axis=0)).astype(int) - 1, 0, (w, h))
    x1, y1 = np.clip(np.ceil(pts.max(axis=0)).astype(int) + 2, 0, (w, h))
    return int(x0), int(y0), int(x1), int(y1)


def warp_triangles(plane, src, dst, triangles):
    """Warp a plane piecewise-affinely from the source mesh to the destination mesh.

    Parameters
    ----------
    plane : ndarray, shape (H, W) or (H, W, C), uint8
        Texture, addressed by the source positions.
    src, dst : ndarray, shape (N, 2)
        Source and destination vertex positions in pixels of ``plane``; triangles may lie
        partly or wholly outside the plane (source samples beyond the edge repeat it).
    triangles : ndarray, shape (T, 3), int
        Vertex indices.

    Returns
    -------
    warped : ndarray, like ``plane``
        The warped texture; zero where no triangle covers the pixel.
    coverage : ndarray, shape (H, W), bool
        Pixels covered by a drawn destination triangle (see :func:`inverse_affines`).
    """
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    dst = np.asarray(dst, dtype=np.float64)
    coeffs, valid = inverse_affines(src, dst, triangles)
    used = np.zeros(len(dst), dtype=bool)
    used[triangles[valid].ravel()] = True
    warped = np.zeros_like(plane)
    coverage = np.zeros(plane.shape[:2], dtype=bool)
    x0, y0, x1, y1 = _mesh_box(dst, used, plane.shape)
    if x1 <= x0 or y1 <= y0:
        return warped, coverage
    index = rasterise(dst, triangles, valid, (x0, y0, x1, y1))
    warped[y0:y1, x0:x1] = sample_affine(plane, coeffs, index, (x0, y0))
    coverage[y0:y1, x0:x1] = index >= 0
    return warped, coverage


def sample_affine(plane, coeffs, index, corner):
    """Sample a plane bilinearly through per-triangle affine maps over a triangle-index map.

    Parameters
    ----------
    plane : ndarray, shape (H, W) or (H, W, C), uint8
        The source texture.
    coeffs : ndarray, shape (T, 2, 3)
        Destination-to-source affine map of each triangle (:func:`inverse_affines`).
    index : ndarray, shape (h, w), int32
        Triangle of each destination pixel, -1 for none (:func:`rasterise`).
    corner : tuple of int
        (x0, y0), the destination pixel of ``index[0, 0]``.

    Returns
    -------
    ndarray, shape (h, w) or (h, w, C), uint8
        The sampled pixels; zero where ``index`` is -1.
    """
    x0, y0 = corner
    h, w = index.shape
    # (6, T + 1): index -1 picks the last, zero, column, so uncovered pixels sample (0, 0), unused
    table = np.concatenate([coeffs.reshape(-1, 6), np.zeros((1, 6))]).T.astype(np.float32, order="C")
    a = np.take(table, index, axis=1)  # (6, h, w): each coefficient contiguous per pixel
    xs = np.arange(x0, x0 + w, dtype=np.float32)[None, :]
    ys = np.arange(y0, y0 + h, dtype=np.float32)[:, None]
    map_x = a[0] * xs
    map_x += a[1] * ys
    map_x += a[2]
    map_y = a[3] * xs
    map_y += a[4] * ys
    map_y += a[5]
    crop = cv2.remap(plane, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    crop[index < 0] = 0
    return crop


def feather_alpha(coverage, radius: float) -> np.ndarray:
    """Blending weight of the warped face: the coverage mask, eroded and blurred.

    Erosion by ``radius`` then a Gaussian of the same reach keeps the seam inside the face,
    so pixels no triangle covers get weight 0.

    Parameters
    ----------
    coverage : ndarray, shape (H, W), bool
        Face region.
    radius : float
        Feather width in pixels of this plane; 0 gives a hard edge.

    Returns
    -------
    ndarray, shape (H, W), float32
        Weights in [0, 1].
    """
    mask = coverage.astype(np.float32)
    r = int(np.ceil(radius))
    if r <= 0 or not coverage.any():
        return mask
    x, y, w, h = cv2.boundingRect(coverage.astype(np.uint8))
    pad = 2 * r + 1
    y0, x0 = max(y - pad, 0), max(x - pad, 0)
    y1, x1 = min(y + h + pad, mask.shape[0]), min(x + w + pad, mask.shape[1])
    crop = mask[y0:y1, x0:x1]
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    core = cv2.erode(crop, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    soft = cv2.GaussianBlur(core, (2 * r + 1, 2 * r + 1), radius / 2.0, borderType=cv2.BORDER_CONSTANT)
    alpha = np.zeros_like(mask)
    alpha[y0:y1, x0:x1] = soft * crop
    return alpha


def composite(foreground, background, alpha) -> np.ndarray:
    """Blend ``alpha * foreground + (1 - alpha) * background``, rounded to uint8.

    Parameters
    ----------
    foreground, background : ndarray, shape (H, W) or (H, W, C), uint8
    alpha : ndarray, shape (H, W), float32 in [0, 1]
    """
    a = alpha if foreground.ndim == 2 else alpha[..., None]
    f = foreground.astype(np.float32)
    out = background.astype(np.float32)
    out += a * (f - out)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


class FaceRenderer:
    """Renders frames by warping the keyframe's Y, U, V planes through the face mesh.

    Parameters
    ----------
    y, u, v : ndarray, uint8
        Keyframe planes: Y (H, W), U and V (ceil(H/2), ceil(W/2)).
    src_vertices : ndarray, shape (N, 2)
        The keyframe mesh in luma pixels (the texture coordinates).
    triangles : ndarray, shape (T, 3), int
        Vertex indices.  Triangles of zero area in the keyframe, or wound against the
        keyframe's dominant (area-weighted) winding, face away from the camera there and
        carry no texture of their own: they are dropped.
    feather : float
        Seam width in luma pixels (half of it in chroma).
    siting : str
        Chroma siting, a key of :data:`CHROMA_SITING`.
    """

    def __init__(self, y, u, v, src_vertices, triangles, feather: float = 3.0, siting: str = "420jpeg"):
        h, w = y.shape
        if u.shape != chroma_shape(h, w) or v.shape != u.shape:
            raise ValueError(f"chroma planes must be {chroma_shape(h, w)} for a {w}x{h} frame")
        if siting not in CHROMA_SITING:
            raise ValueError(f"unknown chroma siting {siting!r}; use one of {sorted(CHROMA_SITING)}")
        self.siting = siting
        self.y = np.ascontiguousarray(y)
        self.uv = np.ascontiguousarray(np.dstack([u, v]))
        self.src = np.asarray(src_vertices, dtype=np.float64)
        self.src_chroma = luma_to_chroma(self.src, siting)
        triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        area2 = signed_areas(self.src, triangles)
        self.triangles = triangles[np.sign(area2) == np.sign(area2.sum())]
        self.feather = float(feather)

    def render(self, dst_vertices):
        """Warp and composite one frame.

        Parameters
        ----------
        dst_vertices : ndarray, shape (N, 2)
            The current mesh in luma pixels (after deformation, pose and projection).

        Returns
        -------
        tuple of ndarray
            Y (H, W), U and V (ceil(H/2), ceil(W/2)), uint8.
        """
        dst = np.asarray(dst_vertices, dtype=np.float64)
        y = render_plane(self.y, self.src, dst, self.triangles, self.feather)
        uv = render_plane(self.uv, self.src_chroma, luma_to_chroma(dst, self.siting), self.triangles,
                          self.feather / 2.0)
        return y, np.ascontiguousarray(uv[..., 0]), np.ascontiguousarray(uv[..., 1])


def render_plane(plane, src, dst, triangles, feather: float) -> np.ndarray:
    """Warp one plane through the mesh and blend it over itself (the keyframe background),
    with a seam ``feather`` pixels wide, inside the face's bounding box."""
    warped, coverage = warp_triangles(plane, src, dst, triangles)
    alpha = feather_alpha(coverage, feather)  # zero outside the coverage
    x, y, w, h = cv2.boundingRect(coverage.view(np.uint8))
    out = plane.copy()
    box = np.s_[y : y + h, x : x + w]
    out[box] = composite(warped[box], plane[box], alpha[box])
    return out
