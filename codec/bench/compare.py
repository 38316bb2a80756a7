"""Rate-distortion comparison of fc against waveform codecs at every frame rate and size a user
could choose: the API behind ``fc-report --compare x264,x265,av1,svtav1``.

fc is swept over :data:`codec.bench.fc_sweep.FC_SWEEP` (a curve per mode, each with its point at
encode()'s defaults). Each peer (:mod:`codec.bench.peers`) is swept over CRF x frame-rate divisor
x size divisor (:mod:`codec.bench.peer_configs`), its CRF chains pruned to what can reach fc's
rates (:mod:`codec.bench.sweep`); every point is encoded, brought back to the source's rate and
size, and measured as :mod:`codec.bench.rd_points` says. The face box is the bounding box of the
mesh points over all compared frames of ``REF.landmarks.npz`` beside the clip
(:mod:`codec.bench.face_box`), unless a box is given.

Per peer three curves (:mod:`codec.bench.envelope`, on face PSNR): ``all``, the envelope over every
configuration; ``conversational``, the envelope over the configurations of a video call; and
``full_rate``, the source's frame rate and size. BD-rate and BD-PSNR (:mod:`codec.bench.bdrate`)
of each fc curve against each of them are computed on face and full-frame PSNR, MS-SSIM (in dB:
-10 log10(1 - MS-SSIM)) and VMAF, along the curve's points; where the curves share no interval
the result says so instead of giving a number.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Iterable, Sequence

from codec.bench.bdrate import bd_all
from codec.bench.elementary import access_unit_sizes
from codec.bench.envelope import ENVELOPE_KEY, best_within, envelope, nearest_rate, spread
from codec.bench.face_box import face_box_from_landmarks, landmarks_beside
from codec.bench.fc_sweep import FC_SWEEP, encode_defaults, fc_label, for_clip, with_defaults
from codec.bench.peer_configs import CALL_MAX_SCALE_DIVISOR, CALL_MIN_FPS, FPS_DIVISORS, SCALE_DIVISORS, Config
from codec.bench.peers import PEERS, CompareError, ffmpeg_path, peer_description
from codec.bench.rd_points import cut_clip, fc_point
from codec.bench.sweep import SATURATION_DB, Pool, peer_chain, perceptual_of_point, rate_cap
from codec.files.y4m import Y4MReader
from codec.metrics import similarity_db

__all__ = ["BD_KEYS", "CURVE_KINDS", "compare", "default_point", "quality_value", "fc_bytes_by_frame",
           "peer_bytes_by_frame", "rate_over_time"]

#: The peers' curves: envelope over every configuration, over the conversational ones, and the
#: source's own rate and size.
CURVE_KINDS = ("all", "conversational", "full_rate")
#: The qualities BD deltas are taken on: (key in the result, key of the point, to dB or not).
BD_KEYS = (("face_psnr_y", "face_psnr_y", False), ("psnr_y", "psnr_y", False),
           ("face_msssim_db", "face_msssim_y", True), ("msssim_db", "msssim_y", True),
           ("face_vmaf", "face_vmaf", False), ("vmaf", "vmaf", False))
#: Where the perceptual measures (MS-SSIM, VMAF, chroma in the face box) are taken: on every
#: point; on fc's points and :data:`CURVE_SAMPLE` points of each peer curve (the others are off
#: every curve or between its samples; it saves most of the run's time, as VMAF costs about
#: 20 ms a QCIF frame); or on fc's points only.
PERCEPTUAL_SCOPES = ("all", "curves", "fc")
#: Points of each peer curve measured in the ``curves`` scope: spread evenly along it, plus its
#: points nearest fc's default rate and best within it; five give BD deltas a cubic fit with a
#: point to spare.
CURVE_SAMPLE = 5


def quality_value(point: dict, key: str, to_db: bool) -> float | None:
    """A point's ``key``, in dB (:func:`codec.metrics.similarity_db`) where ``to_db``."""
    value = point.get(key)
    return similarity_db(value) if value is not None and to_db else value


def _bd(anchor: Sequence[dict], test: Sequence[dict]) -> dict:
    out = {}
    for name, key, to_db in BD_KEYS:
        a = [(p["kbps_total"], q) for p in anchor if (q := quality_value(p, key, to_db)) is not None]
        t = [(p["kbps_total"], q) for p in test if (q := quality_value(p, key, to_db)) is not None]
        if a and t:
            out[name] = bd_all(a, t)
    return out


