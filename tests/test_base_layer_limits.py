"""The decoder's limits on hostile streams: duplicated BASE packets, the pictures held for frames
not yet shown (spec §4.4), a later keyframe that does not decode (§6 step 4)."""

from __future__ import annotations

import io
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from codec.bitstream.container import build_packet, read_packets, read_signature
from codec.bitstream.packets import Keyframe
from codec.bitstream.syntax import PacketType
from codec.decoder import PENDING_BYTES, Decoder, pending_limit
from codec.errors import DecodeWarning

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


def test_a_later_keyframe_that_does_not_decode_is_skipped_as_a_damaged_one(tmp_path):
    """Its CRC holds but its picture is not AV1: it is decoded as the same packet with a bad CRC."""
    data = (CASES / "model_rekey" / "stream.fcb").read_bytes()
    stream = io.BytesIO(data)
    read_signature(stream, "stream")
    later = [p for p in read_packets(stream, "stream") if p.type == PacketType.KEYFRAME][1]
    start, end = later.offset, later.offset + later.size
    keyframe = Keyframe.from_payload(later.payload, "stream")
    garbled = build_packet(PacketType.KEYFRAME, replace(keyframe, image=bytes(len(keyframe.image))).to_payload())
    bad_picture, bad_crc = tmp_path / "picture.fcb", tmp_path / "crc.fcb"
    bad_picture.write_bytes(data[:start] + garbled + data[end:])
    bad_crc.write_bytes(data[:end - 1] + bytes([data[end - 1] ^ 0xFF]) + data[end:])
    with pytest.warns(DecodeWarning, match="skipped as damaged"):
        frames = [f.y for f in Decoder(bad_picture)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = [f.y for f in Decoder(bad_crc)]
    assert len(frames) == len(expected) == 30
    assert all(np.array_equal(a, b) for a, b in zip(frames, expected))
