"""Rate-distortion comparison of fc against waveform codecs run through ffmpeg: the API behind
``fc-report --compare x264,x265,av1``.

Each peer encodes the clip at its lowest rates: one keyframe for the whole clip (GOP longer
than the clip, no scene-cut keyframes) and a CRF sweep up to the encoder's maximum (x264 and
x265 CRF 51, libaom CRF 63). The output is the raw elementary stream, no container
(``-f h264``, ``-f hevc``, ``-f obu``), and its file size is the rate counted. x264 and x265
write an informational SEI (their version and options string, 0.6-2 KB) that no decoder needs;
it is removed with ``-bsf:v filter_units`` and its size reported apart (``bytes_info_sei``),
so ``kbps_total`` is the lowest reachable rate. AV1 streams keep their 2-byte temporal
delimiters (the low-overhead format requires them).

The first (key)frame's size comes from parsing the elementary stream into access units
(H.264/HEVC: start codes, NAL types and the first-slice flag; AV1: temporal units, which begin
at each temporal delimiter OBU), so ``steady_state`` = (total bytes - first access unit's
bytes) over the duration, the same definition as fc-report's (everything after the keyframe
packet, over frames / fps). The first access unit holds the parameter sets / sequence header.

Peers are decoded back to Y4M with ffmpeg (``-fps_mode passthrough``, so no frame is dropped or
repeated) and measured with :mod:`codec.eval.metrics` as fc-report measures fc: mean per-frame PSNR
of Y, U, V, mean Y PSNR inside the face box, mean SSIM of Y.

fc is swept over :data:`FC_SWEEP`, a list of keyword dicts for :func:`codec.encode` (one RD
point each; a curve per mode, named ``fc-<mode>``). Keywords left out take encode()'s defaults,
read from its signature, and each mode's point at the defaults is added when the sweep lacks it:
that point (``"default": true``) is where the issue-7 targets are checked. The face box is the
bounding box of the 468 mesh points over all compared frames of ``REF.landmarks.npz`` beside
the clip (see ``../shared/data/README.md``), unless a box is given.

BD-rate and BD-PSNR (:mod:`codec.eval.bdrate`) of every curve against x264 are computed both on
face-region PSNR and on full-frame PSNR; where the curves share no interval the result says so
instead of giving a number.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from codec.errors import CodecError, CodecWarning
from codec.eval.bdrate import bd_all
from codec.eval.metrics import mse, psnr_from_mse, ssim
from codec.files.atomic import atomic_output
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import kbit_per_s

#: The fc sweep: keyword dicts for :func:`codec.encode` (one RD point each). Model mode is swept
#: over the keyframe's quality (the keyframe is most of its rate) at the default --quality;
#: add ``{"mode": "model", "quality": q}`` entries for a parameter-quality sweep.
FC_SWEEP: list[dict] = [{"mode": "freeze", "keyframe_quality": q} for q in (5, 15, 30, 45, 60, 75, 90)] + [
    {"mode": "model", "keyframe_quality": q} for q in (5, 10, 20, 40, 60, 80)
]
#: The encode() keywords a sweep varies; the others keep their defaults.
SWEPT = ("mode", "keyframe_quality", "quality")
#: Keywords that do not apply to a mode (left out of its labels and of its default check).
UNUSED = {"freeze": ("quality",)}


def encode_defaults() -> dict:
    """:func:`codec.encode`'s defaults of the swept keywords, read from its signature."""
    from codec.encoder import encode

    params = inspect.signature(encode).parameters
    return {k: params[k].default for k in SWEPT if k in params and params[k].default is not inspect.Parameter.empty}


def resolve(kwargs: dict) -> dict:
    """``kwargs`` with encode()'s defaults filled in for the swept keywords the mode uses."""
    out = {**encode_defaults(), **kwargs}
    for k in UNUSED.get(out.get("mode"), ()):
        out.pop(k, None)
    return out


