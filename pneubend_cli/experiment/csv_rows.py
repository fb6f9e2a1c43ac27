"""Rows of float64 as CSV text that reads back as the same float64 values, formatted in compiled code.

Why not a library: the log is written while the loop runs, and on a two-core machine the
writer has one core to keep pace with the loop on the other. Arrow's C++ CSV writer
(about 140 ns a value with its shortest-exact floats), orjson and polars (about 60 ns a
value) all format slower than the loop makes rows (`benchmarks/bench_log.py`); this
formats in about a third of that, and without the interpreter lock, so the log's writer
thread runs beside the loop.

Each value is written with the fewest significant digits, up to 17, that read back as
the same float64, laid out as Python's ``repr`` lays it out: positional for decimal
exponents -4 to 15 (``25.0``, ``0.0012``), else ``1.5e-07``; ``nan``, ``inf``, ``-inf``.
The candidates are the value rounded to 15 and to 16 digits (trailing zeros dropped, so
``0.3`` stays ``0.3``) and the correctly rounded 17, which always read back (Goldberg
1991, Theorem 15). So the text is Python's ``repr`` of the value, except where a
candidate lies within 1e-9 of the boundary of exactness or on it (a tie, which only
values beyond 2^53 = 9.0e15 can meet, 1e23 for one): there a longer exact text is written. Subnormal
values (below 2.2e-308), whose precision is lower, get 15 to 17 digits where fewer would
do. Never fewer than exactness needs.

How: the value is scaled by the power of ten that brings it to 17 integer digits in
double-double arithmetic (Dekker's exact product, 10^k from an exact table), which fixes
each candidate's distance from the value to about 1e-32 relatively, against half the gap
to the neighbouring float64s.
"""

from fractions import Fraction

import numpy as np

from pneubend_cli.compiled import njit

# Decimal exponents k of the scale table's 10^k. Beyond K_TINY (tiny values) the table holds
# 10^k * 2^-SHIFT and the value is multiplied by 2^SHIFT, below K_HUGE (huge values) the reverse:
# exact powers of two that keep Dekker's split inside the float64 range.
K_MIN, K_MAX = -310, 345
K_TINY, K_HUGE = 300, -280
SHIFT = 200
# The longest value text: sign, 17 digits, point, "e-308"; and what a value's writing may touch past
# its text (it writes a fixed number of digits).
MAX_VALUE_CHARS = 24
SLACK_BYTES = 24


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


SCALE = _scale_table()
# Two ASCII digits per entry, "00" to "99".
DIGIT_PAIRS = np.frombuffer("".join(f"{n:02d}" for n in range(100)).encode(), dtype=np.uint8).copy()
POWERS_OF_TEN = np.array([10**i for i in range(20)], dtype=np.uint64)
# Unsigned arithmetic throughout: numba divides a uint64 by a constant with a multiply.
ZERO, ONE, TEN, HUNDRED = (np.uint64(n) for n in (0, 1, 10, 100))
TEN_THOUSAND, HUNDRED_MILLION = np.uint64(10**4), np.uint64(10**8)
SIGNIFICAND_BITS = np.uint64(2**52 - 1)
HIDDEN_BIT = np.uint64(2**52)
EXPONENT_BITS = np.uint64(0x7FF)
SIGN_BIT = np.uint64(2**63)


def row_text_bytes(columns: int) -> int:
    """Bytes of `out` a row of `columns` values needs at most, separators and newline included."""
    return columns * (MAX_VALUE_CHARS + 1) + SLACK_BYTES


