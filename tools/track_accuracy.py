"""Tracking accuracy of codec.analysis.face_tracker against the shared reference landmarks.

For each clip: the five feature points' NME per frame (mean point error / reference
inter-ocular distance), its mean and worst frame, and frame 0's (the initialisation); the
tracked eye and lip contours' mean distance (pixels) to the reference points of the same
MediaPipe indices (the model vertices' ``mediapipe_index``); frames flagged lost and restarts;
and the tracker's speed: frames per second of wall clock (start + track of every frame,
restarts included) and per CPU-second of this process (``cpu fps``, which other load on a
shared machine does not disturb).  OpenCV is limited to one thread, as one encoder would be
on a 2-core machine shared with another job.

Like the encoder, the tool calls ``restart`` on a frame flagged lost (``--no-restart``: not).
The reference landmarks are read here only, to measure; the tracker never sees them.

    .venv/bin/python tools/track_accuracy.py [--json] [--clips NAME ...] [--frames N] [--data DIR]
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
from codec.errors import AnalysisError  # noqa: E402
from codec.face.fit import TRACKED_GROUPS  # noqa: E402
from codec.face.model import default_model  # noqa: E402
from codec.files.y4m import Y4MReader  # noqa: E402

CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")
DATA = REPO.parent / "shared" / "data"


def nme(points5: np.ndarray, ref5: np.ndarray) -> float:
    iod = float(np.linalg.norm(ref5[0] - ref5[1]))
    return float(np.linalg.norm(points5 - ref5, axis=1).mean() / iod)


def evaluate(clip: str, data: Path = DATA, frames: int | None = None, restart: bool = True) -> dict:
    model = default_model()
    ref = np.load(data / f"{clip}.landmarks.npz")
    k5, lm = ref["keypoints5"].astype(np.float64), ref["landmarks"].astype(np.float64)
    tracker = FaceTracker(model)
    errs, lost, cdist = [], [], {g: [] for g in TRACKED_GROUPS}
    restarts = 0
    cpu = 0.0
    elapsed = 0.0
    with Y4MReader(data / f"{clip}.y4m") as reader:
        for i, frame in enumerate(reader):
            if frames is not None and i >= frames:
                break
            t0, c0 = time.perf_counter(), time.process_time()
            if i == 0:
                tracker.start(frame)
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
            errs.append(nme(a.points5, k5[i]))
            lost.append(bool(flagged))
            iod = float(np.linalg.norm(k5[i, 0] - k5[i, 1]))
            for g in TRACKED_GROUPS:
                mp = model.mediapipe_index[model.groups[g]]
                d = np.linalg.norm(a.contours[g] - lm[i, mp], axis=1).mean()
                cdist[g].append((d, d / iod))
    errs = np.array(errs)
    n = len(errs)
    return {
        "clip": clip, "frames": n,
        "nme_mean": float(errs.mean()), "nme_max": float(errs.max()), "worst_frame": int(errs.argmax()),
        "nme_frame0": float(errs[0]), "frames_over_0.20": int((errs > 0.20).sum()),
        "lost_frames": int(sum(lost)), "restarts": restarts,
        "contour_px": {g: float(np.mean([v[0] for v in cdist[g]])) for g in TRACKED_GROUPS},
        "contour_nme": {g: float(np.mean([v[1] for v in cdist[g]])) for g in TRACKED_GROUPS},
        "fps": n / elapsed, "cpu_fps": n / max(cpu, 1e-9), "nme_per_frame": [round(float(e), 4) for e in errs],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--clips", nargs="+", default=list(CLIPS))
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--frames", type=int, default=None, help="only the first N frames")
    ap.add_argument("--no-restart", action="store_true",
                    help="do not re-initialise after a lost frame (the encoder does)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    results = [evaluate(c, args.data, args.frames, not args.no_restart) for c in args.clips]
    if args.json:
        print(json.dumps(results, indent=1))
        return 0
    cols = [("clip", 18), ("frames", 6), ("NME mean", 8), ("NME max", 8), ("@frame", 6), ("NME f0", 6),
            (">0.20", 5), ("lost", 4), ("rst", 3), ("eyeR px", 7), ("eyeL px", 7), ("lipO px", 7),
            ("lipI px", 7), ("fps", 6), ("cpu fps", 7)]
    print(" ".join(f"{name:>{w}s}" if i else f"{name:{w}s}" for i, (name, w) in enumerate(cols)))
    for r in results:
        c = r["contour_px"]
        row = [r["clip"], r["frames"], f"{r['nme_mean']:.4f}", f"{r['nme_max']:.4f}", r["worst_frame"],
               f"{r['nme_frame0']:.3f}", r["frames_over_0.20"], r["lost_frames"], r["restarts"],
               f"{c['right_eye']:.2f}", f"{c['left_eye']:.2f}", f"{c['outer_lips']:.2f}", f"{c['inner_lips']:.2f}",
               f"{r['fps']:.1f}", f"{r['cpu_fps']:.1f}"]
        print(" ".join(f"{str(v):>{w}s}" if i else f"{str(v):{w}s}" for i, (v, (_, w)) in enumerate(zip(row, cols))))
    ok = all(r["nme_mean"] <= 0.06 and r["nme_max"] <= 0.20 for r in results)
    print(f"targets (mean NME <= 0.06, no frame above 0.20, every clip): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
