"""Mass-spring mesh physics for the face wireframe (thesis ch. 4, §4.5-§4.6.1).

Point masses sit at the wireframe's vertices and springs lie along its edges, with rest
lengths taken from the keyframe fit (eq. 4.26-4.28).  Positions are float64 arrays shaped
(N, D).  The code works for any D; the decoder should use D = 3, the face model's own frame,
because pose R, T and the orthographic projection are applied *after* the deformation: rest
lengths measured in 3-D stay right when the head turns, whereas lengths measured in the 2-D
keyframe plane are foreshortened near the face's silhouette.  The eye and lip contour deltas
are in-plane displacements of the frontal model, so they enter as targets that move x and y.

Time is measured in frame intervals: a frame is ``steps_per_frame`` steps of
``dt = 1 / steps_per_frame``.  Every call runs a fixed number of steps and Gauss-Seidel sweeps,
so the result depends on the inputs only (no data-dependent iteration counts).

Explicit Euler is the default: with the default constants it is cheaper and more accurate
than the implicit step (tools/bench_synthesis.py), but it diverges beyond its bound; the
implicit step stays stable at any step, so it is the choice for stiffer constants.

The constants are :class:`~codec.synthesis.spring_params.SpringParams`.

Sign convention: :meth:`SpringMesh.spring_forces` returns the *restoring* force on each node,
so it is added in eq. 4.29, where the thesis subtracts the elastic term of eq. 4.28.
"""

import numpy as np

from codec.synthesis.spring_params import SpringParams, explicit_step_bound

_TINY = 1e-12                  # guards the divisions by a spring's length (a collapsed spring)


#: Largest coordinate (pixels) a target may have: far beyond any frame, well inside float64's
#: range for the squared lengths the forces use.
MAX_COORDINATE = 1e12


def checked_targets(targets, target_mask) -> tuple[np.ndarray, np.ndarray]:
    """Targets as float64 and the mask as bool, refusing non-finite or absurd driven targets."""
    targets = np.asarray(targets, dtype=np.float64)
    mask = np.asarray(target_mask, dtype=bool)
    driven = targets[mask]
    if not np.all(np.isfinite(driven)) or (driven.size and np.abs(driven).max() > MAX_COORDINATE):
        raise ValueError(f"spring targets must be finite and within {MAX_COORDINATE:g} px")
    return targets, mask


def greedy_colouring(n_vertices: int, edges: np.ndarray) -> np.ndarray:
    """Colour vertices so that no edge joins two of one colour (greedy, in index order).

    Parameters
    ----------
    n_vertices : int
        Number of vertices N.
    edges : ndarray, shape (E, 2), int
        Vertex index pairs.

    Returns
    -------
    ndarray, shape (N,), int
        Colour of each vertex, 0-based.
    """
    neighbours = [[] for _ in range(n_vertices)]
    for a, b in edges:
        neighbours[a].append(b)
        neighbours[b].append(a)
    colour = np.full(n_vertices, -1, dtype=np.int64)
    for v in range(n_vertices):
        used = {colour[u] for u in neighbours[v]}
        c = 0
        while c in used:
            c += 1
        colour[v] = c
    return colour


