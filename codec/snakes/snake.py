"""Active contour ("snake") dynamics of thesis §2.4.1-2.6 (eq. 2.4-2.22).

Points are float64 arrays shaped (M, 2) holding (x, y) in frame pixels; a closed contour joins its
last point to its first.  The snake moves in a :class:`~codec.snakes.potential.PotentialField`
(or a :class:`~codec.snakes.nearest_edge.NearestEdgeField`), sampled through its ``sample_grid``.

Dynamics.  With mass m = 0 (§2.4.1), damping γ and time step τ, eq. 2.11-2.12 become
``γ (v_{t+1} - v_t) / τ = -A v_{t+1} + k f(v_t) + k1 n(v_t)``, where A is the pentadiagonal
stiffness matrix of eq. 2.15-2.16 (cyclic for closed contours), f = -∇P the image force and n the
outward unit normal of the balloon force (eq. 2.20).  Internal forces are implicit, image and
balloon forces explicit, so each step is ``v_{t+1} = (I + τ/γ A)^{-1} (v_t + τ/γ (k f + k1 n))``.
(The thesis's eq. 2.15 mixes old and new positions Gauss-Seidel style; the fully implicit internal
term is unconditionally stable in α and β, and its inverse is computed once per parameter set.)

Speed: the thesis takes k "smaller than a pixel" and needs ~600 steps (Fig. 2.11).  With a
potential field smoothed by ``force_sigma`` (see :func:`~codec.snakes.potential.potential_field`)
the force grows linearly across an edge over about ``force_sigma`` pixels, so
``k_ext = 2 q_sigma force_sigma / I_max`` (the field's ``critical_gain``, the default) moves
a point onto the edge in one step without overshoot, and ~``force_sigma`` pixels per step far from it:
tens of steps instead of hundreds.  With a :func:`~codec.snakes.nearest_edge.nearest_edge_field`
(force = vector to the nearest sub-pixel edge point, ``critical_gain`` 1) a point lands on the
edge in one step from anywhere: a handful of steps per fit.  ``max_step`` optionally caps each point's explicit
displacement per step (in pixels), e.g. to tame a strong balloon.

Termination: every ``check_every`` iterations, the fit stops when no point has moved more than
``tol`` pixels *along the contour's normal* since the last check (sliding along the contour
changes only the parametrisation, not the contour, and is slow under small α), or after
``max_iter`` iterations.

Public API
----------
SnakeParams(alpha, beta, gamma, tau, k_ext, balloon, closed, max_iter, tol, check_every,
            max_step, resample_every, adaptive, record_energy)
    Every setting of a fit, immutable.
AdaptiveWeights(k_alpha, k_beta, length, curvature, alpha_range, beta_range, every)
    Per-point α, β of eq. 2.17-2.19, clipped (Leymarie & Levine).
Snake(params).fit(field, points, history_every=0) -> SnakeResult
    Run the snake from ``points``; caches the matrix inverse across calls (and frames).
SnakeResult(points, iterations, converged, energy_internal, energy_external, energy_total, history)
stiffness_matrix(alpha, beta, m, closed) -> (M, M) A;  internal_energy(points, alpha, beta, closed)
    The equations themselves (eq. 2.15-2.16, 2.22), for tests and figures.

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, §2.4-2.6.
.. [2] M. Kass, A. Witkin and D. Terzopoulos, "Snakes: Active contour models", Int. J. Comput.
   Vision, 1(4):321-331, 1988 (the snake and its semi-implicit step).
.. [3] L. D. Cohen and I. Cohen, "Finite-element methods for active contour models and balloons
   for 2-D and 3-D images", IEEE Trans. Pattern Anal. Mach. Intell., 15(11):1131-1147, 1993
   (the balloon force of eq. 2.20).
.. [4] F. Leymarie and M. D. Levine, "Tracking deformable objects in the plane using an active
   contour model", IEEE Trans. Pattern Anal. Mach. Intell., 15(6):617-634, 1993 (the clipping
   of the adaptive α, β).
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from codec.errors import AnalysisError
from codec.snakes.geometry import (
    check_points,
    normal_motion,
    resample,
    segment_lengths,
    turning_angles,
    unit_normals,
)
from codec.snakes.nearest_edge import NearestEdgeField
from codec.snakes.potential import PotentialField

__all__ = [
    "AdaptiveWeights",
    "Snake",
    "SnakeParams",
    "SnakeResult",
    "internal_energy",
    "stiffness_matrix",
]


def _per_point(value, m: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (m,)).copy() if np.ndim(value) == 0 \
        else np.asarray(value, dtype=np.float64)
    if arr.shape != (m,):
        raise AnalysisError(f"{name} must be a scalar or have one value per point ({m}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise AnalysisError(f"{name} contains NaN or inf")
    return arr


def _difference_operators(m: int, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """D1 (row i: v_i - v_{i-1}) and D2 (row i: v_{i+1} - 2 v_i + v_{i-1}) as dense matrices.

    Closed contours wrap around (M rows each); open contours keep only the rows whose
    neighbours exist (rows 1..M-1 of D1, 1..M-2 of D2), i.e. free ends.
    """
    i = np.arange(m)
    d1 = np.zeros((m, m))
    d2 = np.zeros((m, m))
    np.add.at(d1, (i, i), 1.0)
    np.add.at(d1, (i, (i - 1) % m), -1.0)
    np.add.at(d2, (i, (i - 1) % m), 1.0)
    np.add.at(d2, (i, i), -2.0)
    np.add.at(d2, (i, (i + 1) % m), 1.0)
    if not closed:
        d1[0] = 0.0
        d2[[0, -1]] = 0.0
    return d1, d2


def stiffness_matrix(alpha, beta, m: int, closed: bool = True) -> np.ndarray:
    """Pentadiagonal stiffness matrix A of eq. 2.15-2.16 (cyclic if ``closed``).

    ``A = D1ᵀ diag(α) D1 + D2ᵀ diag(β) D2``: α_i weights segment (i-1, i) and β_i the bend at
    point i, exactly the α_i, α_{i+1}, β_{i-1}, β_i, β_{i+1} pattern of eq. 2.15.  A is symmetric
    and, for α, β ≥ 0, positive semi-definite; ``A @ v`` is the internal force -∂E_int/∂v.
    """
    a = _per_point(alpha, m, "alpha")
    b = _per_point(beta, m, "beta")
    d1, d2 = _difference_operators(m, closed)
    return d1.T @ (a[:, None] * d1) + d2.T @ (b[:, None] * d2)


def internal_energy(points: np.ndarray, alpha, beta, closed: bool = True) -> float:
    """Average internal energy per point, eq. 2.22: (1/M) Σ α|v_i - v_{i-1}|² + β|v_{i+1} - 2v_i + v_{i-1}|²."""
    m = len(points)
    d1, d2 = _difference_operators(m, closed)
    a = _per_point(alpha, m, "alpha")
    b = _per_point(beta, m, "beta")
    return float((a * ((d1 @ points) ** 2).sum(axis=1)).sum() + (b * ((d2 @ points) ** 2).sum(axis=1)).sum()) / m


@dataclass(frozen=True)
class AdaptiveWeights:
    """Per-point α(s), β(s) of eq. 2.18-2.19, clipped to ranges as Leymarie & Levine propose.

    ``α_i = clip(k_alpha (l_i - L / M))`` and ``β_i = clip(k_beta (c_i - C / M))`` with l_i the
    segment lengths and c_i the turning angles (radians).  ``length`` L defaults to the
    contour's current length (α then only evens out the spacing), ``curvature`` C to 2π for closed
    contours and the current total turning for open ones.  Recomputed every ``every`` iterations
    (each recomputation refactors the M x M system).
    """

    k_alpha: float = 0.02
    k_beta: float = 0.02
    length: float | None = None
    curvature: float | None = None
    alpha_range: tuple[float, float] = (0.0, 0.2)
    beta_range: tuple[float, float] = (0.0, 0.2)
    every: int = 10

    def weights(self, points: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
        """(α, β) per point for the contour ``points``."""
        m = len(points)
        l = segment_lengths(points, closed)
        c = turning_angles(points, closed)
        length = float(l.sum()) if self.length is None else self.length
        curv = (2 * np.pi if closed else float(c.sum())) if self.curvature is None else self.curvature
        a = self.k_alpha * (l - length / len(l))                      # eq. 2.18
        if not closed:
            a = np.concatenate([[0.0], a])                           # no segment before point 0
        b = self.k_beta * (c - curv / m)                             # eq. 2.19
        return np.clip(a, *self.alpha_range), np.clip(b, *self.beta_range)


@dataclass(frozen=True)
class SnakeParams:
    """Settings of a snake fit.

    Attributes
    ----------
    alpha, beta : float or (M,) array
        Tension and rigidity (eq. 2.5); ignored when ``adaptive`` is given.
    gamma, tau : float
        Damping γ (eq. 2.10) and time step τ; only τ/γ matters with m = 0.
    k_ext : float, optional
        Weight k of the image force in eq. 2.20; ``None``: the field's ``critical_gain``.
    balloon : float
        k1 of eq. 2.20, pixels per unit time: > 0 inflates along the outward normal, < 0 deflates.
    closed : bool
        Closed (cyclic) or open contour.
    max_iter, tol, check_every
        Termination: stop once no point moved more than ``tol`` px along the normal over
        ``check_every`` steps.
    max_step : float, optional
        Cap, in pixels, on each point's explicit (image + balloon) displacement per iteration.
    resample_every : int
        Redistribute the points evenly along the contour every so many steps (0: never).
    adaptive : AdaptiveWeights, optional
        Per-point α, β by eq. 2.17-2.19 instead of the constants.
    record_energy : bool
        Record E_int, E_ext, E_total (eq. 2.21-2.22) after every step (costs a few µs per step).
    """

    alpha: float | np.ndarray = 0.02
    beta: float | np.ndarray = 0.02
    gamma: float = 1.0
    tau: float = 1.0
    k_ext: float | None = None
    balloon: float = 0.0
    closed: bool = True
    max_iter: int = 2000
    tol: float = 0.02
    check_every: int = 5
    max_step: float | None = None
    resample_every: int = 0
    adaptive: AdaptiveWeights | None = None
    record_energy: bool = True

    def __post_init__(self) -> None:
        for name in ("gamma", "tau"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"SnakeParams.{name} must be finite and positive, got {value}")
        if self.max_iter < 0 or self.check_every < 1:
            raise ValueError("SnakeParams.max_iter must be >= 0 and check_every >= 1")


@dataclass
class SnakeResult:
    """Outcome of :meth:`Snake.fit`.

    ``energy_*`` hold one value per state, the initial contour first (length iterations + 1)
    when ``record_energy`` is set, else are empty; ``history`` holds snapshots of the contour
    every ``history_every`` steps (initial and final included) when requested.
    """

    points: np.ndarray
    iterations: int
    converged: bool
    energy_internal: np.ndarray
    energy_external: np.ndarray
    energy_total: np.ndarray
    history: list[np.ndarray] = dataclass_field(default_factory=list)


class Snake:
    """A snake with fixed :class:`SnakeParams`; reuse one instance across frames.

    The inverse of (I + τ/γ A) is cached per contour size, so repeated fits cost only the
    iterations.
    """

    def __init__(self, params: SnakeParams | None = None):
        self.params = params or SnakeParams()
        self._cache: dict = {}

    def _system(self, alpha, beta, m: int) -> tuple[np.ndarray, np.ndarray]:
        """(A, (I + τ/γ A)^{-1}) for per-point weights."""
        p = self.params
        a = stiffness_matrix(alpha, beta, m, p.closed)
        return a, np.linalg.inv(np.eye(m) + (p.tau / p.gamma) * a)

    def _constant_system(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        if m not in self._cache:
            self._cache[m] = self._system(self.params.alpha, self.params.beta, m)
        return self._cache[m]

    def _constant_inv32(self, m: int) -> np.ndarray:
        key = ("inv32", m)
        if key not in self._cache:
            self._cache[key] = self._constant_system(m)[1].astype(np.float32)
        return self._cache[key]

    def _tangent_operator(self, m: int) -> np.ndarray:
        """(M, M) complex64 D with (D z)_i = z_{i+1} - z_{i-1} on a closed contour (cached)."""
        key = ("tangent", m)
        if key not in self._cache:
            i = np.arange(m)
            d = np.zeros((m, m), np.complex64)
            d[i, (i + 1) % m] = 1.0
            d[i, (i - 1) % m] = -1.0
            self._cache[key] = d
        return self._cache[key]

    def fit(self, field: PotentialField | NearestEdgeField, points, history_every: int = 0) -> SnakeResult:
        """Move the contour ``points`` (M, 2) in ``field`` until it settles.

        Raises AnalysisError for an empty contour, NaN/inf, or points outside the field.
        Points are clamped to the field's area at every termination check and at the end.
        """
        p = self.params
        bounds = field.bounds
        v = check_points(points, bounds, min_points=3)
        m = len(v)
        if p.adaptive is None:
            a, inv = self._constant_system(m)
        else:
            alpha, beta = p.adaptive.weights(v, p.closed)
            a, inv = self._system(alpha, beta, m)
        step = p.tau / p.gamma
        kf = step * (field.critical_gain if p.k_ext is None else p.k_ext)
        kb = step * p.balloon
        # Iterate in grid coordinates g = s v + off, in float32 (what the field samples with):
        # the rows of (I + τ/γ A)^{-1} sum to 1, so the affine map commutes with the update, and
        # A annihilates constants, so vᵀAv = gᵀAg / s².  Saves conversions in the hot loop.
        s = float(field.scale)
        x0, y0 = field.origin
        ox, oy = (0.5 - x0) * s - 0.5, (0.5 - y0) * s - 0.5
        off = np.array((ox, oy))

        def to_frame(grid_points):
            return (grid_points.astype(np.float64) - off) / s

        g = (v * s + off).astype(np.float32)
        bx0, by0, bx1, by1 = bounds
        box = np.array(((bx0 * s + ox, by0 * s + oy), (bx1 * s + ox, by1 * s + oy)), np.float32)
        lo, hi = np.repeat(box[:, None], m, axis=1)                  # (M, 2) each: no broadcasting per clamp
        inv32 = self._constant_inv32(m) if p.adaptive is None else inv.astype(np.float32)
        kf32, kb32 = np.float32(kf * s), np.float32(kb * s)
        cap = p.max_step * s if p.max_step else 0.0
        sample = field.sample_grid
        record = p.record_energy
        e_scale = 1.0 / (m * s * s)
        e_int, e_ext = [], []
        history = [v.copy()] if history_every else []
        last = g.copy()
        tol = p.tol * s
        if p.closed:
            # normal_motion(last, g).max() <= tol on points as complex x + iy: the tangent t is D z
            # and the normal motion |Im((z - z_old) conj(t))| / |t| (the hot check of closed fits)
            tangent = self._tangent_operator(m)
            tol32 = np.float32(tol)

            def settled(old, new):
                if tol <= 0:
                    return False
                z = new.view(np.complex64)[:, 0]
                t = tangent.dot(z)
                cross = ((z - old.view(np.complex64)[:, 0]) * t.conjugate()).imag
                return np.count_nonzero(np.abs(cross) <= tol32 * np.abs(t)) == m
        else:
            def settled(old, new):
                return normal_motion(old, new, False).max() < tol
        converged = False
        it = 0
        while it < p.max_iter:
            forces, potential = sample(g, record)
            if record:
                e_int.append(float((g * (a @ g)).sum()) * e_scale)    # eq. 2.22 = vᵀAv / M
                e_ext.append(float(potential.mean()))                 # eq. 2.21
            disp = forces * kf32
            if kb:
                disp += kb32 * unit_normals(g, p.closed)              # eq. 2.20 balloon
            if cap:
                norm = np.sqrt((disp * disp).sum(axis=1))
                disp *= np.minimum(1.0, cap / np.maximum(norm, 1e-12))[:, None]
            g = inv32.dot(g + disp)
            it += 1
            if p.resample_every and it % p.resample_every == 0:
                g = resample(g, p.closed).astype(np.float32)
            if p.adaptive is not None and it % p.adaptive.every == 0:
                alpha, beta = p.adaptive.weights(to_frame(g), p.closed)
                a, inv = self._system(alpha, beta, m)
                inv32 = inv.astype(np.float32)
            if history_every and it % history_every == 0:
                history.append(to_frame(np.clip(g, lo, hi)))
            if it % p.check_every == 0:
                np.maximum(g, lo, out=g)
                np.minimum(g, hi, out=g)
                if settled(last, g):
                    converged = True
                    break
                last = g.copy()
        if not converged:                                             # else clamped at the last check
            np.maximum(g, lo, out=g)
            np.minimum(g, hi, out=g)
        v = to_frame(g)
        if history_every and it % history_every:
            history.append(v.copy())
        if not record:
            none = np.zeros(0)
            return SnakeResult(points=v, iterations=it, converged=converged, energy_internal=none,
                               energy_external=none, energy_total=none, history=history)
        e_int.append(float((g * (a @ g)).sum()) * e_scale)
        e_ext.append(float(sample(g, True)[1].mean()))
        ei, ee = np.array(e_int), np.array(e_ext)
        return SnakeResult(points=v, iterations=it, converged=converged, energy_internal=ei,
                           energy_external=ee, energy_total=ei + ee, history=history)

