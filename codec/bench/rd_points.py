"""One rate-distortion point of the comparison: encode, count the bytes, decode, measure.

Every point is a JSON-ready dict with the same keys for fc and for the peers: ``codec`` (the
curve), ``setting``, ``params``, ``stream``, ``bytes_total``, ``bytes_first_frame``,
``bytes_info_sei``, ``access_units``, the rates ``kbps_total``, ``kbps_steady_state`` and
``kbps_total_with_info_sei`` (:func:`codec.frame.kbit_per_s` over the source's frames / fps),
``frames_decoded`` and the quality means of :func:`codec.report.frame_quality.compare_frames`
(:data:`QUALITY_KEYS`). A peer point also names its configuration (:mod:`codec.bench.peer_configs`).

``steady_state`` = (total bytes - first access unit's bytes) over the duration: for a peer the
first access unit parsed from its stream (:mod:`codec.bench.elementary`), for fc everything up
to the end of the first keyframe packet, the same definition as fc-report's.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import warnings
from contextlib import contextmanager
from pathlib import Path

from codec.bench.elementary import access_unit_sizes, av1_shows_every_frame_at_once
from codec.bench.fc_sweep import fc_curve, fc_label, is_default, resolve
from codec.bench.peer_configs import Config, repeat_frames
from codec.bench.peers import CompareError, Peer, decode_command, ffmpeg_output, peer_command, run_ffmpeg, strip_command
from codec.errors import CodecWarning
from codec.files.atomic import atomic_output
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import kbit_per_s
from codec.report.frame_quality import Box, compare_frames

__all__ = ["PERCEPTUAL_KEYS", "QUALITY_KEYS", "brought_back", "cut_clip", "fc_point", "measure_decode", "peer_point"]

#: The quality means every point carries (None where not measured: no box, or perceptual left out).
QUALITY_KEYS = ("psnr_y", "psnr_u", "psnr_v", "ssim_y", "face_psnr_y", "face_psnr_u", "face_psnr_v",
                "msssim_y", "face_msssim_y", "vmaf", "face_vmaf")
#: Those of them that ``perceptual`` adds.
PERCEPTUAL_KEYS = QUALITY_KEYS[5:]


class _Counted:
    """An iterator of frames that counts what it has given."""

    def __init__(self, frames):
        self._it, self.count = iter(frames), 0

    def __iter__(self):
        return self

    def __next__(self):
        frame = next(self._it)
        self.count += 1
        return frame


@contextmanager
def brought_back(peer: Peer, stream: Path, config: Config, frames: int, what: str):
    """Decode a peer stream and bring it back to the source's size and rate: yields the frames
    (``frames`` at most) and a counter whose ``count`` is the decoder's frames so far."""
    command = decode_command(peer, stream, "-", config.decode_filter())
    with ffmpeg_output(command, f"{what} decode") as pipe, Y4MReader(pipe) as dec:
        if (config.width, config.height) != (dec.info.width, dec.info.height):
            raise CompareError(f"{what}: decoded size {dec.info.width}x{dec.info.height} differs from the reference")
        decoded = _Counted(dec)
        yield repeat_frames(decoded, config.fps_divisor, frames), decoded
        for _ in decoded:
            pass


def measure_decode(peer: Peer, stream: Path, config: Config, reference: Path, frames: int, box: Box | None,
                   perceptual: bool, what: str) -> dict:
    """Measure a peer stream brought back to the source (:func:`brought_back`), with the
    perceptual measures and VMAF where ``perceptual``.

    Returns the :data:`QUALITY_KEYS` and ``frames_decoded`` (the frames the decoder gave).
    """
    with brought_back(peer, stream, config, frames, what) as (dec, decoded), Y4MReader(reference) as ref:
        quality = compare_frames(ref, dec, box, perceptual=perceptual, vmaf=perceptual)
    out = {
        "frames_decoded": decoded.count,
        "psnr_y": quality.mean("psnr_y"),
        "psnr_u": quality.mean("psnr_u"),
        "psnr_v": quality.mean("psnr_v"),
        "ssim_y": quality.mean("ssim_y"),
        "face_psnr_y": quality.mean("face_psnr_y") if box is not None else None,
        **quality.perceptual_means(),
    }
    if len(quality.rows) != frames:
        warnings.warn(f"{what}: measured {len(quality.rows)} frames of {frames}", CodecWarning)
    return out


