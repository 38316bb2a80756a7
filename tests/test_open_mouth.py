"""An open mouth with teeth showing (:mod:`codec.analysis.face_init`): told from a closed slit by
its teeth, white where a lip's shine is red, and followed along the lips' inner edges to where
they meet.  Real clips with an open smile painted on their reference mouths
(:func:`codec.bench.variants.open_mouth`) and profiles made by hand."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_tracker, shared_variant

from codec.analysis.face_init import _opening_rows, cr_at_luma, initial_points


def corner_errors(points5: np.ndarray, ref5: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points5[3:] - ref5[3:], axis=1) / np.linalg.norm(ref5[1] - ref5[0])


def closed_then_open_profile():
    """A mouth's middle rows: skin 140, the upper lip's edge (90) at row 10, teeth (190) on rows
    12-16, the inside of the mouth (40) at row 19, skin again."""
    profile = np.full(40, 140.0)
    profile[8:12] = [120, 90, 100, 150]
    profile[12:17] = 190
    profile[17:22] = [120, 60, 40, 70, 120]
    return profile


def test_teeth_beside_the_slit_open_the_mouth_and_a_red_shine_does_not():
    profile = closed_then_open_profile()
    slit = int(np.argmin(profile))
    white = np.zeros_like(profile)
    top, bottom, _ = _opening_rows(profile, slit, 140.0, white)
    assert (top, bottom) == (9, 19)
    red = white.copy()
    red[12:17] = 8.0                       # the same bright band, redder than the skin: a lip's shine
    assert _opening_rows(profile, slit, 140.0, red) is None
    closed = np.full(40, 140.0)
    closed[8:14] = [120, 100, 60, 100, 120, 140]
    assert _opening_rows(closed, int(np.argmin(closed)), 140.0, white) is None


SMILES = [(clip, variant) for clip in ("foreman_qcif_100f", "akiyo_cif_60f")
          for variant in ("smile", "smile+mirror", "smile+half")]


def smile_corner_errors(clip: str, variant: str, colour: bool) -> np.ndarray:
    frames, k5 = shared_variant(clip, variant, 1)
    frame = frames[0]
    cr = cr_at_luma(frame, frame.y.shape) if colour else None
    return corner_errors(initial_points(frame.y, cr=cr).points5, k5[0])


@pytest.mark.parametrize("clip, variant", SMILES)
def test_an_open_smile_has_its_corners_where_the_lips_meet(clip, variant):
    """Measured: the worse corner 0.05-0.10 iod off (first frames)."""
    assert smile_corner_errors(clip, variant, colour=True).max() < 0.12


def test_without_colour_an_open_smile_is_taken_for_a_slit():
    """Measured: corners 0.064 iod off on average with the open-mouth model, 0.166 without (the
    slit search then follows the dark inside of the mouth and stops inside the opening)."""
    with_model = np.mean([smile_corner_errors(c, v, colour=True) for c, v in SMILES])
    without = np.mean([smile_corner_errors(c, v, colour=False) for c, v in SMILES])
    assert without > 2 * with_model


def test_a_smile_is_tracked_to_its_corners():
    """akiyo with an open smile: over its 60 frames the tracked corners are 0.07 iod off on
    average (0.16 before the open-mouth model), five-point NME 0.047 (0.081)."""
    frames, k5 = shared_variant("akiyo_cif_60f", "smile", 30)
    _, tracked, _ = run_tracker(frames)
    assert len(tracked) >= 25  # the first frames' fits are refused as doubtful: weak outer lips
    errors = np.array([corner_errors(a.points5, k5[i]) for i, a in tracked])
    assert errors.mean() < 0.09 and errors.max() < 0.2


def test_a_plane_without_colour_has_no_cr():
    assert cr_at_luma(np.zeros((8, 8), np.uint8), (8, 8)) is None


def test_a_grey_picture_has_no_colour_to_tell_teeth_by():
    """Mono input (converted to 4:2:0 with Cr flat): every mouth is taken for closed, as without
    Cr, rather than a lip's shine for teeth."""
    frames, _ = shared_variant("akiyo_cif_60f", "smile", 1)
    frame = frames[0]
    flat = np.full(frame.y.shape, 128, np.uint8)
    assert np.allclose(initial_points(frame.y, cr=flat).points5, initial_points(frame.y).points5)
