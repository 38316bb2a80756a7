"""Keyframe picture coding: a 4:2:0 frame as one AV1 intra frame (``image_codec`` 2, spec §4.1).

The frame's Y, U and V planes are coded directly as an AV1 8-bit 4:2:0 key frame — no mosaic, no
colour conversion — by SVT-AV1 and decoded by dav1d, both through PyAV (``av`` 18.x, whose wheel
bundles them).  The picture bytes are the frame's OBUs in AV1's low-overhead format (a sequence
header OBU and a frame OBU, spec §4.1), without the temporal delimiter that the encoder puts
first: a decoder does not need it, and it is two bytes of every keyframe.

AV1 decoding is specified exactly (integer arithmetic), so every conforming AV1 decoder gives
the same samples: conformance checks keyframe pictures by MD5.
"""

from __future__ import annotations

import os
from fractions import Fraction

import cv2
import numpy as np

from codec.errors import BitstreamError
from codec.frame import Frame

# SVT-AV1 prints a banner on standard error for every encoder it opens unless its log level
# (environment variable SVT_LOG, read when an encoder opens) is 1, errors only.
os.environ.setdefault("SVT_LOG", "1")

import av  # noqa: E402  (after SVT_LOG, which SVT-AV1 reads)

#: Default keyframe quality (1-100, :func:`crf_for_quality`): 18 is CRF 52.  A rate choice,
#: bounded below by the pose search.  Measured as ``tools/clip_table.py`` measures (model mode,
#: qualities 12 / 17 / 18 / 20 / 23): face PSNR on suzie 21.69 / 21.96 / 21.89 / 21.83 / 22.02 dB
#: and on foreman 20.82 / 20.79 / 20.79 / 20.89 / 20.75 dB for keyframe pictures of 280 to 700
#: bytes, so over 17-23 the keyframe's quality buys the QCIF face nothing measurable, while each
#: step costs bytes (the totals at 18: 1.58 / 1.98 kbit/s, at 20: 1.63 / 2.13); akiyo (CIF) has
#: 22.69 / 22.98 / 22.91 / 22.93 / 23.08 dB.  The search renders from the decoded keyframe:
#: at 17 it no longer beats the tracked pose on the synthetic clip of tests/test_refine.py
#: (mean rotation error 0.0314 rad against 0.0305), at 18 it does (0.0292).  The top chroma rows
#: stay within 12 levels of the source on every shared clip (tests/test_keyframe_picture.py).
DEFAULT_QUALITY = 18

#: SVT-AV1 preset (0 slowest - 13 fastest): 4 codes suzie's frame 0 in 300 bytes (32 ms), preset
#: 8 in 389 bytes (13 ms), preset 12 in 651 bytes (8 ms), all at CRF 56: keyframes are rare, the
#: bytes count.
PRESET = 4

#: The largest AV1 CRF (quantiser index scale of SVT-AV1), the coarsest.
MAX_CRF = 63

#: Narrowest AV1 frame a keyframe picture is coded in, luma samples (spec §4.1): a 2-pixel-wide
#: picture is coded 4 wide, its columns repeated, because SVT-AV1 4.3 fails ("Cannot allocate
#: memory") on 21 of 48 random 2x2 pictures (uniform samples, 4 CRFs), and on none of 48 at 4x2,
#: 2x4 or any larger size tried up to 64x64 (tests/test_spec.py codes random 2x2 pictures).
MIN_CODED_WIDTH = 4

#: The OBU header of a temporal delimiter (obu_type 2, has_size_field) and its zero size.
TEMPORAL_DELIMITER = b"\x12\x00"


def crf_for_quality(quality: int) -> int:
    """The SVT-AV1 CRF of ``--keyframe-quality`` 1-100: linear, 1 is CRF 63 (coarsest), 100 CRF 0.

    ``round(63 (100 - quality) / 99)``: every 11 quality points are 7 CRF steps.
    """
    if not 1 <= quality <= 100:
        raise ValueError(f"keyframe quality {quality} is outside 1-100")
    return round(MAX_CRF * (100 - quality) / 99)


def coded_width(width: int) -> int:
    """The width of the AV1 frame that codes a picture ``width`` samples wide (spec §4.1)."""
    return max(width, MIN_CODED_WIDTH)


def video_frame(frame: Frame) -> "av.VideoFrame":
    """The frame as a yuv420p ``av.VideoFrame`` of :func:`coded_width` x H, the columns past a
    narrow picture repeating its last one (spec §4.1)."""
    height, width = frame.y.shape[0], coded_width(frame.y.shape[1])
    picture = av.VideoFrame(width, height, "yuv420p")
    for plane, samples in zip(picture.planes, frame.planes):
        rows = np.frombuffer(plane, np.uint8).reshape(-1, plane.line_size)
        rows[: samples.shape[0], : samples.shape[1]] = samples
        rows[:, samples.shape[1] :] = samples[:, -1:]
    return picture


