"""Regenerate the conformance cases in conformance/cases/ (spec/conformance.md).

    python tools/make_conformance.py

Each case is a folder with ``stream.fcb``, its expected parameter trace ``trace.json``, the
reference decoder's output ``expected.y4m.zst`` (zstandard-compressed Y4M) and ``test.json``:
what the case exercises, the MD5 of every decoded frame (Y, U, V planes concatenated), and the
per-frame RMSE and peak-error limits a decoder must meet where its MD5 differs.

The model cases are written from known parameters (no tracking), on frame 0 of suzie from
../shared/data with the face model fitted through that clip's reference landmarks, so they do
not change when the tracker does.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import zstandard

from codec.bitstream.container import build_packet
from codec.bitstream.packets import Keyframe, StreamHeader
from codec.bitstream.param_trace import stream_trace
from codec.bitstream.params import Quantiser
from codec.bitstream.syntax import Mode
from codec.bitstream.writer import FcbWriter
from codec.decoder import Decoder
from codec.encoding.appearance import AppearanceLayer
from codec.encoding.config import quantiser_for_quality
from codec.encoding.model_stream import ModelStreamEncoder
from codec.encoding.pictures import encode_keyframe
from codec.face.fit import KeyframeFit, keyframe_points
from codec.face.geometry import fit_view
from codec.face.model import default_model
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import Frame, StreamInfo
from codec.report.packet_listing import inspect_packets

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"
CASES = REPO / "conformance" / "cases"
MODEL = default_model()

#: Limits for pictures rendered through the face model (floating-point warp), and for pictures
#: that are the keyframe itself (AV1 decoding is exact, spec §4.1).
MODEL_LIMITS = {"rmse": 0.5, "peak": 24}
EXACT_LIMITS = {"rmse": 0.0, "peak": 0}


def suzie_keyframe() -> tuple[Frame, StreamInfo, KeyframeFit]:
    with Y4MReader(SHARED / "suzie_qcif_120f.y4m") as reader:
        frame = reader.read_frame()
        info = reader.info
    pts = np.load(SHARED / "suzie_qcif_120f.landmarks.npz")["landmarks"][0][MODEL.mediapipe_index].astype(np.float64)
    view = fit_view(pts, MODEL.vertices, np.zeros(3))
    rigid = KeyframeFit.rigid(MODEL, view.scale, 0.0, view.origin)
    return frame, info, KeyframeFit(view.scale, 0.02, view.origin, pts - keyframe_points(MODEL, rigid))


def motion(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A talking-head-like trajectory: slow head turns and nods, mouth and eye motion."""
    f = np.arange(n)[:, None]
    pose = np.hstack([
        0.08 * np.sin(2 * np.pi * f / 37),
        0.15 * np.sin(2 * np.pi * f / 53 + 1.0),
        0.05 * np.sin(2 * np.pi * f / 71),
        2.5 * np.sin(2 * np.pi * f / 41),
        1.5 * np.sin(2 * np.pi * f / 29 + 0.5),
    ])
    coeffs = np.zeros((n, 4, 4))
    coeffs[:, 2, 3] = 1.2 * np.maximum(0, np.sin(2 * np.pi * f[:, 0] / 13))  # mouth opens
    coeffs[:, 3, 3] = 1.0 * np.maximum(0, np.sin(2 * np.pi * f[:, 0] / 13))
    coeffs[:, 2, 2] = 0.6 * np.sin(2 * np.pi * f[:, 0] / 31)  # mouth width
    blink = (f[:, 0] % 25 < 3).astype(float)
    coeffs[:, 0, 3] = coeffs[:, 1, 3] = -1.5 * blink
    rng = np.random.default_rng(seed)
    return pose + rng.normal(0, 0.002, pose.shape), coeffs


def model_stream(n: int, *, quantiser: Quantiser | None = None, intra_period: int = 10,
                 rekey_at: int | None = None, poses=None, coeffs=None, frames_per_packet: int = 1,
                 level_interval: int = 1) -> bytes:
    frame, info, fit = suzie_keyframe()
    if poses is None:
        poses, coeffs = motion(n)
    buf = io.BytesIO()
    writer = FcbWriter(buf, frames_per_packet)
    enc = ModelStreamEncoder(writer, info, MODEL, quantiser or quantiser_for_quality(50), intra_period=intra_period,
                             level_interval=level_interval)
    enc.keyframe(0, frame, fit)
    for i in range(n):
        if i == rekey_at:
            shifted = KeyframeFit(fit.scale * 1.01, fit.roll, fit.origin + [1.0, -0.5], fit.offsets)
            enc.keyframe(i, frame, shifted)
        enc.frame(i, poses[i], coeffs[i])
    enc.finish()
    writer.end()
    return buf.getvalue()


