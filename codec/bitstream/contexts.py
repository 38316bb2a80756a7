"""The probabilities of the arithmetic coder's contexts (spec §1 and the table of spec §5.1):
normative, a decoder must use these values.

Each context names the probability, in 1/256, that a bin is 0: one value for a flag ``af(c)``,
five for a signed value ``as(c)`` (its "not zero" bin, then its magnitude prefix bins 0, 1, 2 and
3 or later; :mod:`codec.bitstream.arith`).  Contexts:

* ``short``, ``count``: whether a FRAME group is shorter than the header's group_frames, and
  its frame count if so (spec §5.3);
* ``intra``: a frame's intra flag;
* ``pose.intra``: the five pose levels of an intra frame; ``pose.inter.i``: the difference of
  pose level i (θx, θy, θz, Tx, Ty) from the previous frame's;
* ``changed.intra`` / ``changed.inter``, ``coeff.intra`` / ``coeff.inter``: a contour group's
  changed flag and its coefficients in an intra / inter frame;
* ``moved.after_still`` / ``moved.after_moved``: a fit vertex's moved flag after a vertex that
  did not / did move (the first vertex counts as after one that did not);
* ``offset``: the difference of a moved fit vertex's offset (x, y) from the previous vertex's.

Measured: ``python tools/param_contexts.py`` on the three shared 4 s clips (foreman, suzie and
akiyo in appearance mode at its default rate and in model mode, each at the default settings),
Laplace's rule of succession over their bins (one half for a bin never counted: ``count``,
since the clips' groups are all full).  A table fitted to
the clips it was measured on codes them best; another talking head pays for the difference of
its statistics, a bin at most 8 bits (a probability of 1/256).
"""

PROBABILITIES: dict[str, tuple[int, ...]] = {
    "changed.inter": (246,),
    "changed.intra": (187,),
    "coeff.inter": (191, 236, 205, 128, 128),
    "coeff.intra": (184, 249, 171, 128, 128),
    "count": (128, 128, 128, 128, 128),
    "intra": (213,),
    "moved.after_moved": (17,),
    "moved.after_still": (246,),
    "offset": (134, 180, 240, 224, 128),
    "pose.inter.0": (120, 134, 178, 217, 171),
    "pose.inter.1": (140, 155, 141, 152, 235),
    "pose.inter.2": (160, 186, 203, 192, 171),
    "pose.inter.3": (162, 154, 171, 181, 213),
    "pose.inter.4": (142, 195, 205, 192, 171),
    "pose.intra": (59, 46, 87, 143, 229),
    "short": (253,),
}
