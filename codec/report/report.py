"""Bitrate and quality of a .fcb stream against its reference clip: the API behind ``fc-report``.

Rates are in kbit/s at the stream's frame rate over the coded duration (frames / fps); bytes
are split by component:

* ``header``: the signature and HEADER packet;
* ``keyframe``: the keyframe picture and face-model fit;
* ``pose`` and ``contours``: the bits of the frame parameters (empty in FREEZE streams), as
  bytes in multiples of 1/8;
* ``overhead``: packet framing, CRCs, frame numbers, keyframe fields, padding bits and the END
  packet.

``steady_state`` is everything after the first keyframe packet (later keyframes, sent when
tracking was lost, included): the rate the stream settles to.
Quality is PSNR of Y, U and V per frame and their means (arithmetic mean of per-frame values,
as x264 reports it; ``y_global`` is PSNR of the mean squared error), SSIM of Y, and PSNR of Y
inside a face box ``(x0, y0, x1, y1)``, end-exclusive: the one given, or for a MODEL stream
its own — the bounding box of the face model in the first keyframe (:func:`stream_face_box`).
"""

from __future__ import annotations

import os
import warnings
from collections import Counter
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from codec.bitstream.packets import Keyframe
from codec.bitstream.params import decode_fit, level_frames, params_bits
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import Mode, PacketType
from codec.bitstream.walk import BasePacket, EndPacket, FramePacket, KeyframePacket, Overclaim, Truncated, walk_packets
from codec.decoder import Decoder, stream_model
from codec.errors import BitstreamError, CodecError, CodecWarning
from codec.face.fit import keyframe_points
from codec.files.y4m import Y4MReader
from codec.frame import Frame, kbit_per_s
from codec.metrics import psnr_from_mse
from codec.report.frame_quality import check_box, compare_frames

COMPONENTS = ("header", "keyframe", "base", "pose", "contours", "overhead")


@dataclass
class StreamBreakdown:
    """Bytes by component of a .fcb stream as the decoder reads it, and the bits of each frame.

    ``frames`` counts the frames the decoder shows, coded and concealed; ``frame_bits[n]`` is
    the size in bits of the FRAME packet that coded frame n, shared out evenly over the frames
    of its group (0 for a concealed frame), plus the BASE packet of frame n, if any.
    """

    frames: int
    fps: float
    bytes_by_component: dict[str, int]
    after_keyframe_bytes: int
    frame_bits: list[float]


def stream_breakdown(path: str | os.PathLike) -> StreamBreakdown:
    """Walk a .fcb stream as the decoder does (without decoding pictures) and count its bytes
    by component.

    The walk stops where the decoder stops: where the stream is cut (the bytes of the cut
    packet are not counted) or at a packet that claims more missing frames than a decoder
    conceals (spec §6 step 11).  Damaged and duplicated packets count as overhead.
    """
    counts: Counter[str] = Counter({c: 0 for c in COMPONENTS})
    frame_bits: list[float] = []
    after_keyframe = 0
    seen_keyframe = face = False  # face: the last keyframe has a fit (its groups carry levels)
    base_bits: dict[int, int] = {}  # BASE packets of frames still to come
    with FcbReader(path) as reader:
        counts["header"] += reader.header_bytes
        for event in walk_packets(reader):
            if isinstance(event, (Truncated, Overclaim)):
                break
            packet = event.packet
            if seen_keyframe:
                after_keyframe += packet.size
            if isinstance(event, (KeyframePacket, FramePacket, EndPacket)):
                frame_bits.extend(0 for _ in event.missing)  # within the bound of §6 step 11
            if isinstance(event, KeyframePacket):
                seen_keyframe, face = True, bool(event.keyframe.fit)
                image_and_fit = len(event.keyframe.image) + len(event.keyframe.fit)
                counts["keyframe"] += image_and_fit
                counts["overhead"] += packet.size - image_and_fit
            elif isinstance(event, BasePacket):
                counts["base"] += len(event.base.image)
                counts["overhead"] += packet.size - len(event.base.image)
                base_bits[event.base.frame_number] = base_bits.get(event.base.frame_number, 0) + packet.size * 8
            elif isinstance(event, FramePacket):
                frame_bits.extend(packet.size * 8 / len(event.numbers) + base_bits.pop(n, 0) for n in event.numbers)
                coded = len(level_frames(len(event.numbers), reader.header.level_interval)) if face else 0
                split = _params_split(reader.header.mode, event.params, coded, reader.name)
                counts.update(split)
                counts["overhead"] += packet.size - sum(split.values())
            else:
                counts["overhead"] += packet.size
        return StreamBreakdown(len(frame_bits), float(reader.header.fps), dict(counts), after_keyframe, frame_bits)


