"""End-to-end head pose on fc-synth sequences: render known motion, track it, compare.

The clip is the decoder's own animation of a real face picture (:mod:`codec.report.synth`), so the
rotation is known exactly; the tracker sees only the rendered frames.  The trajectories keep
frame 0 at the rest pose (the tracker's poses are relative to its keyframe) and turn the head
out of the image plane, where the pose comes from parallax between the nose tip, the mouth
corners and the face's other features.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import clip_path

from codec.analysis.face_tracker import FaceTracker
from codec.face.model import default_model
from codec.report import synth

TRAJECTORIES = {
    # the trajectory: θy underestimated (MAE 0.077) when the nose was taken as matched
    "suzie": ("suzie_qcif_120f", {
        "frames": 40, "fps": 25,
        "pose": {"theta_x": {"amplitude": 0.1, "period": 40}, "theta_y": {"amplitude": 0.2, "period": 50},
                 "theta_z": {"amplitude": 0.08, "period": 30}, "t_x": {"amplitude": 4, "period": 45},
                 "t_y": {"amplitude": 2, "period": 35}},
        "contours": {"outer_lips.sy": {"amplitude": 1.5, "period": 12},
                     "inner_lips.sy": {"amplitude": 1.2, "period": 12}}}),
    # another face, larger turn
    "foreman": ("foreman_qcif_100f", {
        "frames": 40, "fps": 25,
        "pose": {"theta_x": {"amplitude": 0.12, "period": 33}, "theta_y": {"amplitude": 0.25, "period": 44},
                 "theta_z": {"amplitude": 0.06, "period": 27}, "t_x": {"amplitude": 3, "period": 50}},
        "contours": {"outer_lips.sy": {"amplitude": 1.0, "period": 15}}}),
}


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_rotation_mae_on_synthetic_clip(name):
    clip, trajectory = TRAJECTORIES[name]
    texture = synth.load_texture(clip_path(clip), 0)
    fit = synth.fit_texture(texture)
    _, poses, coeffs = synth.parse_trajectory(trajectory)
    tracker = FaceTracker(default_model())
    estimated = []
    for i, (frame, _) in enumerate(synth.synthesise(texture, fit, poses, coeffs)):
        if i == 0:
            tracker.start(frame)
        a = tracker.track(frame)
        assert not a.lost, a.reason
        estimated.append(a.pose)
    mae = np.abs(np.array(estimated) - poses).mean(axis=0)
    assert np.all(mae[:3] <= 0.05), f"rotation MAE per axis {np.round(mae[:3], 4)} rad"
    # the turn is measured, not shrunk towards zero (the failure this guards against)
    slope = np.polyfit(poses[:, 1], np.array(estimated)[:, 1], 1)[0]
    assert 0.75 < slope < 1.25, f"θy estimate / truth slope {slope:.2f}"
