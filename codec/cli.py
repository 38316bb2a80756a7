"""The command-line tools: thin wrappers that parse arguments and call the codec's API.

Every tool prints warnings as one line each on stderr, and turns an error the user or the
system can cause — a :class:`codec.errors.CodecError`, or an operating-system error such as a
full disk — into one line on stderr naming the file and the problem, with exit status 2 and no
partial output file (outputs go through :class:`codec.files.atomic.OutputFiles`).  An output
that is one of the inputs, or a closed standard input or output a command needs, is refused the
same way.  SIGINT, SIGTERM and SIGHUP remove the unfinished outputs and exit with 128 + the
signal's number (130, 143, 129); a reader that closes the pipe ends the command quietly with
141, the status of a command that SIGPIPE ended (as ``yes | head`` shows it).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import warnings
from typing import Callable, Sequence

from codec import __version__
from codec.bitstream.syntax import MAX_GROUP_FRAMES
from codec.encoding.config import (
    DEFAULT_INTRA_PERIOD,
    DEFAULT_PARAM_QUALITY,
    DEFAULT_RATE_BITS_PER_PIXEL,
    MAX_RATE_KBPS,
    MODES,
    PACKET_MS,
    RECOVERY_PERIOD_S,
    EncoderConfig,
)
from codec.encoding.pictures import DEFAULT_QUALITY, crf_for_quality
from codec.encoding.pose_search import DEFAULT_ROUNDS
from codec.errors import CodecError, CodecWarning
from codec.files.atomic import STDOUT_NAME, OutputFiles, atomic_output, check_stdout, write_errors_named
from codec.files.interrupts import stop_signals_raise
from codec.files.targets import refuse_input_as_output

#: Exit status after a closed pipe: 128 + SIGPIPE, what a shell shows for `yes` in `yes | head`.
BROKEN_PIPE_STATUS = 128 + signal.SIGPIPE


def _say(prog: str, message: object) -> None:
    """One line on stderr; nothing where stderr is closed or gone (a hung-up terminal)."""
    if sys.stderr is None:
        return  # print(file=None) would write to stdout, into the command's output
    try:
        print(f"{prog}: {message}", file=sys.stderr, flush=True)
    except OSError:
        pass


def _hold_closed_descriptors() -> None:
    """Open /dev/null on descriptor 0, 1 or 2 where it is closed.

    Otherwise the next file opened takes that number, and whatever writes "to stdout" below
    Python (a library, ffmpeg) would write into it.  ``sys.stdin``/``sys.stdout`` stay None,
    which is how a command knows the stream was closed.
    """
    for descriptor in (0, 1, 2):
        try:
            os.fstat(descriptor)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != descriptor:
                os.dup2(null, descriptor)
                os.close(null)


def _print(text: str) -> None:
    """Print a line of the command's result; an error writing it names standard output."""
    with write_errors_named(STDOUT_NAME):
        print(text)


def _os_error_line(exc: OSError) -> str:
    return f"{exc.filename}: {exc.strerror}" if exc.filename is not None else str(exc.strerror or exc)


def _run(prog: str, main: Callable[[argparse.Namespace], int], parser: argparse.ArgumentParser, argv) -> int:
    args = parser.parse_args(argv)

    def show(message, category, filename, lineno, file=None, line=None):
        _say(prog, f"warning: {message}")

    warnings.showwarning = show
    _hold_closed_descriptors()
    try:
        with stop_signals_raise():
            status = main(args)
            if sys.stdout is not None:
                with write_errors_named(STDOUT_NAME):
                    sys.stdout.flush()  # a full disk under `> FILE` shows here, not at exit
        return status
    except CodecError as exc:
        _say(prog, exc)
        return 2
    except BrokenPipeError:
        # The reader went away (e.g. `fc-decode x.fcb -o - | head`): stop quietly, and keep
        # Python's flush of stdout at exit from failing again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
        return BROKEN_PIPE_STATUS
    except KeyboardInterrupt as exc:  # codec.files.interrupts.Interrupted for every stopping signal
        signum = getattr(exc, "signum", signal.SIGINT)
        _say(prog, f"interrupted by {signal.Signals(signum).name}")
        return 128 + signum
    except OSError as exc:
        _say(prog, _os_error_line(exc))
        return 2


