"""The log's float text: every value reads back as the same float64, in (nearly always) the shortest text."""

import math

import numpy as np
import pytest

from pneubend_cli.experiment.csv_rows import format_rows, row_text_bytes


def texts(values, time_decimals=None) -> list[str]:
    """Each value formatted alone (one column), as the log's writer formats it."""
    rows = np.asarray(values, dtype=np.float64).reshape(-1, 1)
    out = np.zeros(rows.shape[0] * row_text_bytes(1), dtype=np.uint8)
    size = format_rows(rows, time_decimals, out)
    return bytes(out[:size]).decode("ascii").splitlines()


def hard_values() -> np.ndarray:
    """Values across the whole float64 range: random bit patterns, the log's magnitudes, subnormals,
    powers of two and ten and their neighbours, whole numbers, and short decimals."""
    rng = np.random.default_rng(20261216)
    bits = rng.integers(0, 2**63, size=200_000, dtype=np.int64).view(np.float64)
    edges = [2.0**e for e in range(-1074, 1024)] + [10.0**e for e in range(-323, 309)]
    edges += [5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308]
    edges = np.array(edges)
    with np.errstate(over="ignore"):
        near = np.concatenate([edges, np.nextafter(edges, 0.0), np.nextafter(edges, np.inf)])
    values = np.concatenate(
        [
            bits[np.isfinite(bits)],
            10.0 ** rng.uniform(-12, 6, 200_000),
            rng.normal(0.0, 30.0, 100_000),
            rng.integers(0, 2**52, size=1000) * 2.0 ** rng.integers(-1074, -1022, size=1000),  # subnormal
            np.arange(-5000, 5000) / 1000.0,
            np.round(rng.uniform(-1e6, 1e6, 10_000)),
            near[np.isfinite(near)],
        ]
    )
    return np.concatenate([values, -values[:1000]])


def test_every_value_reads_back_as_the_same_float64():
    values = hard_values()
    back = np.array([float(text) for text in texts(values)])
    wrong = np.flatnonzero(back != values)
    assert wrong.size == 0, [(repr(values[i]), texts(values[i : i + 1])) for i in wrong[:5]]
    assert np.array_equal(np.signbit(back), np.signbit(values))


def test_the_text_is_pythons_shortest_below_2_to_the_53():
    """Up to 2^53 (and from the least normal value up) the text is exactly Python's repr; beyond it, a
    shortest decimal halfway between two float64 (a tie, as 1e23) gets a longer exact text."""
    values = hard_values()
    magnitude = np.abs(values)
    ordinary = values[(magnitude >= 2.2250738585072014e-308) & (magnitude < 2.0**53)]
    assert texts(ordinary) == [repr(float(v)) for v in ordinary]
    beyond = values[magnitude >= 2.0**53]
    longer = [len(a) > len(repr(float(v))) for a, v in zip(texts(beyond), beyond)]
    assert np.mean(longer) < 0.01
    assert texts([1e23]) == ["9.999999999999999e+22"]


def test_values_a_hair_from_the_boundary_of_exactness_are_still_written_as_repr():
    """Their shortest decimal lies 2e-10 of the half gap inside it (a wider safety margin made them longer)."""
    values = [0.12500922725244, 0.03125692043933, 1.00001278286327, 1.34819278354298]
    assert texts(values) == [repr(v) for v in values]


def test_short_decimals_as_a_config_gives_them_are_written_as_given():
    values = [0.1, 0.3, 0.005, 25.0, 60.0, 0.0012, 1e-05, 1.5e16, 1e100, 123.456, 0.08, 2.5e-07, 1e16, 1e15]
    assert texts(values) == [repr(v) for v in values]
    thousandths = (np.arange(-2000, 2001) / 1000.0).tolist()
    assert texts(thousandths) == [repr(v) for v in thousandths]


