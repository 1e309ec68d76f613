"""codegen.sampling: the seed alone fixes the samples (SplitMix64 and float64 transforms in a fixed order)."""
from __future__ import annotations

import numpy as np
import pytest

from codegen.sampling import SampleStream

MASK = (1 << 64) - 1


def splitmix64(seed: int, n: int) -> list[int]:
    """An independent SplitMix64 in Python integers (Steele, Lea, Flood 2014; Vigna's reference C)."""
    out, x = [], seed & MASK
    for _ in range(n):
        x = (x + 0x9E3779B97F4A7C15) & MASK
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        out.append(z ^ (z >> 31))
    return out


def test_the_bits_are_splitmix64():
    # the reference generator's first output from seed 0, as published with it
    assert int(SampleStream(0)._next_raw(1)[0]) == 0xE220A8397B1DCDAF
    for seed in (0, 1, 20210335, 2**64 - 1):
        s = SampleStream(seed)
        got = [int(v) for v in s._next_raw(5)] + [int(v) for v in s._next_raw(3)]   # the stream continues
        assert got == splitmix64(seed, 8)


def test_uniform_values_are_exact_multiples_of_2_to_the_minus_53_in_range():
    u = SampleStream(7).uniform(0.0, 1.0, 10000)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert np.array_equal(u * 2.0**53, np.floor(u * 2.0**53))
    expected = np.array([(v >> 11) * 2.0**-53 for v in splitmix64(7, 10000)])
    assert np.array_equal(u, expected)
    v = SampleStream(7).uniform(-3.0, 5.0, (100, 2))
    assert v.shape == (100, 2) and v.min() >= -3.0 and v.max() < 5.0
    assert abs(float(np.mean(SampleStream(3).uniform(2.0, 4.0, 20000))) - 3.0) < 0.02


def test_normal_has_mean_and_spread_and_is_bounded():
    z = SampleStream(11).normal(0.5, 2.0, 50000)
    assert abs(float(z.mean()) - 0.5) < 0.05 and abs(float(z.std()) - 2.0) < 0.05
    assert float(np.abs(z - 0.5).max()) <= 12.0


def test_scalars_choice_and_the_same_seed_gives_the_same_samples():
    a, b = SampleStream(5), SampleStream(5)
    first = [a.uniform(1.0, 2.0), a.normal(), a.choice((3, 4, 5))]
    assert first == [b.uniform(1.0, 2.0), b.normal(), b.choice((3, 4, 5))]
    assert isinstance(SampleStream(5).uniform(1.0, 2.0), float)
    picks = {SampleStream(s).choice(("x", "y")) for s in range(40)}
    assert picks == {"x", "y"}
    with pytest.raises(ValueError, match="empty"):
        SampleStream(1).choice(())
