"""Rows of float64 as CSV text that reads back as the same float64 values, formatted in compiled code.

Why not a library: the log is written while the loop runs, and on a two-core machine the
writer has one core to keep pace with the loop on the other. Arrow's C++ CSV writer
(about 140 ns a value with its shortest-exact floats), orjson and polars (about 60 ns a
value) all format slower than the loop makes rows (about 45 ns a value's share of a
tick, `benchmarks/bench_log.py`); this formats in about 33 ns a value, without the
interpreter lock, so the log's writer thread keeps pace beside the loop.

Each value is written with the fewest significant digits, up to 17, that read back as
the same float64, laid out as Python's ``repr`` lays it out: positional for decimal
exponents -4 to 15 (``25.0``, ``0.0012``), else ``1.5e-07``; ``nan``, ``inf``, ``-inf``.
The candidates are the value rounded to 15 and to 16 digits (trailing zeros dropped, so
``0.3`` stays ``0.3``) and the correctly rounded 17, which always read back (Goldberg
1991, Theorem 15). So the text is Python's ``repr`` of the value, except where a
candidate lies within MARGIN (1e-12 of the half gap) of the boundary of exactness, or on
it: there a longer exact text is written. The first is about one value in 10^12; the
second, a tie, which only values beyond 2^53 = 9.0e15 can meet (1e23 for one), is
common from 2^53 to 2^57 (one value in ten there) and rare above. Subnormal values
(below 2.2e-308), whose precision is lower, get 15 to 17 digits where fewer would do.
Never fewer than exactness needs: the arithmetic's error, at most about 1e-14 of the half
gap, is well inside MARGIN.

How: the value is scaled by the power of ten that brings it to 17 integer digits in
double-double arithmetic (an exact product by fused multiply-add, 10^k from an exact
table), which fixes each candidate's distance from the value to about 1e-32 relatively,
against half the gap to the neighbouring float64s. The choice among the candidates is
made without branches (which digit count wins is as good as random, and a mispredicted
branch costs more than the arithmetic). The kept digits, padded to 17 with zeros, become
ASCII eight at a time in a 64-bit word (SWAR: the word's lanes split 8 digits into 4, 2,
then 1 at once), and the words are stored whole, a decimal point opened in them by a
shifted second store, so a value costs a handful of stores rather than one per byte.
"""

from fractions import Fraction

import numpy as np

from pneubend_cli.compiled import njit
from pneubend_cli.machine_ops import fused_multiply_add, leading_zero_bits, load_word, store_word

# Decimal exponents k of the scale table's 10^k. Beyond K_TINY (tiny values) the table holds
# 10^k * 2^-SHIFT and the value is multiplied by 2^SHIFT, below K_HUGE (huge values) the reverse:
# exact powers of two that keep every factor and product inside the float64 range.
K_MIN, K_MAX = -310, 345
K_TINY, K_HUGE = 300, -280
SHIFT = 200
# The longest value text: sign, 17 digits, point, "e-308". A value is written in whole 8-byte words,
# which may reach up to SLACK_BYTES past its text (what follows overwrites them).
MAX_VALUE_CHARS = 24
SLACK_BYTES = 40
# A candidate closer than this (relative to the half gap) to the boundary of exactness counts as inexact.
MARGIN = 1e-12
# Fixed-decimal time: at most this many decimals, and below 10^17 once scaled by them.
MAX_TIME_DECIMALS = 16


def _scale_table() -> np.ndarray:
    """Rows k - K_MIN for K_MIN <= k <= K_MAX: 2^s, and 10^k * 2^-s as double-double hi, lo, exactly."""
    table = np.empty((K_MAX - K_MIN + 1, 3))
    for i, k in enumerate(range(K_MIN, K_MAX + 1)):
        shift = SHIFT if k > K_TINY else (-SHIFT if k < K_HUGE else 0)
        exact = Fraction(10) ** k / Fraction(2) ** shift
        table[i, 0] = 2.0**shift
        table[i, 1] = float(exact)
        table[i, 2] = float(exact - Fraction(table[i, 1]))
    return table


