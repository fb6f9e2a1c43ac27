"""The compiled intrinsics the log's formatter is built on, against exact arithmetic."""

from fractions import Fraction

import numpy as np
from numba import njit

from pneubend_cli.machine_ops import fused_multiply_add, leading_zero_bits, load_word, store_word


@njit
def _product_errors(a, b):
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = fused_multiply_add(a[i], b[i], -(a[i] * b[i]))
    return out


@njit
def _leading_zeros(words):
    out = np.empty(words.size, dtype=np.uint64)
    for i in range(words.size):
        out[i] = leading_zero_bits(words[i])
    return out


@njit
def _store_then_load(buffer, at, word):
    store_word(buffer, at, word)
    return load_word(buffer, at)


def test_fused_multiply_add_gives_the_exact_rounding_error_of_a_product():
    rng = np.random.default_rng(7)
    a, b = rng.normal(0, 1e3, 2000), rng.normal(0, 1e-3, 2000)
    errors = _product_errors(a, b)
    exact = [Fraction(x) * Fraction(y) - Fraction(x * y) for x, y in zip(a, b)]
    assert [Fraction(e) for e in errors] == exact
    assert any(e != 0 for e in exact)


def test_leading_zero_bits_of_every_power_of_two_and_its_neighbours():
    powers = np.array([2**n for n in range(64)], dtype=np.uint64)
    words = np.concatenate([powers, powers - np.uint64(1), [np.uint64(2**64 - 1)]])
    expected = [64 - int(w).bit_length() for w in words]
    assert _leading_zeros(words).tolist() == expected


def test_a_word_is_stored_at_any_offset_least_significant_byte_first_and_nothing_beside_it():
    word = np.uint64(int.from_bytes(b"pneubend", "little"))
    for at in range(9):
        buffer = np.zeros(24, dtype=np.uint8)
        assert _store_then_load(buffer, at, word) == word
        assert bytes(buffer) == bytes(at) + b"pneubend" + bytes(16 - at)
