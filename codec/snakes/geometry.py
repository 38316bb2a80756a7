"""Contour geometry shared by the snake: validation, normals, lengths, turning angles, resampling.

Points are float64 arrays shaped (M, 2) holding (x, y) in frame pixels.  A closed contour joins
its last point to its first; an open one does not.
"""

from __future__ import annotations

import numpy as np

from codec.errors import AnalysisError

__all__ = ["check_points", "normal_motion", "resample", "segment_lengths", "signed_area", "tangents",
           "turning_angles", "unit_normals"]


def check_points(points, bounds: tuple[float, float, float, float] | None = None, min_points: int = 3) -> np.ndarray:
    """Return ``points`` as a float64 (M, 2) array, or raise AnalysisError for bad input.

    Bad input: not (M, 2), fewer than ``min_points`` points, NaN/inf, or a point outside
    ``bounds = (x_min, y_min, x_max, y_max)``.
    """
    try:
        pts = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"contour is not numeric: {exc}") from None
    if pts.size == 0:
        raise AnalysisError("contour is empty")
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise AnalysisError(f"contour must be shaped (M, 2) as (x, y), got {pts.shape}")
    if len(pts) < min_points:
        raise AnalysisError(f"contour needs at least {min_points} points, got {len(pts)}")
    # One pass for the common case (NaN fails every comparison); the diagnosis only on failure.
    ok = np.isfinite(pts) if bounds is None else (pts >= bounds[:2]) & (pts <= bounds[2:])
    if np.count_nonzero(ok) < ok.size:
        _raise_bad_point(pts, bounds)
    return pts


def _raise_bad_point(pts: np.ndarray, bounds) -> None:
    """Raise AnalysisError naming the first non-finite point, else the first one outside ``bounds``."""
    if not np.isfinite(pts).all():
        bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
        raise AnalysisError(f"contour point {bad} is not finite: {pts[bad].tolist()}")
    x0, y0, x1, y1 = bounds
    out = (pts[:, 0] < x0) | (pts[:, 0] > x1) | (pts[:, 1] < y0) | (pts[:, 1] > y1)
    i = int(np.flatnonzero(out)[0])
    raise AnalysisError(
        f"contour point {i} at (x, y) = ({pts[i, 0]:.2f}, {pts[i, 1]:.2f}) lies outside the "
        f"image area x in [{x0:.2f}, {x1:.2f}], y in [{y0:.2f}, {y1:.2f}]")


def segment_lengths(points: np.ndarray, closed: bool) -> np.ndarray:
    """Lengths l_i = |v_i - v_{i-1}| of the contour's segments (eq. 2.17); M of them if closed."""
    d = np.diff(points, axis=0, prepend=points[-1:]) if closed else np.diff(points, axis=0)
    return np.hypot(d[:, 0], d[:, 1])


def turning_angles(points: np.ndarray, closed: bool) -> np.ndarray:
    """Absolute turning angle at each point (radians), the discrete curvature c_i of eq. 2.19.

    A convex closed contour's angles sum to 2π; an open contour's end points get 0.
    """
    prev = np.roll(points, 1, axis=0)
    nxt = np.roll(points, -1, axis=0)
    a, b = points - prev, nxt - points
    ang = np.abs(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], (a * b).sum(axis=1)))
    if not closed:
        ang[[0, -1]] = 0.0
    return ang


def signed_area(points: np.ndarray) -> float:
    """Shoelace area; positive when the contour turns counter-clockwise in (x, y) axes."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(x[:-1] @ y[1:] - x[1:] @ y[:-1] + x[-1] * y[0] - x[0] * y[-1])


def tangents(points: np.ndarray, closed: bool) -> np.ndarray:
    """Central-difference tangents v_{i+1} - v_{i-1} (one-sided at the ends of open contours)."""
    t = np.empty_like(points)
    t[1:-1] = points[2:] - points[:-2]
    if closed:
        t[0] = points[1] - points[-1]
        t[-1] = points[0] - points[-2]
    else:
        t[0] = points[1] - points[0]
        t[-1] = points[-1] - points[-2]
    return t


def unit_normals(points: np.ndarray, closed: bool) -> np.ndarray:
    """Unit normals n(s) of eq. 2.20 from central-difference tangents.

    Closed contours: the normals point outward whatever the point order.  Open contours: the
    tangent turned by +90° in (x, y) axes, i.e. (t_y, -t_x) (to the right when walking the points
    with y pointing down the image).
    """
    t = tangents(points, closed)
    n = t[:, ::-1] * np.array([1.0, -1.0], dtype=points.dtype)
    n /= np.maximum(np.sqrt((n * n).sum(axis=1)), 1e-12)[:, None]
    if closed and signed_area(points) < 0:
        n = -n
    return n


def normal_motion(old: np.ndarray, new: np.ndarray, closed: bool) -> np.ndarray:
    """|component of new - old along the contour's normal at ``new``| per point (pixels)."""
    t = tangents(new, closed)
    d = new - old
    return np.abs(d[:, 0] * t[:, 1] - d[:, 1] * t[:, 0]) / np.maximum(np.sqrt((t * t).sum(axis=1)), 1e-12)


def resample(points: np.ndarray, closed: bool, m: int | None = None) -> np.ndarray:
    """Resample the contour to ``m`` (default: as many) points evenly spaced along its arc length.

    The first point is kept; for open contours the last point is kept too.
    """
    m = len(points) if m is None else int(m)
    pts = np.vstack([points, points[:1]]) if closed else points
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(points[:1], m, axis=0)
    target = np.linspace(0.0, s[-1], m, endpoint=not closed)
    return np.stack([np.interp(target, s, pts[:, 0]), np.interp(target, s, pts[:, 1])], axis=1)