def appearance_stream(n: int, target: float, recovery_s: float | None = None, rekey_at: int | None = None) -> bytes:
    """A MODEL stream with an appearance channel (spec §4.4): suzie's first ``n`` frames as base
    pictures, planned for ``target`` bits a second as ``fc-encode --rate`` plans them (half-size
    pictures at low targets), and the known trajectory of :func:`motion` as the parameters;
    ``rekey_at``: a second keyframe there, of that frame, beginning a second sequence."""
    frame, info, fit = suzie_keyframe()
    with Y4MReader(SHARED / "suzie_qcif_120f.y4m") as reader:
        sources = [reader.read_frame() for _ in range(n)]
    poses, coeffs = motion(n)
    fps = float(info.fps)
    appearance = AppearanceLayer(info.width, info.height, fps, target, recovery_s=recovery_s)
    buf = io.BytesIO()
    writer = FcbWriter(buf, 6)
    enc = ModelStreamEncoder(writer, info, MODEL, quantiser_for_quality(50), intra_period=10, pictures=appearance)
    enc.keyframe(0, frame, fit)
    for i in range(n):
        if i == rekey_at:
            enc.keyframe(i, sources[i], fit)
        enc.frame(i, poses[i], coeffs[i], sources[i])
    writer.end()
    appearance.close()
    return buf.getvalue()


def scene_stream(scene: Frame) -> bytes:
    """A MODEL stream of 30 frames grouped 3 to a packet: a scene keyframe (``scene``) for frames
    0-4, suzie's face for 5-14, the scene again for 15-19 and the face for 20-29 (spec §4.3)."""
    frame, info, fit = suzie_keyframe()
    poses, coeffs = motion(30)
    buf = io.BytesIO()
    writer = FcbWriter(buf, 3)
    enc = ModelStreamEncoder(writer, info, MODEL, quantiser_for_quality(50), intra_period=10)
    for i in range(30):
        if i in (0, 15):
            enc.scene_keyframe(i, scene)
        elif i in (5, 20):
            enc.keyframe(i, frame, fit)
        if i < 5 or 15 <= i < 20:
            enc.scene_frame(i, scene)
        else:
            enc.frame(i, poses[i], coeffs[i])
    writer.end()
    return buf.getvalue()


def freeze_stream(frames: list[Frame], info: StreamInfo, quality: int = 60) -> bytes:
    buf = io.BytesIO()
    writer = FcbWriter(buf)
    writer.header(StreamHeader.for_stream(info, Mode.FREEZE))
    writer.keyframe(Keyframe(0, encode_keyframe(frames[0], quality)))
    for _ in frames:
        writer.frame(writer.frames_written)
    writer.end()
    return buf.getvalue()


def packets(data: bytes) -> list[dict]:
    return list(inspect_packets(io.BytesIO(data)))


def without_nth(data: bytes, kind: str, n: int) -> bytes:
    """The stream without its ``n``-th packet (from 0) of type ``kind`` (as fc-inspect names it)."""
    return without_packets(data, [r for r in packets(data) if r["type"] == kind][n:n + 1])


def without_packets(data: bytes, rows: list[dict]) -> bytes:
    out, pos = b"", 0
    for r in sorted(rows, key=lambda r: r["offset"]):
        out += data[pos : r["offset"]]
        pos = r["offset"] + r["size"]
    return out + data[pos:]


def repeated(data: bytes, copies: dict[int, int]) -> bytes:
    """``data`` with the packet at each offset followed by that many copies of itself."""
    out, pos = b"", 0
    for r in packets(data):
        packet = data[r["offset"] : r["offset"] + r["size"]]
        out += data[pos : r["offset"]] + packet * (1 + copies.get(r["offset"], 0))
        pos = r["offset"] + r["size"]
    return out + data[pos:]