@pytest.mark.parametrize(
    "value, text",
    [(0.0, "0.0"), (-0.0, "-0.0"), (math.nan, "nan"), (-math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf"),
     (-25.5, "-25.5"), (1e22, "1e+22"), (9999999999999998.0, "9999999999999998.0"), (5e-324, "4.94065645841247e-324")],
)  # fmt: skip
def test_special_values(value, text):
    assert texts([value]) == [text]


def test_time_is_written_with_fixed_decimals_resolving_every_tick():
    ticks = np.array([0, 1, 2, 499, 500, 500_001, 43_199_999])
    assert texts(ticks * 0.002, time_decimals=3) == [
        "0.000", "0.002", "0.004", "0.998", "1.000", "1000.002", "86399.998"
    ]  # fmt: skip
    assert texts([5.0, 7.4], time_decimals=0) == ["5", "7"]


def test_rows_are_comma_separated_lines_of_their_columns():
    rows = np.array([[1000.002, -0.5, 3.0], [1000.004, 1e-7, math.pi]])
    out = np.zeros(2 * row_text_bytes(3), dtype=np.uint8)
    size = format_rows(rows, 3, out)
    assert bytes(out[:size]).decode() == "1000.002,-0.5,3.0\n1000.004,1e-07,3.141592653589793\n"


def test_time_keeps_every_digit_at_every_length_of_run():
    """Tick counts from one to 10^13 (each digit count of the text, 4 to 17): the text is the tick exactly."""
    counts = np.unique(np.concatenate([10 ** np.arange(14), 10 ** np.arange(1, 14) - 1, [123_456_789_012, 7]]))
    written = texts(counts * 0.002, time_decimals=3)
    assert written == [f"{2 * k // 1000}.{2 * k % 1000:03d}" for k in counts]
    assert texts([0.5, 12.25], time_decimals=1) == ["0.5", "12.2"]  # ties to even, as the value rounds
    assert texts([3.0], time_decimals=16) == ["3.0000000000000000"]


@pytest.mark.parametrize(
    "rows, time_decimals, out_bytes, message",
    [(np.zeros((3, 2)), None, 3 * row_text_bytes(2) - 1, "at least"),
     (np.zeros((2, 2)), None, np.zeros(10**4, dtype=np.int64), "uint8"),
     (np.zeros(4), None, 10**4, "ticks x columns"),
     (np.array([[-0.002, 1.0]]), 3, 10**4, "fixed-decimal"),
     (np.array([[1e14, 1.0]]), 3, 10**4, "1e14"),
     (np.array([[math.nan, 1.0]]), 3, 10**4, "fixed-decimal"),
     (np.array([[1.0, 1.0]]), 17, 10**4, "0 to 16, not 17"),
     (np.zeros((0, 2)), 17, 10**4, "0 to 16, not 17"),
     (np.array([[1.0, 1.0]]), -1, 10**4, "0 to 16, not -1"),
     (np.array([[1.0, 1.0]]), 2.5, 10**4, "a whole number, not 2.5"),
     (np.array([[1.0, 1.0]]), True, 10**4, "a whole number, not True"),
     (np.array([[1.0, 1.0]]), "3", 10**4, "a whole number, not '3'"),
     (np.zeros((3, 0)), None, 10**4, "at least one column"),
     (np.zeros((1, 2)), None, bytearray(10**4), "numpy array, not bytearray"),
     (np.zeros((1, 2)), None, np.frombuffer(bytes(10**4), dtype=np.uint8), "writable")],
)  # fmt: skip
def test_what_would_write_past_the_buffer_is_refused(rows, time_decimals, out_bytes, message):
    """The formatter stores whole words without bounds checks, so its inputs are checked before it runs."""
    out = np.zeros(out_bytes, dtype=np.uint8) if isinstance(out_bytes, int) else out_bytes
    with pytest.raises(ValueError, match=message):
        format_rows(rows, time_decimals, out)


def test_nothing_is_written_past_the_bytes_a_row_may_use():
    """Every kind of text, the longest included, ends the buffer; the guard bytes past it stay untouched."""
    values = np.array([[-1.2345678901234567e-308, -123456789012345.67, -0.00012345678901234567, 1e300, 7.0]])
    for row in (values, values[:, ::-1].copy(), -values):
        out = np.full(row_text_bytes(5) + 64, 0xAB, dtype=np.uint8)
        size = format_rows(row, None, out[: row_text_bytes(5)])
        assert bytes(out[:size]).decode().strip().split(",") == [repr(float(v)) for v in row[0]]
        assert np.all(out[row_text_bytes(5) :] == 0xAB)