def is_default(kwargs: dict) -> bool:
    """Whether ``kwargs`` encodes with encode()'s defaults, apart from the mode."""
    r = resolve(kwargs)
    return r == resolve({"mode": r.get("mode")})

#: Number of frames beyond which no keyframe may be placed (far longer than any clip we compare).
GOP = 100000


@dataclass(frozen=True)
class Peer:
    """A waveform codec run through ffmpeg: its encoder arguments and raw output format."""

    name: str
    label: str
    encoder: str
    fmt: str  # ffmpeg muxer/demuxer of the raw elementary stream
    ext: str
    crfs: tuple[int, ...]
    args: tuple[str, ...]
    sei_filter: str | None = None  # filter_units remove_types for the informational SEI

    def encode_args(self, crf: int) -> list[str]:
        return ["-c:v", self.encoder, *[a.format(crf=crf, gop=GOP) for a in self.args]]


PEERS: dict[str, Peer] = {
    "x264": Peer(
        "x264",
        "x264 (veryslow)",
        "libx264",
        "h264",
        "h264",
        (31, 35, 39, 43, 47, 51),
        ("-preset", "veryslow", "-crf", "{crf}", "-g", "{gop}", "-keyint_min", "{gop}", "-sc_threshold", "0",
         "-threads", "1"),
        sei_filter="6",
    ),
    "x265": Peer(
        "x265",
        "x265 (veryslow)",
        "libx265",
        "hevc",
        "hevc",
        (31, 35, 39, 43, 47, 51),
        ("-preset", "veryslow", "-crf", "{crf}",
         "-x265-params", "keyint={gop}:min-keyint={gop}:scenecut=0:pools=1:frame-threads=1:log-level=error"),
        sei_filter="39|40",
    ),
    "av1": Peer(
        "av1",
        "AV1 (libaom, cpu-used 3)",
        "libaom-av1",
        "obu",
        "obu",
        (43, 47, 51, 55, 59, 63),
        ("-cpu-used", "3", "-crf", "{crf}", "-b:v", "0", "-g", "{gop}", "-keyint_min", "{gop}",
         "-threads", "1", "-row-mt", "0"),
    ),
}

ANCHOR = "x264"


class CompareError(CodecError):
    """ffmpeg is missing, lacks an encoder, or failed on a peer encode or decode."""


def ffmpeg_path() -> str:
    path = shutil.which("ffmpeg")
    if path is None:
        raise CompareError("ffmpeg is not on PATH; install it (e.g. apt-get install ffmpeg) to compare with peers")
    return path


def parse_peers(text: str) -> list[str]:
    """``"x264,x265,av1"`` as a list of peer names (``all`` for every peer)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if names == ["all"]:
        return list(PEERS)
    unknown = [n for n in names if n not in PEERS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown peer {', '.join(unknown) or text!r}; choose from {', '.join(PEERS)}")
    return names


def _run_ffmpeg(args: Sequence[str], what: str) -> None:
    cmd = [ffmpeg_path(), "-hide_banner", "-loglevel", "error", "-nostdin", "-y", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-3:]
        raise CompareError(f"{what}: ffmpeg failed ({proc.returncode}): {' | '.join(tail)}")


def peer_command(peer: Peer, reference: str | os.PathLike, crf: int, out: str | os.PathLike) -> list[str]:
    """The ffmpeg command line (without the leading ``ffmpeg -y``) encoding one peer point."""
    return ["-i", str(reference), *peer.encode_args(crf), "-f", peer.fmt, str(out)]


def strip_command(peer: Peer, src: str | os.PathLike, out: str | os.PathLike) -> list[str]:
    """The ffmpeg command removing the informational SEI from a raw stream (copy, no re-encode)."""
    return ["-f", peer.fmt, "-i", str(src), "-c", "copy", "-bsf:v", f"filter_units=remove_types={peer.sei_filter}",
            "-f", peer.fmt, str(out)]


def peer_description(peer: Peer) -> dict:
    """The peer's label, CRF sweep and ffmpeg command lines, for the report."""
    enc = ["ffmpeg", "-i", "REF.y4m", "-c:v", peer.encoder, *[a.format(crf="CRF", gop=GOP) for a in peer.args],
           "-f", peer.fmt, f"OUT.{peer.ext}"]
    out = {"label": peer.label, "crfs": list(peer.crfs), "encode": " ".join(enc)}
    if peer.sei_filter:
        out["strip_info_sei"] = "ffmpeg " + " ".join(strip_command(peer, f"OUT.{peer.ext}", f"STRIPPED.{peer.ext}"))
    out["decode"] = "ffmpeg " + " ".join(decode_command(peer, f"STREAM.{peer.ext}", "DEC.y4m"))
    return out