def _params_split(mode: Mode, params: bytes, coded_count: int, name: str) -> dict[str, float]:
    """Bytes (multiples of 1/8) of pose and contours in one FRAME packet's params.

    FREEZE streams and scenes carry no parameters (``coded_count`` 0: params is the group's
    length alone, overhead); padding bits count as overhead.
    """
    if mode != Mode.MODEL or not params or not coded_count:
        return {"pose": 0, "contours": 0}
    try:
        bits = params_bits(params, coded_count, name)
    except BitstreamError:
        return {"pose": 0, "contours": 0}
    return {"pose": bits["pose"] / 8, "contours": bits["contours"] / 8}


def stream_face_box(path: str | os.PathLike) -> tuple[int, int, int, int] | None:
    """The bounding box of the face model's vertices in a MODEL stream's first keyframe with a
    face (a fit), or None."""
    with FcbReader(path) as reader:
        if reader.header.mode != Mode.MODEL:
            return None
        for packet in reader:
            keyframe = (Keyframe.from_payload(packet.payload, reader.name)
                        if packet.type == PacketType.KEYFRAME and packet.crc_ok else None)
            if keyframe is not None and keyframe.fit:  # not a scene keyframe (spec §4.3)
                fit = decode_fit(keyframe.fit, reader.name)
                points = keyframe_points(stream_model(reader.header, reader.name), fit)
                h, w = reader.header.height, reader.header.width
                x0, y0 = np.clip(np.floor(points.min(axis=0)).astype(int), 0, [w - 1, h - 1])
                x1, y1 = np.clip(np.ceil(points.max(axis=0)).astype(int) + 1, [x0 + 1, y0 + 1], [w, h])
                return int(x0), int(y0), int(x1), int(y1)
    return None


def measure(
    reference: str | os.PathLike,
    stream: str | os.PathLike,
    decoded: str | os.PathLike | None = None,
    box: tuple[int, int, int, int] | None = None,
    perceptual: bool = False,
) -> dict:
    """The report of ``stream`` against ``reference`` as a JSON-ready dict (docs/report.md).

    ``decoded`` is a Y4M decode of the stream to measure; without it the stream is decoded
    here, frame by frame. The frames are measured by :func:`codec.report.frame_quality.compare_frames`;
    ``perceptual`` adds MS-SSIM and VMAF on the frame and in the face box, and PSNR of U and V
    in the box: per frame (VMAF only for the clip) and their means under ``perceptual``.
    """
    breakdown = stream_breakdown(stream)
    box_source = "given" if box is not None else "stream"
    if box is None:
        box = stream_face_box(stream)
    ref_reader = Y4MReader(reference)
    concealed: list[int] = []
    if decoded is not None:
        dec_source = Y4MReader(decoded)
        dec_frames: Iterable[Frame] = dec_source
        dec_info = dec_source.info
    else:
        dec_source = Decoder(stream)
        dec_frames, dec_info, concealed = dec_source, dec_source.info, dec_source.concealed
    info = ref_reader.info
    try:
        if (dec_info.width, dec_info.height) != (info.width, info.height):
            raise CodecError(f"{stream}: decoded size {dec_info.width}x{dec_info.height} differs from the "
                             f"reference's {info.width}x{info.height}")
        if box is not None:
            check_box(box, info.width, info.height)
        quality = compare_frames(ref_reader, dec_frames, box, perceptual=perceptual, vmaf=perceptual)
    finally:
        ref_reader.close()
        if isinstance(dec_source, Y4MReader):
            dec_source.close()
    n = len(quality.rows)
    if quality.longer is not None:
        warnings.warn(f"the {quality.longer} has more frames; compared the first {n}", CodecWarning, stacklevel=2)
    if n == 0:
        raise CodecError(f"{reference}: no frames to compare")
    bits = breakdown.frame_bits
    per_frame = [{"frame": i, "bits": bits[i] if i < len(bits) else 0, **row} for i, row in enumerate(quality.rows)]
    b = breakdown.bytes_by_component
    frames, fps = breakdown.frames, breakdown.fps
    report = {
        "reference": str(reference),
        "stream": str(stream),
        "width": info.width,
        "height": info.height,
        "fps": fps,
        "frames": frames,
        "frames_compared": n,
        "duration_s": frames / fps,
        "bytes": {"total": sum(b.values()), **b},
        "kbps": {
            "total": kbit_per_s(sum(b.values()), frames, fps),
            **{c: kbit_per_s(b[c], frames, fps) for c in COMPONENTS},
            "steady_state": kbit_per_s(breakdown.after_keyframe_bytes, frames, fps),
        },
        "psnr": {
            "y": quality.mean("psnr_y"),
            "u": quality.mean("psnr_u"),
            "v": quality.mean("psnr_v"),
            "y_global": psnr_from_mse(quality.mse_y_sum / n),
        },
        "ssim_y": quality.mean("ssim_y"),
        "face_box": list(box) if box is not None else None,
        "face_box_source": box_source if box is not None else None,
        "face_psnr_y": quality.mean("face_psnr_y") if box is not None else None,
        "concealed_frames": list(concealed),
        "per_frame": per_frame,
    }
    if perceptual:
        report["perceptual"] = quality.perceptual_means()
    return report


