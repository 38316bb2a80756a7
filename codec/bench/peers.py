"""The waveform codecs fc is compared with, run through ffmpeg: their catalogue and command lines.

Each peer encodes the clip at its lowest rates: one keyframe for the whole clip (GOP longer
than the clip, no scene-cut keyframes) and a CRF sweep down from the encoder's maximum (x264 and
x265 CRF 51, libaom and SVT-AV1 CRF 63), after an ffmpeg filter that drops frames and scales
(:mod:`codec.bench.peer_configs`). The output is the raw elementary stream, no container
(``-f h264``, ``-f hevc``, ``-f obu``), and its file size is the rate counted. x264 and x265
write an informational SEI (their version and options string, 0.6-2 KB) that no decoder needs;
it is removed with ``-bsf:v filter_units`` (:func:`strip_command`) and its size reported apart.
AV1 streams keep their 2-byte temporal delimiters (the low-overhead format requires them).
Peers are decoded back to Y4M with ffmpeg (``-fps_mode passthrough``, so no frame is dropped or
repeated), scaled back to the source's size by the same filter's inverse.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from typing import BinaryIO, Iterator, Sequence

from codec.errors import CodecError

__all__ = [
    "ANCHOR", "GOP", "PEERS", "CompareError", "Peer", "decode_command", "ffmpeg_path", "ffmpeg_output",
    "parse_peers", "peer_command", "peer_description", "run_ffmpeg", "strip_command",
]

#: Number of frames beyond which no keyframe may be placed (far longer than any clip we compare).
GOP = 100000


@dataclass(frozen=True)
class Peer:
    """A waveform codec run through ffmpeg: its encoder, raw stream format and CRF sweep.

    ``fmt`` is ffmpeg's muxer and demuxer of the raw elementary stream, also the streams' file
    suffix; ``args`` are the encoder options, with ``{crf}`` and ``{gop}`` filled in per point;
    the sweep runs from ``max_crf`` down in steps of ``crf_step``, not below ``min_crf``;
    ``sei_filter`` names the NAL unit types of the informational SEI for ``filter_units``;
    ``min_side`` is the smallest frame side the encoder accepts.
    """

    name: str
    label: str
    encoder: str
    fmt: str
    max_crf: int
    args: tuple[str, ...]
    sei_filter: str | None = None
    min_side: int = 1
    crf_step: int = 6
    min_crf: int = 15
    #: No frame reordering and no lookahead: what a call runs (checked on every stream,
    #: :func:`codec.bench.rd_points.check_low_delay`).
    low_delay: bool = False

    def encode_args(self, crf: int | str) -> list[str]:
        """ffmpeg's codec options for one point (``crf`` may be a placeholder text)."""
        return ["-c:v", self.encoder, *[a.format(crf=crf, gop=GOP) for a in self.args]]