def encode_keyframe(frame: Frame, quality: int = DEFAULT_QUALITY) -> bytes:
    """The frame as AV1 OBUs (sequence header, frame) at ``quality`` (1-100)."""
    crf = crf_for_quality(quality)
    picture = video_frame(frame)
    context = av.CodecContext.create("libsvtav1", "w")
    context.width, context.height, context.pix_fmt = picture.width, picture.height, "yuv420p"
    context.time_base = Fraction(1, 1)
    # tune=1: PSNR tuning (the codec's measure); one thread: the same bytes on every machine.
    context.options = {"crf": str(crf), "preset": str(PRESET), "svtav1-params": "tune=1:lp=1"}
    data = b"".join(bytes(p) for p in [*context.encode(picture), *context.encode(None)])
    return data.removeprefix(TEMPORAL_DELIMITER)


def av1_decoder(width: int, height: int) -> "av.CodecContext":
    """A dav1d context for pictures of ``width`` x ``height`` (coded width, spec §4.1) that gives
    each frame as soon as its temporal unit is decoded (one frame of delay, one thread) and
    refuses a picture of more samples before it allocates it (dav1d's frame size limit)."""
    context = av.CodecContext.create("libdav1d", "r")
    context.options = {"max_pixels": str(coded_width(width) * height), "max_frame_delay": "1"}
    context.thread_count = 1
    return context


def frame_of(picture: "av.VideoFrame", width: int, height: int, name: str, what: str) -> Frame:
    """The 4:2:0 frame of a decoded AV1 picture, checked to be 8-bit 4:2:0 of
    :func:`coded_width` x ``height`` and cut to ``width``."""
    coded = coded_width(width)
    if (picture.width, picture.height) != (coded, height) or picture.format.name != "yuv420p":
        raise BitstreamError(
            f"{name}: the {what} is {picture.width}x{picture.height} {picture.format.name}, "
            f"expected {coded}x{height} yuv420p"
        )
    sizes = ((height, width), (height // 2, width // 2), (height // 2, width // 2))
    planes = [np.frombuffer(plane, np.uint8).reshape(-1, plane.line_size)[:h, :w].copy()
              for plane, (h, w) in zip(picture.planes, sizes)]
    return Frame(*planes)


def half_size(width: int, height: int) -> tuple[int, int] | None:
    """The (width, height) a half-size picture (``image_codec`` 3, spec §4.1.1) of a W x H frame
    is coded at, or None when W or H is not a multiple of 4 (the half-size frame's own 4:2:0
    planes need even sides)."""
    return (width // 2, height // 2) if width % 4 == 0 and height % 4 == 0 else None


def downsample2(frame: Frame) -> Frame:
    """The frame at half the width and height, each sample the mean of a 2 x 2 block (an
    encoder's choice; spec §4.1.1 fixes only the upsampling)."""
    def half(plane):
        return cv2.resize(plane, (plane.shape[1] // 2, plane.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return Frame(*(half(plane) for plane in frame.planes))


def _upsample_axis(plane: np.ndarray, axis: int) -> np.ndarray:
    """Twice as many samples along ``axis``, at weights 3/4 and 1/4 of the two nearest (the
    edges repeated), as int32 in units of 1/4."""
    p = plane.astype(np.int32)
    before = np.concatenate([np.take(p, [0], axis), np.take(p, range(p.shape[axis] - 1), axis)], axis)
    after = np.concatenate([np.take(p, range(1, p.shape[axis]), axis), np.take(p, [-1], axis)], axis)
    out = np.empty(p.shape[:axis] + (2 * p.shape[axis],) + p.shape[axis + 1:], np.int32)
    index = [slice(None)] * p.ndim
    index[axis] = slice(0, None, 2)
    out[tuple(index)] = 3 * p + before
    index[axis] = slice(1, None, 2)
    out[tuple(index)] = 3 * p + after
    return out


def upsample2(frame: Frame) -> Frame:
    """A half-size picture brought to full size (spec §4.1.1, normative): each plane twice as wide
    and high, output sample (2i + a, 2j + b) = (w_a(i) w_b(j) summed) / 16 rounded, where each
    axis weighs the nearest half-size sample 3 and the next one 1 (toward the output sample's
    side; the edge sample repeats past the edge), computed in integers: (s + 8) >> 4."""
    def up(plane):
        return ((_upsample_axis(_upsample_axis(plane, 1), 0) + 8) >> 4).astype(np.uint8)
    return Frame(*(up(plane) for plane in frame.planes))


def decode_keyframe(data: bytes, width: int, height: int, name: str = "stream") -> Frame:
    """Decode AV1 OBUs to a 4:2:0 frame (:func:`frame_of`): exactly one frame, or
    :class:`BitstreamError`."""
    context = av1_decoder(width, height)
    try:
        pictures = [*context.decode(av.Packet(data)), *context.decode(None)] if data else []
    except av.FFmpegError:
        pictures = []
    if len(pictures) != 1:
        raise BitstreamError(f"{name}: the keyframe picture is not one decodable AV1 frame")
    return frame_of(pictures[0], width, height, name, "keyframe picture")
