"""Numerical guards: the potential field, snakes and spring meshes never hand back NaN
or infinity — adversarial images, extreme parameters and degenerate contours end in finite
output or a clean AnalysisError / ValueError.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from codec.errors import AnalysisError
from codec.face.model import mesh_edges
from codec.snakes.potential import potential_field
from codec.snakes.snake import AdaptiveWeights, Snake, SnakeParams
from codec.synthesis.spring_params import SpringParams
from codec.synthesis.springs import SpringMesh, TwoLayerMesh

H = W = 48
YY, XX = np.mgrid[0:H, 0:W]
CIRCLE = np.where((XX - 24) ** 2 + (YY - 24) ** 2 < 100, 200, 40).astype(np.uint8)
IMAGES = {
    "checker1": ((XX + YY) % 2 * 255).astype(np.uint8),
    "checker8": (((XX // 8 + YY // 8) % 2) * 255).astype(np.uint8),
    "one_bright_pixel": np.pad(np.full((1, 1), 255, np.uint8), ((20, 27), (20, 27))),
    "huge_contrast_halves": np.where(XX < 24, 0, 255).astype(np.uint8),
    "float_1e30_contrast": np.where(XX < 24, -1e30, 1e30),
    "float_nan_half": np.where(XX < 24, np.nan, 1.0),
    "float_inf_half": np.where(XX < 24, np.inf, 1.0),
    "noise": np.random.default_rng(0).integers(0, 256, (H, W)).astype(np.uint8),
    "circle": CIRCLE,
    "tiny_2x2_checker": np.array([[0, 255], [255, 0]], np.uint8),
}
FLAT = {"all_zero": np.zeros((H, W), np.uint8), "all_255": np.full((H, W), 255, np.uint8),
        "all_0.5_float": np.full((H, W), 0.5)}
FIELD_OPTIONS = [{}, {"upsample": 4}, {"edge": "canny"}, {"edge": "horizontal", "force_sigma": 2.0}]


def finite_or_clean(fn):
    """Run fn; a clean AnalysisError/ValueError passes, else every returned array must be finite."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # overflow warnings are fine if the result is finite
        try:
            out = fn()
        except (AnalysisError, ValueError):
            return None
    for a in out if isinstance(out, tuple) else (out,):
        assert np.all(np.isfinite(np.asarray(a, dtype=np.float64))), "non-finite output"
    return out


def field_arrays(f):
    return f.fields, f.potential, np.float64(f.critical_gain)


# --------------------------------------------------------------------------- potential field
@pytest.mark.parametrize("options", FIELD_OPTIONS, ids=str)
@pytest.mark.parametrize("name", sorted(IMAGES))
def test_field_of_adversarial_images_is_finite(name, options):
    finite_or_clean(lambda: field_arrays(potential_field(IMAGES[name], **options)))


@pytest.mark.parametrize("options", FIELD_OPTIONS, ids=str)
@pytest.mark.parametrize("name", sorted(FLAT))
def test_field_of_a_flat_image_is_an_analysis_error(name, options):
    with pytest.raises(AnalysisError, match="no edge pixels"):
        potential_field(FLAT[name], **options)


@pytest.mark.parametrize("options", [
    {"smooth_sigma": 0}, {"smooth_sigma": 1e-9}, {"smooth_sigma": 1e3}, {"q_sigma": 1e-30}, {"q_sigma": 1e30},
    {"i_max": 1e-30}, {"i_max": 1e30}, {"force_sigma": 1e3}, {"threshold": 0}, {"threshold": 1.0},
    {"threshold": 2.0}, {"upsample": 8}, {"roi": (20, 20, 2, 2)}, {"roi": (-100, -100, 1000, 1000)},
], ids=str)
def test_field_with_extreme_parameters_is_finite_or_refused(options):
    finite_or_clean(lambda: field_arrays(potential_field(CIRCLE, **options)))


def test_field_with_zero_q_sigma_is_refused():
    with pytest.raises(ValueError, match=r"q_sigma and i_max \(eq. 2.14\) must be finite and positive, got 0, 1.0"):
        potential_field(CIRCLE, q_sigma=0)


