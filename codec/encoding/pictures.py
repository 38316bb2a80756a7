"""Coding the pictures of a stream with SVT-AV1: keyframe pictures and the base layer's sequence.

Encoder policy, not syntax: the spec (§4.1, §4.4) fixes what a picture's bytes are (AV1 OBUs in
low-overhead format, no temporal delimiter) and how they decode
(:mod:`codec.bitstream.picture`); the presets and CRFs chosen here and in
:mod:`codec.encoding.appearance` are the encoder's.  The Y, U and V planes are coded directly as
8-bit 4:2:0 (no colour conversion), with one thread, so the same input gives the same bytes on
every machine.

In appearance mode the keyframe picture is the first frame of an AV1 sequence and BASE packets
carry its later frames (:class:`BaseLayerEncoder`), coded with SVT-AV1's low-delay prediction
structure (``pred-struct=1``): each frame's OBUs come out as soon as the frame goes in, so the
encoder can decode each base picture and render what the decoder will show before it codes the
next frame.
"""

from __future__ import annotations

import os
from fractions import Fraction

import cv2
import numpy as np

from codec.bitstream.picture import coded_width, half_size
from codec.bitstream.syntax import ImageCodec
from codec.frame import Frame

__all__ = ["DEFAULT_QUALITY", "BaseLayerEncoder", "crf_for_quality", "downsample2", "encode_keyframe", "video_frame"]

# SVT-AV1 prints a banner on standard error for every encoder it opens unless its log level
# (environment variable SVT_LOG, read when an encoder opens) is 1, errors only.
os.environ.setdefault("SVT_LOG", "1")

#: Default keyframe quality (1-100, :func:`crf_for_quality`): 18 is CRF 52.  A rate choice: over
#: qualities 17-23 face PSNR on the shared QCIF clips moves by under 0.3 dB while every step costs
#: bytes, and below 18 the pose search, which renders from the decoded keyframe, no longer beats
#: the tracked pose (docs/experiments.md).
DEFAULT_QUALITY = 18
#: SVT-AV1 preset of keyframe pictures (0 slowest - 13 fastest): keyframes are rare, the bytes
#: count (suzie's frame 0 at CRF 56: 300 bytes at preset 4, 389 at 8, 651 at 12).
KEYFRAME_PRESET = 4
#: The largest AV1 CRF (quantiser index scale of SVT-AV1), the coarsest.
MAX_CRF = 63
#: The OBU header of a temporal delimiter (obu_type 2, has_size_field) and its zero size: the
#: encoder puts one first, the stream leaves it out (§4.1).
TEMPORAL_DELIMITER = b"\x12\x00"

#: SVT-AV1 preset of the base layer: it codes every picture within the encoder's speed budget.
BASE_PRESET = 4


def _av():
    import av  # here, not at import: PyAV takes a third of a second to load

    return av


def crf_for_quality(quality: int) -> int:
    """The SVT-AV1 CRF of ``--keyframe-quality`` 1-100: linear, 1 is CRF 63 (coarsest), 100 CRF 0.

    ``round(63 (100 - quality) / 99)``: every 11 quality points are 7 CRF steps.
    """
    if not 1 <= quality <= 100:
        raise ValueError(f"keyframe quality {quality} is outside 1-100")
    return round(MAX_CRF * (100 - quality) / 99)


def video_frame(frame: Frame):
    """The frame as a yuv420p ``av.VideoFrame`` of :func:`coded_width` x H, the columns past a
    narrow picture repeating its last one (spec §4.1)."""
    height, width = frame.y.shape[0], coded_width(frame.y.shape[1])
    picture = _av().VideoFrame(width, height, "yuv420p")
    for plane, samples in zip(picture.planes, frame.planes):
        rows = np.frombuffer(plane, np.uint8).reshape(-1, plane.line_size)
        rows[: samples.shape[0], : samples.shape[1]] = samples
        rows[:, samples.shape[1] :] = samples[:, -1:]
    return picture


