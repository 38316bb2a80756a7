"""The probabilities of the arithmetic coder's contexts (spec §1 and the table of spec §5.1):
normative, a decoder must use these values.

Each context names the probability, in 1/256, that a bin is 0: one value for a flag ``af(c)``,
five for a signed value ``as(c)`` (its "not zero" bin, then its magnitude prefix bins 0, 1, 2 and
3 or later; :mod:`codec.bitstream.arith`).  Contexts:

* ``intra``: a frame's intra flag;
* ``pose.intra``: the five pose levels of an intra frame; ``pose.inter.i``: the difference of
  pose level i (θx, θy, θz, Tx, Ty) from the previous frame's;
* ``changed.intra`` / ``changed.inter``, ``coeff.intra`` / ``coeff.inter``: a contour group's
  changed flag and its coefficients in an intra / inter frame;
* ``moved.after_still`` / ``moved.after_moved``: a fit vertex's moved flag after a vertex that
  did not / did move (the first vertex counts as after one that did not);
* ``offset``: the difference of a moved fit vertex's offset (x, y) from the previous vertex's.

Measured: ``python tools/param_contexts.py`` on the three shared 4 s clips (foreman, suzie and
akiyo at the default settings), Laplace's rule of succession over their bins.  A table fitted to
the clips it was measured on codes them best; another talking head pays for the difference of
its statistics, a bin at most 8 bits (a probability of 1/256).
"""

PROBABILITIES: dict[str, tuple[int, ...]] = {
    "changed.inter": (249,),
    "changed.intra": (191,),
    "coeff.inter": (191, 222, 205, 128, 128),
    "coeff.intra": (186, 248, 128, 128, 128),
    "intra": (230,),
    "moved.after_moved": (17,),
    "moved.after_still": (246,),
    "offset": (129, 179, 239, 205, 128),
    "pose.inter.0": (103, 144, 218, 233, 128),
    "pose.inter.1": (138, 178, 152, 208, 192),
    "pose.inter.2": (171, 172, 247, 128, 128),
    "pose.inter.3": (174, 165, 188, 199, 171),
    "pose.inter.4": (153, 204, 221, 192, 128),
    "pose.intra": (69, 44, 96, 160, 207),
}
