"""fc-synth: trajectories, rendering with ground truth, and the ground-truth stream."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import clip_path

from codec.cli import report_main, synth_main
from codec.errors import CodecError
from codec.files.y4m import Y4MReader
from codec.report.synth import parse_trajectory

TRAJECTORY = {
    "frames": 24,
    "fps": "25/1",
    "pose": {"theta_y": {"amplitude": 0.15, "period": 24}, "t_x": {"amplitude": 3, "period": 12},
             "theta_z": [0.002 * f for f in range(24)]},
    "contours": {"outer_lips.sy": {"amplitude": 1.5, "period": 8}},
}


def test_trajectory_forms():
    fps, poses, coeffs = parse_trajectory(TRAJECTORY)
    assert fps == 25 and poses.shape == (24, 5) and coeffs.shape == (24, 4, 4)
    assert poses[6, 1] == pytest.approx(0.15) and poses[3, 3] == pytest.approx(3.0)
    assert poses[10, 2] == pytest.approx(0.02) and coeffs[2, 2, 3] == pytest.approx(1.5)
    assert np.all(poses[:, 0] == 0) and np.all(poses[:, 4] == 0)


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"fps": 25}, "needs 'frames'"),
        ({"frames": 3, "pose": {"roll": [0, 0, 0]}}, "unknown pose parameter"),
        ({"frames": 3, "pose": {"t_x": [0, 1]}}, "has 2 values for 3 frames"),
        ({"frames": 3, "pose": {"t_x": {"amplitude": 1}}}, "period > 0"),
        ({"frames": 3, "contours": {"nose.sy": [0, 0, 0]}}, "unknown contour parameter"),
        ({"frames": 0}, "frames must be"),
    ],
)
def test_bad_trajectories(bad, message):
    with pytest.raises(CodecError, match=message):
        parse_trajectory(bad)


def test_synth_renders_with_truth_and_its_stream_decodes_faithfully(tmp_path, capsys):
    texture = clip_path("suzie_qcif_120f")
    traj = tmp_path / "traj.json"
    traj.write_text(json.dumps(TRAJECTORY))
    out, fcb = tmp_path / "synth.y4m", tmp_path / "truth.fcb"
    argv = [str(texture), str(out), "--trajectory", str(traj), "--fcb", str(fcb), "--keyframe-quality", "90"]
    assert synth_main(argv) == 0
    truth = json.loads(out.with_suffix(".truth.json").read_text())
    frames = list(Y4MReader(out))
    assert len(frames) == truth["frames"] == 24 and len(truth["per_frame"][5]["points5"]) == 5
    # Frame 0 is at rest: the picture is the texture itself inside the face.
    original = Y4MReader(texture).read_frame()
    x0, y0, x1, y1 = 39, 12, 135, 114
    assert np.abs(frames[0].y[y0:y1, x0:x1].astype(int) - original.y[y0:y1, x0:x1]).mean() < 0.5
    # The head turns: feature points move with the trajectory.
    p5 = np.array([f["points5"] for f in truth["per_frame"]])
    assert np.ptp(p5[:, 2, 0]) > 4
    # Renderer fidelity: the ground-truth stream decodes to >= 35 dB in the face region.
    capsys.readouterr()
    assert report_main([str(out), str(fcb), "--box", f"{x0},{y0},{x1},{y1}", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["face_psnr_y"] >= 35