def test_field_with_zero_i_max_is_refused():
    with pytest.raises(ValueError, match=r"q_sigma and i_max \(eq. 2.14\) must be finite and positive, got 4.0, 0"):
        potential_field(CIRCLE, i_max=0)


def test_field_samples_far_outside_are_clamped_and_finite():
    f = potential_field(CIRCLE, upsample=2, force_sigma=1.0)
    forces, p = f.sample(np.array([[-1e9, -1e9], [1e9, 1e9], [24.0, 24.0]]))
    assert np.isfinite(forces).all() and np.isfinite(p).all()


# --------------------------------------------------------------------------- snakes
FIELD = potential_field(CIRCLE, upsample=2, force_sigma=1.0)
T = np.linspace(0, 2 * np.pi, 20, endpoint=False)
RING = np.c_[24 + 8 * np.cos(T), 24 + 8 * np.sin(T)]
SNAKE_OPTIONS = [
    {}, {"alpha": 1e-12, "beta": 1e-12}, {"alpha": 1e12, "beta": 1e12}, {"gamma": 1e-12}, {"gamma": 1e12},
    {"tau": 1e9}, {"tau": 1e-12}, {"balloon": 1e9}, {"balloon": -1e9}, {"k_ext": 1e12}, {"k_ext": -1e12},
    {"alpha": -1.0}, {"beta": -5.0}, {"tau": 0.0}, {"max_step": 0.0}, {"max_step": 1e-12}, {"resample_every": 1},
    {"adaptive": AdaptiveWeights()}, {"closed": False},
    {"adaptive": AdaptiveWeights(k_alpha=1e12, k_beta=1e12, alpha_range=(0, 1e12), beta_range=(0, 1e12))},
]


def _inside(points):
    x0, y0, x1, y1 = FIELD.bounds
    return np.all((points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= y0) & (points[:, 1] <= y1))


@pytest.mark.parametrize("options", SNAKE_OPTIONS, ids=str)
def test_snake_with_extreme_parameters_stays_finite_and_inside(options):
    result = finite_or_clean(lambda: Snake(SnakeParams(max_iter=200, **options)).fit(FIELD, RING).points)
    if result is not None:
        assert _inside(result)


def test_snake_with_zero_damping_is_refused():
    with pytest.raises(ValueError, match="SnakeParams.gamma must be finite and positive, got 0.0"):
        SnakeParams(gamma=0.0, max_iter=10)


DEGENERATE = {
    "all_points_equal": np.full((20, 2), 24.0),
    "collinear": np.c_[np.linspace(10, 38, 20), np.full(20, 24.0)],
    "three_points": RING[:3],
    "repeated_pairs": np.repeat(RING[::2], 2, axis=0),
    "on_the_border": np.c_[np.full(20, FIELD.bounds[0]), np.linspace(FIELD.bounds[1], FIELD.bounds[3], 20)],
}


@pytest.mark.parametrize("options", [{}, {"resample_every": 5}, {"adaptive": AdaptiveWeights()}, {"closed": False},
                                     {"balloon": 1.0}], ids=str)
@pytest.mark.parametrize("name", sorted(DEGENERATE))
def test_snake_from_degenerate_contours_stays_finite(name, options):
    result = finite_or_clean(lambda: Snake(SnakeParams(max_iter=100, **options)).fit(FIELD, DEGENERATE[name]).points)
    if result is not None:
        assert _inside(result)


@pytest.mark.parametrize("points", [RING[:2], np.vstack([RING[:-1], [np.nan, 1]]), np.vstack([RING[:-1], [np.inf, 1]]),
                                    RING + 100, np.zeros((0, 2)), RING[:, :1]],
                         ids=["two_points", "nan", "inf", "outside", "empty", "one_column"])
def test_snake_refuses_bad_contours(points):
    with pytest.raises(AnalysisError):
        Snake(SnakeParams(max_iter=10)).fit(FIELD, points)