def decode_command(peer: Peer, stream: str | os.PathLike, out: str | os.PathLike) -> list[str]:
    return ["-f", peer.fmt, "-i", str(stream), "-fps_mode", "passthrough", "-pix_fmt", "yuv420p",
            "-f", "yuv4mpegpipe", str(out)]


# --- elementary stream parsing: access-unit sizes ------------------------------------------

def _annexb_nals(data: bytes) -> list[tuple[int, int]]:
    """(start, header offset) of each NAL unit of an Annex B byte stream; start includes the
    start code and a leading zero byte (a NAL unit ends in a non-zero byte, its RBSP trailing
    bits, so a zero just before a start code is the next unit's ``zero_byte``)."""
    nals = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0:
        start = i - 1 if i > 0 and data[i - 1] == 0 else i
        nals.append((start, i + 3))
        i = data.find(b"\x00\x00\x01", i + 3)
    return nals


def access_unit_sizes(data: bytes, fmt: str) -> list[int]:
    """Byte sizes of the access units (H.264/HEVC) or temporal units (AV1 ``obu``) of a raw
    elementary stream, in stream order; they sum to ``len(data)``."""
    starts: list[int] = []
    if fmt in ("h264", "hevc"):
        have_vcl = False
        for start, h in _annexb_nals(data):
            if h >= len(data):
                continue
            if fmt == "h264":
                t = data[h] & 0x1F
                vcl = 1 <= t <= 5
                first = vcl and h + 1 < len(data) and data[h + 1] & 0x80  # first_mb_in_slice == 0
                opens = t in (6, 7, 8, 9, 14, 15, 16, 17, 18)
            else:
                t = (data[h] >> 1) & 0x3F
                vcl = t <= 31
                first = vcl and h + 2 < len(data) and data[h + 2] & 0x80  # first_slice_segment_in_pic_flag
                opens = t in (32, 33, 34, 35, 39) or 41 <= t <= 44 or 48 <= t <= 55
            if not starts or (have_vcl and (opens or first)):
                starts.append(start)
                have_vcl = False
            have_vcl = have_vcl or vcl
    elif fmt == "obu":
        pos = 0
        while pos < len(data):
            header = data[pos]
            obu_type, ext, has_size = (header >> 3) & 0xF, (header >> 2) & 1, (header >> 1) & 1
            if not has_size:
                raise CompareError("AV1 OBU without obu_size: not a low-overhead bitstream")
            p = pos + 1 + ext
            size, shift = 0, 0
            while True:
                byte = data[p]
                size |= (byte & 0x7F) << shift
                p += 1
                shift += 7
                if not byte & 0x80:
                    break
            if obu_type == 2 or not starts:  # OBU_TEMPORAL_DELIMITER opens a temporal unit
                starts.append(pos)
            pos = p + size
        if pos != len(data):
            raise CompareError("AV1 stream ends inside an OBU")
    else:
        raise ValueError(f"unknown elementary stream format {fmt!r}")
    if not starts:
        return [len(data)] if data else []
    starts[0] = 0
    bounds = starts + [len(data)]
    return [b - a for a, b in zip(bounds, bounds[1:])]


# --- measurement ---------------------------------------------------------------------------

