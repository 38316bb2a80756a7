"""Helpers of the CLI reliability tests: inputs to run the commands on, and their outcomes."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

from codec.cli import encode_main

BIN = Path(sys.executable).parent
#: The clip shipped with the package: a face, so that model mode (with --trace, --overlay) runs.
SAMPLE = Path(__file__).resolve().parents[1] / "codec" / "data" / "foreman_qcif_50f.y4m"


def face_clip(path: Path, frames: int) -> Path:
    """The first ``frames`` frames of the sample clip, written to ``path``."""
    data = SAMPLE.read_bytes()
    header = data.index(b"\n") + 1
    frame = len(b"FRAME\n") + 176 * 144 * 3 // 2
    path.write_bytes(data[:header + frames * frame])
    return path


def device_copy(folder: Path, name: str) -> str:
    """A character device with the numbers of ``/dev/NAME``, made in ``folder`` where this runs as
    root, so that a regression replacing devices replaces only the copy; elsewhere ``/dev/NAME``
    itself (whose folder the user cannot write, so that it cannot be replaced)."""
    real = f"/dev/{name}"
    try:
        os.mknod(folder / name, 0o666 | stat.S_IFCHR, os.stat(real).st_rdev)
    except PermissionError:
        return real
    return str(folder / name)


def freeze_stream(clip: Path, out: Path) -> Path:
    """A FREEZE stream of ``clip`` (fast: no tracking)."""
    assert encode_main([str(clip), str(out), "--mode", "freeze", "--quiet"]) == 0
    return out


def leftovers(folder: Path, *keep: Path) -> list[str]:
    """What lies in ``folder`` besides ``keep``: temporary files, partial outputs."""
    kept = {p.name for p in keep}
    return sorted(p.name for p in folder.iterdir() if p.name not in kept)


def check_one_line(err: str, *parts: str) -> None:
    """``err`` is one line holding every one of ``parts``, with no traceback."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for part in parts:
        assert part in lines[0], lines[0]
