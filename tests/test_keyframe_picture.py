"""The keyframe picture (spec §4.1) on the shared clips: no colour stripe at the top.

Version 1 coded the planes as one grey WebP mosaic with U and V right under the luma, and WebP
carried luma into the first chroma rows: errors of 33-40 levels in the top three rows of U and V
of every decoded frame.  The AV1 picture codes the planes directly.  Every pixel a decoded frame
shows outside the face is the keyframe picture's, so the picture is what is checked, on the
first and the middle frame of every shared clip, at the default quality.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CLIPS, SHARED_DATA, clip_path

from codec.bitstream.picture import decode_keyframe
from codec.encoding.pictures import encode_keyframe
from codec.files.y4m import Y4MReader

#: The brief's bound on chroma error in the top rows of a decoded frame, levels.
TOP_ROWS_MAX_ERROR = 12
#: Chroma rows checked: the three that version 1 spoiled.
TOP_ROWS = 3

#: Every clip in ../shared/data; without it, the clips conftest knows, which then skip.
SHARED_CLIPS = sorted(p.stem for p in SHARED_DATA.glob("*.y4m")) or sorted(CLIPS)


@pytest.mark.parametrize("clip", SHARED_CLIPS)
def test_no_chroma_stripe_in_the_top_rows(clip):
    with Y4MReader(clip_path(clip)) as reader:
        middle = reader.estimated_frames() // 2
        frames = [f for i, f in zip(range(middle + 1), reader) if i in (0, middle)]
    for frame in frames:
        height, width = frame.y.shape
        decoded = decode_keyframe(encode_keyframe(frame), width, height)
        for got, want in ((decoded.u, frame.u), (decoded.v, frame.v)):
            error = np.abs(got[:TOP_ROWS].astype(int) - want[:TOP_ROWS]).max()
            assert error <= TOP_ROWS_MAX_ERROR, f"{clip}: chroma error {error} in the top {TOP_ROWS} rows"