def face_box_from_landmarks(path: str | os.PathLike, width: int, height: int, frames: int | None = None):
    """The bounding box (x0, y0, x1, y1), end-exclusive, of the 468 mesh points over the first
    ``frames`` frames (all by default) of a ``*.landmarks.npz`` file, clipped to the frame."""
    with np.load(path) as data:
        pts = np.asarray(data["landmarks"], dtype=np.float64)[:frames, :468]
    if not np.isfinite(pts).any():
        raise CodecError(f"{path}: no face landmarks")
    x0, y0 = np.floor(np.nanmin(pts[..., 0])), np.floor(np.nanmin(pts[..., 1]))
    x1, y1 = np.floor(np.nanmax(pts[..., 0])) + 1, np.floor(np.nanmax(pts[..., 1])) + 1
    return (int(max(0, x0)), int(max(0, y0)), int(min(width, x1)), int(min(height, y1)))


def landmarks_beside(reference: str | os.PathLike) -> Path | None:
    """``CLIP.landmarks.npz`` next to ``CLIP.y4m``, if it exists."""
    p = Path(reference)
    cand = p.with_name(p.name[: -len(p.suffix)] + ".landmarks.npz") if p.suffix else None
    return cand if cand is not None and cand.exists() else None


def measure_y4m(reference: str | os.PathLike, decoded: str | os.PathLike, box=None) -> dict:
    """Mean per-frame PSNR (Y, U, V), face-region Y PSNR and SSIM Y of a decoded Y4M."""
    rows = []
    with Y4MReader(reference) as ref, Y4MReader(decoded) as dec:
        if (ref.info.width, ref.info.height) != (dec.info.width, dec.info.height):
            raise CompareError(f"{decoded}: size differs from the reference")
        for a, b in zip(ref, dec):
            errs = [mse(p, q) for p, q in zip(a.planes, b.planes)]
            row = [psnr_from_mse(e) for e in errs] + [ssim(a.y, b.y)]
            if box is not None:
                x0, y0, x1, y1 = box
                row.append(psnr_from_mse(mse(a.y[y0:y1, x0:x1], b.y[y0:y1, x0:x1])))
            rows.append(row)
        extra = dec.read_frame() is not None
    m = np.mean(rows, axis=0) if rows else [math.nan] * 5
    return {
        "frames_decoded": len(rows) + (1 if extra else 0),
        "psnr_y": float(m[0]),
        "psnr_u": float(m[1]),
        "psnr_v": float(m[2]),
        "ssim_y": float(m[3]),
        "face_psnr_y": float(m[4]) if box is not None else None,
    }


def peer_point(peer: Peer, reference: Path, crf: int, workdir: Path, frames: int, fps: Fraction, box) -> dict:
    """Encode, parse, decode and measure one peer point; the stream is kept in ``workdir``."""
    stem = f"{reference.stem}.{peer.name}.crf{crf}"
    stream = workdir / f"{stem}.{peer.ext}"
    info_bytes = 0
    if peer.sei_filter:
        raw = workdir / f"{stem}.sei.{peer.ext}"
        _run_ffmpeg(peer_command(peer, reference, crf, raw), f"{peer.name} CRF {crf}")
        _run_ffmpeg(strip_command(peer, raw, stream), f"{peer.name} CRF {crf} SEI removal")
        info_bytes = raw.stat().st_size - stream.stat().st_size
        raw.unlink()
    else:
        _run_ffmpeg(peer_command(peer, reference, crf, stream), f"{peer.name} CRF {crf}")
    data = stream.read_bytes()
    aus = access_unit_sizes(data, peer.fmt)
    decoded = workdir / f"{stem}.decoded.y4m"
    _run_ffmpeg(decode_command(peer, stream, decoded), f"{peer.name} CRF {crf} decode")
    quality = measure_y4m(reference, decoded, box)
    decoded.unlink()
    if quality["frames_decoded"] != frames:
        warnings.warn(f"{peer.name} CRF {crf}: decoded {quality['frames_decoded']} frames of {frames}", CodecWarning)
    total = len(data)
    return {
        "codec": peer.name,
        "setting": f"CRF {crf}",
        "params": {"crf": crf},
        "stream": str(stream),
        "bytes_total": total,
        "bytes_first_frame": aus[0] if aus else 0,
        "bytes_info_sei": info_bytes,
        "access_units": len(aus),
        "kbps_total": kbit_per_s(total, frames, fps),
        "kbps_steady_state": kbit_per_s(total - (aus[0] if aus else 0), frames, fps),
        "kbps_total_with_info_sei": kbit_per_s(total + info_bytes, frames, fps),
        **quality,
    }


