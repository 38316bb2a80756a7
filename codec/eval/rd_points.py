"""One rate-distortion point of the comparison: encode, count the bytes, decode, measure.

Every point is a JSON-ready dict with the same keys for fc and for the peers: ``codec`` (the
curve), ``setting``, ``params``, ``stream``, ``bytes_total``, ``bytes_first_frame``,
``bytes_info_sei``, ``access_units``, the rates ``kbps_total``, ``kbps_steady_state`` and
``kbps_total_with_info_sei`` (:func:`codec.frame.kbit_per_s` over the clip's frames / fps) and
the quality means of :func:`codec.eval.frame_quality.compare_frames`.

``steady_state`` = (total bytes - first access unit's bytes) over the duration: for a peer the
first access unit parsed from its stream (:mod:`codec.eval.elementary`), for fc everything
before the first keyframe packet ends, the same definition as fc-report's.
"""

from __future__ import annotations

import os
import warnings
from fractions import Fraction
from pathlib import Path

from codec.errors import CodecWarning
from codec.eval.elementary import access_unit_sizes
from codec.eval.fc_sweep import fc_curve, fc_label, is_default, resolve
from codec.eval.frame_quality import compare_frames
from codec.eval.peers import CompareError, Peer, decode_command, peer_command, run_ffmpeg, strip_command
from codec.files.atomic import atomic_output
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import kbit_per_s

__all__ = ["cut_clip", "fc_point", "measure_y4m", "peer_point"]


def measure_y4m(reference: str | os.PathLike, decoded: str | os.PathLike, box=None) -> dict:
    """Mean per-frame PSNR (Y, U, V), face-region Y PSNR and SSIM Y of a decoded Y4M, and the
    number of frames decoded (one more than compared when the decode is the longer)."""
    with Y4MReader(reference) as ref, Y4MReader(decoded) as dec:
        if (ref.info.width, ref.info.height) != (dec.info.width, dec.info.height):
            raise CompareError(f"{decoded}: size differs from the reference")
        quality = compare_frames(ref, dec, box)
    return {
        "frames_decoded": len(quality.rows) + (quality.longer == "decoded clip"),
        "psnr_y": quality.mean("psnr_y"),
        "psnr_u": quality.mean("psnr_u"),
        "psnr_v": quality.mean("psnr_v"),
        "ssim_y": quality.mean("ssim_y"),
        "face_psnr_y": quality.mean("face_psnr_y") if box is not None else None,
    }


def peer_point(peer: Peer, reference: Path, crf: int, workdir: Path, frames: int, fps: Fraction, box) -> dict:
    """Encode, parse, decode and measure one peer point; the stream is kept in ``workdir``."""
    stem = f"{reference.stem}.{peer.name}.crf{crf}"
    stream = workdir / f"{stem}.{peer.fmt}"
    info_bytes = 0
    if peer.sei_filter:
        raw = workdir / f"{stem}.sei.{peer.fmt}"
        run_ffmpeg(peer_command(peer, reference, crf, raw), f"{peer.name} CRF {crf}")
        run_ffmpeg(strip_command(peer, raw, stream), f"{peer.name} CRF {crf} SEI removal")
        info_bytes = raw.stat().st_size - stream.stat().st_size
        raw.unlink()
    else:
        run_ffmpeg(peer_command(peer, reference, crf, stream), f"{peer.name} CRF {crf}")
    data = stream.read_bytes()
    aus = access_unit_sizes(data, peer.fmt)
    decoded = workdir / f"{stem}.decoded.y4m"
    run_ffmpeg(decode_command(peer, stream, decoded), f"{peer.name} CRF {crf} decode")
    quality = measure_y4m(reference, decoded, box)
    decoded.unlink()
    if quality["frames_decoded"] != frames:
        warnings.warn(f"{peer.name} CRF {crf}: decoded {quality['frames_decoded']} frames of {frames}", CodecWarning)
    total = len(data)
    first = aus[0] if aus else 0
    return {
        "codec": peer.name,
        "setting": f"CRF {crf}",
        "params": {"crf": crf},
        "stream": str(stream),
        "bytes_total": total,
        "bytes_first_frame": first,
        "bytes_info_sei": info_bytes,
        "access_units": len(aus),
        "kbps_total": kbit_per_s(total, frames, fps),
        "kbps_steady_state": kbit_per_s(total - first, frames, fps),
        "kbps_total_with_info_sei": kbit_per_s(total + info_bytes, frames, fps),
        **quality,
    }


def fc_point(reference: Path, kwargs: dict, workdir: Path, box) -> dict:
    """Encode with ``codec.encode(reference, ..., **kwargs)`` and measure with fc-report."""
    from codec.encoder import encode
    from codec.eval.report import measure, stream_breakdown

    name = fc_label(kwargs).replace(" ", "_").replace("=", "")
    stream = workdir / f"{reference.stem}.fc.{name}.fcb"
    encode(reference, stream, quiet=True, **kwargs)
    rep = measure(reference, stream, box=box)
    after = stream_breakdown(stream).after_keyframe_bytes
    total = rep["bytes"]["total"]
    return {
        "codec": fc_curve(kwargs),
        "setting": fc_label(kwargs),
        "params": resolve(kwargs),
        "default": is_default(kwargs),
        "stream": str(stream),
        "bytes_total": total,
        "bytes_first_frame": int(total - after),
        "bytes_info_sei": 0,
        "access_units": rep["frames"],
        "kbps_total": rep["kbps"]["total"],
        "kbps_steady_state": rep["kbps"]["steady_state"],
        "kbps_total_with_info_sei": rep["kbps"]["total"],
        "frames_decoded": rep["frames_compared"],
        "psnr_y": rep["psnr"]["y"],
        "psnr_u": rep["psnr"]["u"],
        "psnr_v": rep["psnr"]["v"],
        "ssim_y": rep["ssim_y"],
        "face_psnr_y": rep["face_psnr_y"],
    }


def cut_clip(reference: str | os.PathLike, frames: int, out: Path) -> Path:
    """The first ``frames`` frames of ``reference`` as a Y4M file."""
    with Y4MReader(reference) as reader, atomic_output(out) as stream:
        writer = Y4MWriter(stream, reader.info)
        for i, frame in enumerate(reader):
            if i >= frames:
                break
            writer.write(frame)
    return out
