"""The waveform codecs fc is compared with, run through ffmpeg: their catalogue and command lines.

Each peer encodes the clip at its lowest rates: one keyframe for the whole clip (GOP longer
than the clip, no scene-cut keyframes) and a CRF sweep up to the encoder's maximum (x264 and
x265 CRF 51, libaom CRF 63). The output is the raw elementary stream, no container
(``-f h264``, ``-f hevc``, ``-f obu``), and its file size is the rate counted. x264 and x265
write an informational SEI (their version and options string, 0.6-2 KB) that no decoder needs;
it is removed with ``-bsf:v filter_units`` (:func:`strip_command`) and its size reported apart.
AV1 streams keep their 2-byte temporal delimiters (the low-overhead format requires them).
Peers are decoded back to Y4M with ffmpeg (``-fps_mode passthrough``, so no frame is dropped or
repeated).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from typing import Sequence

from codec.errors import CodecError

__all__ = [
    "ANCHOR", "GOP", "PEERS", "CompareError", "Peer", "decode_command", "ffmpeg_path", "parse_peers",
    "peer_command", "peer_description", "run_ffmpeg", "strip_command",
]

#: Number of frames beyond which no keyframe may be placed (far longer than any clip we compare).
GOP = 100000


@dataclass(frozen=True)
class Peer:
    """A waveform codec run through ffmpeg: its encoder, raw stream format and CRF sweep.

    ``fmt`` is ffmpeg's muxer and demuxer of the raw elementary stream, also the streams' file
    suffix; ``args`` are the encoder options, with ``{crf}`` and ``{gop}`` filled in per point;
    ``sei_filter`` names the NAL unit types of the informational SEI for ``filter_units``.
    """

    name: str
    label: str
    encoder: str
    fmt: str
    crfs: tuple[int, ...]
    args: tuple[str, ...]
    sei_filter: str | None = None

    def encode_args(self, crf: int | str) -> list[str]:
        """ffmpeg's codec options for one point (``crf`` may be a placeholder text)."""
        return ["-c:v", self.encoder, *[a.format(crf=crf, gop=GOP) for a in self.args]]


#: x264 and x265 sweep CRF 31-51 (51 is their maximum), libaom 43-63 (63 is its maximum), in
#: steps of 4: the low-rate end where fc's rates lie. x264 and libaom run single-threaded, so
#: the streams do not depend on the machine.
PEERS: dict[str, Peer] = {
    peer.name: peer
    for peer in (
        Peer("x264", "x264 (veryslow)", "libx264", "h264", (31, 35, 39, 43, 47, 51),
             ("-preset", "veryslow", "-crf", "{crf}", "-g", "{gop}", "-keyint_min", "{gop}",
              "-sc_threshold", "0", "-threads", "1"), sei_filter="6"),
        Peer("x265", "x265 (veryslow)", "libx265", "hevc", (31, 35, 39, 43, 47, 51),
             ("-preset", "veryslow", "-crf", "{crf}", "-x265-params",
              "keyint={gop}:min-keyint={gop}:scenecut=0:pools=1:frame-threads=1:log-level=error"),
             sei_filter="39|40"),
        Peer("av1", "AV1 (libaom, cpu-used 3)", "libaom-av1", "obu", (43, 47, 51, 55, 59, 63),
             ("-cpu-used", "3", "-crf", "{crf}", "-b:v", "0", "-g", "{gop}", "-keyint_min", "{gop}",
              "-threads", "1", "-row-mt", "0")),
    )
}

#: The peer every BD delta is measured against.
ANCHOR = "x264"


class CompareError(CodecError):
    """ffmpeg is missing, lacks an encoder, or failed on a peer encode or decode."""


def ffmpeg_path() -> str:
    """The ffmpeg on PATH, or a :class:`CompareError` saying how to install it."""
    path = shutil.which("ffmpeg")
    if path is None:
        raise CompareError("ffmpeg is not on PATH; install it (e.g. apt-get install ffmpeg) to compare with peers")
    return path


def parse_peers(text: str) -> list[str]:
    """``"x264,x265,av1"`` as a list of peer names (``all`` for every peer).

    Raises
    ------
    ValueError
        For an unknown name or an empty list.
    """
    names = [n.strip() for n in text.split(",") if n.strip()]
    if names == ["all"]:
        return list(PEERS)
    unknown = [n for n in names if n not in PEERS]
    if unknown or not names:
        raise ValueError(f"unknown peer {', '.join(unknown) or text!r}; choose from {', '.join(PEERS)}")
    return names


def run_ffmpeg(args: Sequence[str], what: str) -> None:
    """Run ``ffmpeg -y ARGS`` quietly; a failure is a :class:`CompareError` naming ``what``."""
    cmd = [ffmpeg_path(), "-hide_banner", "-loglevel", "error", "-nostdin", "-y", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-3:]
        raise CompareError(f"{what}: ffmpeg failed ({proc.returncode}): {' | '.join(tail)}")


def peer_command(peer: Peer, reference: str | os.PathLike, crf: int | str, out: str | os.PathLike) -> list[str]:
    """The ffmpeg arguments (without the leading ``ffmpeg -y``) encoding one peer point."""
    return ["-i", str(reference), *peer.encode_args(crf), "-f", peer.fmt, str(out)]


def strip_command(peer: Peer, src: str | os.PathLike, out: str | os.PathLike) -> list[str]:
    """The ffmpeg arguments removing the informational SEI from a raw stream (copy, no re-encode)."""
    return ["-f", peer.fmt, "-i", str(src), "-c", "copy", "-bsf:v", f"filter_units=remove_types={peer.sei_filter}",
            "-f", peer.fmt, str(out)]


def decode_command(peer: Peer, stream: str | os.PathLike, out: str | os.PathLike) -> list[str]:
    """The ffmpeg arguments decoding a raw stream to Y4M, every frame once."""
    return ["-f", peer.fmt, "-i", str(stream), "-fps_mode", "passthrough", "-pix_fmt", "yuv420p",
            "-f", "yuv4mpegpipe", str(out)]


def peer_description(peer: Peer) -> dict:
    """The peer's label, CRF sweep and ffmpeg command lines, for the report."""
    out = {"label": peer.label, "crfs": list(peer.crfs),
           "encode": " ".join(["ffmpeg", *peer_command(peer, "REF.y4m", "CRF", f"OUT.{peer.fmt}")])}
    if peer.sei_filter:
        out["strip_info_sei"] = "ffmpeg " + " ".join(strip_command(peer, f"OUT.{peer.fmt}", f"STRIPPED.{peer.fmt}"))
    out["decode"] = "ffmpeg " + " ".join(decode_command(peer, f"STREAM.{peer.fmt}", "DEC.y4m"))
    return out