def fc_label(kwargs: dict) -> str:
    """``model Q=20 q=50``: mode, keyframe quality (Q) and parameter quality (q), then the rest."""
    short = {"keyframe_quality": "Q", "quality": "q"}
    r = resolve(kwargs)
    return " ".join(str(v) if k == "mode" else f"{short.get(k, k)}={v}" for k, v in r.items())


def fc_curve(kwargs: dict) -> str:
    return f"fc-{resolve(kwargs).get('mode', 'default')}"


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


def _targets(curves: dict[str, list[dict]]) -> dict[str, dict]:
    """The issue-7 targets at each fc curve's default point against x264's lowest rate."""
    out = {}
    for name, pts in curves.items():
        fc_default = next((p for p in pts if p.get("default")), None)
        if ANCHOR in curves and fc_default is not None:
            out[name] = _target(curves[ANCHOR], fc_default)
    return out


def _target(anchor: list[dict], fc_default: dict) -> dict:
    low = min(anchor, key=lambda p: p["kbps_total"])
    rate_ok = fc_default["kbps_total"] <= 0.5 * low["kbps_total"]
    face_ok = None
    if fc_default["face_psnr_y"] is not None and low["face_psnr_y"] is not None:
        face_ok = fc_default["face_psnr_y"] >= low["face_psnr_y"]
    return {
        "fc_setting": fc_default["setting"],
        "fc_kbps_total": fc_default["kbps_total"],
        "fc_face_psnr_y": fc_default["face_psnr_y"],
        "x264_lowest_setting": low["setting"],
        "x264_lowest_kbps_total": low["kbps_total"],
        "x264_lowest_kbps_total_with_info_sei": low["kbps_total_with_info_sei"],
        "x264_lowest_face_psnr_y": low["face_psnr_y"],
        "rate_limit_kbps": 0.5 * low["kbps_total"],
        "rate_ok": rate_ok,
        "face_psnr_ok": face_ok,
        "met": bool(rate_ok and face_ok),
    }