def downsample2(frame: Frame) -> Frame:
    """The frame at half the width and height, each sample the mean of a 2 x 2 block (an
    encoder's choice; spec §4.1.1 fixes only the upsampling)."""
    def half(plane):
        return cv2.resize(plane, (plane.shape[1] // 2, plane.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return Frame(*(half(plane) for plane in frame.planes))


def encode_keyframe(frame: Frame, quality: int = DEFAULT_QUALITY) -> bytes:
    """The frame as AV1 OBUs (sequence header, frame) at ``quality`` (1-100)."""
    crf = crf_for_quality(quality)
    picture = video_frame(frame)
    context = _av().CodecContext.create("libsvtav1", "w")
    context.width, context.height, context.pix_fmt = picture.width, picture.height, "yuv420p"
    context.time_base = Fraction(1, 1)
    # tune=1: PSNR tuning (the codec's measure); one thread: the same bytes on every machine.
    context.options = {"crf": str(crf), "preset": str(KEYFRAME_PRESET), "svtav1-params": "tune=1:lp=1"}
    data = b"".join(bytes(p) for p in [*context.encode(picture), *context.encode(None)])
    return data.removeprefix(TEMPORAL_DELIMITER)


class BaseLayerEncoder:
    """Codes frames as one low-delay AV1 sequence at constant quality ``crf`` (0-63).

    Constant quality, not SVT-AV1's constant-bit-rate control: that gives each picture the same
    share of its rate whether the face is still or moving, and ignores the frames fc leaves out,
    so the bits saved on a still face are never spent on a moving one (docs/experiments.md).
    The appearance channel holds the rate itself, through the picture rate and the CRF of each
    sequence (:class:`codec.encoding.appearance.AppearanceLayer`).  ``frame_rate`` is the rate at
    which frames are given.  ``half``: the sequence codes the W x H frames at half their width and
    height (``image_codec`` 3, spec §4.1.1; :func:`codec.bitstream.picture.half_size` must allow it).
    """

    def __init__(self, width: int, height: int, frame_rate: Fraction, crf: int, half: bool = False):
        if not 0 <= crf <= MAX_CRF:
            raise ValueError(f"base layer CRF {crf} is outside 0-{MAX_CRF}")
        if half and half_size(width, height) is None:
            raise ValueError(f"a {width}x{height} frame has no half-size picture (sides must be multiples of 4)")
        self.half = half
        self.image_codec = ImageCodec.AV1_HALF if half else ImageCodec.AV1
        coded = half_size(width, height) if half else (width, height)
        context = _av().CodecContext.create("libsvtav1", "w")
        context.width, context.height, context.pix_fmt = coded_width(coded[0]), coded[1], "yuv420p"
        context.framerate = Fraction(frame_rate)
        context.time_base = 1 / Fraction(frame_rate)
        context.gop_size = (1 << 31) - 1  # key frames only where asked for (a KEYFRAME packet)
        # tune=1: PSNR tuning; one thread; pred-struct=1: low delay, each frame out as it goes in;
        # no loop restoration: its per-unit filter parameters cost more than they gain in pictures
        # of a few hundred bytes (docs/experiments.md, "Loop restoration off in the base layer").
        context.options = {"preset": str(BASE_PRESET), "crf": str(crf),
                           "svtav1-params": "tune=1:lp=1:pred-struct=1:enable-restoration=0"}
        self._context, self._pts = context, 0

    def encode(self, frame: Frame, key: bool = False) -> bytes:
        """The OBUs of ``frame`` as the sequence's next frame (a key frame, with its sequence
        header, when ``key``), without the temporal delimiter."""
        picture = video_frame(downsample2(frame) if self.half else frame)
        picture.pts = self._pts
        if key:
            picture.pict_type = _av().video.frame.PictureType.I
        self._pts += 1
        data = b"".join(bytes(p) for p in self._context.encode(picture))
        if not data:
            raise RuntimeError("SVT-AV1 gave no packet for a frame in its low-delay structure")
        return data.removeprefix(TEMPORAL_DELIMITER)

    def close(self) -> None:
        """End the sequence (SVT-AV1 wants its end-of-stream before it is freed)."""
        if self._context is not None and self._context.is_open:
            self._context.encode(None)
        self._context = None
