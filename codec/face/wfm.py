"""Loader for a user-supplied Candide-3 ``.wfm`` wireframe file.

Candide-3 (Ahlberg 2001, the model of the thesis's Fig. 3.5) has no redistribution grant we
could find, so it is not shipped; users who hold ``candide3.wfm`` can load it here.  The format
is plain text: ``#`` comment lines, then sections headed ``VERTEX LIST:`` (a count, then one
``x y z`` line per vertex) and ``FACE LIST:`` (a count, then one ``i j k`` line per triangle);
the headers may themselves start with ``#``.  Later sections (animation and shape units) are
not needed by the codec and are skipped.  Candide's axes are x to the subject's left, y up,
z towards the viewer; they are converted to the model axes of :mod:`codec.face.model`.
Candide vertices have no MediaPipe counterpart (index -1) and the file names no groups.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from codec.errors import ModelError
from codec.face.model import FaceModel

_HEADER = re.compile(r"^#?\s*(VERTEX LIST|FACE LIST|[A-Z][A-Z ]*LIST|DYNAMIC MOVEMENTS)\s*:?",
                     re.IGNORECASE)


def _sections(lines: list[str]) -> dict[str, list[str]]:
    """Split the file into {HEADER: data lines}, dropping comments and blank lines."""
    out: dict[str, list[str]] = {}
    current = None
    for raw in lines:
        line = raw.strip()
        match = _HEADER.match(line)
        if match:
            current = match.group(1).upper()
            out[current] = []
        elif line and not line.startswith("#") and current is not None:
            out[current].append(line)
    return out


def _table(rows: list[str], width: int, dtype, what: str, path) -> np.ndarray:
    """Parse a counted table: first row the count, then ``count`` rows of ``width`` numbers."""
    try:
        count = int(rows[0])
        table = np.array([r.split()[:width] for r in rows[1:count + 1]], dtype=dtype)
    except (IndexError, ValueError) as exc:
        raise ModelError(f"{path}: malformed {what} ({exc})") from exc
    if table.shape != (count, width):
        raise ModelError(f"{path}: {what} declares {count} rows, holds {len(table)}")
    return table


def load_wfm(path: str | Path, model_id: str = "candide3") -> FaceModel:
    """Load the vertices and triangles of a Candide ``.wfm`` file.

    Parameters
    ----------
    path : str or Path
        The ``.wfm`` file.
    model_id : str
        Id the returned model carries in the bitstream header.

    Returns
    -------
    FaceModel
        With ``mediapipe_index`` all -1 and no groups.

    Raises
    ------
    ModelError
        If the file cannot be read or a section is missing or malformed.
    """
    try:
        sections = _sections(Path(path).read_text().splitlines())
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: cannot read ({exc})") from exc
    for name in ("VERTEX LIST", "FACE LIST"):
        if name not in sections:
            raise ModelError(f"{path}: no {name} section")
    vertices = _table(sections["VERTEX LIST"], 3, np.float64, "vertex list", path)
    triangles = _table(sections["FACE LIST"], 3, np.int64, "face list", path)
    vertices = vertices * np.array([1.0, -1.0, -1.0]) + 0.0  # y up, z to viewer -> y down, z away
    return FaceModel(model_id=model_id, vertices=vertices, triangles=triangles,
                     mediapipe_index=np.full(len(vertices), -1))