class SpringMesh:
    """One layer of point masses joined by springs along the mesh edges (eq. 4.26-4.28).

    Parameters
    ----------
    rest_vertices : ndarray, shape (N, D), float
        Vertex positions of the keyframe fit; they fix the rest lengths l_k and the initial
        state (at rest, zero velocity).
    edges : ndarray, shape (E, 2), int
        Springs as vertex index pairs; each pair once.
    params : SpringParams
        Constants.
    max_attachment : float
        Largest stiffness of the springs to a virtual layer that :meth:`step` will be given
        (0 for a single layer); it enters the stability bound.

    Raises
    ------
    ValueError
        If the explicit integrator is asked for a step above its stability bound
        (:meth:`stable_step`), or the inputs are malformed.
    """

    def __init__(self, rest_vertices, edges, params: SpringParams = SpringParams(), max_attachment=0.0):
        rest = np.array(rest_vertices, dtype=np.float64)
        edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        if rest.ndim != 2 or not np.all(np.isfinite(rest)):
            raise ValueError("rest_vertices must be a finite (N, D) array")
        n = rest.shape[0]
        if edges.size and (edges.min() < 0 or edges.max() >= n or np.any(edges[:, 0] == edges[:, 1])):
            raise ValueError("edges must join two distinct vertices in range")
        if params.integrator not in ("explicit", "implicit"):
            raise ValueError(f"unknown integrator {params.integrator!r}")
        if not 0 < params.stiffness <= params.stiffness_large:
            raise ValueError("need 0 < stiffness <= stiffness_large (eq. 4.33)")
        self.params = params
        self.max_attachment = float(max_attachment)
        self.rest = rest
        self.edges = edges
        self._i, self._j = edges[:, 0], edges[:, 1]
        self._ends = np.concatenate([self._i, self._j])
        self.rest_lengths = np.linalg.norm(rest[self._j] - rest[self._i], axis=1)
        self._threshold = params.strain_threshold * self.rest_lengths
        self.degree_stiffness = params.stiffness * np.bincount(self._ends, minlength=n)
        self.positions = rest.copy()
        self.velocities = np.zeros_like(rest)
        self._setup_scatter(n, rest.shape[1])
        self._setup_colours(n)
        if params.integrator == "explicit" and params.dt >= self.stable_step():
            raise ValueError(
                f"explicit Euler needs dt < {self.stable_step():.4f} frames for these constants; "
                f"raise steps_per_frame (now {params.steps_per_frame})"
            )

    # ----------------------------------------------------------------------- set-up
    def _setup_scatter(self, n: int, d: int) -> None:
        """Flat indices so that one bincount accumulates per-edge vectors into nodes (eq. 4.27)."""
        axes = np.arange(d)
        self._scatter_i = (self._i[:, None] * d + axes).ravel()
        self._scatter_j = (self._j[:, None] * d + axes).ravel()
        self._flat_size = n * d

    def _setup_colours(self, n: int) -> None:
        """Per colour: its nodes and their half-edges, for vectorised Gauss-Seidel sweeps."""
        colour = greedy_colouring(n, self.edges)
        d = self.rest.shape[1]
        rows = self._ends
        nbrs = np.concatenate([self._j, self._i])
        edge_of = np.concatenate([np.arange(len(self.edges))] * 2)
        self._colours = []
        for c in range(int(colour.max()) + 1 if n else 0):
            nodes = np.flatnonzero(colour == c)
            local = np.full(n, -1, dtype=np.int64)
            local[nodes] = np.arange(len(nodes))
            sel = np.flatnonzero(colour[rows] == c)
            flat = (local[rows[sel]][:, None] * d + np.arange(d)).ravel()
            self._colours.append((nodes, nbrs[sel], edge_of[sel], flat))

    def stable_step(self) -> float:
        """Explicit Euler step bound for the stiffest linearised mode, in frame intervals.

        The stiffest mode obeys w^2 <= lambda_max(K)/m with lambda_max(K) <= 2 max_i sum_k
        beta_k (Gershgorin on the spring Laplacian) plus ``max_attachment`` (Weyl); damping
        enters with the largest gamma_i (:func:`explicit_step_bound`).  On the benchmark grid
        explicit Euler diverged from 1.23 times this bound up and stayed stable at 1.15 times.
        """
        p = self.params
        ratio = p.stiffness_large / p.stiffness
        k_max = 2.0 * ratio * self.degree_stiffness.max(initial=0.0) + self.max_attachment
        gamma = self.damping(np.full(len(self.rest), self.max_attachment))
        return explicit_step_bound(p.mass, float(gamma.max(initial=0.0)), k_max)

    # ----------------------------------------------------------------------- forces
    def damping(self, attachment=None) -> np.ndarray:
        """Per-node damping gamma_i = 2 zeta sqrt(m k_i) (slightly overdamped, §4.6).

        Parameters
        ----------
        attachment : ndarray, shape (N,), optional
            Stiffness of each node's spring to the virtual layer (two-layer model).
        """
        k = self.degree_stiffness if attachment is None else self.degree_stiffness + attachment
        return 2.0 * self.params.damping_ratio * np.sqrt(self.params.mass * k)

    def _spring_terms(self, p):
        """Per-edge vector r_k, length, strain e_k and biphasic force magnitude (eq. 4.26, 4.33).

        Departure from eq. 4.33: beyond e^c the *tangent* stiffness switches from alpha to
        beta, so the force alpha e^c + beta (e - e^c) stays continuous; switching the secant
        c_k as printed makes the force jump at e^c, which excites ringing.
        """
        p_ = self.params
        r = p[self._j] - p[self._i]
        length = np.sqrt(np.einsum("ij,ij->i", r, r))
        e = length - self.rest_lengths
        over = np.maximum(e - self._threshold, 0.0)
        magnitude = p_.stiffness * e + (p_.stiffness_large - p_.stiffness) * over
        return r, length, e, over, magnitude

    def _scatter(self, per_edge: np.ndarray) -> np.ndarray:
        """Add +per_edge to each spring's first node and -per_edge to its second (eq. 4.27)."""
        flat = per_edge.ravel()
        total = np.bincount(self._scatter_i, flat, self._flat_size)
        total -= np.bincount(self._scatter_j, flat, self._flat_size)
        return total.reshape(self.positions.shape)

    def spring_forces(self, p=None) -> np.ndarray:
        """Net restoring spring force on every node (eq. 4.26-4.27, biphasic eq. 4.33).

        Parameters
        ----------
        p : ndarray, shape (N, D), optional
            Positions; the current state if omitted.
        """
        r, length, _, _, magnitude = self._spring_terms(self.positions if p is None else p)
        return self._scatter((magnitude / np.maximum(length, _TINY))[:, None] * r)

    def energy(self, anchor=None, attachment=None) -> float:
        """Kinetic plus elastic energy of the current state (with the attachment springs if given)."""
        p_ = self.params
        _, _, e, over, _ = self._spring_terms(self.positions)
        elastic = 0.5 * p_.stiffness * e @ e + 0.5 * (p_.stiffness_large - p_.stiffness) * over @ over
        kinetic = 0.5 * p_.mass * float(np.sum(self.velocities**2))
        if anchor is not None:
            elastic += 0.5 * float(np.sum(attachment[:, None] * (self.positions - anchor) ** 2))
        return float(kinetic + elastic)

    # ----------------------------------------------------------------------- stepping
    def step(self, held=None, held_positions=None, external=None, anchor=None, attachment=None):
        """Advance one time step with the configured integrator.

        Parameters
        ----------
        held : ndarray, shape (N,), bool, optional
            Nodes moved kinematically ("pulling and pushing of the point itself", §4.6): they
            sit at ``held_positions`` with zero velocity.
        held_positions : ndarray, shape (N, D), optional
            Positions of the held nodes (rows of the others are ignored).
        external : ndarray, shape (N, D), optional
            External force F_external (eq. 4.28); the face decoder passes none.
        anchor : ndarray, shape (N, D), optional
            Virtual-layer positions each node is tied to by a zero-length spring (§4.6.1).
        attachment : ndarray, shape (N,), optional
            Stiffness of those springs (required with ``anchor``).
        """
        if held is not None:
            self.positions[held] = held_positions[held]
            self.velocities[held] = 0.0
        if self.params.integrator == "explicit":
            self._explicit(external, anchor, attachment)
        else:
            self._implicit(external, anchor, attachment, held, held_positions)
        if held is not None:
            self.positions[held] = held_positions[held]
            self.velocities[held] = 0.0

    def _explicit(self, external, anchor, attachment) -> None:
        """Explicit Euler, eq. 4.29-4.32 (velocity first, then position with the new velocity)."""
        p_ = self.params
        dt = p_.dt
        force = self.spring_forces() - self.damping(attachment)[:, None] * self.velocities  # eq. 4.29
        if external is not None:
            force += external
        if anchor is not None:
            force += attachment[:, None] * (anchor - self.positions)
        self.velocities += dt * force / p_.mass  # eq. 4.30-4.31
        self.positions += dt * self.velocities  # eq. 4.32

    def _implicit(self, external, anchor, attachment, held, held_positions) -> None:
        """Implicit step A p(t+dt) = b (eq. 4.17-4.21), multicolour Gauss-Seidel (eq. 4.25).

        K(p) p (eq. 4.16) is split into a spring Laplacian with the tangent stiffness c_k,
        taken at p(t+dt), and a rest-length term along the current spring directions, taken
        at p(t): A = K + M/dt^2 + D/(2 dt) then stays symmetric positive definite and
        diagonally dominant, so Gauss-Seidel converges (§4.5).  Departure from eq. 4.21: the
        q term is (M/dt - D/2) q, which is what eq. 4.18-4.19 give; the printed
        (M/dt + D/(2dt)) q is dimensionally inconsistent.  Sweeping colour by colour is
        Gauss-Seidel in an order where each colour's rows are independent, so each colour is
        one vectorised update.
        """
        p_ = self.params
        dt = p_.dt
        p, q = self.positions, self.velocities
        r, length, _, over, magnitude = self._spring_terms(p)
        tangent = np.where(over > 0.0, p_.stiffness_large, p_.stiffness)
        rest_eff = length - magnitude / tangent
        rest_force = self._scatter(-(tangent * rest_eff / np.maximum(length, _TINY))[:, None] * r)
        gamma = self.damping(attachment)
        inertia = p_.mass / dt**2 + gamma / (2.0 * dt)
        diag = inertia + np.bincount(self._ends, np.concatenate([tangent, tangent]), len(p))
        b = rest_force + inertia[:, None] * p + (p_.mass / dt - gamma / 2.0)[:, None] * q
        if external is not None:
            b += external
        if anchor is not None:
            diag = diag + attachment
            b += attachment[:, None] * anchor
        x = p + dt * q
        d = p.shape[1]
        for _ in range(p_.sweeps):
            for nodes, nbrs, edge_of, flat in self._colours:
                coupled = (tangent[edge_of][:, None] * x[nbrs]).ravel()
                s = np.bincount(flat, coupled, len(nodes) * d).reshape(len(nodes), d)
                x[nodes] = (b[nodes] + s) / diag[nodes][:, None]
                if held is not None:  # held rows are Dirichlet conditions, not unknowns
                    x[held] = held_positions[held]
        self.velocities = (x - p) / dt
        self.positions = x

    def relax(self, targets, target_mask, n_steps=None) -> np.ndarray:
        """Hold the masked nodes at their targets and run a fixed number of steps (one layer).

        Parameters
        ----------
        targets : ndarray, shape (N, D)
            Target positions; only rows where ``target_mask`` is true are used.
        target_mask : ndarray, shape (N,), bool
            Nodes to hold.
        n_steps : int, optional
            Steps to run; ``params.steps_per_frame`` (one frame) if omitted.

        Returns
        -------
        ndarray, shape (N, D)
            A copy of the node positions afterwards.
        """
        targets, mask = checked_targets(targets, target_mask)
        return self.advance(n_steps, held=mask, held_positions=targets)

    def advance(self, n_steps=None, **step_args) -> np.ndarray:
        """Run ``n_steps`` :meth:`step` calls with the same arguments; a copy of the positions after.

        ``n_steps`` defaults to ``params.steps_per_frame`` (one frame); ``step_args`` are
        :meth:`step`'s keyword arguments.
        """
        for _ in range(self.params.steps_per_frame if n_steps is None else n_steps):
            self.step(**step_args)
        return self.positions.copy()


