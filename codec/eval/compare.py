"""Rate-distortion comparison of fc against waveform codecs run through ffmpeg: the API behind
``fc-report --compare x264,x265,av1``.

fc is swept over :data:`codec.eval.fc_sweep.FC_SWEEP` (a curve per mode, each with its point at
encode()'s defaults), each peer over its CRF sweep (:mod:`codec.eval.peers`); every point is
encoded, decoded and measured as :mod:`codec.eval.rd_points` says. The face box is the bounding
box of the mesh points over all compared frames of ``REF.landmarks.npz`` beside the clip
(:mod:`codec.eval.face_box`), unless a box is given.

BD-rate and BD-PSNR (:mod:`codec.eval.bdrate`) of every curve against x264 are computed both on
face-region PSNR and on full-frame PSNR; where the curves share no interval the result says so
instead of giving a number.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Iterable, Sequence

from codec.eval.bdrate import bd_all
from codec.eval.face_box import face_box_from_landmarks, landmarks_beside
from codec.eval.fc_sweep import FC_SWEEP, encode_defaults, fc_label, with_defaults
from codec.eval.peers import ANCHOR, PEERS, CompareError, ffmpeg_path, peer_description
from codec.eval.rd_points import cut_clip, fc_point, peer_point
from codec.files.y4m import Y4MReader

__all__ = ["bd_against_anchor", "compare"]


def bd_against_anchor(curves: dict[str, list[dict]]) -> dict[str, dict]:
    """BD deltas of every curve against :data:`ANCHOR`'s, on face and on full-frame PSNR Y."""
    bd: dict[str, dict] = {}
    if ANCHOR not in curves:
        return bd
    anchor = curves[ANCHOR]
    for name, pts in curves.items():
        if name == ANCHOR:
            continue
        entry = {}
        for key in ("face_psnr_y", "psnr_y"):
            if any(p[key] is None for p in pts + anchor):
                continue
            entry[key] = bd_all([(p["kbps_total"], p[key]) for p in anchor], [(p["kbps_total"], p[key]) for p in pts])
        bd[name] = entry
    return bd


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
    sweep) on ``reference``, with BD deltas against x264.

    ``frames`` cuts the clip to its first frames. Streams are written to ``workdir`` (a
    temporary folder, removed afterwards, by default). The result is JSON-ready.
    """
    peers = list(peers)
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
            "bd_vs_anchor": bd_against_anchor(curves),
            "fc_defaults": encode_defaults(),
        }
        if tmp is not None:  # the streams go with the temporary folder
            for pts in curves.values():
                for p in pts:
                    p["stream"] = None
    finally:
        if tmp is not None:
            tmp.cleanup()
    return result
