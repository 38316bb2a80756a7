"""The arithmetic coder of spec §1: exact round trips, the shortest code, bounded work on damage."""

from __future__ import annotations

import numpy as np
import pytest
from construct import ConstructError

from codec.bitstream.arith import ArithmeticDecoder, ArithmeticEncoder, MalformedCode, bin_cost, signed_cost
from codec.bitstream.contexts import PROBABILITIES
from codec.bitstream.params import frame_fields, pack_group, parse_group


def test_bins_and_values_round_trip_at_every_probability():
    rng = np.random.default_rng(5)
    probs = rng.integers(1, 256, 2000)
    bins = (rng.random(2000) * 256 >= probs).astype(int)  # bins drawn with their own probability
    values = np.concatenate([rng.integers(-3, 4, 300), rng.integers(-(1 << 24), 1 << 24, 20),
                             [(1 << 25) - 1, -(1 << 25) + 1]])
    context = PROBABILITIES["pose.intra"]
    enc = ArithmeticEncoder()
    for b, p in zip(bins, probs):
        enc.encode(int(b), int(p))
    for v in values:
        enc.encode_signed(int(v), context)
    data = enc.finish()
    dec = ArithmeticDecoder(data)
    assert [dec.decode(int(p)) for p in probs] == bins.tolist()
    assert [dec.decode_signed(context) for _ in values] == values.tolist()
    # The code is about the information content of its bins: within a few bytes of it.
    info = float(bin_cost(probs, bins).sum() + signed_cost(values, context).sum())
    assert info / 8 - 1 <= len(data) <= info / 8 + 4


def test_a_group_of_unchanged_frames_has_an_empty_code():
    zero = frame_fields(False, np.zeros(5, int), np.zeros((4, 4), int))
    assert pack_group([zero] * 6, 6, 6) == b""
    assert all(not f.intra and not f.pose.any() and not f.coeffs.any() for f in parse_group(b"", 6, "t"))


def test_a_value_beyond_the_codable_range_is_refused():
    with pytest.raises(ValueError, match="outside the codable range"):
        ArithmeticEncoder().encode_signed(1 << 25, PROBABILITIES["pose.intra"])
    with pytest.raises(ConstructError):
        pack_group([frame_fields(True, np.array([1 << 25, 0, 0, 0, 0]), np.zeros((4, 4), int))], 1, 1)


def test_a_magnitude_prefix_over_24_bins_is_rejected():
    """All-ones bytes decode every bin as 1: the prefix runs on, and the reader stops at 25."""
    with pytest.raises(MalformedCode):
        ArithmeticDecoder(b"\xff" * 16).decode_signed(PROBABILITIES["pose.intra"])


def test_signed_cost_is_the_information_content_of_the_bins():
    context = PROBABILITIES["pose.inter.0"]
    for v in (0, 1, -1, 2, 5, -9, 1000):
        z = int(np.log2(abs(v))) if v else 0
        expected = float(bin_cost(context[0], 0)) if v == 0 else (
            float(bin_cost(context[0], 1)) + 1 + sum(float(bin_cost(context[1 + min(j, 3)], 1)) for j in range(z))
            + float(bin_cost(context[1 + min(z, 3)], 0)) + z)
        assert float(signed_cost(np.array([v]), context)[0]) == pytest.approx(expected)