def _int_in(lo: int, hi: int | None) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{value} is outside {lo}-{hi if hi is not None else 'any'}")
        return value

    return parse


def _float_in(hi: float, unit: str = "", zero: bool = False) -> Callable[[str], float]:
    """argparse type of a number in (0, hi], or [0, hi] with ``zero``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
        if not (0 <= value if zero else 0 < value) or not value <= hi:
            exclusive = "" if zero else " (exclusive of 0)"
            raise argparse.ArgumentTypeError(f"{text} is outside 0-{hi:g}{unit}{exclusive}")
        return value

    return parse


_positive_float = _float_in(MAX_RATE_KBPS)
_seconds_or_zero = _float_in(3600, " s", zero=True)
_quality = _int_in(1, 100)
_percent = _int_in(0, 100)
_positive = _int_in(1, None)


def _box(text: str) -> tuple[int, int, int, int]:
    try:
        x0, y0, x1, y1 = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not x0,y0,x1,y1") from None
    return x0, y0, x1, y1


def _parser(prog: str, description: str, example: str | None = None) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=description, epilog=example and f"Example: {example}")
    p.add_argument("--version", action="version", version=f"%(prog)s (facecodec) {__version__}")
    return p


def _load_init(path: str | None) -> dict | None:
    """The hand-given initial points of ``--init`` (format: :func:`codec.analysis.face_tracker.load_init`)."""
    if path is None:
        return None
    from codec.analysis.face_tracker import load_init

    return load_init(path)


def encode_parser() -> argparse.ArgumentParser:
    p = _parser("fc-encode", "Encode a Y4M clip of a talking head into a .fcb stream.",
                "ffmpeg -i talk.mp4 -f yuv4mpegpipe - | fc-encode - talk.fcb")
    p.add_argument("input", help="input .y4m (8-bit 4:2:0; 4:4:4, 4:2:2 and mono are converted), or - for stdin")
    p.add_argument("output", nargs="?", help="output .fcb path (written only when complete), or - for stdout; "
                   "or give it with -o")
    p.add_argument("-o", "--output", dest="output_option", metavar="OUT.fcb", help="the output, as the second argument")
    p.add_argument(
        "--mode",
        choices=MODES,
        default="appearance",
        help="appearance: track the face, send pose and contour parameters every frame and base pictures "
        "(AV1) at a reduced frame rate; the face model animates the latest picture in between. "
        "model: the thesis's mode, one keyframe animated by the parameters alone. "
        "freeze: send the keyframe only, every frame repeats it (the baseline). Default: %(default)s",
    )
    p.add_argument(
        "--rate",
        type=_positive_float,
        metavar="KBPS",
        help="appearance mode: target total rate in kbit/s, keyframes included, over the clip (default: "
        f"{DEFAULT_RATE_BITS_PER_PIXEL * 176 * 144 * 30 / 1000:.0f} kbit/s for QCIF at 30 fps, in proportion to "
        "pixels and frame rate); the closing summary prints the rate reached, and says why where it is more "
        "than 10 %% off: over where the keyframe and parameters alone take more, or on a clip too short to "
        "repay its keyframe; under on a short clip whose face costs less than the base layer's first quality "
        "expects",
    )
    p.add_argument("--recovery-period", type=_seconds_or_zero, metavar="S",
                   help="appearance mode: a recovery point in the base layer every S seconds, so that a lost packet "
                   "costs at most about S seconds of base pictures; 0: none.  Default: every "
                   f"{RECOVERY_PERIOD_S:g} s where the base layer codes half-size pictures (rates under about 5 "
                   "kbit/s at 30 fps, QCIF's default among them), where they cost nothing measurable, and none "
                   "at full size, where one a second costs 1 dB of face PSNR at CIF (docs/failure.md)")
    p.add_argument(
        "--quality",
        type=_percent,
        metavar="Q",
        help="parameter quality 0-100 (appearance and model modes): every 25 points halve the quantiser steps of pose "
        f"and contours; default {DEFAULT_PARAM_QUALITY} (24 mrad, 1.5 px, 3 px)",
    )
    p.add_argument(
        "--intra-period",
        type=_positive,
        metavar="N",
        help="appearance and model modes: code the parameters absolutely at least every N frames, so a lost packet "
        f"disturbs at most N frames (default {DEFAULT_INTRA_PERIOD}; in model mode only every third frame carries "
        "levels, so at most that often)",
    )
    p.add_argument("--face", type=_int_in(0, None), metavar="N",
                   help="appearance and model modes: with several faces in the picture, code the N-th largest "
                   "(default 0: the largest)")
    p.add_argument(
        "--frames-per-packet",
        type=_int_in(1, MAX_GROUP_FRAMES),
        metavar="N",
        help=f"frames grouped in one FRAME packet, 1-{MAX_GROUP_FRAMES} (default: {PACKET_MS} ms of frames, "
        "6 at 30 fps); a lost packet loses its frames",
    )
    p.add_argument("--init", metavar="FILE.json", help="initial feature points given by hand (format: docs/design.md)")
    p.add_argument("--trace", metavar="FILE.jsonl", help="write one JSON object per frame: points, pose, contours "
                   "(appearance and model modes)")
    p.add_argument("--overlay", metavar="FILE.y4m", help="write the input with snakes, feature points and wireframe "
                   "drawn on it (appearance and model modes)")
    p.add_argument(
        "--keyframe-quality",
        type=_quality,
        metavar="Q",
        help="model and freeze modes: quality of the keyframe picture, 1-100, mapped to AV1 CRF "
        f"round(63 (100 - Q) / 99) (default {DEFAULT_QUALITY}: CRF {crf_for_quality(DEFAULT_QUALITY)})",
    )
    p.add_argument(
        "--pose-search",
        type=_int_in(0, None),
        metavar="N",
        help="appearance and model modes: render candidate poses as the decoder will and code the best match, moving "
        "at most N quantiser steps from the tracked or previous pose (0: only choose between those two); "
        f"default {DEFAULT_ROUNDS}",
    )
    p.add_argument("--no-pose-search", action="store_true", help="appearance and model modes: code the tracked pose "
                   "as measured (faster)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary line")
    return p


def _encode_config(args: argparse.Namespace) -> EncoderConfig:
    """The encoder configuration of fc-encode's flags.  The mode's options default to None here
    (EncoderConfig's defaults apply), so a flag the mode does not take is refused where given."""
    options = {"rate": args.rate, "recovery_period": args.recovery_period, "keyframe_quality": args.keyframe_quality,
               "quality": args.quality,
               "intra_period": args.intra_period, "frames_per_packet": args.frames_per_packet, "face": args.face,
               "search_rounds": args.pose_search, "init": _load_init(args.init)}
    options = {k: v for k, v in options.items() if v is not None}
    if args.no_pose_search:
        options["search_rounds"] = None
    return EncoderConfig(mode=args.mode, **options)


def _output(args: argparse.Namespace, kind: str) -> str:
    """The one output of a command that takes it as an argument or as ``-o`` (``kind``: its name
    in the message, e.g. OUT.fcb)."""
    if args.output is not None and args.output_option is not None:
        raise CodecError(f"give the output once: {args.output} or -o {args.output_option}")
    output = args.output if args.output is not None else args.output_option
    if output is None:
        raise CodecError(f"give the output: {kind} after the input, or -o {kind}")
    return output


def _overshoot_cause(summary) -> str:
    """Why an appearance stream came out over its ``--rate``: what it spent beside its base
    pictures alone, or the budget line's allowances (codec.encoding.appearance)."""
    from codec.encoding.appearance import KEYFRAME_LOAN_S, MAX_KEYFRAME_LOAN_S

    seconds = summary.frames / summary.fps
    if 8 * (summary.total_bytes - summary.bytes_by_component.get("base", 0)) > summary.target_bit_rate * seconds:
        return "the keyframe and the parameters alone take that much here"
    return (f"the budget lets a stream run ahead of its target by a keyframe, for {KEYFRAME_LOAN_S:g}-"
            f"{MAX_KEYFRAME_LOAN_S:g} s after it, "
            f"and by one base picture, which weighs most on a clip as short as this ({seconds:.1f} s)")


def _encode(args: argparse.Namespace) -> int:
    from codec.encoder import encode

    args.output = _output(args, "OUT.fcb")
    if args.mode == "freeze" and (args.trace is not None or args.overlay is not None):
        raise CodecError("--trace and --overlay need --mode appearance or model: a freeze stream tracks nothing")
    refuse_input_as_output([args.input, args.init], [args.output, args.trace, args.overlay])
    summary = encode(args.input, args.output, _encode_config(args), trace=args.trace, overlay=args.overlay,
                     quiet=args.quiet)
    if not args.quiet:
        _say("fc-encode", f"{args.output}: {summary.line()}")
        if summary.target_kbps is not None and summary.kbps > 1.1 * summary.target_kbps:
            _say("fc-encode", f"warning: {summary.kbps:.2f} kbit/s is over the {summary.target_kbps:g} kbit/s "
                 f"asked for: {_overshoot_cause(summary)}; --mode model goes lower")
        elif summary.target_kbps is not None and summary.kbps < 0.9 * summary.target_kbps:
            _say("fc-encode", f"note: {summary.kbps:.2f} kbit/s is under the {summary.target_kbps:g} kbit/s asked "
                 "for: these base pictures cost less than the quality they were coded at was planned for, and the "
                 "stream had not saved enough for a finer keyframe (a longer call does; the first quality leans "
                 "coarse, since one too fine holds back the motion that follows: docs/appearance.md)")
    return 0


def decode_parser() -> argparse.ArgumentParser:
    p = _parser("fc-decode", "Decode a .fcb stream to Y4M with the source's frame rate, aspect and chroma siting.",
                "fc-decode talk.fcb -o - | ffplay -")
    p.add_argument("input", help="input .fcb, or - for stdin")
    p.add_argument("-o", "--output", help="output .y4m, or - for stdout (default: the input with .y4m)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return p


def _decode(args: argparse.Namespace) -> int:
    from codec.decoder import decode_to_file

    output = args.output
    if output is None:
        if args.input == "-":
            raise CodecError("<stdin>: give -o OUT.y4m (or -o -) when reading from stdin")
        output = os.path.splitext(args.input)[0] + ".y4m"
    refuse_input_as_output([args.input], [output])
    decode_to_file(args.input, output, quiet=args.quiet)
    return 0


def peer_names(text: str) -> list[str]:
    """argparse type of a peer list: ``x264,av1`` or ``all`` (:func:`codec.bench.peers.parse_peers`)."""
    from codec.bench.peers import parse_peers

    try:
        return parse_peers(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def report_parser() -> argparse.ArgumentParser:
    from codec.bench.peers import PEERS

    p = _parser("fc-report", "Bitrate by component, and PSNR/SSIM of a .fcb stream against its reference clip.")
    p.add_argument("reference", help="the original .y4m")
    p.add_argument("stream", nargs="?", help="the .fcb stream (not needed with --compare)")
    p.add_argument("--decoded", metavar="OUT.y4m", help="an existing decode of the stream (default: decode it here)")
    p.add_argument("--box", type=_box, metavar="x0,y0,x1,y1", help="face region for face-region PSNR (end-exclusive)")
    p.add_argument("--json", action="store_true", help="print the full report as JSON (its keys: docs/report.md)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw per-frame PSNR and bits to a PNG (with --compare: the RD curves)")
    p.add_argument("--perceptual", action="store_true",
                   help="also MS-SSIM and VMAF on the frame and in the face box, and PSNR of U and V in the box "
                        "(VMAF takes about 20 ms a QCIF frame)")
    p.add_argument("--side-by-side", metavar="OUT.y4m", help="also write reference | decode as one Y4M video")
    g = p.add_argument_group("peer comparison (needs ffmpeg with libx264, libx265, libaom-av1, libsvtav1)")
    g.add_argument("--compare", type=peer_names, metavar="PEERS",
                   help=f"encode REF with fc over a quality sweep and with these peers ({','.join(PEERS)} or all) "
                        "over CRF x frame rate (1/1 to 1/12) x size (1, 1/2, 1/4), brought back to REF's rate and "
                        "size; report each peer's envelopes (every configuration, and conversational: >= 10 fps "
                        "and >= half size) against fc's curves, BD-rate/BD-PSNR on PSNR, MS-SSIM and VMAF, with "
                        "the configuration of every point (the STREAM argument is then optional)")
    g.add_argument("--landmarks", metavar="FILE.npz",
                   help="landmarks for the face box (default: REF.landmarks.npz beside REF, if any; --box wins)")
    g.add_argument("--frames", type=_positive, metavar="N", help="compare on the first N frames only")
    g.add_argument("--compare-dir", metavar="DIR",
                   help="keep the encoded streams here (default: a temporary folder, removed)")
    g.add_argument("--markdown", metavar="FILE.md", help="also write the comparison as Markdown")
    g.add_argument("--strip", metavar="FILE.png",
                   help="draw the first, middle, last and fc's worst face-PSNR frame: reference | fc | each peer's "
                        "envelope point nearest fc's rate, labelled")
    g.add_argument("--rate-plot", metavar="FILE.png", help="draw the cumulative kbit/s over time")
    g.add_argument("--jobs", type=_positive, default=os.cpu_count() or 1, metavar="N",
                   help="encode and measure in N processes (default: one per core, %(default)s)")
    return p


def _compare(args: argparse.Namespace) -> int:
    from codec.bench.compare import compare
    from codec.bench.rd_markdown import format_markdown
    from codec.bench.rd_plot import plot_rate_over_time, plot_rd

    if args.stream:
        warnings.warn(f"{args.stream}: ignored with --compare (fc is encoded over its quality sweep)", CodecWarning)

    def progress(msg: str) -> None:
        _say("fc-report", msg)

    result = compare(args.reference, args.compare, box=args.box, landmarks=args.landmarks, frames=args.frames,
                     jobs=args.jobs, workdir=args.compare_dir, strip=args.strip, progress=progress)
    if args.plot:
        plot_rd(result, args.plot)
    if args.rate_plot:
        plot_rate_over_time(result, args.rate_plot)
    if args.markdown:
        here = os.path.dirname(os.path.abspath(args.markdown))
        links = {k: os.path.relpath(v, here) if v else None for k, v in
                 (("plot", args.plot), ("strip", args.strip), ("rate_plot", args.rate_plot))}
        with atomic_output(args.markdown) as stream:
            stream.write(format_markdown(result, heading="#", **links).encode())
    _print(json.dumps(result, indent=1) if args.json else format_markdown(result).rstrip("\n"))
    return 0


def _report(args: argparse.Namespace) -> int:
    from codec.report.report import format_report, measure, plot_report
    from codec.report.side_by_side import side_by_side

    check_stdout()
    refuse_input_as_output([args.reference, args.stream, args.decoded, args.landmarks],
                           [args.plot, args.markdown, args.strip, args.rate_plot, args.side_by_side])
    if args.compare:
        return _compare(args)
    if args.stream is None:
        raise CodecError("give the .fcb stream to report on, or --compare PEERS")
    with OutputFiles() as outputs:
        plot = outputs.open(args.plot) if args.plot else None  # opened first: a bad path fails before the work
        report = measure(args.reference, args.stream, decoded=args.decoded, box=args.box, perceptual=args.perceptual)
        if plot is not None:
            plot_report(report, plot)
    if args.side_by_side:
        side_by_side(args.reference, args.stream, args.side_by_side, decoded=args.decoded)
    _print(json.dumps(report, indent=1) if args.json else format_report(report))
    return 0


def inspect_parser() -> argparse.ArgumentParser:
    p = _parser("fc-inspect",
                "List the packets of a .fcb stream, one JSON object per line (offset, type, size, fields).")
    p.add_argument("input", help="input .fcb, or - for stdin")
    return p


def _inspect(args: argparse.Namespace) -> int:
    from codec.report.packet_listing import inspect_packets

    check_stdout()
    for row in inspect_packets(args.input):
        _print(json.dumps(row))
    return 0


def synth_parser() -> argparse.ArgumentParser:
    p = _parser("fc-synth", "Render a talking head with a known pose trajectory from a real face picture, "
                "and write its ground truth beside it (formats: docs/report.md, fc-synth).")
    p.add_argument("texture", help="a face picture: PNG/JPEG, or a .y4m (see --frame)")
    p.add_argument("output", nargs="?", help="output .y4m (the ground truth goes to OUTPUT with .truth.json); "
                   "or give it with -o")
    p.add_argument("-o", "--output", dest="output_option", metavar="OUT.y4m", help="the output, as the second argument")
    p.add_argument("--trajectory", required=True, metavar="FILE.json", help="poses and contour motion per frame")
    p.add_argument("--frame", type=_int_in(0, None), default=0, help="frame of a .y4m texture to use (default 0)")
    p.add_argument("--init", metavar="FILE.json", help="initial feature points by hand, as fc-encode --init")
    p.add_argument("--fcb", metavar="OUT.fcb", help="also encode the ground-truth parameters as a stream (no tracking)")
    p.add_argument("--quality", type=_percent, default=DEFAULT_PARAM_QUALITY, metavar="Q",
                   help="parameter quality of --fcb")
    p.add_argument("--keyframe-quality", type=_quality, default=DEFAULT_QUALITY, metavar="Q",
                   help="keyframe quality of --fcb")
    return p


def _synth(args: argparse.Namespace) -> int:
    from codec.report.synth import (
        encode_truth,
        fit_texture,
        load_texture,
        write_synthetic,
    )

    args.output = _output(args, "OUT.y4m")
    truth_path = os.path.splitext(args.output)[0] + ".truth.json"
    refuse_input_as_output([args.texture, args.trajectory, args.init], [args.output, truth_path, args.fcb])
    try:
        with open(args.trajectory, encoding="utf-8") as stream:
            trajectory = json.load(stream)
    except (OSError, ValueError) as exc:
        raise CodecError(f"{args.trajectory}: cannot read the trajectory ({exc})") from None
    texture = load_texture(args.texture, args.frame)
    fit = fit_texture(texture, _load_init(args.init))
    truth = write_synthetic(texture, fit, trajectory, args.output, truth_path)
    if args.fcb:
        encode_truth(texture, fit, trajectory, args.fcb, quality=args.quality, keyframe_quality=args.keyframe_quality)
    _say("fc-synth", f"{args.output}: {truth['frames']} frames at {truth['fps']} fps")
    return 0


def synth_main(argv: Sequence[str] | None = None) -> int:
    return _run("fc-synth", _synth, synth_parser(), argv)


def encode_main(argv: Sequence[str] | None = None) -> int:
    return _run("fc-encode", _encode, encode_parser(), argv)


def decode_main(argv: Sequence[str] | None = None) -> int:
    return _run("fc-decode", _decode, decode_parser(), argv)


def report_main(argv: Sequence[str] | None = None) -> int:
    return _run("fc-report", _report, report_parser(), argv)


def inspect_main(argv: Sequence[str] | None = None) -> int:
    return _run("fc-inspect", _inspect, inspect_parser(), argv)
