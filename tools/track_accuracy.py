"""Tracking accuracy of codec.analysis.face_tracker against the shared reference landmarks.

For each clip (and, with ``--variants``, its variants from :mod:`codec.bench.variants`): coverage
(the share of the reference's face frames on which a face was tracked), the five feature points'
NME per tracked face frame (mean point error / reference inter-ocular distance), its mean and
worst frame, and the first tracked frame's (the initialisation); the mouth corners' mean error
alone (``corners``, iod); the
tracked eye and lip contours' mean distance (pixels) to the reference points of the same
MediaPipe indices (the model vertices' ``mediapipe_index``); frames flagged lost and restarts;
and the tracker's speed: frames per second of wall clock (start + track of every frame,
restarts included) and per CPU-second of this process (``cpu fps``, which other load on a
shared machine does not disturb).  OpenCV is limited to one thread, as one encoder would be
on a 2-core machine shared with another job.

Like the encoder, the tool calls ``restart`` on a frame flagged lost (``--no-restart``: not).
The reference landmarks are read here only, to measure; the tracker never sees them.

    .venv/bin/python tools/track_accuracy.py [--json] [--clips NAME ...] [--variants NAME ...]
                                             [--frames N] [--data DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.analysis.face_tracker import FaceTracker  # noqa: E402
from codec.bench.variants import load_variant, variant_names, variant_points  # noqa: E402
from codec.errors import AnalysisError  # noqa: E402
from codec.face.fit import TRACKED_GROUPS  # noqa: E402
from codec.face.model import default_model  # noqa: E402

CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")
DATA = REPO.parent / "shared" / "data"


def nme(points5: np.ndarray, ref5: np.ndarray, which=slice(None)) -> float:
    """Mean error of the five points (or of ``which`` of them) over the reference iod."""
    iod = float(np.linalg.norm(ref5[0] - ref5[1]))
    return float(np.linalg.norm(points5[which] - ref5[which], axis=1).mean() / iod)


def evaluate(clip: str, data: Path = DATA, frames: int | None = None, restart: bool = True,
             variant: str | None = None) -> dict:
    """Track ``clip`` (under ``variant``, :mod:`codec.bench.variants`) and measure it.

    As the encoder: the first frame with a face found starts the tracker, and a lost frame is
    re-initialised (``restart``).  Coverage is the share of the reference's face frames on which
    the tracker held a face (not lost); NME and contour distances are over those frames.
    """
    model = default_model()
    video, k5 = load_variant(clip, variant, data, frames)
    ref = np.load(data / f"{clip}.landmarks.npz")
    lm = ref["landmarks"].astype(np.float64)[:len(video)]
    if variant is not None:
        lm = variant_points(variant, lm, int(ref["width"]), int(ref["height"]))
    # a mirror swaps the subject's sides, and the mesh indices do not say which: no contour check
    contours_comparable = "mirror" not in (variant or "").split("+")
    tracker = FaceTracker(model)
    errs, corner_errs, lost, cdist = [], [], [], {g: [] for g in TRACKED_GROUPS}
    restarts, started, covered, extra = 0, False, 0, 0
    cpu = elapsed = 0.0
    for i, frame in enumerate(video):
        t0, c0 = time.perf_counter(), time.process_time()
        a, flagged = None, False
        if not started:
            try:
                tracker.start(frame)
                started = True
            except AnalysisError:
                pass
        if started:
            a = tracker.track(frame)
            flagged = a.lost
            if a.lost and restart:          # what the encoder does: re-initialise, new keyframe
                try:
                    tracker.restart(frame)
                    a = tracker.track(frame)
                    restarts += 1
                except AnalysisError:
                    pass
        elapsed += time.perf_counter() - t0
        cpu += time.process_time() - c0
        lost.append(bool(flagged))
        has_face = bool(np.isfinite(k5[i]).all())
        tracked = a is not None and not a.lost
        extra += tracked and not has_face
        if not (has_face and tracked):
            continue
        covered += 1
        errs.append(nme(a.points5, k5[i]))
        iod = float(np.linalg.norm(k5[i, 0] - k5[i, 1]))
        corner_errs.append(nme(a.points5, k5[i], slice(3, 5)))
        for g in TRACKED_GROUPS if contours_comparable else ():
            mp = model.mediapipe_index[model.groups[g]]
            d = np.linalg.norm(a.contours[g] - lm[i, mp], axis=1).mean()
            cdist[g].append((d, d / iod))
    n = len(video)
    face_frames = int(np.isfinite(k5[:, 0, 0]).sum())
    errs = np.array(errs) if errs else np.array([np.nan])
    return {
        "clip": clip if variant is None else f"{clip}:{variant}", "frames": n,
        "face_frames": face_frames, "coverage": covered / max(face_frames, 1), "tracked_without_face": int(extra),
        "nme_mean": float(np.mean(errs)), "nme_max": float(np.max(errs)), "worst_frame": int(np.argmax(errs)),
        "corner_nme": float(np.mean(corner_errs or [np.nan])),
        "nme_frame0": float(errs[0]), "frames_over_0.20": int((errs > 0.20).sum()),
        "lost_frames": int(sum(lost)), "restarts": restarts,
        "contour_px": {g: float(np.mean([v[0] for v in cdist[g]] or [np.nan])) for g in TRACKED_GROUPS},
        "contour_nme": {g: float(np.mean([v[1] for v in cdist[g]] or [np.nan])) for g in TRACKED_GROUPS},
        "fps": n / elapsed, "cpu_fps": n / max(cpu, 1e-9), "nme_per_frame": [round(float(e), 4) for e in errs],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--clips", nargs="+", default=list(CLIPS))
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--frames", type=int, default=None, help="only the first N frames")
    ap.add_argument("--variants", nargs="*", default=[], metavar="NAME",
                    help="also measure these variants of each clip (codec.bench.variants: "
                    + ", ".join(variant_names()) + "; chained with +, e.g. smile+mirror)")
    ap.add_argument("--no-restart", action="store_true",
                    help="do not re-initialise after a lost frame (the encoder does)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    results = [evaluate(c, args.data, args.frames, not args.no_restart, v)
               for c in args.clips for v in [None, *args.variants]]
    if args.json:
        print(json.dumps(results, indent=1))
        return 0
    cols = [("clip", 24), ("frames", 6), ("cover", 5), ("NME mean", 8), ("NME max", 8), ("@frame", 6), ("NME f0", 6),
            ("corners", 7),
            (">0.20", 5), ("lost", 4), ("rst", 3), ("eyeR px", 7), ("eyeL px", 7), ("lipO px", 7),
            ("lipI px", 7), ("fps", 6), ("cpu fps", 7)]
    print(" ".join(f"{name:>{w}s}" if i else f"{name:{w}s}" for i, (name, w) in enumerate(cols)))
    for r in results:
        c = r["contour_px"]
        row = [r["clip"], r["frames"], f"{r['coverage']:.2f}", f"{r['nme_mean']:.4f}", f"{r['nme_max']:.4f}",
               r["worst_frame"], f"{r['nme_frame0']:.3f}", f"{r['corner_nme']:.3f}", r["frames_over_0.20"],
               r["lost_frames"], r["restarts"],
               f"{c['right_eye']:.2f}", f"{c['left_eye']:.2f}", f"{c['outer_lips']:.2f}", f"{c['inner_lips']:.2f}",
               f"{r['fps']:.1f}", f"{r['cpu_fps']:.1f}"]
        print(" ".join(f"{str(v):>{w}s}" if i else f"{str(v):{w}s}" for i, (v, (_, w)) in enumerate(zip(row, cols))))
    ok = all(r["nme_mean"] <= 0.06 and r["nme_max"] <= 0.20 for r in results)
    print(f"targets (mean NME <= 0.06, no frame above 0.20, every clip): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
