"""A chunk's compiled statistics are NumPy's and math.fsum's numbers, bit for bit."""

import math

import numpy as np
import pytest

from pneubend_cli.analysis import chunk_sums

# Around NumPy's pairwise block (128) and its halving on multiples of eight, a run's chunk, a 30 s run.
SIZES = [*range(1, 140), 255, 256, 257, 1023, 1024, 1025, 2500, 15_000, 100_003]


def _expected(reference, angle):
    error = reference - angle
    mean = float(np.mean(error))
    return [mean, float(np.sum((error - mean) ** 2)), math.fsum(np.abs(error).tolist()),
            math.fsum(np.abs(reference).tolist()), float(error.max()), float(error.min())]  # fmt: skip


@pytest.mark.parametrize("size", SIZES)
def test_statistics_are_numpys_and_fsums_bit_for_bit(size):
    rng = np.random.default_rng(size)
    cases = [
        (rng.uniform(0, 60, size), rng.uniform(0, 60, size)),  # tracking-like
        (1e8 + rng.normal(0, 1, size), rng.normal(0, 1e-8, size)),  # a large offset: the pairwise order shows
        (rng.standard_cauchy(size) * 1e6, rng.standard_cauchy(size)),  # wide dynamic range: fsum's partials
    ]
    for reference, angle in cases:
        assert list(chunk_sums.chunk_statistics(reference, angle)) == _expected(reference, angle)


def test_exact_sums_round_half_even_across_partials():
    # math.fsum's own example: 1e-16 tips 1e16 + 1 over the halfway point, to 1e16 + 2.
    reference = np.array([1e-16, 1.0, 1e16])
    stats = chunk_sums.chunk_statistics(reference, np.zeros(3))
    assert stats[chunk_sums.ABS_REFERENCE_SUM] == math.fsum([1e-16, 1.0, 1e16]) == 1e16 + 2
    assert sum([1e-16, 1.0, 1e16]) != 1e16 + 2  # a plain sum would not


def test_a_non_finite_value_makes_the_sum_that_value():
    stats = chunk_sums.chunk_statistics(np.array([1.0, np.inf, 2.0]), np.zeros(3))
    assert stats[chunk_sums.ABS_REFERENCE_SUM] == np.inf
    stats = chunk_sums.chunk_statistics(np.array([1.0, np.nan, 2.0]), np.zeros(3))
    assert np.isnan(stats[chunk_sums.ABS_REFERENCE_SUM])
