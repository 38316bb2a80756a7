"""Packet listing of a .fcb stream, like ``ffprobe -show_packets``: the API behind ``fc-inspect``."""

from __future__ import annotations

import os
from typing import Iterator

import numpy as np

from codec.bitstream.container import RawPacket
from codec.bitstream.packets import FrameParams, Keyframe, next_frame_number, parse_end
from codec.bitstream.params import ParamDecoder, Quantiser, decode_fit, parse_params
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import Mode, PacketType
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
        "model_id": h.model_id,
        "model_hash": h.model_hash.hex(),
        "angle_step_urad": h.angle_step_urad,
        "translation_step_mpx": h.translation_step_mpx,
        "contour_step_mpx": h.contour_step_mpx,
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
    return {"offset": packet.offset, "type": packet.type_name.lower(), "size": packet.size, "crc_ok": packet.crc_ok, **fields}


def inspect_packets(path: str | os.PathLike) -> Iterator[dict]:
    """One dict per packet: offset, type, size, CRC status and decoded fields.

    MODEL-mode FRAME rows give the decoded pose and contour coefficients (predicted inter
    packets resolved against the previous frame); KEYFRAME rows the fit's scale, roll and
    origin.  A damaged packet is listed with ``crc_ok`` false and no decoded fields; a stream
    cut inside a packet ends the listing with a row of type ``error``.
    """
    with FcbReader(path) as reader:
        yield _row(reader.header_packet, _header_fields(reader))
        h = reader.header
        params = (ParamDecoder(Quantiser(h.angle_step_urad, h.translation_step_mpx, h.contour_step_mpx))
                  if h.mode == Mode.MODEL else None)
        last = -1
        packets = iter(reader)
        while True:
            try:
                packet = next(packets)
            except StopIteration:
                return
            except BitstreamError as exc:
                yield {"type": "error", "message": str(exc)}
                return
            fields: dict = {}
            if packet.crc_ok:
                if packet.type == PacketType.KEYFRAME:
                    kf = Keyframe.from_payload(packet.payload, reader.name)
                    fields = {
                        "frame": kf.frame_number,
                        "image_codec": kf.image_codec.name.lower(),
                        "image_bytes": len(kf.image),
                        "fit_bytes": len(kf.fit),
                    }
                    if params is not None:
                        fields["fit"] = _fit_fields(decode_fit(kf.fit, reader.name))
                        params.reset()
                        last = kf.frame_number - 1
                elif packet.type == PacketType.FRAME:
                    fp = FrameParams.from_payload(packet.payload, reader.name)
                    last = next_frame_number(last, fp.frame_lsb)
                    fields = {"frame": last, "params_bytes": len(fp.params)}
                    if params is not None:
                        intra = parse_params(fp.params, reader.name)[0]
                        pose, coeffs = params.decode(fp.params, reader.name)
                        fields.update(intra=intra, pose=_rounded(pose), contour_coeffs=_rounded(coeffs))
                elif packet.type == PacketType.END:
                    fields = {"frame_count": parse_end(packet.payload, reader.name)}
                else:
                    fields = {"payload_bytes": len(packet.payload)}
            yield _row(packet, fields)