def _ascii_word(text: bytes) -> np.uint64:
    """Up to 8 ASCII bytes as the uint64 whose store writes them in order."""
    return np.uint64(int.from_bytes(text.ljust(8, b"\0"), "little"))


SCALE = _scale_table()
POWERS_OF_TEN = np.array([10**i for i in range(20)], dtype=np.uint64)
# Unsigned arithmetic throughout: numba divides a uint64 by a constant with a multiply, and an
# unsigned index needs no wrap-around of negative indices. (A uint64 meeting a signed int makes a
# float64 in numba, so every constant is a uint64.)
ZERO, ONE, TWO, THREE, EIGHT, NINE, TEN = (np.uint64(n) for n in (0, 1, 2, 3, 8, 9, 10))
SIXTEEN, SEVENTEEN, THIRTY_TWO, SIXTY_THREE = (np.uint64(n) for n in (16, 17, 32, 63))
HUNDRED, TEN_THOUSAND, HUNDRED_MILLION = np.uint64(100), np.uint64(10**4), np.uint64(10**8)
TEN_TO_16, TEN_TO_17 = np.uint64(10**16), np.uint64(10**17)
SIGNIFICAND_BITS = np.uint64(2**52 - 1)
HIDDEN_BIT = np.uint64(2**52)
EXPONENT_BITS = np.uint64(0x7FF)
# Eight digit values (0-9) in the bytes of a word become their ASCII characters.
ASCII_ZEROS = _ascii_word(b"00000000")
NAN_TEXT, INF_TEXT, ZERO_TEXT = _ascii_word(b"nan"), _ascii_word(b"inf"), _ascii_word(b"0.0")
ZERO_POINT = _ascii_word(b"0.000000")  # "0." and the zeros of 0.0001 to 0.1


def row_text_bytes(columns: int) -> int:
    """Bytes of `out` a row of `columns` values needs at most, separators and newline included."""
    return columns * (MAX_VALUE_CHARS + 1) + SLACK_BYTES


