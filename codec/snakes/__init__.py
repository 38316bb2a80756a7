"""Active contours ("snakes") after thesis ch. 2: a small library in scikit-image's manner.

Users: the face tracker (:mod:`codec.analysis.features`: eye and lip contours in sigmoid fields),
the thesis experiments (tools/snake_experiments.py: Figs 2.10-2.17, the balloon, the shrinking
bias, the centre-of-gravity prediction of §2.7) and the benchmark against scikit-image's
``active_contour`` (tools/bench_snakes.py, squared-profile fields).

Conventions: images are (H, W) planes (uint8 or float); points are float64 arrays shaped (M, 2)
holding (x, y) in frame pixels, pixel centres at integer coordinates (scikit-image uses
(row, col)); a closed contour joins its last point to its first.  Distances, σ and forces are in
frame pixels whatever a field's upsampling.

Public API
----------
Fields (what pulls a snake onto edges):

potential_field(image, edge, ...) -> PotentialField
    The thesis's field: P = Q(distance to edges), the sigmoid of eq. 2.13-2.14
    (:mod:`codec.snakes.potential`).
nearest_edge_field(image, edge, ...) -> NearestEdgeField
    The squared profile: P = d²/2 to sub-pixel edge points, force = the vector to the nearest
    one; a snake lands on an edge in one step (:mod:`codec.snakes.nearest_edge`).
smooth, edge_map, distance_to_edges, sigmoid_q, subpixel_edges
    The pipeline's steps (:mod:`codec.snakes.edges`, :mod:`codec.snakes.potential`,
    :mod:`codec.snakes.nearest_edge`).

Snakes (:mod:`codec.snakes.snake`, eq. 2.4-2.22):

Snake(SnakeParams(...)).fit(field, points) -> SnakeResult
    Semi-implicit dynamics with image and balloon forces; AdaptiveWeights for the per-point α, β
    of eq. 2.17-2.19; stiffness_matrix and internal_energy are the equations themselves.
SnakeTracker(snake, initial).update(field) -> SnakeResult
    One contour through a sequence, each frame started from the centre-of-gravity prediction of
    eq. 2.23-2.24 (:mod:`codec.snakes.tracking`); centre_of_gravity, predict_centre.

Contours and test objects:

unit_normals, resample, segment_lengths, turning_angles, normal_motion
    Contour geometry (:mod:`codec.snakes.geometry`).
Shape.disk / .ellipse / .square / .blob, circle, ellipse_points
    Synthetic objects with a known boundary and initial contours, as ``skimage.data`` holds
    test images (:mod:`codec.snakes.shapes`).

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, ch. 2 and Appendix C.
.. [2] M. Kass, A. Witkin and D. Terzopoulos, "Snakes: Active contour models", Int. J. Comput.
   Vision, 1(4):321-331, 1988.
.. [3] L. D. Cohen and I. Cohen, "Finite-element methods for active contour models and balloons
   for 2-D and 3-D images", IEEE Trans. Pattern Anal. Mach. Intell., 15(11):1131-1147, 1993.
.. [4] F. Leymarie and M. D. Levine, "Tracking deformable objects in the plane using an active
   contour model", IEEE Trans. Pattern Anal. Mach. Intell., 15(6):617-634, 1993.
.. [5] G. Borgefors, "Distance transformations in digital images", Comput. Vision Graphics
   Image Process., 34(3):344-371, 1986.
.. [6] U. Montanari, "A method for obtaining skeletons using a quasi-Euclidean distance",
   J. ACM, 15(4):600-624, 1968.
.. [7] J. Canny, "A computational approach to edge detection", IEEE Trans. Pattern Anal. Mach.
   Intell., 8(6):679-698, 1986.
.. [8] F. Devernay, "A non-maxima suppression method for edge detection with sub-pixel
   accuracy", INRIA Research Report RR-2724, 1995.
"""

from codec.snakes.edges import edge_map, smooth
from codec.snakes.geometry import normal_motion, resample, segment_lengths, turning_angles, unit_normals
from codec.snakes.nearest_edge import NearestEdgeField, nearest_edge_field, subpixel_edges
from codec.snakes.potential import PotentialField, distance_to_edges, potential_field, sigmoid_q
from codec.snakes.shapes import Shape, circle, ellipse_points
from codec.snakes.snake import AdaptiveWeights, Snake, SnakeParams, SnakeResult, internal_energy, stiffness_matrix
from codec.snakes.tracking import SnakeTracker, centre_of_gravity, predict_centre

__all__ = [
    "AdaptiveWeights",
    "NearestEdgeField",
    "PotentialField",
    "Shape",
    "Snake",
    "SnakeParams",
    "SnakeResult",
    "SnakeTracker",
    "centre_of_gravity",
    "circle",
    "distance_to_edges",
    "edge_map",
    "ellipse_points",
    "internal_energy",
    "nearest_edge_field",
    "normal_motion",
    "potential_field",
    "predict_centre",
    "resample",
    "segment_lengths",
    "sigmoid_q",
    "smooth",
    "stiffness_matrix",
    "subpixel_edges",
    "turning_angles",
    "unit_normals",
]
