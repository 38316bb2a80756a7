"""The tracker's face layout (which points, which contours) and its 2-D similarity maps."""

import numpy as np

from codec.analysis import affine
from codec.analysis.face_layout import EYES, MOUTH_CORNERS, FaceLayout
from codec.face.fit import KeyframeFit, keyframe_points
from codec.face.model import default_model


def placed_model():
    """The default model's vertices in a keyframe (scale 40 px per unit, a slight roll) and P1..P5."""
    model = default_model()
    fit = KeyframeFit.rigid(model, 40.0, 0.1, (90.0, 70.0))
    points = keyframe_points(model, fit)
    p5 = np.stack([points[model.groups[g]].mean(0) for g in
                   ("right_eye", "left_eye", "nose_tip", "right_mouth_corner", "left_mouth_corner")])
    return model, points, p5


def test_lip_corners_are_the_corner_vertices_in_both_lip_contours():
    model = default_model()
    layout = FaceLayout.of(model)
    outer, inner = model.groups["outer_lips"], model.groups["inner_lips"]
    corners = [model.groups["right_mouth_corner"][0], model.groups["left_mouth_corner"][0]]
    assert [outer[i] for i in layout.lip_corners] == corners
    # inner_lips is ordered as outer_lips: its corners (MediaPipe 78 and 308) at the same places
    assert model.mediapipe_index[inner[list(layout.lip_corners)]].tolist() == [78, 308]


def test_start_shapes_sit_on_the_points_and_pin_makes_contours_agree():
    model, points, p5 = placed_model()
    layout = FaceLayout.of(model)
    moved = p5 + [[1.0, -0.5], [-0.7, 0.3], [0.0, 0.0], [1.5, 0.5], [-1.0, 0.8]]
    shapes = {g: layout.start_shape(g, points[model.groups[g]], moved)
              for g in ("right_eye", "left_eye", "outer_lips", "inner_lips")}
    np.testing.assert_allclose([shapes["right_eye"].mean(0), shapes["left_eye"].mean(0)], moved[EYES])
    np.testing.assert_allclose(shapes["outer_lips"][list(layout.lip_corners)], moved[MOUTH_CORNERS], atol=1e-9)
    inner = shapes["inner_lips"][list(layout.lip_corners)]
    assert np.linalg.norm(inner[1] - inner[0]) < np.linalg.norm(moved[4] - moved[3])
    noisy = {g: c + 0.3 for g, c in shapes.items()}
    before = {g: c.copy() for g, c in noisy.items()}
    pinned = layout.pin(noisy, moved)
    np.testing.assert_allclose(pinned["right_eye"].mean(0), moved[0])
    np.testing.assert_allclose(pinned["outer_lips"][list(layout.lip_corners)], moved[MOUTH_CORNERS])
    np.testing.assert_array_equal(pinned["inner_lips"], noisy["inner_lips"])
    for g in noisy:                                       # the input is left alone
        np.testing.assert_array_equal(noisy[g], before[g])


def test_similarity_maps_compose_and_invert():
    a = affine.similarity_matrix(1.3, 0.4, np.array([5.0, -2.0]))
    b = affine.similarity_matrix(0.8, -0.2, np.array([-1.0, 3.0]))
    p = np.array([[0.0, 0.0], [10.0, 4.0], [-3.0, 7.5]])
    np.testing.assert_allclose(affine.apply(affine.compose(a, b), p), affine.apply(a, affine.apply(b, p)))
    np.testing.assert_allclose(affine.apply(affine.relative(a, b), affine.apply(b, p)), affine.apply(a, p))
    np.testing.assert_allclose(affine.scale_and_angle(a), (1.3, 0.4))