def check_low_delay(data: bytes, stream: Path, fmt: str, what: str) -> None:
    """Refuse a low-delay peer's stream that reorders frames: AV1 with a hidden or repeated frame
    (:func:`codec.bench.elementary.av1_shows_every_frame_at_once`), H.264/HEVC with B-frame
    reordering (ffprobe's ``has_b_frames``, from the stream's reorder depth)."""
    if fmt == "obu":
        ordered = av1_shows_every_frame_at_once(data)
    else:
        probe = subprocess.run([shutil.which("ffprobe") or "ffprobe", "-v", "error", "-select_streams", "v:0",
                                "-show_entries", "stream=has_b_frames", "-of", "csv=p=0", str(stream)],
                               capture_output=True, text=True)
        ordered = probe.returncode == 0 and probe.stdout.strip() == "0"
    if not ordered:
        raise CompareError(f"{what}: the stream reorders frames, so it is not low delay")


def peer_point(peer: Peer, reference: Path, crf: int, config: Config, workdir: Path, frames: int, box: Box | None,
               perceptual: bool = True) -> dict:
    """Encode, parse, decode and measure one peer point (the perceptual measures and VMAF left
    None unless ``perceptual``); the stream is kept in ``workdir``."""
    stem = f"{reference.stem}.{peer.name}.{config.tag()}.crf{crf}"
    what = f"{peer.name} CRF {crf} {config.label()}"
    stream = workdir / f"{stem}.{peer.fmt}"
    info_bytes = 0
    if peer.sei_filter:
        raw = workdir / f"{stem}.sei.{peer.fmt}"
        run_ffmpeg(peer_command(peer, reference, crf, raw, config.encode_filter()), what)
        run_ffmpeg(strip_command(peer, raw, stream), f"{what} SEI removal")
        info_bytes = raw.stat().st_size - stream.stat().st_size
        raw.unlink()
    else:
        run_ffmpeg(peer_command(peer, reference, crf, stream, config.encode_filter()), what)
    data = stream.read_bytes()
    if peer.low_delay:
        check_low_delay(data, stream, peer.fmt, what)
    aus = access_unit_sizes(data, peer.fmt)
    quality = measure_decode(peer, stream, config, reference, frames, box, perceptual, what)
    if quality["frames_decoded"] != config.coded_frames(frames):
        warnings.warn(f"{what}: decoded {quality['frames_decoded']} frames of {config.coded_frames(frames)}",
                      CodecWarning)
    total = len(data)
    first = aus[0] if aus else 0
    fps = config.fps
    width, height = config.coded_size
    return {
        "codec": peer.name,
        "setting": f"CRF {crf}, {config.label()}",
        "params": {"crf": crf, **config.params()},
        "full": config.full,
        "conversational": config.conversational,
        "coded_width": width,
        "coded_height": height,
        "coded_fps": config.coded_fps,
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


def fc_point(reference: Path, kwargs: dict, workdir: Path, box: Box | None) -> dict:
    """Encode with ``codec.encode(reference, ..., **kwargs)`` and measure with fc-report
    (perceptual measures included); a point at encode()'s defaults also keeps its per-frame face
    PSNR and the bytes of each frame packet."""
    from codec.encoder import encode
    from codec.report.report import measure, stream_breakdown

    name = fc_label(kwargs).replace(" kbit/s", "kbps").replace(" ", "_").replace("=", "")
    stream = workdir / f"{reference.stem}.fc.{name}.fcb"
    encode(reference, stream, quiet=True, **kwargs)
    rep = measure(reference, stream, box=box, perceptual=True)
    breakdown = stream_breakdown(stream)
    total = rep["bytes"]["total"]
    point = {
        "codec": fc_curve(kwargs),
        "setting": fc_label(kwargs),
        "params": resolve(kwargs),
        "default": is_default(kwargs),
        "stream": str(stream),
        "bytes_total": total,
        "bytes_first_frame": int(total - breakdown.after_keyframe_bytes),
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
        **{k: rep["perceptual"][k] for k in PERCEPTUAL_KEYS},
    }
    if point["default"]:  # for the strip's worst frame and the rate over time
        point["face_psnr_y_per_frame"] = [r.get("face_psnr_y") for r in rep["per_frame"]]
        point["frame_packet_bytes"] = [bits // 8 for bits in breakdown.frame_bits]
    return point


def cut_clip(reference: str | os.PathLike, frames: int, out: Path) -> Path:
    """The first ``frames`` frames of ``reference`` as a Y4M file."""
    with Y4MReader(reference) as reader, atomic_output(out) as stream:
        writer = Y4MWriter(stream, reader.info)
        for i, frame in enumerate(reader):
            if i >= frames:
                break
            writer.write(frame)
    return out
