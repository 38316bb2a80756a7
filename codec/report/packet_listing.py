"""Packet listing of a .fcb stream, like ``ffprobe -show_packets``: the API behind ``fc-inspect``."""

from __future__ import annotations

import os
from typing import Iterator

import numpy as np

from codec.bitstream.container import RawPacket
from codec.bitstream.params import ParamDecoder, Quantiser, decode_fit
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import Mode
from codec.bitstream.walk import (
    BasePacket,
    Duplicate,
    EndPacket,
    FramePacket,
    KeyframePacket,
    Overclaim,
    RepeatedKeyframe,
    Skipped,
    Truncated,
    walk_packets,
)
from codec.decoder import stream_model
from codec.errors import BitstreamError
from codec.face.fit import KeyframeFit


def _header_fields(reader: FcbReader) -> dict:
    h = reader.header
    return {
        "version": f"{h.version[0]}.{h.version[1]}",
        "width": h.width,
        "height": h.height,
        "fps": f"{h.fps.numerator}/{h.fps.denominator}",
        "aspect": f"{h.aspect[0]}:{h.aspect[1]}",
        "chroma": h.chroma,
        "mode": h.mode.name.lower(),
        **h.coding_fields(),
    }


def _rounded(values: np.ndarray) -> list:
    return np.round(values, 6).tolist()


def _fit_fields(fit: KeyframeFit) -> dict:
    return {
        "scale": fit.scale,
        "roll": fit.roll,
        "origin": _rounded(fit.origin),
        "moved_vertices": int(np.count_nonzero(np.any(fit.offsets != 0, axis=1))),
    }


def _row(packet: RawPacket, fields: dict) -> dict:
    return {"offset": packet.offset, "type": packet.type_name.lower(), "size": packet.size, "crc_ok": packet.crc_ok,
            **fields}


def inspect_packets(path: str | os.PathLike) -> Iterator[dict]:
    """One dict per packet: offset, type, size, CRC status and decoded fields.

    The packets are walked and numbered as the decoder walks them (:mod:`codec.bitstream.walk`),
    and refused where the decoder refuses them: a MODEL stream whose face model or quantiser
    the decoder does not accept, a keyframe fit of another vertex count than the model's, a
    malformed payload (each a :class:`BitstreamError`).  MODEL-mode FRAME rows give the decoded
    pose and contour coefficients (predicted inter packets resolved against the previous frame),
    or, where the parameters do not parse and the decoder conceals the frame, ``undecodable``
    and why; KEYFRAME rows the fit's scale, roll and origin, or ``scene`` true for a MODEL
    keyframe without a fit (whose FRAME packets carry no parameters); BASE rows the frame, sequence
    number and picture size.  A damaged packet is listed with
    ``crc_ok`` false and no decoded fields, a duplicated FRAME packet (which the decoder drops)
    with ``duplicate`` true and no decoded parameters; a stream cut inside a packet ends the
    listing with a row of type ``truncated`` (the decoder decodes what came before it).
    Every packet is listed, also after a packet that makes
    the decoder stop for claiming too many missing frames.
    """
    with FcbReader(path) as reader:
        yield _row(reader.header_packet, _header_fields(reader))
        h, name = reader.header, reader.name
        model = stream_model(h, name) if h.mode == Mode.MODEL else None
        quantiser = Quantiser.from_header(h, name) if model is not None else None
        levels = ParamDecoder(h.level_interval)
        face = False  # the last keyframe has a face-model fit
        for event in walk_packets(reader):
            if isinstance(event, Truncated):
                yield {"type": "truncated", "message": event.message}  # the decoder stops here too
                return
            if isinstance(event, Overclaim):
                continue  # the packet it names is the next event
            fields: dict = {}
            if isinstance(event, KeyframePacket):
                kf = event.keyframe
                fields = {
                    "frame": kf.frame_number,
                    "image_codec": kf.image_codec.name.lower(),
                    "image_bytes": len(kf.image),
                    "fit_bytes": len(kf.fit),
                }
                face = model is not None and bool(kf.fit)
                if face:
                    fields["fit"] = _fit_fields(decode_fit(kf.fit, name, len(model.vertices)))
                    levels.reset()
                elif model is not None:
                    fields["scene"] = True  # a scene keyframe (spec §4.3): shown as it is
            elif isinstance(event, FramePacket):
                fields = {"frame": event.numbers[0], "frames": len(event.numbers), "params_bytes": len(event.params)}
                if face:
                    fields.update(_params_fields(levels, quantiser, event.params, len(event.numbers), name))
            elif isinstance(event, RepeatedKeyframe):
                fields = {"frame": event.keyframe.frame_number, "image_bytes": len(event.keyframe.image),
                          "duplicate": True}
            elif isinstance(event, Duplicate):
                fields = {"frame": event.numbers[0], "frames": len(event.numbers), "params_bytes": len(event.params),
                          "duplicate": True}
            elif isinstance(event, BasePacket):
                fields = {"frame": event.base.frame_number, "sequence": event.base.sequence,
                          "image_bytes": len(event.base.image)}
            elif isinstance(event, EndPacket):
                fields = {"frame_count": event.frame_count}
            elif isinstance(event, Skipped):
                fields = {"payload_bytes": len(event.packet.payload)}
            yield _row(event.packet, fields)


def _params_fields(levels: ParamDecoder, quantiser: Quantiser, params: bytes, frame_count: int, name: str) -> dict:
    """The decoded fields of a MODEL FRAME's params, a list with one entry per frame of the
    group under ``intra`` (None for a frame interpolated between two that carry levels, spec
    §5.1), ``pose`` and ``contour_coeffs``; or why the decoder conceals the group."""
    try:
        group = levels.decode(params, frame_count, name)
    except BitstreamError as exc:
        return {"undecodable": str(exc).removeprefix(name + ": ")}
    decoded = [quantiser.dequantise(frame.pose, frame.coeffs) for frame in group]
    return {"intra": [frame.intra for frame in group], "pose": [_rounded(pose) for pose, _ in decoded],
            "contour_coeffs": [_rounded(coeffs) for _, coeffs in decoded]}
