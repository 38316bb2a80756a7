"""The appearance channel's base layer: one low-delay AV1 sequence per keyframe (spec §4.4).

In appearance mode the keyframe picture is the first frame of an AV1 sequence, and BASE
packets carry the sequence's later frames, each coded against the frames before it (AV1 inter
prediction): a waveform layer at a reduced frame rate, under the face model.  Between two base
pictures the decoder animates the latest one with the face model (model-based frame
interpolation; :mod:`codec.synthesis.animator`), so the frames in between cost only parameters.

SVT-AV1 codes the sequence (through PyAV, as the keyframe pictures of :mod:`codec.bitstream.picture`)
with its low-delay prediction structure (``pred-struct=1``): each frame's OBUs come out as soon as
the frame goes in, so the encoder can decode each base picture (dav1d) and render what the decoder
will show before it codes the next frame.  Its constant-bit-rate control (``rc=2``) holds the
layer to the rate it is given.
"""

from __future__ import annotations

from fractions import Fraction

from codec.bitstream.picture import (
    TEMPORAL_DELIMITER,
    av,
    av1_decoder,
    coded_width,
    downsample2,
    frame_of,
    half_size,
    upsample2,
    video_frame,
)
from codec.bitstream.syntax import ImageCodec
from codec.errors import BitstreamError
from codec.frame import Frame

#: Smallest side, in samples, of a picture SVT-AV1 4.x rate-controls (its constant-bit-rate mode
#: refuses to open for 64x62, 48x64 or 32x24 pictures and opens for 66x64: tried with PyAV).
MIN_RATE_CONTROLLED_SIDE = 64
#: The AV1 CRF of a base layer whose pictures are too small for SVT-AV1's rate control: a middle
#: quality; the budget line of codec.encoding.appearance still caps the stream's rate.
SMALL_PICTURE_CRF = 40

#: SVT-AV1 preset of the base layer (0 slowest - 13 fastest).  Measured with
#: ``tools/bench_codec.py`` and ``tools/rd_report.py`` (README, "The appearance channel"): the
#: layer codes every frame it is given within the encoder's speed targets at 8.
PRESET = 4


class BaseLayerEncoder:
    """Codes frames as one low-delay AV1 sequence held to ``bit_rate`` (bits per second).

    ``frame_rate`` is the rate at which frames are given (the base frame rate, not the video's):
    SVT-AV1's rate control spreads ``bit_rate`` over that many frames a second.  ``half``: the
    sequence codes the W x H frames at half their width and height (``image_codec`` 3, spec
    §4.1.1; :func:`codec.bitstream.picture.half_size` must allow it).  One thread, so the same
    input gives the same bytes on every machine.
    """

    def __init__(self, width: int, height: int, frame_rate: Fraction, bit_rate: int, half: bool = False):
        if bit_rate < 1:
            raise ValueError(f"base layer bit rate {bit_rate} must be at least 1 bit/s")
        if half and half_size(width, height) is None:
            raise ValueError(f"a {width}x{height} frame has no half-size picture (sides must be multiples of 4)")
        self.half = half
        self.image_codec = ImageCodec.AV1_HALF if half else ImageCodec.AV1
        coded = half_size(width, height) if half else (width, height)
        context = av.CodecContext.create("libsvtav1", "w")
        context.width, context.height, context.pix_fmt = coded_width(coded[0]), coded[1], "yuv420p"
        context.framerate = Fraction(frame_rate)
        context.time_base = 1 / Fraction(frame_rate)
        context.gop_size = (1 << 31) - 1  # key frames only where asked for (a KEYFRAME packet)
        # tune=1: PSNR tuning; one thread; pred-struct=1: low delay, each frame out as it goes in.
        params = "tune=1:lp=1:pred-struct=1"
        if min(coded_width(coded[0]), coded[1]) >= MIN_RATE_CONTROLLED_SIDE:
            context.bit_rate = int(bit_rate)
            context.options = {"preset": str(PRESET), "svtav1-params": params + ":rc=2"}
        else:
            context.options = {"preset": str(PRESET), "crf": str(SMALL_PICTURE_CRF), "svtav1-params": params}
        self._context, self._pts = context, 0

    def encode(self, frame: Frame, key: bool = False) -> bytes:
        """The OBUs of ``frame`` as the sequence's next frame (a key frame, with its sequence
        header, when ``key``), without the temporal delimiter."""
        picture = video_frame(downsample2(frame) if self.half else frame)
        picture.pts = self._pts
        if key:
            picture.pict_type = av.video.frame.PictureType.I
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


class BaseLayerDecoder:
    """Decodes a base-layer sequence in stream order: the keyframe picture, then each BASE image.

    ``image_codec`` is the keyframe's: 3 (half size, spec §4.1.1) gives W x H pictures upsampled
    from W/2 x H/2 ones.  ``decode`` raises :class:`BitstreamError` for an image that is not one
    decodable AV1 frame of the sequence's size; after that the sequence is broken and the caller
    stops feeding it.
    """

    def __init__(self, width: int, height: int, name: str = "stream", image_codec: ImageCodec = ImageCodec.AV1):
        self.name, self.half = name, image_codec == ImageCodec.AV1_HALF
        if self.half and half_size(width, height) is None:
            raise BitstreamError(f"{name}: a {width}x{height} stream cannot have half-size pictures (image_codec 3)")
        self.width, self.height = half_size(width, height) if self.half else (width, height)
        self._context = av1_decoder(self.width, self.height)

    def decode(self, data: bytes, what: str = "base picture") -> Frame:
        try:
            pictures = list(self._context.decode(av.Packet(data))) if data else []
        except av.FFmpegError:
            pictures = []
        if len(pictures) != 1:
            raise BitstreamError(f"{self.name}: the {what} is not one decodable AV1 frame")
        frame = frame_of(pictures[0], self.width, self.height, self.name, what)
        return upsample2(frame) if self.half else frame