def format_rows(rows: np.ndarray, time_decimals: int | None, out: np.ndarray) -> int:
    """Write `rows` (ticks x columns, float64, C order) into `out` (uint8, at least ticks x
    `row_text_bytes(columns)`) as CSV lines; returns the bytes written.

    With `time_decimals`, the first column (a time >= 0) is written with that many fixed decimals.
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    decimals = -1 if time_decimals is None else time_decimals
    digits = np.zeros(64, dtype=np.uint8)  # 18 digits, and room to read a fixed 18 past any of them
    return _format_rows(rows, rows.view(np.uint64), decimals, out, digits, SCALE, DIGIT_PAIRS, POWERS_OF_TEN)


@njit(cache=True, nogil=True, _nrt=False)
def _format_rows(rows, bits, time_decimals, out, digits, scale, pairs, powers):
    at = 0
    for i in range(rows.shape[0]):
        for j in range(rows.shape[1]):
            if j > 0:
                out[at] = 44  # ","
                at += 1
            if j == 0 and time_decimals >= 0:
                at = _write_fixed(rows[i, j], time_decimals, out, at, digits, pairs, powers)
            else:
                at = _write_float(rows[i, j], bits[i, j], out, at, digits, scale, pairs, powers)
        out[at] = 10  # "\n"
        at += 1
    return at


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_fixed(value, decimals, out, at, digits, pairs, powers):
    """`value` >= 0 with `decimals` fixed decimals, rounded to nearest."""
    scaled = np.uint64(np.int64(np.rint(value * float(np.int64(powers[decimals])))))
    count = max(_digit_count(scaled, powers), decimals + 1)
    _fill_digits(scaled, digits, pairs)
    if decimals == 0:
        for d in range(count):
            out[at + d] = digits[18 - count + d]
        return at + count
    return _write_positional(digits, 18 - count, count, count - decimals - 1, out, at)


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _digit_count(value, powers):
    n = 1
    while n < 20 and value >= powers[n]:
        n += 1
    return n


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _fill_digits(value, digits, pairs):
    """digits[:18] = `value` (< 10^18) in 18 decimal digits, leading zeros included.

    Two at a time, in two independent halves (the processor overlaps them): fixed work, with no
    branch on how many digits the value has."""
    high = value // HUNDRED_MILLION
    low = value - high * HUNDRED_MILLION
    for pair in range(4):  # digits[10 + 2 * pair] and the next: the low eight
        rest_low = low // HUNDRED
        rest_high = high // HUNDRED
        at_low = 2 * (low - rest_low * HUNDRED)
        at_high = 2 * (high - rest_high * HUNDRED)
        digits[16 - 2 * pair] = pairs[at_low]
        digits[17 - 2 * pair] = pairs[at_low + ONE]
        digits[8 - 2 * pair] = pairs[at_high]
        digits[9 - 2 * pair] = pairs[at_high + ONE]
        low, high = rest_low, rest_high
    at_high = 2 * (high - (high // HUNDRED) * HUNDRED)
    digits[0] = pairs[at_high]
    digits[1] = pairs[at_high + ONE]


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_float(value, bits, out, at, digits, scale, pairs, powers):
    # The sign without a branch: in a log it changes at random, and a mispredicted branch costs more.
    negative = np.int64(bits >> np.uint64(63))
    biased = np.int64((bits >> np.uint64(52)) & EXPONENT_BITS)
    significand = bits & SIGNIFICAND_BITS
    if biased == 0x7FF and significand:
        return _write_ascii(out, at, 110, 97, 110)  # "nan"
    out[at] = 45  # "-", kept if negative
    at += negative
    value = abs(value)
    if biased == 0x7FF:
        return _write_ascii(out, at, 105, 110, 102)  # "inf"
    if value == 0.0:
        return _write_ascii(out, at, 48, 46, 48)  # "0.0"
    lower_gap_halved = significand == ZERO and biased > 1  # a power of two (not the least normal one)
    if biased:
        significand |= HIDDEN_BIT
    binary_exponent = max(biased, 1) - 1075  # value = significand * 2^binary_exponent
    top_bit = 52 if biased else 63 - _leading_zeros(significand)  # below 52 for a subnormal only
    # The decimal exponent of the leading digit, floor(log10(2^(binary_exponent + top_bit))): right or one low.
    exponent = ((binary_exponent + top_bit) * 78913) >> 18
    whole, fraction = _scaled(value, 16 - exponent, scale)
    if whole >= powers[17]:
        exponent += 1
        whole, fraction = _scaled(value, 16 - exponent, scale)
    # A candidate is exact if its distance from the value, in units of the 17th digit, is below half the
    # gap to the neighbouring float64 on its side: (whole + fraction) / significand is one gap, and for a
    # power of two the float64 below is half as far. Compared times the significand (no division), with
    # the 1e-9 margin.
    significand_f = float(np.int64(significand))
    half_gap_above = 0.5 * (float(np.int64(whole)) + fraction) * (1.0 - 1e-9)
    half_gap_below = 0.5 * half_gap_above if lower_gap_halved else half_gap_above
    tens = whole // TEN
    hundreds = tens // TEN
    above_16 = float(np.int64(whole - tens * TEN)) + fraction  # how far the value lies above tens * 10
    above_15 = float(np.int64(whole - hundreds * HUNDRED)) + fraction
    # The value rounded down or up to 15 (16) digits: exact where its distance is below the half gap
    # on its side; of two exact ones the nearer (ties to even).
    down_15 = above_15 * significand_f < half_gap_below
    up_15 = (100.0 - above_15) * significand_f < half_gap_above
    down_16 = above_16 * significand_f < half_gap_below
    up_16 = (10.0 - above_16) * significand_f < half_gap_above
    nearer_up_15 = above_15 > 50.0 or (above_15 == 50.0 and hundreds & ONE)
    nearer_up_16 = above_16 > 5.0 or (above_16 == 5.0 and tens & ONE)
    # The first of 15, 16 and 17 digits that is exact: at most one 15-digit decimal lies within the gap,
    # so when the shortest text has 15 digits or fewer, it is this one with its trailing zeros dropped.
    if down_15 or up_15:
        kept, count = hundreds + np.uint64(up_15 and (nearer_up_15 or not down_15)), 15
    elif down_16 or up_16:
        kept, count = tens + np.uint64(up_16 and (nearer_up_16 or not down_16)), 16
    else:
        kept, count = whole + np.uint64(fraction > 0.5 or (fraction == 0.5 and whole & ONE)), 17
    if kept == powers[count]:  # rounded up to the next power of ten
        kept = powers[count - 1]
        exponent += 1
    # Drop trailing zeros (at most 16): most values have none, else halve the search; constant divisors
    # compile to multiplies.
    if kept % TEN == ZERO:
        kept //= TEN
        count -= 1
        if kept % HUNDRED_MILLION == ZERO:
            kept //= HUNDRED_MILLION
            count -= 8
        if kept % TEN_THOUSAND == ZERO:
            kept //= TEN_THOUSAND
            count -= 4
        if kept % HUNDRED == ZERO:
            kept //= HUNDRED
            count -= 2
        if kept % TEN == ZERO:
            kept //= TEN
            count -= 1
    _fill_digits(kept, digits, pairs)
    if -4 <= exponent < 16:
        return _write_positional(digits, 18 - count, count, exponent, out, at)
    return _write_scientific(digits, 18 - count, count, exponent, out, at, pairs)


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _leading_zeros(value):
    """Leading zero bits of a uint64 > 0 (only subnormal significands have more than 11)."""
    n = 0
    top = np.uint64(2**63)
    while not value & top:
        value <<= ONE
        n += 1
    return n


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _two_product(a, b):
    """a * b exactly, as hi + lo (Dekker's split: no fused multiply-add needed)."""
    hi = a * b
    t = 134217729.0 * a  # 2^27 + 1
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = 134217729.0 * b
    b_hi = t - (t - b)
    b_lo = b - b_hi
    lo = ((a_hi * b_hi - hi) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return hi, lo


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _scaled(magnitude, k, scale):
    """magnitude * 10^k, between 10^16 and 10^17 here, as a whole number and a fraction in [0, 1)."""
    i = k - K_MIN
    magnitude *= scale[i, 0]  # exact: a power of two
    hi, lo = _two_product(magnitude, scale[i, 1])
    lo += magnitude * scale[i, 2]
    floor_lo = np.floor(lo)  # hi >= 2^53 is a whole number here; lo is a few units at most
    # Through int64 (hi < 2^63): float64 to and from int64 are single instructions, uint64 are not.
    return np.uint64(np.int64(hi) + np.int64(floor_lo)), lo - floor_lo


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_positional(digits, first, count, exponent, out, at):
    """digits[first:first + count] (d.ddd x 10^exponent, -4 <= exponent < 16) as 12.5, 0.00125 or 1250.0.

    Writes a fixed 18 digits (those past `count` are overwritten by what follows: `out` has the room),
    so the processor meets no branch on the count."""
    if exponent < 0:  # "0.", up to three zeros, the digits
        lead = 1 - exponent
        for d in range(5):
            out[at + d] = 46 if d == 1 else 48
        for d in range(18):
            out[at + lead + d] = digits[first + d]
        return at + lead + count
    if count > exponent + 1:  # digits, with the point after the exponent + 1st: two fixed copies
        for d in range(18):
            out[at + d] = digits[first + d]
        for d in range(18):
            out[at + exponent + 2 + d] = digits[first + exponent + 1 + d]
        out[at + exponent + 1] = 46
        return at + count + 1
    for d in range(16):  # a whole number: its digits, zeros, ".0"
        out[at + d] = digits[first + d] if d < count else 48
    out[at + exponent + 1] = 46
    out[at + exponent + 2] = 48
    return at + exponent + 3


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_scientific(digits, first, count, exponent, out, at, pairs):
    """digits[first:first + count] (d.ddd x 10^exponent) as 1.25e-07 or 1e+16."""
    out[at] = digits[first]
    at += 1
    if count > 1:
        out[at] = 46
        at += 1
        for d in range(1, count):
            out[at] = digits[first + d]
            at += 1
    out[at] = 101  # "e"
    out[at + 1] = 45 if exponent < 0 else 43  # "-", "+"
    at += 2
    magnitude = np.uint64(-exponent if exponent < 0 else exponent)
    _fill_digits(magnitude, digits, pairs)
    first = 15 if magnitude >= HUNDRED else 16
    for d in range(first, 18):
        out[at] = digits[d]
        at += 1
    return at


@njit(cache=True, nogil=True, _nrt=False, inline="always")
def _write_ascii(out, at, a, b, c):
    out[at] = a
    out[at + 1] = b
    out[at + 2] = c
    return at + 3