def format_report(report: dict) -> str:
    """The report as a short human-readable table."""
    b, k, p = report["bytes"], report["kbps"], report["psnr"]
    lines = [
        f"{report['stream']}: {report['frames']} frames {report['width']}x{report['height']} "
        f"at {report['fps']:.3f} fps ({report['duration_s']:.2f} s)",
        f"  {'component':<13}{'bytes':>9}{'kbit/s':>10}",
    ]
    for c in ("total",) + COMPONENTS:
        # pose and contours share one arithmetic code: their bytes are its split, to the byte here
        lines.append(f"  {c:<13}{b[c]:>9.0f}{k[c]:>10.3f}")
    lines.append(f"  {'steady state':<13}{'':>9}{k['steady_state']:>10.3f}")
    lines.append(f"  PSNR Y {p['y']:.2f} dB  U {p['u']:.2f} dB  V {p['v']:.2f} dB   SSIM Y {report['ssim_y']:.4f}")
    if report["face_psnr_y"] is not None:
        source = " (the stream's face model)" if report["face_box_source"] == "stream" else ""
        lines.append(f"  face-region PSNR Y {report['face_psnr_y']:.2f} dB in box {report['face_box']}{source}")
    q = report.get("perceptual")
    if q is not None:
        lines.append(f"  MS-SSIM Y {q['msssim_y']:.4f}   VMAF {q['vmaf']:.1f}")
        if q["face_msssim_y"] is not None:
            lines.append(f"  face region: MS-SSIM Y {q['face_msssim_y']:.4f}  VMAF {q['face_vmaf']:.1f}  "
                         f"PSNR U {q['face_psnr_u']:.2f} dB  V {q['face_psnr_v']:.2f} dB")
    if report["concealed_frames"]:
        lines.append(f"  concealed frames: {len(report['concealed_frames'])}")
    return "\n".join(lines)


def plot_report(report: dict, path: str | os.PathLike) -> None:
    """Draw per-frame PSNR (Y, U, V, face) and bits per frame to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = report["per_frame"]
    x = [r["frame"] for r in rows]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for key, label in (("psnr_y", "Y"), ("psnr_u", "U"), ("psnr_v", "V"), ("face_psnr_y", "face Y")):
        if key in rows[0]:
            top.plot(x, [r[key] for r in rows], label=label)
    top.set_ylabel("PSNR (dB)")
    top.legend()
    top.set_title(os.path.basename(report["stream"]))
    bottom.bar(x, [r["bits"] for r in rows], width=1.0)
    bottom.set_ylabel("bits per frame packet")
    bottom.set_xlabel("frame")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