def compare(
    reference: str | os.PathLike,
    peers: Iterable[str] = ("x264", "x265", "av1"),
    *,
    box: tuple[int, int, int, int] | None = None,
    landmarks: str | os.PathLike | None = None,
    frames: int | None = None,
    fc_sweep: Sequence[dict] | None = None,
    crfs: dict[str, Sequence[int]] | None = None,
    workdir: str | os.PathLike | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """RD curves of fc (``fc_sweep``) and each peer (``crfs`` per peer, default each peer's
    sweep) on ``reference``, with BD deltas against x264 and the issue-7 target check.

    ``frames`` cuts the clip to its first frames. Streams are written to ``workdir`` (a
    temporary folder, removed afterwards, by default). The result is JSON-ready.
    """
    peers = list(peers)
    fc_sweep = list(FC_SWEEP if fc_sweep is None else fc_sweep)
    for mode in dict.fromkeys(resolve(kw).get("mode") for kw in fc_sweep):
        if not any(is_default(kw) and resolve(kw).get("mode") == mode for kw in fc_sweep):
            fc_sweep.append({"mode": mode})  # each mode's point at the defaults
    say = progress or (lambda msg: None)
    for name in peers:
        if name not in PEERS:
            raise CompareError(f"unknown peer {name!r}; choose from {', '.join(PEERS)}")
    if peers:
        ffmpeg_path()
    reference = Path(reference)
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="fc-compare-")
        workdir = tmp.name
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    try:
        with Y4MReader(reference) as reader:
            info = reader.info
            total_frames = sum(1 for _ in reader)
        n = total_frames if frames is None else min(frames, total_frames)
        clip = reference if n == total_frames else cut_clip(reference, n, workdir / f"{reference.stem}.cut{n}.y4m")
        if box is None:
            lm = Path(landmarks) if landmarks is not None else landmarks_beside(reference)
            if lm is not None:
                box = face_box_from_landmarks(lm, info.width, info.height, n)
        jobs = [("fc", kw) for kw in fc_sweep] + [
            (p, crf) for p in peers for crf in (crfs or {}).get(p, PEERS[p].crfs)
        ]
        curves: dict[str, list[dict]] = {}
        for i, (name, setting) in enumerate(jobs, 1):
            label = fc_label(setting) if name == "fc" else f"CRF {setting}"
            say(f"{reference.stem}: [{i}/{len(jobs)}] {name} {label}")
            if name == "fc":
                point = fc_point(clip, setting, workdir, box)
            else:
                point = peer_point(PEERS[name], clip, setting, workdir, n, info.fps, box)
            curves.setdefault(point["codec"], []).append(point)
        bd = {}
        if ANCHOR in curves:
            anchor = curves[ANCHOR]
            for name, pts in curves.items():
                if name == ANCHOR:
                    continue
                entry = {}
                for key in ("face_psnr_y", "psnr_y"):
                    if any(p[key] is None for p in pts + anchor):
                        continue
                    entry[key] = bd_all([(p["kbps_total"], p[key]) for p in anchor],
                                        [(p["kbps_total"], p[key]) for p in pts])
                bd[name] = entry
        result = {
            "reference": str(reference),
            "clip": reference.stem,
            "width": info.width,
            "height": info.height,
            "fps": float(info.fps),
            "fps_exact": f"{info.fps.numerator}/{info.fps.denominator}",
            "frames": n,
            "duration_s": n / float(info.fps),
            "face_box": list(box) if box is not None else None,
            "anchor": ANCHOR,
            "peers": {p: peer_description(PEERS[p]) for p in peers},
            "curves": curves,
            "bd_vs_anchor": bd,
            "fc_defaults": encode_defaults(),
            "targets": _targets(curves),
        }
        if tmp is not None:  # the streams go with the temporary folder
            for pts in curves.values():
                for p in pts:
                    p["stream"] = None
    finally:
        if tmp is not None:
            tmp.cleanup()
    return result


# --- output --------------------------------------------------------------------------------

COLORS = {"fc-freeze": "tab:red", "fc-model": "tab:orange", "x264": "tab:blue", "x265": "tab:green",
          "av1": "tab:purple"}


