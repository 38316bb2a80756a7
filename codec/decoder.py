"""The decoder: a .fcb stream in, 4:2:0 frames out, one frame at a time.

``Decoder`` is the API behind ``fc-decode``: iterate it for frames, in frame-number order, one
per coded frame.  A damaged or missing FRAME packet is concealed by repeating the previous
frame, with a :class:`codec.errors.DecodeWarning`; so is a stream cut short after its keyframe.
A stream whose signature, header or keyframe is missing or damaged cannot be decoded and
raises :class:`codec.errors.BitstreamError`.
"""

from __future__ import annotations

import os
import warnings
from typing import BinaryIO, Iterator

from codec.bitstream.packets import FrameParams, Keyframe, next_frame_number, parse_end
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import PacketType
from codec.errors import BitstreamError, DecodeWarning
from codec.fileio import atomic_output
from codec.keyframe import decode_keyframe
from codec.progress import progress_bar
from codec.y4m import Frame, StreamInfo, Y4MWriter


class Decoder:
    """Decode a .fcb stream (a path, ``-`` or a binary stream) frame by frame.

    ``info`` gives the Y4M parameters to write the frames with; after iteration,
    ``concealed`` lists the frame numbers that were concealed and ``frame_count`` the number
    of frames delivered.
    """

    def __init__(self, source: str | os.PathLike | BinaryIO):
        self._reader = FcbReader(source)
        self.name = self._reader.name
        self.header = self._reader.header
        self.info: StreamInfo = self.header.stream_info()
        self.concealed: list[int] = []
        self.frame_count = 0

    def _warn(self, message: str) -> None:
        warnings.warn(f"{self.name}: {message}", DecodeWarning, stacklevel=3)

    def _conceal(self, frames: range, why: str) -> None:
        if len(frames):
            span = f"frame {frames[0]}" if len(frames) == 1 else f"frames {frames[0]}-{frames[-1]}"
            self._warn(f"{span} {why}; concealed by repeating the previous frame")
            self.concealed.extend(frames)

    def __iter__(self) -> Iterator[Frame]:
        keyframe: Frame | None = None
        last = -1  # the last frame number delivered
        declared = None
        packets = iter(self._reader)
        try:
            while True:
                try:
                    packet = next(packets)
                except StopIteration:
                    break
                except BitstreamError as exc:
                    if keyframe is None:
                        raise
                    self._warn(f"{str(exc).removeprefix(self.name + ': ')}; decoding stops there")
                    break
                if not packet.crc_ok:
                    if packet.type in (PacketType.KEYFRAME, PacketType.HEADER):
                        raise BitstreamError(f"{self.name}: the {packet.type_name} packet at offset {packet.offset} is damaged")
                    self._warn(f"damaged {packet.type_name} packet at offset {packet.offset} skipped")
                    continue
                if packet.type == PacketType.KEYFRAME:
                    kf = Keyframe.from_payload(packet.payload, self.name)
                    keyframe = decode_keyframe(kf.image, self.header.width, self.header.height, self.name)
                elif packet.type == PacketType.FRAME:
                    if keyframe is None:
                        raise BitstreamError(f"{self.name}: frame packet at offset {packet.offset} comes before any keyframe")
                    params = FrameParams.from_payload(packet.payload, self.name)
                    number = next_frame_number(last, params.frame_lsb)
                    self._conceal(range(last + 1, number), "missing")
                    for _ in range(last + 1, number + 1):
                        yield keyframe
                    last = number
                elif packet.type == PacketType.END:
                    declared = parse_end(packet.payload, self.name)
                    break
                elif packet.type == PacketType.HEADER:
                    self._warn(f"repeated HEADER packet at offset {packet.offset} ignored")
                # Unknown packet types are skipped, as the spec's versioning rules ask.
            if keyframe is None:
                raise BitstreamError(f"{self.name}: the stream has no keyframe")
            if declared is None:
                self._warn(f"the stream ends without an END packet (truncated?) after frame {last}")
            elif declared > last + 1:
                self._conceal(range(last + 1, declared), "missing at the end")
                for _ in range(last + 1, declared):
                    yield keyframe
                last = declared - 1
            elif declared < last + 1:
                self._warn(f"the END packet declares {declared} frames but {last + 1} were coded")
        finally:
            self.frame_count = last + 1
            self._reader.close()


def decode(source: str | os.PathLike | BinaryIO) -> Iterator[Frame]:
    """Yield the decoded frames of a .fcb stream."""
    yield from Decoder(source)


def decode_to_file(source: str | os.PathLike | BinaryIO, output: str | os.PathLike, quiet: bool = True) -> Decoder:
    """Decode a .fcb stream to a Y4M file (``-`` for stdout) that appears only when complete.

    Returns the finished :class:`Decoder`, whose ``frame_count`` and ``concealed`` tell what
    was written.
    """
    decoder = Decoder(source)
    with atomic_output(output) as stream, progress_bar(None, "fc-decode", quiet) as bar:
        writer = Y4MWriter(stream, decoder.info)
        for frame in decoder:
            writer.write(frame)
            bar.update()
    return decoder