def resent(data: bytes, later: dict[int, int], lost: bool = False) -> bytes:
    """``data`` with the packet at each offset sent again that many packets after itself (a
    retransmission that comes late); ``lost``: the first time it was lost."""
    rows = packets(data)
    out, pos, due = b"", 0, {}
    for i, r in enumerate(rows):
        packet = data[r["offset"] : r["offset"] + r["size"]]
        first = b"" if lost and r["offset"] in later else packet
        out += data[pos : r["offset"]] + first + b"".join(due.pop(i, []))
        pos = r["offset"] + r["size"]
        if r["offset"] in later:
            due.setdefault(i + later[r["offset"]], []).append(packet)
    return out + data[pos:] + b"".join(p for copies in due.values() for p in copies)


def flip(data: bytes, offsets: list[int]) -> bytes:
    d = bytearray(data)
    for o in offsets:
        d[o] ^= 0x20
    return bytes(d)


def gradient_frame(w: int, h: int) -> Frame:
    y = ((np.add.outer(np.arange(h), np.arange(w)) * 255) // max(1, w + h - 2)).astype(np.uint8)
    return Frame(y, np.full((h // 2, w // 2), 90, np.uint8), np.full((h // 2, w // 2), 170, np.uint8))


def build_cases() -> dict[str, tuple[bytes, str, dict]]:
    """name -> (stream bytes, description, limits)."""
    cases = {}
    with Y4MReader(SHARED / "foreman_qcif_100f.y4m") as r:
        foreman = [r.read_frame() for _ in range(10)]
        foreman_info = r.info
    cases["freeze_qcif"] = (freeze_stream(foreman, foreman_info), "FREEZE stream, 10 QCIF frames of foreman",
                            EXACT_LIMITS)
    cases["model_qcif"] = (model_stream(40), "MODEL stream, 40 QCIF frames: head turns, nods, mouth and blinks; "
                           "intra every 10", MODEL_LIMITS)
    cases["model_rekey"] = (model_stream(30, rekey_at=15),
                            "MODEL stream with a second KEYFRAME (a re-sync) at frame 15", MODEL_LIMITS)
    cases["model_one_frame"] = (model_stream(1), "MODEL stream of a single frame", MODEL_LIMITS)
    fine = Quantiser(1, 1, 1)
    cases["model_fine_steps"] = (model_stream(12, quantiser=fine, intra_period=4),
                                 "MODEL stream with the smallest quantiser steps: large levels, long magnitude codes",
                                 MODEL_LIMITS)
    coarse = Quantiser(65535, 65535, 65535)
    poses = np.tile([[0.0, 0.0, 0.0, 65.535, -65.535]], (6, 1))
    poses[::2, 3:] = 0
    cases["model_coarse_steps"] = (model_stream(6, quantiser=coarse, poses=poses, coeffs=np.zeros((6, 4, 4))),
                                   "MODEL stream with the largest quantiser steps (65535): one-level moves of 65 px",
                                   MODEL_LIMITS)
    big = model_stream(20)
    rows = [r for r in packets(big) if r["type"] == "frame"]
    cases["model_damaged"] = (flip(big, [rows[3]["offset"] + 3, rows[11]["offset"] + 2]),
                              "MODEL stream with two FRAME packets damaged (CRC mismatch): concealed", MODEL_LIMITS)
    cases["model_missing"] = (without_packets(big, rows[5:8] + rows[15:16]),
                              "MODEL stream with FRAME packets 5-7 and 15 missing: concealed", MODEL_LIMITS)
    desync = bytearray(big)
    desync[rows[6]["offset"]] = 0x80 | 40  # a FRAME head claiming 40 bytes: the length is damaged
    garbage = bytes(range(0x83, 0x83 + 9)) * 3
    desync = bytes(desync[: rows[12]["offset"]]) + garbage + bytes(desync[rows[12]["offset"]:])
    cases["model_desync"] = (desync, "MODEL stream with a FRAME head whose length is damaged and 27 bytes of garbage "
                             "between packets: the reader resynchronises (spec §6 step 6)", MODEL_LIMITS)
    cases["model_duplicates"] = (repeated(big, {rows[4]["offset"]: 3, rows[9]["offset"]: 1, rows[19]["offset"]: 2}),
                                 "MODEL stream with FRAME packets 4 (3 more times), 9 (once more) and 19 (twice more) "
                                 "repeated in place, as a retransmitting link delivers them: the duplicates are "
                                 "dropped (spec §5)", MODEL_LIMITS)
    grouped = model_stream(40, rekey_at=16, frames_per_packet=3)
    cases["model_grouped"] = (grouped, "MODEL stream of 40 frames grouped 3 to a FRAME packet (spec §5), the group "
                              "before a KEYFRAME at frame 16 ending early (15 alone)", MODEL_LIMITS)
    groups = [r for r in packets(grouped) if r["type"] == "frame"]
    lost = flip(without_packets(grouped, groups[2:3]), [groups[8]["offset"] + 2 - groups[2]["size"]])
    cases["model_grouped_lost"] = (repeated(lost, {groups[10]["offset"] - groups[2]["size"]: 1}),
                                   "the grouped stream with the group of frames 6-8 missing, that of 22-24 damaged "
                                   "(concealed whole) and that of 28-30 repeated (dropped)", MODEL_LIMITS)
    interpolated = model_stream(40, rekey_at=16, frames_per_packet=6, level_interval=3)
    cases["model_interpolated"] = (interpolated, "MODEL stream of 40 frames grouped 6 to a FRAME packet with a "
                                   "level_interval of 3 (spec §5.1): frames 2, 5, 8, ... carry levels and the decoder "
                                   "interpolates the others; the group before a KEYFRAME at frame 16 ends early "
                                   "(12-15, levels on 14 and 15)", MODEL_LIMITS)
    cases["model_interpolated_lost"] = (without_nth(interpolated, "frame", 1),
                                        "the interpolated stream with the group of frames 6-11 missing (concealed): "
                                        "frames 12-13 lie between the levels the decoder kept from frame 5 and frame "
                                        "14's", MODEL_LIMITS)
    cases["model_scene"] = (scene_stream(foreman[0]), "MODEL stream that starts with a scene keyframe (an empty fit: "
                            "foreman's frame 0 shown as it is, spec §4.3), a face keyframe at frame 5, a scene "
                            "keyframe at 15 and a face keyframe at 20; grouped 3 frames to a packet", MODEL_LIMITS)
    appearance = appearance_stream(40, 8000)
    cases["appearance_qcif"] = (appearance, "MODEL stream with an appearance channel (version 2.1): full-size BASE "
                                "pictures, an AV1 sequence begun by the keyframe, animated by the face model in "
                                "between (spec §4.4); 40 frames grouped 6 to a packet", MODEL_LIMITS)
    cases["appearance_half"] = (appearance_stream(40, 1500), "the appearance channel at half size (image_codec 3): "
                                "pictures upsampled as spec §4.1.1 says", MODEL_LIMITS)
    cases["appearance_lost_base"] = (without_nth(appearance, "base", 3),
                                     "the appearance stream with its fourth BASE packet missing: the sequence breaks "
                                     "there, the later BASE packets are discarded and the face model animates the last "
                                     "picture until the end (spec §4.4, Loss)", MODEL_LIMITS)
    third_base = [r for r in packets(appearance) if r["type"] == "base"][2]
    cases["appearance_duplicate_base"] = (repeated(appearance, {third_base["offset"]: 1}),
                                          "the appearance stream with its third BASE packet sent twice (a "
                                          "retransmission): the copy is discarded and the frames are those of "
                                          "appearance_qcif (spec §4.4, Loss)", MODEL_LIMITS)
    listed = packets(appearance)
    late = {next(r for r in listed if r["type"] == "keyframe")["offset"]: 3, third_base["offset"]: 3,
            [r for r in listed if r["type"] == "frame"][2]["offset"]: 3}
    cases["appearance_late_copies"] = (resent(appearance, late),
                                       "the appearance stream with its KEYFRAME, its third BASE packet and its third "
                                       "FRAME packet each sent again three packets later (retransmissions that come "
                                       "late): the copies are discarded and the frames are those of appearance_qcif "
                                       "(spec §4, §4.4, §5)", MODEL_LIMITS)
    cases["appearance_resent_base"] = (resent(appearance, {third_base["offset"]: 3}, lost=True),
                                       "the appearance stream (no recovery points) with its third BASE packet lost "
                                       "and sent again three packets later: the sequence waits, keeping the BASE "
                                       "packets after the loss, and the copy repairs it; from the next base picture "
                                       "on the frames are those of appearance_qcif (spec §4.4, Loss)", MODEL_LIMITS)
    rekeyed_appearance = appearance_stream(40, 8000, rekey_at=20)
    cases["appearance_rekey"] = (rekeyed_appearance, "the appearance stream with a second KEYFRAME at frame 20, "
                                 "which begins a second AV1 sequence (spec §4.4)", MODEL_LIMITS)
    second_key = [r for r in packets(rekeyed_appearance) if r["type"] == "keyframe"][1]
    cases["appearance_late_keyframe"] = (resent(rekeyed_appearance, {second_key["offset"]: 3}, lost=True),
                                         "appearance_rekey with its second KEYFRAME lost and sent again three packets "
                                         "later, after its first FRAME packet: it is taken late, the frames after it "
                                         "are held until intra levels, and the BASE packets of its sequence that came "
                                         "before it are decoded (spec §4, §4.4)", MODEL_LIMITS)
    rekeyed = cases["model_rekey"][0]
    keys = [r for r in packets(rekeyed) if r["type"] == "keyframe"]
    stale = rekeyed[keys[0]["offset"] : keys[0]["offset"] + keys[0]["size"]]
    after = keys[1]["offset"] + keys[1]["size"]
    cases["model_stale_keyframe"] = (rekeyed[:after] + stale + rekeyed[after:],
                                     "the re-keyed MODEL stream with its first KEYFRAME (frame 0) sent again after "
                                     "the second (frame 15): a keyframe for a frame before the last one's is a "
                                     "repeat, discarded; the frames are those of model_rekey (spec §4)", MODEL_LIMITS)
    recovering = appearance_stream(40, 8000, recovery_s=0.5)
    cases["appearance_recovery"] = (without_nth(recovering, "base", 1),
                                    "an appearance stream with a recovery point (a BASE packet of sequence 1, "
                                    "predicted from the keyframe picture alone) every 0.5 s and its second BASE packet "
                                    "missing: the sequence breaks there and begins again at the next recovery point "
                                    "(spec §4.4, Loss)", MODEL_LIMITS)
    unknown = build_packet(0x7E, b"a packet type this version does not define")
    cases["unknown_packet"] = (big[: rows[2]["offset"]] + unknown + big[rows[2]["offset"]:],
                               "an unknown packet type (0x7E) between frames: skipped", MODEL_LIMITS)
    cases["truncated"] = (big[: rows[14]["offset"] + 2], "MODEL stream cut inside frame 14's packet", MODEL_LIMITS)
    cases["no_end"] = (big[: packets(big)[-1]["offset"]], "MODEL stream without its END packet", MODEL_LIMITS)
    cases["smallest"] = (freeze_stream([gradient_frame(2, 2)], StreamInfo(2, 2, Fraction(1), (1, 1), "420")),
                         "the smallest frame (2x2), one frame, C420 tag, 1 fps", EXACT_LIMITS)
    cases["largest"] = (freeze_stream([gradient_frame(4096, 4096)],
                                      StreamInfo(4096, 4096, Fraction(60000, 1001), (1, 1), "420mpeg2"), 20),
                        "the largest frame (4096x4096), one frame, C420mpeg2 tag", EXACT_LIMITS)
    tiny = gradient_frame(16, 16)
    cases["long"] = (freeze_stream([tiny] * 3000, StreamInfo(16, 16, Fraction(30000, 1001), (0, 0), "420paldv"), 40),
                     "3000 frames: the 8-bit frame number wraps 11 times; C420paldv tag", EXACT_LIMITS)
    return cases


def frame_md5s(frames) -> list[str]:
    return [hashlib.md5(b"".join(np.ascontiguousarray(p).tobytes() for p in f.planes)).hexdigest() for f in frames]


def main() -> int:
    if not SHARED.exists():
        print(f"make_conformance: needs {SHARED}", file=sys.stderr)
        return 2
    if CASES.exists():
        shutil.rmtree(CASES)
    for name, (data, description, limits) in build_cases().items():
        folder = CASES / name
        folder.mkdir(parents=True)
        (folder / "stream.fcb").write_bytes(data)
        (folder / "trace.json").write_text(json.dumps(stream_trace(folder / "stream.fcb"), indent=None) + "\n")
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            decoder = Decoder(folder / "stream.fcb")
            y4m = io.BytesIO()
            writer = Y4MWriter(y4m, decoder.info)
            frames = []
            for frame in decoder:
                writer.write(frame)
                frames.append(frame)
        (folder / "expected.y4m.zst").write_bytes(zstandard.ZstdCompressor(level=19).compress(y4m.getvalue()))
        test = {"description": description, "frames": len(frames), "concealed": list(decoder.concealed),
                "md5": frame_md5s(frames), "limits": limits}
        (folder / "test.json").write_text(json.dumps(test, indent=1) + "\n")
        size = sum(p.stat().st_size for p in folder.iterdir())
        print(f"{name:<20} {len(data):>8} bytes stream, {len(frames):>5} frames, folder {size} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
