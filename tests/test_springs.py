"""Known-answer tests of the mass-spring mesh (thesis ch. 4, Appendix D)."""

import numpy as np
import pytest

from codec.face.model import mesh_edges
from codec.synthesis.spring_params import SpringParams, explicit_step_bound
from codec.synthesis.springs import SpringMesh, TwoLayerMesh

INTEGRATORS = ["explicit", "implicit"]


def grid_plane(n, dim):
    """n x n vertices at unit spacing in the z = 0 plane, split into triangles; edges, border."""
    ys, xs = np.mgrid[0:n, 0:n]
    vertices = np.zeros((n * n, dim))
    vertices[:, 0], vertices[:, 1] = xs.ravel(), ys.ravel()
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    edges = mesh_edges(tris)
    border = np.zeros(n * n, dtype=bool)
    border[idx[0]] = border[idx[-1]] = border[idx[:, 0]] = border[idx[:, -1]] = True
    return vertices, edges, border, idx[n // 2, n // 2]


def ball(n=8, radius=1.0):
    """A ring of n masses, each joined to its two nearest neighbours on either side (degree 4)."""
    angle = 2 * np.pi * np.arange(n) / n
    vertices = radius * np.stack([np.cos(angle), np.sin(angle)], 1)
    k = np.arange(n)
    edges = np.concatenate([np.stack([k, (k + 1) % n], 1), np.stack([k, (k + 2) % n], 1)])
    return vertices, edges


def pairwise(p):
    return np.linalg.norm(p[:, None] - p[None], axis=2)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_falling_ball_free_fall(integrator):
    """Appendix D: an undamped elastic ball under gravity falls as a rigid body, y = g t^2 / 2."""
    vertices, edges = ball()
    params = SpringParams(stiffness=1.0, damping_ratio=0.0, steps_per_frame=8, integrator=integrator)
    mesh = SpringMesh(vertices, edges, params)
    g, n = 9.81, 80
    gravity = np.tile([0.0, g], (len(vertices), 1)) * params.mass
    for _ in range(n):
        mesh.step(external=gravity)
    drop = mesh.positions.mean(axis=0)[1]
    dt = params.dt
    tolerance = 1e-12 if integrator == "explicit" else 1e-6  # a fixed number of Gauss-Seidel sweeps
    assert drop == pytest.approx(g * dt**2 * n * (n + 1) / 2, rel=tolerance)  # the discrete answer
    t = n * dt
    assert abs(drop - g * t**2 / 2) <= g * t * dt / 2 + 1e-9  # first order in dt
    np.testing.assert_allclose(pairwise(mesh.positions), pairwise(vertices), atol=10 * tolerance)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_falling_ball_terminal_velocity(integrator):
    """With damping gamma the fall speed tends to m g / gamma as (1 - exp(-gamma t / m))."""
    vertices, edges = ball()
    params = SpringParams(stiffness=1.0, damping_ratio=1.1, steps_per_frame=16, integrator=integrator)
    mesh = SpringMesh(vertices, edges, params)
    g = 2.0
    gravity = np.tile([0.0, g], (len(vertices), 1))
    gamma = mesh.damping()[0]
    for frame in range(1, 6):
        for _ in range(params.steps_per_frame):
            mesh.step(external=gravity)
        speed = mesh.velocities.mean(axis=0)[1]
        expected = g / gamma * (1 - np.exp(-gamma * frame))
        assert speed == pytest.approx(expected, rel=0.05)
    np.testing.assert_allclose(pairwise(mesh.positions), pairwise(vertices), atol=1e-5)


def damped_spring(zeta, t, x0):
    """x(t) of m x'' + 2 zeta w x' + w^2 x = 0, x(0) = x0, x'(0) = 0, with m = w = 1."""
    if zeta < 1:
        wd = np.sqrt(1 - zeta**2)
        return x0 * np.exp(-zeta * t) * (np.cos(wd * t) + zeta / wd * np.sin(wd * t))
    s = np.sqrt(zeta**2 - 1)
    r1, r2 = -(zeta - s), -(zeta + s)
    return x0 * (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)


def spring_error(integrator, zeta, steps_per_frame):
    params = SpringParams(stiffness=1.0, stiffness_large=1.0, damping_ratio=zeta,
                          steps_per_frame=steps_per_frame, integrator=integrator)
    mesh = SpringMesh([[0.0, 0.0], [1.0, 0.0]], [[0, 1]], params)
    mesh.positions[1, 0] += 0.5
    held, anchor = np.array([True, False]), np.zeros((2, 2))
    errors = [abs(mesh.relax(anchor, held)[1, 0] - 1.0 - damped_spring(zeta, f, 0.5)) for f in range(1, 11)]
    return max(errors)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("zeta", [0.3, 1.1])
def test_damped_spring_matches_analytic(integrator, zeta):
    """A mass on a spring (eq. 4.3) follows the analytic solution, with first-order error."""
    coarse, fine = spring_error(integrator, zeta, 16), spring_error(integrator, zeta, 32)
    assert fine < 0.01 * 2
    assert 1.7 < coarse / fine < 2.3


def linear_static_pull(vertices, edges, stiffness, held, displacement):
    """Small-displacement equilibrium of a spring net: solve K u = 0 with u fixed on held nodes."""
    n, d = vertices.shape
    k = np.zeros((n * d, n * d))
    for a, b in edges:
        u = vertices[b] - vertices[a]
        block = stiffness * np.outer(u, u) / (u @ u)
        for p, q, s in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
            k[p * d:(p + 1) * d, q * d:(q + 1) * d] += s * block
    fixed = np.repeat(held, d)
    u = displacement.ravel().copy()
    u[~fixed] = np.linalg.solve(k[np.ix_(~fixed, ~fixed)], -k[np.ix_(~fixed, fixed)] @ u[fixed])
    return u.reshape(n, d)


def test_plane_pull_reaches_static_equilibrium():
    """Fig 4.1: a plane held at its border, one point pulled, relaxes to the static solution."""
    vertices, edges, border, centre = grid_plane(7, 2)
    params = SpringParams()
    mesh = SpringMesh(vertices, edges, params)
    held = border.copy()
    held[centre] = True
    pull = np.zeros_like(vertices)
    pull[centre] = [1e-3, 0.5e-3]
    for _ in range(150):
        result = mesh.relax(vertices + pull, held)
    expected = linear_static_pull(vertices, edges, params.stiffness, held, pull)
    np.testing.assert_allclose(result - vertices, expected, atol=2e-5)
    assert np.all(np.abs(expected[~held]) < np.abs(pull[centre]).max())


@pytest.mark.parametrize("integrator,steps", [("explicit", 24), ("implicit", 6), ("implicit", 1)])
def test_energy_never_grows_without_input(integrator, steps):
    """Released from a random deformation, with the virtual layer at rest, energy only falls."""
    vertices, edges, _, _ = grid_plane(6, 3)
    mesh = TwoLayerMesh(vertices, edges, SpringParams(integrator=integrator, steps_per_frame=steps))
    mesh.skin.positions += np.random.default_rng(0).normal(0.0, 0.3, vertices.shape)
    energies = [mesh.energy()]
    for _ in range(25):
        mesh.relax(vertices, np.zeros(len(vertices), dtype=bool))
        energies.append(mesh.energy())
    assert np.all(np.diff(energies) <= 1e-12 * energies[0])
    assert energies[-1] < 1e-2 * energies[0]


@pytest.mark.parametrize("integrator,steps", [("explicit", 24), ("implicit", 6)])
def test_two_layers_return_to_rest_one_layer_does_not(integrator, steps):
    """§4.6.1: after a pull and release, one layer keeps a different shape; two layers do not.

    One layer, border held: the centre is pulled out of the plane and let go.  Two layers: the
    centre's virtual node is pulled and let go.  A flat net of springs at rest length has no
    linear restoring force across its plane, so the one-layer bulge decays only slowly; the
    inter-layer springs restore every node linearly.
    """
    vertices, edges, border, centre = grid_plane(9, 3)
    params = SpringParams(integrator=integrator, steps_per_frame=steps)
    one, two = SpringMesh(vertices, edges, params), TwoLayerMesh(vertices, edges, params)
    pulled = vertices.copy()
    pulled[centre, 2] = 2.0
    one_held = border.copy()
    one_held[centre] = True
    driven = np.zeros(len(vertices), dtype=bool)
    driven[centre] = True
    for _ in range(10):
        one.relax(pulled, one_held)
        two.relax(pulled, driven)
    assert two.positions[centre, 2] > 1.0
    for _ in range(60):
        one.relax(vertices, border)
        two.relax(vertices, np.zeros_like(driven))
    rms = lambda p: np.sqrt(np.mean(np.sum((p - vertices) ** 2, axis=1)))  # noqa: E731
    print(f"rest-shape error after release: one layer {rms(one.positions):.4f}, two layers {rms(two.positions):.2e}")
    assert rms(one.positions) > 0.1
    assert rms(two.positions) < 0.01


def test_explicit_bound():
    """The bound is where explicit Euler's step matrix reaches spectral radius 1."""
    m, gamma, k = 1.0, 1.5, 4.0
    bound = explicit_step_bound(m, gamma, k)

    def radius(dt):
        step = np.array([[1 - k * dt**2 / m, 1 - gamma * dt / m], [-k * dt**2 / m, 1 - gamma * dt / m]])
        return np.abs(np.linalg.eigvals(step)).max()

    assert radius(0.99 * bound) < 1 < radius(1.01 * bound)
    assert explicit_step_bound(1.0, 0.0, 1.0) == pytest.approx(2.0)
    vertices, edges, _, _ = grid_plane(4, 2)
    with pytest.raises(ValueError, match="steps_per_frame"):
        SpringMesh(vertices, edges, SpringParams(steps_per_frame=2))
    SpringMesh(vertices, edges, SpringParams(steps_per_frame=2, integrator="implicit"))


def test_biphasic_force():
    """Eq. 4.33: stiffness alpha up to the strain threshold, beta beyond it (continuously)."""
    params = SpringParams(stiffness=1.0, stiffness_large=4.0, strain_threshold=0.1)
    mesh = SpringMesh([[0.0, 0.0], [2.0, 0.0]], [[0, 1]], params)
    for stretch, expected in [(0.1, 0.1), (-0.3, -0.3), (0.5, 1.0 * 0.2 + 4.0 * 0.3)]:
        force = mesh.spring_forces(np.array([[0.0, 0.0], [2.0 + stretch, 0.0]]))
        np.testing.assert_allclose(force, [[expected, 0.0], [-expected, 0.0]], atol=1e-12)


def test_deterministic():
    """The same inputs give bit-identical outputs (fixed step and sweep counts)."""
    vertices, edges, _, centre = grid_plane(6, 3)
    target = vertices.copy()
    target[centre] += [0.3, -0.2, 0.1]
    driven = np.zeros(len(vertices), dtype=bool)
    driven[centre] = True
    runs = []
    for _ in range(2):
        mesh = TwoLayerMesh(vertices, edges, SpringParams(integrator="implicit", steps_per_frame=2))
        runs.append([mesh.relax(target, driven) for _ in range(3)])
    assert all(np.array_equal(a, b) for a, b in zip(*runs))


def test_shipped_face_model_with_defaults():
    """The default constants are stable on the shipped wireframe and move the lips as asked."""
    from codec.face.model import default_model

    model = default_model()
    driven = np.zeros(len(model.vertices), dtype=bool)
    for name in ("right_eye", "left_eye", "outer_lips", "inner_lips"):
        driven[model.groups[name]] = True
    mesh = TwoLayerMesh(model.vertices, model.edges)
    lips = np.concatenate([model.groups["outer_lips"], model.groups["inner_lips"]])
    lower = lips[model.vertices[lips, 1] > model.vertices[lips, 1].mean()]
    target = model.vertices.copy()
    target[lower, 1] += 0.5  # open the mouth by half a model unit
    for _ in range(10):
        skin = mesh.relax(target, driven)
    assert np.all(np.isfinite(skin))
    assert 0.9 < np.mean(skin[lower, 1] - model.vertices[lower, 1]) / 0.5 < 1.0