#: The sweeps start at each encoder's maximum CRF (x264 and x265 51, libaom and SVT-AV1 63) and
#: step down by 6 (for x264 about twice the rate a step) to CRF 15 at the lowest, far below
#: where any of them meets fc's rates. libaom runs at cpu-used 4 (a third faster than 3, and
#: what a user tried first). Every encoder runs on one thread, so the streams do not
#: depend on the machine. SVT-AV1 refuses frames under 64 pixels high or wide (its error:
#: "Source Height must be at least 64").
PEERS: dict[str, Peer] = {
    peer.name: peer
    for peer in (
        Peer("x264", "x264 (veryslow)", "libx264", "h264", 51,
             ("-preset", "veryslow", "-crf", "{crf}", "-g", "{gop}", "-keyint_min", "{gop}",
              "-sc_threshold", "0", "-threads", "1"), sei_filter="6"),
        Peer("x265", "x265 (veryslow)", "libx265", "hevc", 51,
             ("-preset", "veryslow", "-crf", "{crf}", "-x265-params",
              "keyint={gop}:min-keyint={gop}:scenecut=0:pools=1:frame-threads=1:log-level=error"),
             sei_filter="39|40"),
        Peer("av1", "AV1 (libaom, cpu-used 4)", "libaom-av1", "obu", 63,
             ("-cpu-used", "4", "-crf", "{crf}", "-b:v", "0", "-g", "{gop}", "-keyint_min", "{gop}",
              "-threads", "1", "-row-mt", "0")),
        Peer("svtav1", "AV1 (SVT-AV1, preset 4)", "libsvtav1", "obu", 63,
             ("-preset", "4", "-crf", "{crf}", "-g", "{gop}", "-svtav1-params", "lp=1"), min_side=64),
        # Low delay, as a call codec runs: x264's zerolatency tune (no B-frames, no lookahead);
        # libaom without lag, at a constant quantiser (with -lag-in-frames 0 and -crf alone it
        # holds inter frames at one quantiser whatever the CRF); SVT-AV1's low-delay prediction
        # structure, which Debian's SVT-AV1 1.4 runs at preset 8 only.
        Peer("x264ld", "x264 (veryslow, zerolatency)", "libx264", "h264", 51,
             ("-preset", "veryslow", "-tune", "zerolatency", "-crf", "{crf}", "-g", "{gop}", "-keyint_min", "{gop}",
              "-sc_threshold", "0", "-threads", "1"), sei_filter="6", low_delay=True),
        Peer("av1ld", "AV1 (libaom, cpu-used 4, no lag, constant q)", "libaom-av1", "obu", 63,
             ("-cpu-used", "4", "-lag-in-frames", "0", "-crf", "{crf}", "-qmin", "{crf}", "-qmax", "{crf}", "-b:v", "0",
              "-g", "{gop}", "-keyint_min", "{gop}", "-threads", "1", "-row-mt", "0"), low_delay=True),
        Peer("svtav1ld", "AV1 (SVT-AV1, preset 8, low delay)", "libsvtav1", "obu", 63,
             ("-preset", "8", "-crf", "{crf}", "-g", "{gop}", "-svtav1-params", "lp=1:pred-struct=1"), min_side=64,
             low_delay=True),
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


@contextmanager
def ffmpeg_output(args: Sequence[str], what: str) -> Iterator[BinaryIO]:
    """Run ``ffmpeg ARGS`` (writing to ``-``) and give its standard output as a stream; what the
    reader leaves unread is drained, and a failure is a :class:`CompareError` naming ``what``."""
    cmd = [ffmpeg_path(), "-hide_banner", "-loglevel", "error", "-nostdin", *args]
    with tempfile.TemporaryFile() as errors:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=errors)
        try:
            yield proc.stdout
            while proc.stdout.read(1 << 16):
                pass
        finally:
            proc.stdout.close()
            status = proc.wait()
        if status != 0:
            errors.seek(0)
            tail = errors.read().decode(errors="replace").strip().splitlines()[-3:]
            raise CompareError(f"{what}: ffmpeg failed ({status}): {' | '.join(tail)}")


def peer_command(peer: Peer, reference: str | os.PathLike, crf: int | str, out: str | os.PathLike,
                 video_filter: str | None = None) -> list[str]:
    """The ffmpeg arguments (without the leading ``ffmpeg -y``) encoding one peer point, after
    ``video_filter`` (an ffmpeg ``-vf`` chain) where given."""
    vf = ["-vf", video_filter] if video_filter else []
    return ["-i", str(reference), *vf, *peer.encode_args(crf), "-f", peer.fmt, str(out)]


def strip_command(peer: Peer, src: str | os.PathLike, out: str | os.PathLike) -> list[str]:
    """The ffmpeg arguments removing the informational SEI from a raw stream (copy, no re-encode)."""
    return ["-f", peer.fmt, "-i", str(src), "-c", "copy", "-bsf:v", f"filter_units=remove_types={peer.sei_filter}",
            "-f", peer.fmt, str(out)]


def decode_command(peer: Peer, stream: str | os.PathLike, out: str | os.PathLike,
                   video_filter: str | None = None) -> list[str]:
    """The ffmpeg arguments decoding a raw stream to Y4M, every frame once, through
    ``video_filter`` where given."""
    vf = ["-vf", video_filter] if video_filter else []
    return ["-f", peer.fmt, "-i", str(stream), *vf, "-fps_mode", "passthrough", "-pix_fmt", "yuv420p",
            "-f", "yuv4mpegpipe", str(out)]


def peer_description(peer: Peer) -> dict:
    """The peer's label, CRF sweep and ffmpeg command lines (filters as placeholders), for the report."""
    out = {"label": peer.label, "max_crf": peer.max_crf, "crf_step": peer.crf_step, "min_crf": peer.min_crf,
           "min_side": peer.min_side,
           "encode": " ".join(["ffmpeg", *peer_command(peer, "REF.y4m", "CRF", f"OUT.{peer.fmt}", "ENCODE_FILTER")])}
    if peer.sei_filter:
        out["strip_info_sei"] = "ffmpeg " + " ".join(strip_command(peer, f"OUT.{peer.fmt}", f"STRIPPED.{peer.fmt}"))
    out["decode"] = "ffmpeg " + " ".join(decode_command(peer, f"STREAM.{peer.fmt}", "DEC.y4m", "DECODE_FILTER"))
    return out
