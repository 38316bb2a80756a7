"""Measure the face-box proportions that codec.analysis.face_init rests on.

On frames 0, 10, 20, ... of the shared clips (../shared/data), with their reference landmarks:

* how many frames the face cascades find a face in, with the frame upsampled to several widths
  (``DETECTION_WIDTH``);
* where the reference eye centres lie in the detected face box, as fractions of its width and
  height (``BOX_EYE_X``, ``BOX_EYE_Y``), and the reference inter-ocular distance as a fraction of
  the box width (``EYE_SIZE``, ``EYE_ACCEPT``, ``EYE_DISTANCE_RANGE``): medians over the frames.

Usage::

    python tools/face_init_stats.py [--every 10] [--widths 0 352 704]

A width of 0 means no upsampling.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from codec.analysis.face_init import DETECTION_WIDTH, detect_face
from codec.files.y4m import Y4MReader

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")


def sampled_frames(clip: str, every: int) -> list[tuple[int, np.ndarray]]:
    """(index, luma plane) of every ``every``-th frame of a shared clip."""
    with Y4MReader(DATA / f"{clip}.y4m") as reader:
        return [(i, f.y) for i, f in enumerate(reader) if i % every == 0]


def box_proportions(planes, eyes: np.ndarray) -> np.ndarray:
    """Rows (right x, right y, left x, left y, iod / w) of the reference eyes in each found box."""
    rows = []
    for i, y in planes:
        box = detect_face(y)
        if box is None:
            continue
        x0, y0, w, h = box
        rel = (eyes[i] - (x0, y0)) / (w, h)
        rows.append([*rel.ravel(), np.linalg.norm(eyes[i, 1] - eyes[i, 0]) / w])
    return np.array(rows).reshape(-1, 5)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--every", type=int, default=10, help="frame step (default 10)")
    parser.add_argument("--widths", type=int, nargs="+", default=[0, 352, DETECTION_WIDTH],
                        help="detection widths to compare (0: no upsampling)")
    args = parser.parse_args(argv)
    print("faces found (of the frames), per detection width")
    print(f"{'clip':20s}" + "".join(f"{w:>8d}" for w in args.widths))
    every = []
    for clip in CLIPS:
        planes = sampled_frames(clip, args.every)
        found = [sum(detect_face(y, w or 1) is not None for _, y in planes) for w in args.widths]
        print(f"{clip:20s}" + "".join(f"{n:>5d}/{len(planes):<2d}" for n in found))
        eyes = np.load(DATA / f"{clip}.landmarks.npz")["keypoints5"][:, :2].astype(np.float64)
        every.append(box_proportions(planes, eyes))
    table = np.vstack(every)
    print(f"\nreference eyes in the face box, median of {len(table)} frames (fractions of w, h)")
    for name, value in zip(("right eye x", "right eye y", "left eye x", "left eye y", "iod / w"),
                           np.median(table, axis=0)):
        print(f"  {name:12s} {value:.3f}")
    print(f"  iod / w range {table[:, 4].min():.3f}-{table[:, 4].max():.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
