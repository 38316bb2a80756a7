"""Keyframe picture coding: a 4:2:0 frame as one lossy WebP image, through OpenCV.

The three planes travel as a single grey picture of W x 3H/2 samples: Y on top, and below it
U (left half) and V (right half), each W/2 x H/2 — the layout of an I420 buffer with the chroma
rows placed side by side.  Coding the planes as grey samples keeps chroma without any colour
conversion (an RGB round trip clips out-of-gamut YUV: 30.8 dB on akiyo's U plane before any
coding loss), and WebP spends almost nothing on the flat chroma of a grey picture.
"""

from __future__ import annotations

import cv2
import numpy as np

from codec.errors import BitstreamError
from codec.frame import Frame

#: Default WebP quality (1-100) of the keyframe.  Low, by measurement: in model mode the
#: face-region PSNR is bounded by the animation, not the keyframe — on the shared QCIF clips it
#: moves by under 0.2 dB between qualities 5 and 80, while the keyframe's bytes triple
#: (results/report.md).
DEFAULT_QUALITY = 5


def frame_to_mosaic(frame: Frame) -> np.ndarray:
    """The (3H/2, W) grey mosaic of a 4:2:0 frame: Y above, U and V side by side below."""
    return np.concatenate([frame.y, np.concatenate([frame.u, frame.v], axis=1)], axis=0)


def mosaic_to_frame(mosaic: np.ndarray, width: int, height: int) -> Frame:
    """Split a (3H/2, W) grey mosaic back into Y, U and V planes."""
    y = mosaic[:height]
    chroma = mosaic[height:]
    return Frame(y.copy(), chroma[:, : width // 2].copy(), chroma[:, width // 2 :].copy())


def encode_keyframe(frame: Frame, quality: int = DEFAULT_QUALITY) -> bytes:
    """The frame as WebP bytes at ``quality`` (1-100)."""
    if not 1 <= quality <= 100:
        raise ValueError(f"keyframe quality {quality} is outside 1-100")
    ok, buf = cv2.imencode(".webp", frame_to_mosaic(frame), [cv2.IMWRITE_WEBP_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("OpenCV failed to encode the keyframe as WebP")
    return buf.tobytes()


def webp_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a WebP file's header (simple lossy, lossless or extended), else None."""
    if len(data) < 30 or data[:4] != b"RIFF" or data[8:12] != b"WEBP":
        return None
    chunk = data[12:16]
    if chunk == b"VP8 " and data[23:26] == b"\x9d\x01\x2a":
        return int.from_bytes(data[26:28], "little") & 0x3FFF, int.from_bytes(data[28:30], "little") & 0x3FFF
    if chunk == b"VP8L" and data[20] == 0x2F:
        bits = int.from_bytes(data[21:25], "little")
        return (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1
    if chunk == b"VP8X":
        return int.from_bytes(data[24:27], "little") + 1, int.from_bytes(data[27:30], "little") + 1
    return None


def check_keyframe_picture(data: bytes, width: int, height: int, name: str) -> None:
    """Refuse a keyframe picture that is not WebP or not the W x 3H/2 mosaic, before decoding it
    (a 466 kB WebP can declare 16383x16383 and take 1 GB to decode)."""
    size = webp_size(data)
    if size is None:
        raise BitstreamError(f"{name}: the keyframe picture is not a WebP image")
    if size != (width, height * 3 // 2):
        raise BitstreamError(
            f"{name}: the keyframe picture is {size[0]}x{size[1]}, "
            f"expected {width}x{height * 3 // 2} for a {width}x{height} frame"
        )


def decode_keyframe(data: bytes, width: int, height: int, name: str = "stream") -> Frame:
    """Decode WebP bytes to a 4:2:0 frame, checking the picture is the mosaic of ``width`` x ``height``.

    The grey samples are those of spec §4.1: libwebp's RGB decoding taken to BT.601 luma,
    ``(4899 R + 9617 G + 1868 B + 8192) >> 14``, which is what OpenCV's grey decoding of a WebP
    image computes.
    """
    check_keyframe_picture(data, width, height, name)
    grey = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE) if data else None
    if grey is None:
        raise BitstreamError(f"{name}: the keyframe picture cannot be decoded")
    if grey.shape != (height * 3 // 2, width):
        raise BitstreamError(
            f"{name}: the keyframe picture is {grey.shape[1]}x{grey.shape[0]}, "
            f"expected {width}x{height * 3 // 2} for a {width}x{height} frame"
        )
    return mosaic_to_frame(grey, width, height)
