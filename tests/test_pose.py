"""Pose inputs (eqs. 3.13-3.14), the shipped network and the two baselines."""

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codec.analysis.pose import (
    WEIGHTS_SHA256,
    PoseEstimator,
    default_net,
    load_net,
    network_inputs,
    pose_lsq,
    pose_pnp,
)
from codec.errors import AnalysisError, ModelError
from codec.face.geometry import View, project
from codec.face.model import default_model

ROOT = Path(__file__).resolve().parents[1]
F3D = default_model().feature_points()
VIEW = View(scale=27.0 / np.linalg.norm(F3D[0, :2] - F3D[1, :2]), pivot=np.zeros(3),
            origin=[88.0, 72.0])
P0 = project(F3D, np.zeros(5), VIEW)


def random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(-0.3, 0.3, (n, 3)), rng.uniform(-8, 8, (n, 2))], axis=1)


def test_weights_file_is_the_recorded_one():
    path = ROOT / "codec/analysis/pose_weights.npz"
    assert hashlib.sha256(path.read_bytes()).hexdigest() == WEIGHTS_SHA256
    net = default_net()
    assert net.variant == "nose" and net.command.startswith("python tools/train_pose.py")


def test_weights_load_without_training_code():
    code = ("import sys; sys.modules['torch'] = None\n"
            "from codec.analysis.pose import PoseEstimator\n"
            "import numpy as np\n"
            "p = np.array([[70., 60], [97, 60], [83, 75], [74, 88], [92, 88]])\n"
            "print(PoseEstimator(p).estimate(p + 1.0))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/")
    assert out.returncode == 0, out.stderr
    assert "torch" not in out.stderr


def test_round_trip_noise_free():
    est = PoseEstimator(P0)
    for pose in random_poses(50):
        points = project(F3D, pose, VIEW)
        got = est.estimate(points)
        np.testing.assert_allclose(got[:3], pose[:3], atol=0.02)
        np.testing.assert_allclose(got[3:], pose[3:], atol=1e-4)  # mean displacement
        np.testing.assert_allclose(pose_lsq(P0, points, F3D), pose, atol=1e-7)
        np.testing.assert_allclose(pose_pnp(P0, points, F3D), pose, atol=5e-3)


def test_translation_only_gives_no_rotation():
    got = PoseEstimator(P0).estimate(P0 + [3.0, -2.0])
    np.testing.assert_allclose(got[:3], 0.0, atol=5e-3)
    np.testing.assert_allclose(got[3:], [3.0, -2.0])


def test_inputs_do_not_depend_on_resolution_or_translation():
    pose = np.array([0.1, -0.2, 0.05, 2.0, 1.0])
    big = View(scale=VIEW.scale * 4, pivot=np.zeros(3), origin=[300.0, 200.0])
    p_small, p_big = project(F3D, pose, VIEW), project(F3D, pose * [1, 1, 1, 4, 4], big)
    x_small = network_inputs(P0, p_small, "nose")
    x_big = network_inputs(project(F3D, np.zeros(5), big), p_big, "nose")
    np.testing.assert_allclose(x_small, x_big, atol=1e-12)
    np.testing.assert_allclose(network_inputs(P0, p_small + 5.0, "nose"), x_small, atol=1e-12)
    assert network_inputs(P0, p_small, "full").shape == (10,)


@pytest.mark.parametrize("bad", [np.zeros((4, 2)), np.zeros((5, 3)), np.zeros(10),
                                 np.full((5, 2), np.nan), "five points"])
def test_malformed_points(bad):
    with pytest.raises(AnalysisError):
        PoseEstimator(bad)
    with pytest.raises(AnalysisError):
        PoseEstimator(P0).estimate(bad)
    with pytest.raises(AnalysisError):
        pose_lsq(P0, bad, F3D)


def test_zero_inter_ocular_distance():
    p = P0.copy()
    p[1] = p[0]
    with pytest.raises(AnalysisError, match="inter-ocular"):
        PoseEstimator(p)


def test_bad_noise_level():
    with pytest.raises(AnalysisError):
        PoseEstimator(P0, noise_px=-1.0)


def test_malformed_weights_file(tmp_path):
    bad = tmp_path / "w.npz"
    bad.write_bytes(b"not an npz")
    with pytest.raises(ModelError):
        load_net(bad)
    net = default_net()
    np.savez(bad, w1=net.w1[:, :3], b1=net.b1, w2=net.w2, b2=net.b2, in_mean=net.in_mean,
             in_std=net.in_std, out_scale=net.out_scale, variant="nose", noise_input=True,
             command="x")
    with pytest.raises(ModelError, match="malformed"):
        load_net(bad)


def test_estimator_view_projects_the_mesh():
    """Decoder path: the keyframe view and an estimated pose place the whole mesh."""
    est = PoseEstimator(P0)
    np.testing.assert_allclose(project(F3D, np.zeros(5), est.view), P0, atol=1e-9)
    pose = np.array([0.1, -0.1, 0.2, 3.0, -1.0])
    mesh = project(default_model().vertices, est.estimate(project(F3D, pose, VIEW)), est.view)
    truth = project(default_model().vertices, pose, VIEW)
    assert mesh.shape == (len(default_model().vertices), 2)
    assert np.abs(mesh - truth).max() < 0.5  # pixels, at a 27 px inter-ocular distance