def plot_rd(result: dict, path: str | os.PathLike) -> None:
    """Two panels: kbit/s (log axis) against face-region PSNR and against full-frame PSNR."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    keys = [("face_psnr_y", "face-region PSNR Y (dB)"), ("psnr_y", "full-frame PSNR Y (dB)")]
    if result["face_box"] is None:
        keys = keys[1:]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.2 * len(keys), 4), squeeze=False)
    for ax, (key, label) in zip(axes[0], keys):
        for name, pts in result["curves"].items():
            pts = sorted(pts, key=lambda p: p["kbps_total"])
            lab = result["peers"].get(name, {}).get("label", name)
            ax.plot([p["kbps_total"] for p in pts], [p[key] for p in pts], "o-", ms=3.5,
                    color=COLORS.get(name), label=lab)
            for p in pts:
                if p.get("default"):
                    ax.plot(p["kbps_total"], p[key], "*", ms=12, color=COLORS.get(name), label=f"{name} default")
        t = next(iter(result.get("targets", {}).values()), None)
        ax.set_xscale("log")
        if t is not None and key == "face_psnr_y" and t["x264_lowest_face_psnr_y"] is not None:
            (left, right), (bottom, top) = ax.get_xlim(), ax.get_ylim()
            left = min(left, 0.8 * t["rate_limit_kbps"])
            ax.fill_between([left, t["rate_limit_kbps"]], t["x264_lowest_face_psnr_y"], top, color="grey",
                            alpha=0.15, lw=0, label="issue-7 target region")
            ax.set_xlim(left, right)
            ax.set_ylim(bottom, top)
        ax.xaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(ticker.NullFormatter())
        ax.set_xlabel("total kbit/s (keyframe included)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{result['clip']}: {result['width']}x{result['height']}, {result['frames']} frames", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _fmt(v, spec=".2f"):
    return "–" if v is None else format(v, spec)


def format_markdown(result: dict, plot: str | None = None, heading: str = "##") -> str:
    """The comparison as Markdown: the points, the BD deltas, the target check, the plot link."""
    r = result
    lines = [
        f"{heading} {r['clip']}",
        "",
        f"{r['width']}x{r['height']}, {r['frames']} frames at {r['fps']:.3f} fps ({r['duration_s']:.2f} s); "
        f"face box {r['face_box']} (x0, y0, x1, y1, end-exclusive).",
        "",
    ]
    if plot:
        lines += [f"![RD curves of {r['clip']}]({plot})", ""]
    lines += [
        "| codec | setting | total kbit/s | steady kbit/s | first frame B | info SEI B | PSNR Y | face PSNR Y | SSIM Y | frames |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, pts in r["curves"].items():
        for p in sorted(pts, key=lambda p: p["kbps_total"]):
            star = " (default)" if p.get("default") else ""
            lines.append(
                f"| {name} | {p['setting']}{star} | {p['kbps_total']:.2f} | {p['kbps_steady_state']:.2f} | "
                f"{p['bytes_first_frame']} | {p['bytes_info_sei'] or '–'} | {p['psnr_y']:.2f} | "
                f"{_fmt(p['face_psnr_y'])} | {p['ssim_y']:.4f} | {p['frames_decoded']} |"
            )
    if r["bd_vs_anchor"]:
        lines += [
            "",
            f"Bjøntegaard deltas against {r['anchor']} (total kbit/s; BD-rate: rate change at equal PSNR, "
            "negative is better; BD-PSNR: PSNR gain at equal rate). cubic = VCEG-M33 fit, pchip = VCEG-AL22 "
            "piecewise cubic.",
            "",
            "| codec | PSNR | BD-rate cubic | BD-rate pchip | BD-PSNR cubic | BD-PSNR pchip | shared PSNR dB | shared kbit/s |",
            "|---|---|---:|---:|---:|---:|---:|---:|",
        ]
        for name, entry in r["bd_vs_anchor"].items():
            for key, what in (("face_psnr_y", "face"), ("psnr_y", "full frame")):
                if key not in entry:
                    continue
                e = entry[key]
                cells = []
                for k in ("bd_rate_cubic", "bd_rate_pchip", "bd_psnr_cubic", "bd_psnr_pchip"):
                    v = e[k]
                    unit = " %" if k.startswith("bd_rate") else " dB"
                    cells.append(f"{v['value']:+.1f}{unit}" if v["overlap"] else "no overlap")
                ip, ir = e["bd_rate_cubic"]["interval"], e["bd_psnr_cubic"]["interval"]
                cells.append(f"{ip[0]:.2f}..{ip[1]:.2f}" if ip else "none")
                cells.append(f"{10 ** ir[0]:.2f}..{10 ** ir[1]:.2f}" if ir else "none")
                lines.append(f"| {name} | {what} | " + " | ".join(cells) + " |")
        notes = sorted({f"{name}, {'face' if key == 'face_psnr_y' else 'full-frame'} PSNR: {e[k]['note']}"
                        for name, entry in r["bd_vs_anchor"].items() for key, e in entry.items()
                        for k in e if not e[k]["overlap"] and k.endswith("cubic")})
        if notes:
            lines += ["", "Not overlapping, so no number (it would be an extrapolation); a narrow shared interval "
                      "makes a number that says little:"]
            lines += [f"- {n}" for n in notes]
    for t in r.get("targets", {}).values():
        verdict = "**met**" if t["met"] else "**not met**"
        lines += [
            "",
            f"Issue-7 target at fc's default ({t['fc_setting']}): total rate ≤ ½ of x264's lowest "
            f"({t['x264_lowest_setting']}: {t['x264_lowest_kbps_total']:.2f} kbit/s without the info SEI, "
            f"{t['x264_lowest_kbps_total_with_info_sei']:.2f} with it) = {t['rate_limit_kbps']:.2f} kbit/s, "
            f"and face PSNR ≥ x264's {_fmt(t['x264_lowest_face_psnr_y'])} dB there. "
            f"fc: {t['fc_kbps_total']:.2f} kbit/s ({'ok' if t['rate_ok'] else 'too high'}), face PSNR "
            f"{_fmt(t['fc_face_psnr_y'])} dB ({'ok' if t['face_psnr_ok'] else 'too low'}): {verdict}.",
        ]
    return "\n".join(lines) + "\n"


# --- command line --------------------------------------------------------------------------

def add_compare_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--compare`` and its options to fc-report's parser."""
    g = parser.add_argument_group("peer comparison (needs ffmpeg with libx264, libx265, libaom-av1)")
    g.add_argument("--compare", type=parse_peers, metavar="PEERS",
                   help=f"encode REF with fc over a quality sweep and with these peers ({','.join(PEERS)} or all) "
                        "over a CRF sweep at their lowest rates; report RD points, BD-rate/BD-PSNR against x264 "
                        "and the issue-7 targets (the STREAM argument is then optional)")
    g.add_argument("--landmarks", metavar="FILE.npz",
                   help="landmarks for the face box (default: REF.landmarks.npz beside REF, if any; --box wins)")
    g.add_argument("--frames", type=int, metavar="N", help="compare on the first N frames only")
    g.add_argument("--compare-dir", metavar="DIR",
                   help="keep the encoded streams here (default: a temporary folder, removed)")
    g.add_argument("--markdown", metavar="FILE.md", help="also write the comparison as Markdown")