def format_rows(rows: np.ndarray, time_decimals: int | None, out: np.ndarray) -> int:
    """Write `rows` as CSV lines into `out`; returns the bytes written.

    Parameters
    ----------
    rows : numpy.ndarray
        Ticks x columns, float64.
    time_decimals : int or None
        With a whole number d from 0 to 16, the first column (a time >= 0, below 10^(17 - d)) is
        written with d fixed decimals: the whole number nearest to time * 10^d as float64 computes
        it (for a tick's time, the tick exactly), a point before its last d digits.
    out : numpy.ndarray
        Writable, uint8, 1-d and contiguous, at least ``len(rows) * row_text_bytes(columns)``
        bytes (the formatter stores whole words there without bounds checks, so this is checked
        first).

    Returns
    -------
    int
        The bytes of `out` that hold the lines; what lies past them is scratch.
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if rows.ndim != 2 or rows.shape[1] == 0:
        raise ValueError(f"rows must be ticks x columns, at least one column, not of shape {rows.shape}")
    needed = rows.shape[0] * row_text_bytes(rows.shape[1])
    if not (isinstance(out, np.ndarray) and out.dtype == np.uint8 and out.ndim == 1 and out.flags.c_contiguous):
        raise ValueError(f"out must be a contiguous 1-d uint8 numpy array, not {type(out).__name__}")
    if not out.flags.writeable or out.size < needed:
        raise ValueError(f"out must be writable and of at least {needed} bytes (it has {out.size})")
    decimals = -1
    if time_decimals is not None:
        if not isinstance(time_decimals, int | np.integer) or isinstance(time_decimals, bool):
            raise ValueError(f"time_decimals must be None or a whole number, not {time_decimals!r}")
        if not 0 <= time_decimals <= MAX_TIME_DECIMALS:
            raise ValueError(f"time_decimals must be 0 to {MAX_TIME_DECIMALS}, not {time_decimals}")
        decimals = int(time_decimals)
        times = rows[:, 0]
        if rows.size and not (np.all(times >= 0.0) and times.max() < 10.0 ** (17 - decimals)):
            raise ValueError(f"fixed-decimal times must be in [0, 1e{17 - decimals}) with {decimals} decimals")
    staging = np.zeros(48, dtype=np.uint8)  # a time's 17 digits, read back at any offset
    return int(_format_rows(rows, rows.view(np.uint64), decimals, out, staging, SCALE, POWERS_OF_TEN))


@njit(cache=True, nogil=True, _nrt=False)
def _format_rows(rows, bits, time_decimals, out, staging, scale, powers):
    at = ZERO
    last = rows.shape[1] - 1
    for i in range(rows.shape[0]):
        for j in range(rows.shape[1]):
            if j == 0 and time_decimals >= 0:
                at = _write_fixed(rows[i, j], time_decimals, out, at, staging, powers)
            else:
                at = _write_float(rows[i, j], bits[i, j], out, at, scale, powers)
            out[at] = 10 if j == last else 44  # "\n", ","
            at += ONE
    return at


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_fixed(value, decimals, out, at, staging, powers):
    """`value` >= 0 with `decimals` fixed decimals, rounded to nearest: at least one digit before the point."""
    places = np.uint64(decimals)
    scaled = np.uint64(np.int64(np.rint(value * float(np.int64(powers[places])))))
    count = max(_digit_count(scaled, powers), places + ONE)
    top, first, second = _digit_words(scaled)
    # The number zero-padded to 17 digits, so that it ends at staging[17].
    _put_digits(staging, ZERO, top, first + ASCII_ZEROS, second + ASCII_ZEROS)
    start = SEVENTEEN - count
    for word in range(3):  # the whole part (what lies past it is overwritten next)
        offset = np.uint64(8 * word)
        store_word(out, at + offset, load_word(staging, start + offset))
    if places == ZERO:
        return at + count
    point = at + count - places
    out[point] = 46  # "."
    store_word(out, point + ONE, load_word(staging, SEVENTEEN - places))
    store_word(out, point + NINE, load_word(staging, SEVENTEEN - places + EIGHT))
    return point + ONE + places


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _digit_count(value, powers):
    """Decimal digits of `value` (0 for 0): log10 from the bit length, one compare to correct it."""
    estimate = ((np.uint64(64) - leading_zero_bits(value)) * np.uint64(1233)) >> np.uint64(12)
    return estimate + np.uint64(value >= powers[estimate])


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_float(value, bits, out, at, scale, powers):
    # The sign without a branch: in a log it changes at random, and a mispredicted branch costs more.
    negative = bits >> SIXTY_THREE
    biased = np.int64((bits >> np.uint64(52)) & EXPONENT_BITS)
    significand = bits & SIGNIFICAND_BITS
    if biased == 0x7FF and significand:
        store_word(out, at, NAN_TEXT)
        return at + THREE
    out[at] = 45  # "-", kept if negative
    at += negative
    value = abs(value)
    if biased == 0x7FF:
        store_word(out, at, INF_TEXT)
        return at + THREE
    if value == 0.0:
        store_word(out, at, ZERO_TEXT)
        return at + THREE
    lower_gap_halved = significand == ZERO and biased > 1  # a power of two (not the least normal one)
    if biased:
        significand |= HIDDEN_BIT
    binary_exponent = max(biased, 1) - 1075  # value = significand * 2^binary_exponent
    top_bit = 52 if biased else 63 - np.int64(leading_zero_bits(significand))  # below 52: subnormal
    # The decimal exponent of the leading digit, floor(log10(2^(binary_exponent + top_bit))): right or one low.
    exponent = ((binary_exponent + top_bit) * 78913) >> 18
    whole, fraction = _scaled(value, 16 - exponent, scale)
    if whole >= TEN_TO_17:
        exponent += 1
        whole, fraction = _scaled(value, 16 - exponent, scale)
    # A candidate is exact if its distance from the value, in units of the 17th digit, is below half the
    # gap to the neighbouring float64 on its side: (whole + fraction) / significand is one gap, and for a
    # power of two the float64 below is half as far. Compared times the significand (no division), with
    # the margin.
    significand_f = float(np.int64(significand))
    half_gap_above = 0.5 * (float(np.int64(whole)) + fraction) * (1.0 - MARGIN)
    half_gap_below = 0.5 * half_gap_above if lower_gap_halved else half_gap_above
    tens = whole // TEN
    hundreds = tens // TEN
    above_16 = float(np.int64(whole - tens * TEN)) + fraction  # how far the value lies above tens * 10
    above_15 = float(np.int64(whole - hundreds * HUNDRED)) + fraction
    # The value rounded down or up to 15 (16) digits: exact where its distance is below the half gap on
    # its side; of two exact ones the nearer (ties to even). Bitwise & and |, so no branch is taken.
    down_15 = above_15 * significand_f < half_gap_below
    up_15 = (100.0 - above_15) * significand_f < half_gap_above
    down_16 = above_16 * significand_f < half_gap_below
    up_16 = (10.0 - above_16) * significand_f < half_gap_above
    nearer_up_15 = (above_15 > 50.0) | ((above_15 == 50.0) & ((hundreds & ONE) == ONE))
    nearer_up_16 = (above_16 > 5.0) | ((above_16 == 5.0) & ((tens & ONE) == ONE))
    nearer_up_17 = (fraction > 0.5) | ((fraction == 0.5) & ((whole & ONE) == ONE))
    # The first of 15, 16 and 17 digits that is exact: at most one 15-digit decimal lies within the gap,
    # so when the shortest text has 15 digits or fewer, it is this one with its trailing zeros dropped.
    # Each is scaled back to 17 digits, the dropped places zero.
    exact_15 = down_15 | up_15
    exact_16 = down_16 | up_16
    kept_15 = (hundreds + np.uint64(up_15 & (nearer_up_15 | ~down_15))) * HUNDRED
    kept_16 = (tens + np.uint64(up_16 & (nearer_up_16 | ~down_16))) * TEN
    kept_17 = whole + np.uint64(nearer_up_17)
    kept = kept_15 if exact_15 else (kept_16 if exact_16 else kept_17)
    if kept == TEN_TO_17:  # rounded up to the next power of ten
        kept = TEN_TO_16
        exponent += 1
    top, first, second = _digit_words(kept)
    # The zero digits at the end (the text's last digits are the words' high bytes), dropped.
    zeros = (leading_zero_bits(second) >> THREE) + (leading_zero_bits(first) >> THREE) * np.uint64(second == ZERO)
    count = SEVENTEEN - zeros
    first += ASCII_ZEROS
    second += ASCII_ZEROS
    if exponent < -4 or exponent >= 16:
        return _write_scientific(top, first, second, count, exponent, out, at)
    if exponent < 0:  # "0.", up to three zeros, the digits
        lead = np.uint64(1 - exponent)
        store_word(out, at, ZERO_POINT)
        _put_digits(out, at + lead, top, first, second)
        return at + lead + count
    return _write_positional(top, first, second, count, np.uint64(exponent), out, at)


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _scaled(magnitude, k, scale):
    """magnitude * 10^k, between 10^16 and 10^17 here, as a whole number and a fraction in [0, 1)."""
    i = k - K_MIN
    magnitude *= scale[i, 0]  # exact: a power of two
    hi = magnitude * scale[i, 1]
    lo = fused_multiply_add(magnitude, scale[i, 1], -hi) + magnitude * scale[i, 2]
    floor_lo = np.floor(lo)  # hi >= 2^53 is a whole number here; lo is a few units at most
    # Through int64 (hi < 2^63): float64 to and from int64 are single instructions, uint64 are not.
    return np.uint64(np.int64(hi) + np.int64(floor_lo)), lo - floor_lo


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _digit_words(number):
    """`number` (< 10^17) as 17 digits, zeros leading: the first as ASCII, the next 16 as digit values
    in two words (`ASCII_ZEROS` added makes them characters)."""
    top = number // TEN_TO_16
    rest = number - top * TEN_TO_16
    high = rest // HUNDRED_MILLION
    return np.uint8(top) + np.uint8(48), _eight_digits(high), _eight_digits(rest - high * HUNDRED_MILLION)


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _eight_digits(number):
    """`number` (< 10^8) as 8 digit values (0-9), one a byte, the first in the low byte.

    The word is split in lanes: two of 32 bits hold the two 4-digit halves, then four of 16 bits
    the 2-digit quarters, then eight bytes the digits. Dividing a lane by 100 (by 10) is a
    multiply and a shift, exact below 10^4 (10^2), and no lane's product reaches the next lane."""
    upper = number // TEN_THOUSAND
    lanes = upper | ((number - upper * TEN_THOUSAND) << THIRTY_TWO)
    hundreds = ((lanes * np.uint64(10486)) >> np.uint64(20)) & np.uint64(0x0000007F0000007F)
    lanes = hundreds | ((lanes - hundreds * HUNDRED) << SIXTEEN)
    tens = ((lanes * np.uint64(103)) >> np.uint64(10)) & np.uint64(0x000F000F000F000F)
    return tens | ((lanes - tens * TEN) << EIGHT)


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _put_digits(out, at, top, first, second):
    """The 17 digit characters at out[at:at + 17]."""
    out[at] = top
    store_word(out, at + ONE, first)
    store_word(out, at + NINE, second)


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_positional(top, first, second, count, exponent, out, at):
    """`count` digits d.ddd x 10^exponent (0 <= exponent < 16) as 12.5, 1250.0 or 1.25.

    The 17 digits are stored, then those after the point (zeros in a whole number) again one place
    to the right, shifted out of the words in registers, and the point between."""
    _put_digits(out, at, top, first, second)
    if exponent < EIGHT:  # the point falls in the first word: the digits after it span both
        shift = exponent * EIGHT
        store_word(out, at + exponent + TWO, (first >> shift) | ((second << ONE) << (SIXTY_THREE - shift)))
        store_word(out, at + exponent + np.uint64(10), second >> shift)
    else:
        store_word(out, at + exponent + TWO, second >> ((exponent - EIGHT) * EIGHT))
    out[at + exponent + ONE] = 46  # "."
    return at + max(count, exponent + TWO) + ONE


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_scientific(top, first, second, count, exponent, out, at):
    """`count` digits d.ddd x 10^exponent as 1.25e-07 or 1e+16 (two exponent digits at least)."""
    out[at] = top
    out[at + ONE] = 46  # "."
    store_word(out, at + TWO, first)
    store_word(out, at + np.uint64(10), second)
    at += count + np.uint64(count > ONE)  # "1" or "1.25": the point only before more digits
    magnitude = np.uint64(abs(exponent))
    hundreds = magnitude // HUNDRED
    tens = (magnitude - hundreds * HUNDRED) // TEN
    units = magnitude - hundreds * HUNDRED - tens * TEN
    out[at] = 101  # "e"
    out[at + ONE] = 45 if exponent < 0 else 43  # "-", "+"
    at += TWO
    if hundreds:
        out[at] = np.uint8(hundreds) + np.uint8(48)
        at += ONE
    out[at] = np.uint8(tens) + np.uint8(48)
    out[at + ONE] = np.uint8(units) + np.uint8(48)
    return at + TWO
