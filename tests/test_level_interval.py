"""The level interval (spec §5.1): every k-th frame of a FRAME group and its last carry levels,
and the decoder puts the frames between on the straight line between their levels."""

from __future__ import annotations

import io
from fractions import Fraction

import numpy as np
import pytest

from codec.bitstream.packets import StreamHeader
from codec.bitstream.param_trace import stream_trace
from codec.bitstream.params import INTERPOLATED, ParamDecoder, frame_fields, level_frames
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import Mode
from codec.bitstream.walk import FramePacket, walk_packets
from codec.bitstream.writer import FcbWriter
from codec.encoding.appearance import AppearanceLayer
from codec.encoding.config import quantiser_for_quality
from codec.encoding.model_stream import ModelStreamEncoder
from codec.face.fit import KeyframeFit
from codec.face.model import default_model
from codec.frame import Frame, StreamInfo
from codec.report.packet_listing import inspect_packets

MODEL = default_model()
INFO = StreamInfo(176, 144, Fraction(30), (1, 1), "420jpeg")
#: A face the size of suzie's (inter-ocular distance about 30 px) in the middle of the picture.
FIT = KeyframeFit.rigid(MODEL, 30.0, 0.0, np.array([88.0, 72.0]))


def grey_frame() -> Frame:
    return Frame(np.full((144, 176), 128, np.uint8), np.full((72, 88), 128, np.uint8), np.full((72, 88), 128, np.uint8))


def test_the_frames_that_carry_levels():
    assert level_frames(6, 3) == [2, 5]
    assert level_frames(5, 3) == [2, 4]  # a group closed early, or of 5 frames at 25 fps
    assert level_frames(5, 2) == [1, 3, 4]
    assert level_frames(2, 3) == [1]
    assert level_frames(6, 1) == list(range(6))
    with pytest.raises(ValueError):
        level_frames(6, 0)


def interval_stream(poses, keyframe_at=None, interval=3) -> bytes:
    buf = io.BytesIO()
    writer = FcbWriter(buf, frames_per_packet=6)
    enc = ModelStreamEncoder(writer, INFO, MODEL, quantiser_for_quality(50), intra_period=10, level_interval=interval)
    enc.keyframe(0, grey_frame(), FIT)
    for i, pose in enumerate(poses):
        if i == keyframe_at:
            enc.keyframe(i, grey_frame(), FIT)
        enc.frame(i, np.asarray(pose, float), np.zeros((4, 4)))
    enc.finish()
    writer.end()
    return buf.getvalue()


def listed_poses(data: bytes) -> np.ndarray:
    rows = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"]
    return np.array([p for r in rows for p in r["pose"]])


def test_frames_between_lie_on_the_line_between_the_coded_ones():
    """Tx moving 0.9 px a frame (levels of 0.75 px): frames 2, 5, 8, 11 carry levels, those
    between are a third and two thirds of the way (the first two from the keyframe's zero)."""
    poses = [[0, 0, 0, 0.9 * i, 0] for i in range(12)]
    data = interval_stream(poses)
    trace = stream_trace(io.BytesIO(data))
    assert trace["header"]["level_interval"] == 3
    assert [f["frame"] for f in trace["frames"] if f["intra"] is not None] == [2, 5, 8, 11]
    coded = {f["frame"]: f["pose"][3] for f in trace["frames"] if f["intra"] is not None}
    assert coded == {2: 2, 5: 6, 8: 10, 11: 13}  # round(0.9 i / 0.75)
    tx = listed_poses(data)[:, 3] / 0.75
    assert np.allclose(tx, [2 / 3, 4 / 3, 2, 10 / 3, 14 / 3, 6, 22 / 3, 26 / 3, 10, 11, 12, 13], atol=1e-6)


def test_a_group_closed_by_a_keyframe_codes_its_last_frame():
    """Frames 0-3, then a keyframe at 4: the group of four carries levels on 2 and 3; the
    encoder's interpolation, as the trace shows it, starts from zero again after the keyframe."""
    data = interval_stream([[0, 0, 0, 1.5 * i, 0] for i in range(10)], keyframe_at=4)
    rows = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"]
    assert [(r["frame"], r["frames"]) for r in rows] == [(0, 4), (4, 6)]
    assert [r["intra"] for r in rows] == [[None, None, True, False], [None, None, True, None, None, False]]
    tx = listed_poses(data)[:, 3]
    assert tx[:4] == pytest.approx([1.0, 2.0, 3.0, 4.5]) and tx[4:7] == pytest.approx([3.0, 6.0, 9.0])


def test_a_decoder_interpolates_from_the_levels_it_kept_over_a_lost_group():
    """Group 6-11 lost (with frame 11, intra): the decoder keeps frame 5's levels, adds frame
    14's difference to them, and puts frames 12-13 between the two: the picture moves on from
    where it stopped instead of jumping, off by the lost frames' motion until the next intra."""
    data = interval_stream([[0, 0, 0, 0.75 * i, 0] for i in range(18)])
    groups = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"]
    decoder = ParamDecoder(3)
    with FcbReader(io.BytesIO(data)) as reader:
        packets = [e for e in walk_packets(reader) if isinstance(e, FramePacket)]
    assert [len(p.numbers) for p in packets] == [6, 6, 6] and groups[1]["intra"][5] is True
    decoder.decode(packets[0].params, 6, "t")
    after_loss = decoder.decode(packets[2].params, 6, "t")
    assert [float(f.pose[3]) for f in after_loss[:3]] == pytest.approx([6, 7, 8])


def test_the_writer_refuses_levels_on_other_frames():
    writer = FcbWriter(io.BytesIO(), frames_per_packet=6)
    writer.header(StreamHeader.for_stream(INFO, Mode.MODEL, level_interval=3, angle_step_urad=1,
                                          translation_step_mpx=1, contour_step_mpx=1))
    fields = frame_fields(True, np.zeros(5, int), np.zeros((4, 4), int))
    for number, f in enumerate([INTERPOLATED, fields, INTERPOLATED, INTERPOLATED, INTERPOLATED]):
        writer.frame(number, f)
    with pytest.raises(ValueError, match="carry levels"):
        writer.frame(5, fields)


def test_the_appearance_channel_needs_levels_on_every_frame():
    with pytest.raises(ValueError, match="level interval 1"):
        ModelStreamEncoder(FcbWriter(io.BytesIO()), INFO, MODEL, quantiser_for_quality(50),
                           pictures=AppearanceLayer(INFO.width, INFO.height, float(INFO.fps), 4000), level_interval=3)
