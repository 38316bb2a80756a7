"""The decoder's memory on a hostile stream (run on demand): base pictures sent far ahead.

    python tools/hostile_memory.py [--width 1920 --height 1080 --pictures 250]

Builds a small stream of W x H frames whose header claims 255-frame groups, with one keyframe
and then ``--pictures`` BASE packets for frames still to come (the same inter picture, its count
stepping on) and no FRAME packet: a decoder that held every picture it has not shown would need
``pictures x W x H x 1.5`` bytes.  Decodes it with ``fc-decode`` in a child process and prints
the stream's size and the child's peak resident memory (spec §4.4 bounds the held pictures to
128 MiB of samples).
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
import warnings
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec import Frame, StreamInfo, encode  # noqa: E402
from codec.bitstream.container import build_packet, read_packets, read_signature  # noqa: E402
from codec.bitstream.packets import BasePicture, StreamHeader  # noqa: E402
from codec.bitstream.syntax import BARE_FRAME, SEQUENCE_MODULUS, SIGNATURE, PacketType  # noqa: E402


def hostile_stream(width: int, height: int, pictures: int) -> bytes:
    """The stream of the module docstring, from a real encode of a few flat frames."""
    frames = [Frame(np.full((height, width), 100 + 3 * i, np.uint8), np.full((height // 2, width // 2), 128, np.uint8),
                    np.full((height // 2, width // 2), 128, np.uint8)) for i in range(8)]
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = Path(tmp) / "source.fcb"
        encode(frames, out, info=StreamInfo(width, height, Fraction(30), (1, 1), "420jpeg"), rate=200)
        data = out.read_bytes()
    stream = io.BytesIO(data)
    read_signature(stream, "source")
    packets = list(read_packets(stream, "source"))
    header = StreamHeader.from_payload(packets[0].payload, "source")
    key = next(p for p in packets if p.type == PacketType.KEYFRAME)
    base = BasePicture.from_payload(next(p for p in packets if p.type == PacketType.BASE).payload, "source")
    hostile = SIGNATURE + build_packet(PacketType.HEADER, replace(header, group_frames=255).to_payload())
    hostile += data[key.offset:key.offset + key.size]
    for i in range(pictures):
        picture = BasePicture(10 + i, (i + 1) % SEQUENCE_MODULUS | base.sequence & BARE_FRAME, base.image)
        hostile += build_packet(PacketType.BASE, picture.to_payload())
    return hostile


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--width", type=int, default=1920)
    p.add_argument("--height", type=int, default=1080)
    p.add_argument("--pictures", type=int, default=250)
    p.add_argument("--write", metavar="FILE.fcb", help="only write the stream")
    args = p.parse_args()
    if args.write:
        Path(args.write).write_bytes(hostile_stream(args.width, args.height, args.pictures))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hostile.fcb"
        # written by a child too: a child forked from a parent that encoded 1080p frames would
        # count the parent's pages in its own peak
        subprocess.run([sys.executable, __file__, "--width", str(args.width), "--height", str(args.height),
                        "--pictures", str(args.pictures), "--write", str(path)], check=True)
        decode = subprocess.Popen([sys.executable, "-c", "import sys; from codec.cli import decode_main; "
                                   "sys.exit(decode_main(sys.argv[1:]))", str(path), "-o", str(Path(tmp) / "out.y4m"),
                                   "-q"], stderr=subprocess.PIPE, text=True)
        stderr = decode.stderr.read()
        _, status, usage = os.wait4(decode.pid, 0)  # this child's own peak, in KiB on Linux
        print(f"{args.width}x{args.height}, {args.pictures} base pictures ahead: stream {path.stat().st_size} bytes, "
              f"fc-decode exit {os.waitstatus_to_exitcode(status)}, peak memory {usage.ru_maxrss / 1024:.0f} MiB")
        for line in stderr.strip().splitlines()[-2:]:
            print("  " + line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
