"""Decoding the pictures of a stream (spec §4.1, §4.1.1, §4.4): AV1 OBUs to 4:2:0 frames.

A KEYFRAME's picture is one AV1 8-bit 4:2:0 key frame; in appearance mode it starts a sequence
whose later frames come in BASE packets, each predicted from the ones before.  The picture bytes
are the frame's OBUs in AV1's low-overhead format without a temporal delimiter.  dav1d decodes
them, through PyAV (``av`` 18.x, whose wheel bundles it).  :class:`PictureDecoder` is the one
decode path: the decoder and the encoder (which must know what the decoder shows) both use it.

AV1 decoding is specified exactly (integer arithmetic), so every conforming AV1 decoder gives
the same samples: conformance checks pictures by MD5.  The half-size upsampler (§4.1.1) is
normative too and is computed in integers here.
"""

from __future__ import annotations

import io

import numpy as np
from construct import ConstructError, VarInt

from codec.bitstream.syntax import ImageCodec
from codec.errors import BitstreamError
from codec.frame import Frame

__all__ = ["FRAME_OBU_HEADER", "MIN_CODED_WIDTH", "PictureDecoder", "bare_frame", "base_obus", "coded_width",
           "decode_keyframe", "frame_of", "half_size", "upsample2"]

#: Narrowest AV1 frame a picture is coded in, luma samples (spec §4.1): a 2-pixel-wide picture is
#: coded 4 wide, its last column repeated, because SVT-AV1 4.3 fails on some 2x2 pictures.
MIN_CODED_WIDTH = 4


#: The OBU header byte a bare frame is restored with (spec §4.4): obu_type 6 (OBU_FRAME), no
#: extension, obu_has_size_field 1.
FRAME_OBU_HEADER = 0x32


def bare_frame(obus: bytes) -> bytes | None:
    """The payload of ``obus`` if they are one AV1 frame OBU without an extension, as SVT-AV1's
    base pictures are (a *bare frame*, spec §4.4: a BASE image without the OBU's header and size,
    2-3 bytes of a 30-300 byte picture); None for any other OBUs.  AV1's leb128 is the stream's
    own varint (construct's ``VarInt``), of at most 8 bytes."""
    if len(obus) < 2 or obus[0] != FRAME_OBU_HEADER:
        return None
    rest = io.BytesIO(obus[1:])
    try:
        size = VarInt.parse_stream(rest)
    except ConstructError:  # the size field runs past the end
        return None
    at = 1 + rest.tell()
    return obus[at:] if at <= 9 and at + size == len(obus) else None


def base_obus(image: bytes, bare: bool) -> bytes:
    """The AV1 OBUs of a BASE packet's image (spec §4.4): a bare frame with its OBU header
    (:data:`FRAME_OBU_HEADER`) and size (leb128, fewest bytes) put back; other images as they are."""
    return bytes([FRAME_OBU_HEADER]) + VarInt.build(len(image)) + image if bare else image


def coded_width(width: int) -> int:
    """The width of the AV1 frame that codes a picture ``width`` samples wide (spec §4.1)."""
    return max(width, MIN_CODED_WIDTH)


def half_size(width: int, height: int) -> tuple[int, int] | None:
    """The (width, height) a half-size picture (``image_codec`` 3, spec §4.1.1) of a W x H frame
    is coded at, or None when W or H is not a multiple of 4 (the half-size frame's own 4:2:0
    planes need even sides)."""
    return (width // 2, height // 2) if width % 4 == 0 and height % 4 == 0 else None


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


def frame_of(picture, width: int, height: int, name: str, what: str) -> Frame:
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


class PictureDecoder:
    """Decodes one AV1 sequence in stream order: a keyframe picture, then each BASE image (§4.4).

    ``width`` x ``height`` is the stream's frame size; ``image_codec`` is the keyframe's: 3 (half
    size, §4.1.1) gives W x H pictures upsampled from W/2 x H/2 ones.  dav1d gives each frame as
    soon as its temporal unit is decoded (one frame of delay, one thread) and refuses a picture of
    more samples than the sequence's before it allocates it.  :meth:`decode` raises
    :class:`BitstreamError` for an image that is not one decodable AV1 frame of the sequence's
    size; after that the sequence is broken and the caller stops feeding it.
    """

    def __init__(self, width: int, height: int, name: str = "stream", image_codec: ImageCodec = ImageCodec.AV1):
        import av  # here, not at import: PyAV takes a third of a second to load

        self._av, self.name, self.half = av, name, image_codec == ImageCodec.AV1_HALF
        if self.half and half_size(width, height) is None:
            raise BitstreamError(f"{name}: a {width}x{height} stream cannot have half-size pictures (image_codec 3)")
        self.width, self.height = half_size(width, height) if self.half else (width, height)
        context = av.CodecContext.create("libdav1d", "r")
        context.options = {"max_pixels": str(coded_width(self.width) * self.height), "max_frame_delay": "1"}
        context.thread_count = 1
        self._context = context

    def decode(self, data: bytes, what: str = "base picture") -> Frame:
        """The next picture of the sequence, at the stream's size."""
        try:
            pictures = list(self._context.decode(self._av.Packet(data))) if data else []
        except self._av.FFmpegError:
            pictures = []
        if len(pictures) != 1:
            raise BitstreamError(f"{self.name}: the {what} is not one decodable AV1 frame")
        frame = frame_of(pictures[0], self.width, self.height, self.name, what)
        return upsample2(frame) if self.half else frame


def decode_keyframe(data: bytes, width: int, height: int, name: str = "stream") -> Frame:
    """A full-size keyframe picture on its own: the first picture of a fresh :class:`PictureDecoder`."""
    return PictureDecoder(width, height, name).decode(data, "keyframe picture")
