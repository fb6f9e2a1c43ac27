"""A chunk's error statistics, compiled and without the GIL, for `metrics.RunningMetrics`.

Every path that computes tracking metrics (`pneubend run` chunk by chunk, the
evaluation path on its worker threads) goes through `chunk_statistics`, so the figures
are those of one computation. They are the numbers NumPy and `math.fsum` give, bit for
bit: the mean and the squared deviations are summed in NumPy's pairwise order (its
`add.reduce` on a contiguous float64 array: eight interleaved partial sums per block of
at most PW_BLOCKSIZE values, longer runs halved on multiples of eight), and the absolute
error and reference sums are exact, correctly rounded sums (Shewchuk's partials with
CPython's final half-even correction, as `math.fsum`).
"""

import numpy as np

from pneubend_cli.compiled import njit

# NumPy's pairwise summation: the largest block summed by the eight-way unrolled loop.
PW_BLOCKSIZE = 128
# Non-overlapping partials of an exact float64 sum: at most (2098 exponents / 53 bits) + 1 of them.
MAX_PARTIALS = 48
# Layout of `chunk_statistics`' result.
MEAN, SQUARED_DEVIATIONS, ABS_ERROR_SUM, ABS_REFERENCE_SUM, ERROR_MAX, ERROR_MIN = range(6)
FIELDS = 6


@njit(cache=True, nogil=True)
def chunk_statistics(reference_deg, angle_deg):
    """The statistics of e = reference - angle over one chunk (at least one value), laid out by the constants above.

    Mean and sum of squared deviations from it as `np.mean(e)` and `np.sum((e - mean) ** 2)`;
    sum |e| and sum |reference| as `math.fsum`; max and min of e.
    """
    n = reference_deg.size
    error = np.empty(n)
    for i in range(n):
        error[i] = reference_deg[i] - angle_deg[i]
    mean = _pairwise_sum(error, 0, n) / n
    deviations = np.empty(n)
    for i in range(n):
        deviations[i] = (error[i] - mean) * (error[i] - mean)
    out = np.empty(FIELDS)
    out[MEAN] = mean
    out[SQUARED_DEVIATIONS] = _pairwise_sum(deviations, 0, n)
    out[ABS_ERROR_SUM] = _exact_abs_sum(error)
    out[ABS_REFERENCE_SUM] = _exact_abs_sum(reference_deg)
    out[ERROR_MAX] = error.max()
    out[ERROR_MIN] = error.min()
    return out


@njit(cache=True)
def _pairwise_sum(values, start, n):
    """NumPy's `pairwise_sum` of values[start:start + n] (numpy/_core/src/umath/loops_utils.h.src).

    NumPy recurses: a run longer than PW_BLOCKSIZE is the sum of its halves (the first
    rounded down to a multiple of eight), each summed the same way. Here the recursion is
    a loop over an explicit stack (numba's cache mishandles recursive functions), which
    adds the same partial sums in the same order.
    """
    if n <= PW_BLOCKSIZE:
        return _block_sum(values, start, n)
    depth = 64  # each level halves the run: more than enough for any array
    frame_start = np.empty(depth, dtype=np.int64)
    frame_n = np.empty(depth, dtype=np.int64)
    frame_stage = np.empty(depth, dtype=np.int64)  # 0: first half next, 1: second half next, 2: both summed
    sums = np.empty(depth + 1)
    frames, done = 1, 0
    frame_start[0], frame_n[0], frame_stage[0] = start, n, 0
    while frames > 0:
        top = frames - 1
        first, count = frame_start[top], frame_n[top]
        if count <= PW_BLOCKSIZE:
            sums[done] = _block_sum(values, first, count)
            done += 1
            frames -= 1
            continue
        half = count // 2
        half -= half % 8
        stage = frame_stage[top]
        frame_stage[top] = stage + 1
        if stage < 2:
            frame_start[frames] = first if stage == 0 else first + half
            frame_n[frames] = half if stage == 0 else count - half
            frame_stage[frames] = 0
            frames += 1
        else:
            done -= 1
            sums[done - 1] = sums[done - 1] + sums[done]
            frames -= 1
    return sums[0]


@njit(cache=True)
def _block_sum(values, start, n):
    """NumPy's sum of a run of at most PW_BLOCKSIZE values: eight interleaved partial sums, then the rest."""
    if n < 8:
        total = 0.0
        for i in range(start, start + n):
            total += values[i]
        return total
    r0, r1, r2, r3 = values[start], values[start + 1], values[start + 2], values[start + 3]
    r4, r5, r6, r7 = values[start + 4], values[start + 5], values[start + 6], values[start + 7]
    i = start + 8
    whole = start + n - n % 8
    while i < whole:
        r0 += values[i]
        r1 += values[i + 1]
        r2 += values[i + 2]
        r3 += values[i + 3]
        r4 += values[i + 4]
        r5 += values[i + 5]
        r6 += values[i + 6]
        r7 += values[i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < start + n:
        total += values[i]
        i += 1
    return total


@njit(cache=True)
def _exact_abs_sum(values):
    """sum(|v|), exact then correctly rounded: `math.fsum` (CPython's Modules/mathmodule.c) of the absolute values.

    A non-finite value makes the sum that value (inf, or nan), as fsum's does.
    """
    partials = np.empty(MAX_PARTIALS)
    n = 0
    special = 0.0
    for value in values:
        x = abs(value)
        if not np.isfinite(x):
            special += x
            continue
        i = 0
        for j in range(n):
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        n = i
        if not np.isfinite(x):  # intermediate overflow (fsum raises): the sum is that infinity
            special += x
            n = 0
        elif x != 0.0:
            partials[n] = x
            n += 1
    if special != 0.0:
        return special
    if n == 0:
        return 0.0
    n -= 1
    hi = partials[n]
    lo = 0.0
    while n > 0:
        x = hi
        n -= 1
        y = partials[n]
        hi = x + y
        lo = y - (hi - x)
        if lo != 0.0:
            break
    # Half-even rounding across partials: a 1-ulp correction when the rest points the same way as lo.
    if n > 0 and ((lo < 0.0 and partials[n - 1] < 0.0) or (lo > 0.0 and partials[n - 1] > 0.0)):
        y = lo * 2.0
        x = hi + y
        if y == x - hi:
            hi = x
    return hi