# --------------------------------------------------------------------------- springs
TRIANGLES = np.array([[0, 1, 2], [1, 2, 3], [2, 3, 4], [3, 4, 5]])
EDGES = mesh_edges(TRIANGLES)
GRID = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0, 2], [1, 2]], float) * 10
MESHES = {"grid": GRID, "all_points_equal": np.zeros((6, 2)), "collinear": np.c_[np.arange(6.0), np.zeros(6)],
          "huge_1e150": GRID * 1e150, "tiny_1e-300": GRID * 1e-300}
MASK = np.zeros(6, bool)
MASK[0] = True


@pytest.mark.parametrize("offset", [1.0, 1e6, 1e12, 1e100])
@pytest.mark.parametrize("integrator", ["explicit", "implicit"])
@pytest.mark.parametrize("name", sorted(MESHES))
def test_spring_meshes_stay_finite(name, integrator, offset):
    rest = MESHES[name]
    target = rest.copy()
    target[0] += offset

    def one_layer():
        mesh = SpringMesh(rest, EDGES, SpringParams(integrator=integrator))
        return mesh.relax(target, MASK, n_steps=50), np.float64(mesh.energy()), mesh.spring_forces()

    def two_layers():
        mesh = TwoLayerMesh(rest, EDGES, SpringParams(integrator=integrator))
        return [mesh.relax(target, MASK) for _ in range(5)][-1], np.float64(mesh.energy())

    finite_or_clean(one_layer)
    finite_or_clean(two_layers)


@pytest.mark.parametrize("integrator", ["explicit", "implicit"])
@pytest.mark.parametrize("params", [
    {"stiffness": 1e-12, "stiffness_large": 1e-12}, {"stiffness": 1e12, "stiffness_large": 1e12}, {"mass": 1e-12},
    {"mass": 1e12}, {"damping_ratio": 0}, {"damping_ratio": 1e6}, {"steps_per_frame": 1}, {"strain_threshold": 0},
    {"strain_threshold": -1}, {"damping_ratio": -1}, {"sweeps": 0}, {"anchor_stiffness": 1e12}, {"drive_stiffness": -5},
    {"stiffness": 0}, {"stiffness": 2, "stiffness_large": 1},
], ids=str)
def test_two_layer_mesh_with_extreme_constants_is_finite_or_refused(params, integrator):
    def run():
        mesh = TwoLayerMesh(GRID, EDGES, SpringParams(integrator=integrator, **params))
        target = GRID.copy()
        target[0] += 3
        return [mesh.relax(target, MASK) for _ in range(5)][-1], np.float64(mesh.energy())

    finite_or_clean(run)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_spring_relax_refuses_non_finite_targets(bad):
    mesh = SpringMesh(GRID, EDGES)
    with pytest.raises(ValueError, match=r"spring targets must be finite and within 1e\+12 px"):
        mesh.relax(np.full_like(GRID, bad), MASK)
    np.testing.assert_array_equal(mesh.positions, GRID)  # refused before any step


def test_spring_relax_refuses_a_target_beyond_1e154():
    """Squared, such a distance would overflow; targets are refused past MAX_COORDINATE (1e12 px)."""
    target = GRID.copy()
    target[0] += 1e200
    with pytest.raises(ValueError, match=r"spring targets must be finite and within 1e\+12 px"):
        SpringMesh(GRID, EDGES).relax(target, MASK)


@pytest.mark.parametrize("params, message", [
    ({"steps_per_frame": 0}, "SpringParams.steps_per_frame must be a whole number >= 1, got 0"),
    ({"mass": 0}, "SpringParams.mass must be finite and positive, got 0"),
], ids=["steps_per_frame", "mass"])
def test_spring_constants_that_divide_by_zero_are_refused(params, message):
    with pytest.raises(ValueError, match=message):
        SpringParams(**params)


@pytest.mark.parametrize("integrator", ["explicit", "implicit"])
def test_negative_mass_is_refused(integrator):
    with pytest.raises(ValueError, match="SpringParams.mass must be finite and positive, got -1"):
        SpringParams(mass=-1, integrator=integrator)


def test_spring_mesh_refuses_non_finite_rest_vertices():
    with pytest.raises(ValueError):
        SpringMesh(np.full_like(GRID, np.nan), EDGES)
