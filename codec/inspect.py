"""Packet listing of a .fcb stream, like ``ffprobe -show_packets``: the API behind ``fc-inspect``."""

from __future__ import annotations

import os
from typing import Iterator

from codec.bitstream.container import RawPacket
from codec.bitstream.packets import FrameParams, Keyframe, next_frame_number, parse_end
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import PacketType
from codec.errors import BitstreamError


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


def _row(packet: RawPacket, fields: dict) -> dict:
    return {"offset": packet.offset, "type": packet.type_name.lower(), "size": packet.size, "crc_ok": packet.crc_ok, **fields}


def inspect_packets(path: str | os.PathLike) -> Iterator[dict]:
    """One dict per packet: offset, type, size, CRC status and decoded fields.

    A damaged packet is listed with ``crc_ok`` false and no decoded fields; a stream cut
    inside a packet ends the listing with a row of type ``error``.
    """
    with FcbReader(path) as reader:
        yield _row(reader.header_packet, _header_fields(reader))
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
                elif packet.type == PacketType.FRAME:
                    fp = FrameParams.from_payload(packet.payload, reader.name)
                    last = next_frame_number(last, fp.frame_lsb)
                    fields = {"frame": last, "params_bytes": len(fp.params)}
                elif packet.type == PacketType.END:
                    fields = {"frame_count": parse_end(packet.payload, reader.name)}
                else:
                    fields = {"payload_bytes": len(packet.payload)}
            yield _row(packet, fields)
