"""Measure the probabilities of the arithmetic coder's contexts (codec/bitstream/contexts.py).

    .venv/bin/python tools/param_contexts.py [--data DIR] [--clips NAME ...] [--modes MODE ...]

Encodes each clip at the default settings in appearance and in model mode, counts the
bins of every context in its FRAME params and keyframe fits, and prints the table of
``codec/bitstream/contexts.py``: for each context and bin, the probability of a 0 in 1/256 by
Laplace's rule of succession, round(256 (n0 + 1) / (n0 + n1 + 2)), held within 1-255.  It also
prints what the clips' parameters cost under the current table and under the measured one, in
all and by mode.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.bitstream.arith import PROB_BITS, SIGNED_PROBABILITIES, BinTally, bin_cost  # noqa: E402
from codec.bitstream.contexts import PROBABILITIES  # noqa: E402
from codec.bitstream.params import level_frames, parse_fit  # noqa: E402
from codec.bitstream.reader import FcbReader  # noqa: E402
from codec.bitstream.syntax import FitPayload, ModelGroup, parse_payload  # noqa: E402
from codec.bitstream.walk import FramePacket, KeyframePacket, walk_packets  # noqa: E402
from codec.encoder import encode  # noqa: E402

CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")
#: The modes whose parameters the table serves: both send FRAME packets with the same contexts,
#: model mode every third frame's levels (its level interval), appearance mode every frame's.
MODES = ("appearance", "model")


def tally_stream(path: Path, tally: BinTally) -> None:
    """Add the bins of a MODEL stream's fits and FRAME params (after face keyframes) to ``tally``."""
    with FcbReader(path) as reader:
        face = False
        for event in walk_packets(reader):
            if isinstance(event, KeyframePacket):
                face = bool(event.keyframe.fit)
                if face:
                    FitPayload.build(parse_fit(event.keyframe.fit, reader.name), arith_encoder=lambda: tally)
            elif isinstance(event, FramePacket) and face:
                n = len(level_frames(len(event.numbers), reader.header.level_interval))
                frames = parse_payload(ModelGroup, event.params, reader.name, "frame parameters", coded_count=n)
                ModelGroup.build(frames, coded_count=n, arith_encoder=lambda: tally)


def measured_table(tally: BinTally) -> dict[str, tuple[int, ...]]:
    """Each context's probabilities of a 0 bin, in 1/256 (Laplace's rule, within 1-255)."""
    table = {}
    for context in sorted({c for c, _ in tally.counts} | set(PROBABILITIES)):  # 128 where never counted
        size = (len(PROBABILITIES[context]) if context in PROBABILITIES
                else SIGNED_PROBABILITIES if context in tally.signed else 1)
        row = []
        for k in range(size):
            n0, n1 = tally.counts.get((context, k), [0, 0])
            row.append(min(255, max(1, round((1 << PROB_BITS) * (n0 + 1) / (n0 + n1 + 2)))))
        table[context] = tuple(row)
    return table


def cost(tally: BinTally, table: dict[str, tuple[int, ...]]) -> float:
    """Bits of the tallied context bins under ``table`` (sign and suffix bits left out)."""
    return sum(n0 * float(bin_cost(table[c][k], 0)) + n1 * float(bin_cost(table[c][k], 1))
               for (c, k), (n0, n1) in tally.counts.items())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data", help="folder of the clips")
    parser.add_argument("--clips", nargs="+", default=CLIPS, help="clip names (without .y4m)")
    parser.add_argument("--modes", nargs="+", default=MODES, choices=MODES, help="fc-encode modes to count")
    args = parser.parse_args()
    tally, tallies = BinTally(), {mode: BinTally() for mode in args.modes}
    with tempfile.TemporaryDirectory() as tmp:
        for clip in args.clips:
            for mode in args.modes:
                out = Path(tmp) / f"{clip}.{mode}.fcb"
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    encode(args.data / f"{clip}.y4m", out, mode=mode)
                tally_stream(out, tallies[mode])
                tally_stream(out, tally)
    table = measured_table(tally)
    print(f"# context bins of {', '.join(args.clips)}: {cost(tally, PROBABILITIES):.0f} bits under the current "
          f"table, {cost(tally, table):.0f} under the measured one")
    for mode, counted in tallies.items():
        print(f"#   {mode} mode: {cost(counted, PROBABILITIES):.0f} and {cost(counted, table):.0f} bits")
    print("PROBABILITIES = {")
    for context, row in table.items():
        print(f'    "{context}": {row},')
    print("}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
