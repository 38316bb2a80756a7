"""The parameter trace of a .fcb stream (spec/conformance.md): ``python -m codec.bitstream.param_trace STREAM``.

What a decoder parses — header, keyframes with their fit levels, each frame's parameter levels
after prediction, damaged packets, the frame count — as one JSON object.  Conformance streams
carry their expected trace; the clean-room parser in tools/ must print the same.
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np
from construct import ConstructError

from codec.bitstream.packets import FrameParams, Keyframe, next_frame_number, parse_end
from codec.bitstream.params import parse_params
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import FitPayload, Mode, PacketType
from codec.errors import BitstreamError, CodecError


def _header(reader: FcbReader) -> dict:
    h, p = reader.header, reader.header_packet.payload
    return {
        "version": list(h.version),
        "width": h.width,
        "height": h.height,
        "fps": [h.fps.numerator, h.fps.denominator],
        "aspect": list(h.aspect),
        "chroma_siting": p[18],
        "mode": int(h.mode),
        "model_id": h.model_id,
        "model_hash": h.model_hash.hex(),
        "angle_step_urad": h.angle_step_urad,
        "translation_step_mpx": h.translation_step_mpx,
        "contour_step_mpx": h.contour_step_mpx,
    }


def _fit(data: bytes, name: str) -> dict:
    try:
        p = FitPayload.parse(data)
    except ConstructError:
        raise BitstreamError(f"{name}: malformed keyframe fit") from None
    return {
        "scale_q": p.scale_q,
        "roll_q": p.roll_q,
        "origin_x_q": p.origin_x_q,
        "origin_y_q": p.origin_y_q,
        "offsets": [list(o.d) if o.moved else [0, 0] for o in p.offsets],
    }


def stream_trace(path: str | os.PathLike) -> dict:
    """The parameter trace of a stream, as spec/conformance.md defines it."""
    with FcbReader(path) as reader:
        model = reader.header.mode == Mode.MODEL
        trace = {"header": _header(reader), "keyframes": [], "frames": [], "damaged": [], "frame_count": None, "truncated": True}
        last = -1
        prev_pose, prev_coef = np.zeros(5, np.int64), np.zeros((4, 4), np.int64)
        packets = iter(reader)
        while True:
            try:
                packet = next(packets)
            except StopIteration:
                break
            except BitstreamError:
                return trace
            if not packet.crc_ok:
                trace["damaged"].append(packet.offset)
                continue
            if packet.type == PacketType.KEYFRAME:
                kf = Keyframe.from_payload(packet.payload, reader.name)
                trace["keyframes"].append({
                    "frame": kf.frame_number,
                    "image_codec": int(kf.image_codec),
                    "image_bytes": len(kf.image),
                    "fit": _fit(kf.fit, reader.name) if model else None,
                })
                prev_pose, prev_coef = np.zeros(5, np.int64), np.zeros((4, 4), np.int64)
                last = max(last, kf.frame_number - 1)
            elif packet.type == PacketType.FRAME:
                fp = FrameParams.from_payload(packet.payload, reader.name)
                last = next_frame_number(last, fp.frame_lsb)
                row = {"frame": last, "intra": None, "pose": None, "contours": None}
                if model:
                    intra, pose, coef = parse_params(fp.params, reader.name)
                    if not intra:
                        pose, coef = pose + prev_pose, coef + prev_coef
                    prev_pose, prev_coef = pose, coef
                    row.update(intra=intra, pose=pose.tolist(), contours=coef.tolist())
                trace["frames"].append(row)
            elif packet.type == PacketType.END:
                trace["frame_count"] = parse_end(packet.payload, reader.name)
                trace["truncated"] = False
                break
        return trace


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] in ("-h", "--help"):
        print("usage: python -m codec.bitstream.param_trace STREAM.fcb   (prints the parameter trace as JSON)", file=sys.stderr)
        return 2
    try:
        print(json.dumps(stream_trace(argv[0])))
    except CodecError as exc:
        print(f"codec.bitstream.param_trace: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