def default_point(fc: dict[str, list[dict]]) -> dict | None:
    """fc's point at encode()'s defaults in its default mode (in another mode when the sweep has
    none of the default mode's points)."""
    first = f"fc-{encode_defaults().get('mode')}"
    curves = [fc[first]] if first in fc else []
    return next((p for pts in curves + list(fc.values()) for p in pts if p.get("default")), None)


def _summary_points(curve: list[dict], target: float, key: str) -> list[dict]:
    """A curve's point nearest ``target`` kbit/s and its best point within it: what the summary shows."""
    return [p for p in (nearest_rate(curve, target), best_within(curve, target, key)) if p is not None]


def _curves(points: list[dict], key: str) -> dict[str, list[dict]]:
    return {
        "all": envelope(points, key),
        "conversational": envelope((p for p in points if p["conversational"]), key),
        "full_rate": sorted((p for p in points if p["full"]), key=lambda p: p["kbps_total"]),
    }


def _configs(peer_names: Sequence[str], width: int, height: int, fps, fps_divisors, scale_divisors):
    configs, skipped = [], []
    for name in peer_names:
        for d in fps_divisors:
            for s in scale_divisors:
                config = Config(d, s, width, height, fps)
                if min(config.coded_size) < PEERS[name].min_side:
                    skipped.append(f"{name} {config.label()}: under its {PEERS[name].min_side}-pixel minimum")
                else:
                    configs.append((name, config))
    return configs, skipped


def rate_over_time(label: str, bytes_by_frame: Sequence[int], fps: float) -> dict:
    """Cumulative kbit/s after each source frame: the bytes sent by then over the time elapsed."""
    kbps, sent = [], 0
    for i, b in enumerate(bytes_by_frame):
        sent += b
        kbps.append(sent * 8 / ((i + 1) / fps) / 1000)
    return {"label": label, "kbps": kbps}


def fc_bytes_by_frame(point: dict) -> list[int]:
    """fc's bytes sent at each frame: header and keyframe with the first frame packet, the rest
    of the stream (its END packet) with the last."""
    sizes = [point["bytes_first_frame"] + point["frame_packet_bytes"][0], *point["frame_packet_bytes"][1:]]
    sizes[-1] += point["bytes_total"] - sum(sizes)
    return sizes


def peer_bytes_by_frame(unit_bytes: Sequence[int], fps_divisor: int, frames: int) -> list[int]:
    """A peer's bytes sent at each source frame: one access unit at each kept frame 0, d, 2d, ..."""
    sizes = [0] * frames
    for k, b in enumerate(unit_bytes):
        if k * fps_divisor < frames:
            sizes[k * fps_divisor] += b
    return sizes


