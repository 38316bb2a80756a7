"""Encoder-side face analysis: find the face on a keyframe, then measure it in every frame.

:class:`codec.analysis.face_tracker.FaceTracker` is the entry point; it orchestrates one module per
step: face_init (keyframe detection) or init_file (points given by hand), features (eye and lip
snakes, on :mod:`codec.snakes`), model_fit (the face model on the keyframe), rigid_motion and
optical_flow (the face region's motion), feature_points (the five points), face_layout (which
points and contours), face_region (the loss check by correlation), pose (the pose network of
§3.5), with the tracker's state in tracker_state and 2-D maps in affine; overlay draws what it
measured.
"""