class TwoLayerMesh:
    """Skin layer tied to a virtual layer by one spring per node (§4.6.1, Fig 4.4).

    The virtual layer holds the rest shape except at the driven nodes (eye and lip contour
    vertices), which the decoded contour deltas move; the skin relaxes around it and returns
    to its rest shape when the virtual layer does.  Departures from the thesis: the virtual
    layer coincides with the skin instead of lying parallel to it, with zero-length springs,
    because a spring of nonzero length restores only along its own direction and leaves the
    skin free to slide sideways; the virtual layer is kinematic (set by the stream), not one
    that absorbs deformation, so the decoder's output depends on the stream alone.

    Parameters
    ----------
    rest_vertices : ndarray, shape (N, D), float
        Keyframe fit of the skin and virtual layers.
    edges : ndarray, shape (E, 2), int
        Skin springs.
    params : SpringParams
        Constants; ``anchor_stiffness`` and ``drive_stiffness`` set the inter-layer springs.
    """

    def __init__(self, rest_vertices, edges, params: SpringParams = SpringParams()):
        self.skin = SpringMesh(rest_vertices, edges, params, max(params.anchor_stiffness, params.drive_stiffness))
        self.virtual = self.skin.rest.copy()
        self._attachment = np.full(len(self.virtual), params.anchor_stiffness)

    @property
    def positions(self) -> np.ndarray:
        """Current skin positions (N, D); read-only view."""
        view = self.skin.positions.view()
        view.flags.writeable = False
        return view

    def energy(self) -> float:
        """Kinetic, skin and inter-layer spring energy."""
        return self.skin.energy(self.virtual, self._attachment)

    def relax(self, targets, target_mask, n_steps=None) -> np.ndarray:
        """Move the virtual nodes of ``target_mask`` to ``targets`` and relax the skin.

        The arguments and the result are those of :meth:`SpringMesh.relax`, except that
        ``targets`` are virtual-layer positions (the other virtual nodes go back to rest) and the
        skin positions are returned.
        """
        p = self.skin.params
        targets, mask = checked_targets(targets, target_mask)
        self.virtual = np.where(mask[:, None], targets, self.skin.rest)
        self._attachment = np.where(mask, p.drive_stiffness, p.anchor_stiffness)
        return self.skin.advance(n_steps, anchor=self.virtual, attachment=self._attachment)
