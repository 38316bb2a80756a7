"""Keyframe picture codecs by rate and Y/U/V PSNR: the measurement behind bitstream 2.0's choice.

Usage::

    .venv/bin/python tools/keyframe_codecs.py [--data ../shared/data] [CLIP ...]

On the first frame of each clip (default: suzie_qcif_120f and akiyo_cif_60f) it codes:

* ``av1``: the codec's own keyframe picture (:mod:`codec.encoding.pictures`: one AV1 intra
  frame of the 4:2:0 planes, SVT-AV1 through PyAV, decoded by dav1d) over keyframe qualities;
* ``webp``: bitstream 1's grey mosaic (Y above, U | V below) through OpenCV's WebP, and the same
  with 16 grey rows between luma and chroma (``webp+pad16``), which stops WebP's prediction and
  loop filter from carrying luma into the top chroma rows;
* ``jxl+pad8`` and ``avif+pad8``: the padded grey mosaic as JPEG XL and AVIF, where imagecodecs
  and pillow are installed (they are not dependencies of the codec: ``pip install imagecodecs``).

Each row: bytes, PSNR of Y, U and V, and the largest chroma error in the top three rows (the
colour stripe of bitstream 1). Rows over 2,500 bytes are left out (keyframes are smaller).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.bitstream.picture import decode_keyframe  # noqa: E402
from codec.encoding.pictures import encode_keyframe  # noqa: E402
from codec.files.y4m import Y4MReader  # noqa: E402
from codec.frame import Frame  # noqa: E402
from codec.metrics import mse, psnr_from_mse  # noqa: E402

#: Largest picture worth listing: a keyframe of a few-kbit/s stream is well under it.
MAX_BYTES = 2500


def mosaic(frame: Frame, pad: int = 0) -> np.ndarray:
    """The grey mosaic of bitstream 1 (Y above, U | V below), with ``pad`` grey rows between."""
    width = frame.y.shape[1]
    gap = np.full((pad, width), 128, np.uint8)
    return np.concatenate([frame.y, gap, np.concatenate([frame.u, frame.v], axis=1)])


def unmosaic(grey: np.ndarray, width: int, height: int, pad: int = 0) -> Frame:
    chroma = grey[height + pad:]
    return Frame(grey[:height].copy(), chroma[:, : width // 2].copy(), chroma[:, width // 2:].copy())


def av1(frame: Frame, quality: int) -> tuple[int, Frame]:
    data = encode_keyframe(frame, quality)
    return len(data), decode_keyframe(data, frame.y.shape[1], frame.y.shape[0])


def webp(frame: Frame, quality: int, pad: int = 0) -> tuple[int, Frame]:
    ok, buf = cv2.imencode(".webp", mosaic(frame, pad), [cv2.IMWRITE_WEBP_QUALITY, quality])
    grey = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    return len(buf), unmosaic(grey, frame.y.shape[1], frame.y.shape[0], pad)


def jxl(frame: Frame, distance: float, pad: int = 8) -> tuple[int, Frame]:
    import imagecodecs

    data = imagecodecs.jpegxl_encode(mosaic(frame, pad), distance=distance, effort=9)
    return len(data), unmosaic(imagecodecs.jpegxl_decode(data), frame.y.shape[1], frame.y.shape[0], pad)


def avif(frame: Frame, quality: int, pad: int = 8) -> tuple[int, Frame]:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(mosaic(frame, pad)).save(out, "AVIF", quality=quality, speed=4)
    grey = np.array(Image.open(io.BytesIO(out.getvalue())).convert("L"))
    return len(out.getvalue()), unmosaic(grey, frame.y.shape[1], frame.y.shape[0], pad)


def candidates():
    """(name, setting, coder) for every codec available here."""
    rows = [("av1", q, av1) for q in (5, 10, 15, 20, 30, 40, 50)]
    rows += [("webp", q, webp) for q in (1, 5, 10, 20, 40, 60)]
    rows += [("webp+pad16", q, lambda f, q: webp(f, q, 16)) for q in (1, 5, 10, 20, 40)]
    try:
        import imagecodecs

        if imagecodecs.JPEGXL.available:
            rows += [("jxl+pad8", d, jxl) for d in (8, 6, 4, 3)]
    except ImportError:
        print("(imagecodecs not installed: no JPEG XL rows)", file=sys.stderr)
    try:
        from PIL import features

        if features.check("avif"):
            rows += [("avif+pad8", q, avif) for q in (10, 30, 50)]
    except ImportError:
        print("(pillow not installed: no AVIF rows)", file=sys.stderr)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("clips", nargs="*", default=["suzie_qcif_120f", "akiyo_cif_60f"])
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "data"))
    args = ap.parse_args(argv)
    rows = candidates()
    for clip in args.clips:
        with Y4MReader(Path(args.data) / f"{clip}.y4m") as reader:
            frame = next(iter(reader))
        print(f"## {clip} frame 0\n\n| codec | setting | bytes | Y dB | U dB | V dB | top-row chroma error |\n"
              "|---|---|---|---|---|---|---|")
        for name, setting, coder in rows:
            size, decoded = coder(frame, setting)
            if size > MAX_BYTES:
                continue
            y, u, v = (psnr_from_mse(mse(a, b)) for a, b in zip(frame.planes, decoded.planes))
            stripe = max(int(np.abs(d[:3].astype(int) - s[:3]).max())
                         for d, s in ((decoded.u, frame.u), (decoded.v, frame.v)))
            print(f"| {name} | {setting} | {size} | {y:.2f} | {u:.2f} | {v:.2f} | {stripe} |")
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
