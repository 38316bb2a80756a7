"""The parameter trace of a .fcb stream (spec/conformance.md): ``python -m codec.bitstream.param_trace STREAM``.

What a decoder parses — header, keyframes with their fit levels, each frame's parameter levels
after prediction, damaged packets, the frame count — as one JSON object.  Conformance streams
carry their expected trace; the clean-room parser in tools/ must print the same.
"""

from __future__ import annotations

import json
import os
import sys

from codec.bitstream.params import FrameLevels, ParamDecoder, fit_offset_levels, parse_fit
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import Mode
from codec.bitstream.walk import BasePacket, Damaged, EndPacket, FramePacket, KeyframePacket, walk_packets
from codec.errors import CodecError


def _header(reader: FcbReader) -> dict:
    h = reader.header
    return {
        "version": list(h.version),
        "width": h.width,
        "height": h.height,
        "fps": [h.fps.numerator, h.fps.denominator],
        "aspect": list(h.aspect),
        "chroma_siting": int(h.chroma_siting),
        "mode": int(h.mode),
        **h.coding_fields(),
    }


def _fit(data: bytes, name: str) -> dict:
    p = parse_fit(data, name)
    return {
        "scale_q": p.scale_q,
        "roll_q": p.roll_q,
        "origin_x_q": p.origin_x_q,
        "origin_y_q": p.origin_y_q,
        "offsets": fit_offset_levels(p).tolist(),
    }


def _frame(number: int, levels: FrameLevels) -> dict:
    """A frame's trace entry: its levels after prediction, or nulls where interpolated (§5.1)."""
    if levels.intra is None:
        return {"frame": number, "intra": None, "pose": None, "contours": None}
    return {"frame": number, "intra": levels.intra, "pose": levels.pose.tolist(), "contours": levels.coeffs.tolist()}


def stream_trace(path: str | os.PathLike) -> dict:
    """The parameter trace of a stream, as spec/conformance.md defines it."""
    with FcbReader(path) as reader:
        model = reader.header.mode == Mode.MODEL
        trace = {"header": _header(reader), "keyframes": [], "bases": [], "frames": [], "damaged": [],
                 "frame_count": None, "truncated": True}
        levels = ParamDecoder(reader.header.level_interval)
        face = False  # the last keyframe has a face-model fit
        for event in walk_packets(reader):
            if isinstance(event, Damaged):
                trace["damaged"].append(event.packet.offset)
            elif isinstance(event, KeyframePacket):
                kf = event.keyframe
                trace["keyframes"].append({
                    "frame": kf.frame_number,
                    "image_codec": int(kf.image_codec),
                    "image_bytes": len(kf.image),
                    "fit": _fit(kf.fit, reader.name) if model and kf.fit else None,
                })
                levels.reset()
                face = model and bool(kf.fit)  # a scene keyframe (§4.3): frames carry no parameters
            elif isinstance(event, FramePacket):
                if face:
                    group = levels.decode(event.params, len(event.numbers), reader.name)
                    trace["frames"] += [_frame(number, frame) for number, frame in zip(event.numbers, group)]
                else:
                    trace["frames"] += [{"frame": number, "intra": None, "pose": None, "contours": None}
                                        for number in event.numbers]
            elif isinstance(event, BasePacket):
                base = event.base
                trace["bases"].append({"frame": base.frame_number, "sequence": base.sequence,
                                       "image_bytes": len(base.image)})
            elif isinstance(event, EndPacket):
                trace["frame_count"] = event.frame_count
                trace["truncated"] = False
        return trace


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] in ("-h", "--help"):
        print("usage: python -m codec.bitstream.param_trace STREAM.fcb   (prints the parameter trace as JSON)",
              file=sys.stderr)
        return 2
    try:
        print(json.dumps(stream_trace(argv[0])))
    except CodecError as exc:
        print(f"codec.bitstream.param_trace: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
