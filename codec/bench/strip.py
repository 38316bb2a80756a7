"""Pictures where people would rather look than read: the same few frames of the reference, of
fc and of each peer's envelope point nearest fc's rate, side by side in one PNG.

Rows are frames: the first, the middle, the last and the one where fc's face PSNR is worst
(each once). Columns are reference | fc | one per peer, each under a header naming the codec,
its configuration, kbit/s and mean face PSNR (dB); the frame number stands in the reference's
panel.
Panels are shown at their pixels (nearest-neighbour zoom where a clip is narrower than
:data:`MIN_PANEL_WIDTH`, so that the header fits).
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from codec.bench.peer_configs import Config
from codec.bench.peers import PEERS
from codec.frame import Frame

__all__ = ["HEADER_LINES", "MIN_PANEL_WIDTH", "draw_strip", "strip_frames"]

#: Narrowest panel, in pixels: a QCIF width, where header lines of 30 characters fit.
MIN_PANEL_WIDTH = 176
#: Lines of text in each column's header, and their height and the font scale (OpenCV's Hershey
#: simplex at 0.33 is about 7 px tall and 5.5 px a character).
HEADER_LINES, LINE_PX, FONT_SCALE = 3, 11, 0.33
#: Space between panels, in pixels.
GAP = 4


def strip_frames(frames: int, face_psnr_per_frame: list[float | None]) -> list[int]:
    """First, middle, last and worst-face-PSNR frame numbers, each once, in that order."""
    chosen = [0, frames // 2, frames - 1]
    known = [(v, i) for i, v in enumerate(face_psnr_per_frame[:frames]) if v is not None]
    if known:
        chosen.append(min(known)[1])
    return list(dict.fromkeys(chosen))


def _pick(frames, wanted: list[int]) -> dict[int, Frame]:
    out, want = {}, set(wanted)
    for i, frame in enumerate(frames):
        if i in want:
            out[i] = Frame(frame.y.copy(), frame.u.copy(), frame.v.copy())
            if len(out) == len(want):
                break
    return out


def _bgr(frame: Frame, zoom: int) -> np.ndarray:
    h, w = frame.y.shape
    i420 = np.concatenate([frame.y.ravel(), frame.u.ravel(), frame.v.ravel()]).reshape(h * 3 // 2, w)
    img = cv2.cvtColor(i420, cv2.COLOR_YUV2BGR_I420)
    return cv2.resize(img, (w * zoom, h * zoom), interpolation=cv2.INTER_NEAREST) if zoom > 1 else img


def _text(img: np.ndarray, text: str, x: int, y: int) -> None:
    cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, FONT_SCALE, (255, 255, 255), 1, cv2.LINE_AA)


def _header(point: dict | None, title: str) -> list[str]:
    if point is None:
        return [title, "", ""]
    face = point.get("face_psnr_y")
    return [title, point["setting"],
            f"{point['kbps_total']:.2f} kbit/s" + (f", face {face:.2f} dB" if face is not None else "")]


def draw_strip(clip: Path, fc_default: dict, nearest: dict[str, tuple[dict, Config]], frames: int,
               path: str | os.PathLike) -> dict:
    """Draw the strip to ``path`` (PNG); returns its layout: frames, column titles, sizes."""
    from codec.bench.rd_points import brought_back
    from codec.decoder import Decoder
    from codec.files.y4m import Y4MReader

    wanted = strip_frames(frames, fc_default.get("face_psnr_y_per_frame", []))
    with Y4MReader(clip) as reader:
        columns = [("reference", None, _pick(reader, wanted))]
    columns.append((f"fc ({fc_default['codec']})", fc_default, _pick(Decoder(fc_default["stream"]), wanted)))
    for name, (point, config) in nearest.items():
        peer = PEERS[name]
        with brought_back(peer, Path(point["stream"]), config, frames, f"{name} strip") as (dec, _):
            columns.append((peer.label, point, _pick(dec, wanted)))
    width, height = columns[0][2][wanted[0]].y.shape[::-1]
    zoom = max(1, -(-MIN_PANEL_WIDTH // width))
    pw, ph = width * zoom, height * zoom
    top = HEADER_LINES * LINE_PX + GAP
    size = (len(columns) * pw + (len(columns) - 1) * GAP, top + len(wanted) * ph + (len(wanted) - 1) * GAP)
    canvas = np.zeros((size[1], size[0], 3), np.uint8)
    for c, (title, point, picked) in enumerate(columns):
        x = c * (pw + GAP)
        for k, line in enumerate(_header(point, title)):
            _text(canvas, line, x + 2, (k + 1) * LINE_PX - 3)
        for r, i in enumerate(wanted):
            y = top + r * (ph + GAP)
            if i in picked:
                canvas[y:y + ph, x:x + pw] = _bgr(picked[i], zoom)
            if c == 0:
                cv2.rectangle(canvas, (x, y), (x + 56, y + LINE_PX + 2), (0, 0, 0), -1)
                _text(canvas, f"frame {i}", x + 3, y + LINE_PX - 2)
    if not cv2.imwrite(str(path), canvas, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise OSError(f"{path}: cannot write the strip")
    return {"path": str(path), "frames": wanted, "columns": [title for title, _, _ in columns],
            "panel": [pw, ph], "size": list(size)}
