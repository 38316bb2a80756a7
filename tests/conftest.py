"""Shared fixtures: the real clips in ../shared/data and small synthetic Y4M files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
CLIPS = {
    "foreman_qcif_100f": (176, 144, 100),
    "suzie_qcif_120f": (176, 144, 120),
    "akiyo_cif_60f": (352, 288, 60),
}


def shared_file(name: str) -> Path:
    """``../shared/data/<name>``, or skip the test where it is missing (a user's clone has no ../shared).

    Every test that reads the shared clips or their landmarks comes through here."""
    path = SHARED_DATA / name
    if not path.exists():
        where = "a clone without ../shared" if not SHARED_DATA.is_dir() else "missing from ../shared/data"
        pytest.skip(f"{name} not available: {where}")
    return path


def clip_path(name: str) -> Path:
    """A shared clip's Y4M file, or skip the test without it."""
    return shared_file(f"{name}.y4m")


def landmarks(name: str):
    """The reference landmarks of a shared clip (numpy npz), or skip the test without them."""
    return np.load(shared_file(f"{name}.landmarks.npz"))


def shared_variant(clip: str, variant: str | None, count: int | None = None):
    """:func:`codec.bench.variants.load_variant` on a shared clip, or skip the test without it."""
    from codec.bench.variants import load_variant

    clip_path(clip)
    shared_file(f"{clip}.landmarks.npz")
    return load_variant(clip, variant, SHARED_DATA, count)


def run_tracker(frames, tracker=None) -> tuple:
    """Track ``frames`` as the encoder and tools/track_accuracy.py do: started on the first frame
    whose fit is taken (a frame with no face, or a doubtful fit, is skipped), restarted on a lost
    frame.  Returns the first keyframe fit, the list of (frame index, FrameAnalysis) of the
    frames tracked (a lost frame whose restart failed is left out) and the number of restarts."""
    from codec.analysis.face_tracker import FaceTracker
    from codec.errors import AnalysisError

    tracker = tracker or FaceTracker()
    fit, tracked, restarts = None, [], 0
    for i, frame in enumerate(frames):
        if fit is None:
            try:
                fit = tracker.start(frame)
            except AnalysisError:
                continue
        a = tracker.track(frame)
        if a.lost:
            try:
                tracker.restart(frame)
            except AnalysisError:
                continue
            restarts += 1
            a = tracker.track(frame)
        tracked.append((i, a))
    return fit, tracked, restarts


def sample_clip(path: Path, frames: int) -> Path:
    """The first ``frames`` frames of the bundled sample clip, written to ``path``."""
    from codec.demo import sample_clip as bundled
    from codec.files.y4m import Y4MReader, Y4MWriter

    with Y4MReader(bundled()) as reader, open(path, "wb") as f:
        writer = Y4MWriter(f, reader.info)
        for _, frame in zip(range(frames), reader):
            writer.write(frame)
    return path


def y4m_bytes(width: int, height: int, frames: int, header_extra: str = "C420jpeg", seed: int = 0,
              plane_sizes: list[int] | None = None) -> bytes:
    """A Y4M stream of random frames, written by hand (independent of codec.files.y4m)."""
    rng = np.random.default_rng(seed)
    sizes = plane_sizes or [width * height, (width // 2) * (height // 2), (width // 2) * (height // 2)]
    out = f"YUV4MPEG2 W{width} H{height} F25:1 Ip A1:1 {header_extra}\n".encode()
    for _ in range(frames):
        out += b"FRAME\n" + rng.integers(0, 256, sum(sizes), dtype=np.uint8).tobytes()
    return out


@pytest.fixture
def small_clip(tmp_path: Path) -> Path:
    """A 32x24, 5-frame 4:2:0 clip of random pixels."""
    path = tmp_path / "small.y4m"
    path.write_bytes(y4m_bytes(32, 24, 5))
    return path
