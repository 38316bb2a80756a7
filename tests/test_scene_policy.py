"""The encoder's scene coding policy (codec.encoding.scene_policy) and the grouping of frames
into FRAME packets (codec.bitstream.writer)."""

from __future__ import annotations

import io
from fractions import Fraction

import numpy as np

from codec.bitstream.packets import Keyframe, StreamHeader
from codec.bitstream.syntax import Mode
from codec.bitstream.writer import FcbWriter
from codec.encoding.scene_policy import ScenePolicy
from codec.frame import Frame, StreamInfo
from codec.report.packet_listing import inspect_packets


def _frame(value: float, noise: float = 2.0, seed: int = 0) -> Frame:
    rng = np.random.default_rng(seed)
    y = np.clip(value + rng.normal(0, noise, (48, 64)), 0, 255).astype(np.uint8)
    return Frame(y, np.full((24, 32), 128, np.uint8), np.full((24, 32), 128, np.uint8))


def test_a_still_scene_is_not_refreshed_and_a_changed_one_is_after_a_second():
    """Whatever the keyframe's quality: its own coding error (here 1 level, 48 dB) may be far
    below the sensor noise between frames (2 levels), which the first frame after it measures."""
    policy = ScenePolicy(30.0)
    source = _frame(100)
    decoded = Frame(np.clip(source.y.astype(int) + 1, 0, 255).astype(np.uint8), source.u, source.v)
    policy.keyframe(0, decoded)
    # The same room with new sensor noise every frame: never stale.
    assert not any(policy.stale(n, _frame(100, seed=n)) for n in range(1, 90))
    changed = _frame(160, seed=1)  # a person fills the picture
    assert not policy.stale(29, changed)  # under MIN_REFRESH_SECONDS after the keyframe
    assert policy.stale(30, changed)


def test_the_face_is_looked_for_every_quarter_second_of_scene():
    policy = ScenePolicy(30.0)
    policy.keyframe(40, _frame(100))
    assert [n for n in range(40, 80) if policy.face_check_due(n)] == [40, 48, 56, 64, 72]


def test_frames_are_grouped_and_a_keyframe_ends_a_group_early():
    buf = io.BytesIO()
    writer = FcbWriter(buf, frames_per_packet=3)
    writer.header(StreamHeader.for_stream(StreamInfo(16, 16, Fraction(25)), Mode.FREEZE))
    picture = b"\x00"  # never decoded: the listing parses packets only
    writer.keyframe(Keyframe(0, picture))
    for number in range(5):
        writer.frame(number)
    writer.keyframe(Keyframe(5, picture))
    for number in range(5, 12):
        writer.frame(number)
    writer.end()
    groups = [(r["frame"], r["frames"]) for r in inspect_packets(io.BytesIO(buf.getvalue())) if r["type"] == "frame"]
    assert groups == [(0, 3), (3, 2), (5, 3), (8, 3), (11, 1)]
    assert writer.bytes_by_component["params"] == 0 and writer.frames_written == 12