def run_compare(args: argparse.Namespace) -> dict:
    """Run the comparison fc-report's arguments ask for; writes --plot and --markdown if given.

    Progress goes to stderr unless ``args.quiet``; ``args.fc_sweep``, if set, replaces
    :data:`FC_SWEEP`. Returns the JSON-ready result.
    """
    quiet = getattr(args, "quiet", False)
    if getattr(args, "stream", None):
        warnings.warn(f"{args.stream}: ignored with --compare (fc is encoded over its quality sweep)", CodecWarning)
    result = compare(
        args.reference,
        args.compare,
        box=getattr(args, "box", None),
        landmarks=getattr(args, "landmarks", None),
        frames=getattr(args, "frames", None),
        fc_sweep=getattr(args, "fc_sweep", None),
        workdir=getattr(args, "compare_dir", None),
        progress=None if quiet else (lambda msg: print(f"fc-report: {msg}", file=sys.stderr, flush=True)),
    )
    plot = getattr(args, "plot", None)
    if plot:
        plot_rd(result, plot)
    md = getattr(args, "markdown", None)
    if md:
        rel = os.path.relpath(plot, os.path.dirname(os.path.abspath(md))) if plot else None
        with atomic_output(md) as stream:
            stream.write(format_markdown(result, rel, heading="#").encode())
    return result


def print_compare(result: dict, as_json: bool) -> None:
    """Print the result as JSON or as Markdown on stdout."""
    print(json.dumps(result, indent=1) if as_json else format_markdown(result), end="" if not as_json else "\n")
