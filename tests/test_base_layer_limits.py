"""The appearance layer's limits in the decoder: duplicated BASE packets and the pictures held
for frames not yet shown (spec §4.4)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from codec.decoder import PENDING_BYTES, Decoder, pending_limit

CASES = Path(__file__).resolve().parents[1] / "conformance" / "cases"


def decoded(path: Path) -> list[np.ndarray]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a duplicate is no loss: nothing to warn of
        return [frame.y.copy() for frame in Decoder(path)]


def test_a_duplicated_base_packet_changes_nothing():
    original = decoded(CASES / "appearance_qcif" / "stream.fcb")
    duplicated = decoded(CASES / "appearance_duplicate_base" / "stream.fcb")
    assert len(original) == len(duplicated) == 40
    assert all(np.array_equal(a, b) for a, b in zip(original, duplicated))


def test_pictures_held_for_later_frames_are_bounded_by_the_group_and_by_memory():
    assert pending_limit(6, 176, 144) == 6  # a group's worth
    assert pending_limit(255, 176, 144) == 255
    full_hd = pending_limit(255, 1920, 1080)
    assert full_hd * 1920 * 1080 * 3 // 2 <= PENDING_BYTES < (full_hd + 1) * 1920 * 1080 * 3 // 2
    assert full_hd * 1920 * 1080 * 3 // 2 < (1 << 30) // 4  # well under a GiB whatever the stream says
    assert pending_limit(255, 4096, 4096) == 5
    assert pending_limit(1, 4096, 4096) == 1