def compare(
    reference: str | os.PathLike,
    peers: Iterable[str] = tuple(PEERS),
    *,
    box: tuple[int, int, int, int] | None = None,
    landmarks: str | os.PathLike | None = None,
    frames: int | None = None,
    fc_sweep: Sequence[dict] | None = None,
    crfs: dict[str, Sequence[int]] | None = None,
    fps_divisors: Sequence[int] = FPS_DIVISORS,
    scale_divisors: Sequence[int] = SCALE_DIVISORS,
    perceptual: str = "all",
    jobs: int = 1,
    workdir: str | os.PathLike | None = None,
    strip: str | os.PathLike | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """fc's curves and each peer's points, envelopes and BD deltas on ``reference``.

    ``crfs`` fixes a peer's CRFs (no pruning); ``fps_divisors`` and ``scale_divisors`` narrow
    the grid; ``perceptual`` is one of :data:`PERCEPTUAL_SCOPES`; ``jobs`` worker processes encode and
    measure. ``frames`` cuts the clip to its first frames. Streams are written to ``workdir`` (a
    temporary folder, removed afterwards, by default); ``strip`` draws the picture strip there
    (:mod:`codec.bench.strip`). The result is JSON-ready.
    """
    peers = list(peers)
    if perceptual not in PERCEPTUAL_SCOPES:
        raise ValueError(f"perceptual must be one of {PERCEPTUAL_SCOPES}")
    fc_sweep = with_defaults(FC_SWEEP if fc_sweep is None else fc_sweep)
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
        pool = Pool(jobs, lambda msg: say(f"{reference.stem}: {msg}"))
        fc_sweep = [for_clip(kw, info.width, info.height, float(info.fps)) for kw in fc_sweep]
        fc: dict[str, list[dict]] = {}
        for point in pool.map([(f"fc {fc_label(kw)}", fc_point, (clip, kw, workdir, box)) for kw in fc_sweep]):
            fc.setdefault(point["codec"], []).append(point)
        fc_default = default_point(fc)
        cap = rate_cap([p for pts in fc.values() for p in pts], fc_default and fc_default["kbps_total"])
        configs, skipped = _configs(peers, info.width, info.height, info.fps, fps_divisors, scale_divisors)
        chains = pool.map([
            (f"{name} {config.label()}", peer_chain,
             (PEERS[name], clip, config, workdir, n, box, cap, perceptual == "all", (crfs or {}).get(name)))
            for name, config in configs
        ])
        points: dict[str, list[dict]] = {name: [] for name in peers}
        config_of: dict[int, Config] = {}
        for (name, config), chain in zip(configs, chains):
            points[name] += chain
            config_of.update({id(p): config for p in chain})
        key = ENVELOPE_KEY if box is not None else "psnr_y"
        curves = {name: _curves(pts, key) for name, pts in points.items()}
        if perceptual == "curves":
            target = fc_default["kbps_total"] if fc_default else 1.0
            shown = list({id(p): (name, p) for name in peers for kind, pts in curves[name].items()
                          for p in spread(pts, CURVE_SAMPLE, _summary_points(pts, target, key))}.values())
            measured = pool.map([(f"perceptual {name} {p['setting']}", perceptual_of_point,
                                  (PEERS[name], Path(p["stream"]), config_of[id(p)], clip, n, box))
                                 for name, p in shown])
            for (_, p), values in zip(shown, measured):
                p.update(values)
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
            "envelope_key": key,
            "peers": {p: peer_description(PEERS[p]) for p in peers},
            "grid": {
                "fps_divisors": list(fps_divisors), "scale_divisors": list(scale_divisors),
                "conversational": f">= {CALL_MIN_FPS:g} fps and at least 1/{CALL_MAX_SCALE_DIVISOR} of the width "
                                  "and height",
                "skipped": skipped, "rate_cap_kbps": cap, "saturation_db": SATURATION_DB,
                "perceptual_measured": {"all": "every point", "fc": "fc's points only",
                                        "curves": f"fc's points and {CURVE_SAMPLE} points spread along each peer "
                                                  "curve, with its point nearest fc's rate"}[perceptual],
            },
            "fc": fc,
            "points": points,
            "curves": curves,
            "bd": {c: {name: {kind: _bd(curves[name][kind], pts) for kind in CURVE_KINDS} for name in peers}
                   for c, pts in fc.items()},
            "fc_defaults": encode_defaults(),
        }
        low_delay = [name for name in peers if PEERS[name].low_delay]
        if low_delay:  # the headline: what a call codec gives, every low-delay peer's best point
            calls = envelope((p for name in low_delay for p in points[name] if p["conversational"]), key)
            result["low_delay"] = {"peers": low_delay, "envelope": calls,
                                   "bd": {c: _bd(calls, pts) for c, pts in fc.items()}}
        if fc_default is not None:
            picks = {f"{name} {kind}": nearest_rate(curves[name][kind], fc_default["kbps_total"])
                     for name in peers for kind in ("all", "conversational")}
            result["nearest_fc_rate"] = {k: (p["setting"] if p else None) for k, p in picks.items()}
            fps = float(info.fps)
            result["rate_over_time"] = [rate_over_time(f"fc {fc_default['setting']}", fc_bytes_by_frame(fc_default),
                                                       fps)]
            for k, p in picks.items():
                if p is not None:
                    units = access_unit_sizes(Path(p["stream"]).read_bytes(), PEERS[p["codec"]].fmt)
                    sizes = peer_bytes_by_frame(units, config_of[id(p)].fps_divisor, n)
                    result["rate_over_time"].append(rate_over_time(f"{k}: {p['setting']}", sizes, fps))
            if strip is not None:
                from codec.bench.strip import draw_strip

                nearest = {name: (p, config_of[id(p)]) for name in peers if (p := picks[f"{name} all"]) is not None}
                result["strip"] = draw_strip(clip, fc_default, nearest, n, strip)
        if tmp is not None:  # the streams go with the temporary folder
            for pts in [*fc.values(), *points.values()]:
                for p in pts:
                    p["stream"] = None
    finally:
        if tmp is not None:
            tmp.cleanup()
    return result
