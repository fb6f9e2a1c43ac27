"""Every size and bound the project refuses to go past, in one place, with the reason for each.

Sizes are checked from the validated config before anything is allocated or written;
the divergence bounds are checked on every chunk of a loop's log.
"""

# Longest run (and longest identification waveform) in ticks: 24 h at 500 Hz. A run
# streams its log, so this bounds the disk (about 8 GB of log.csv), not the memory.
MAX_RUN_TICKS = 24 * 3600 * 500
# An identification's ramp from 0 to its top pressure takes at least this many ticks: a loop
# sampled more coarsely has too few points per branch to fit (or cross-validate) a model.
MIN_IDENTIFY_RAMP_TICKS = 50
# An identification (of the twin or rig, or of a CSV) keeps its whole record and fits every family to it, with
# cross-validation: measured, about 5.5 KiB per sample at the peak (100,000 CSV rows: 800 MB RSS, 250 MB of which
# the interpreter), so the memory check is what bounds most machines. It takes at most this many samples (4000 s
# at 500 Hz: a major loop at 0.5 kPa/s; eight times the default waveform's 250,003).
IDENTIFY_BYTES_PER_SAMPLE = 6 * 1024
MAX_IDENTIFY_SAMPLES = 2_000_000
# An identification CSV larger than this is refused before it is read: MAX_IDENTIFY_SAMPLES rows of a few columns
# of 17-digit numbers each stay well inside it.
MAX_IDENTIFY_CSV_BYTES = MAX_IDENTIFY_SAMPLES * 200
# A run kept in memory (the API without `out`) holds its whole log: its arrays while it runs, then the
# DataFrame built from them (measured: 50 M ticks peaked at 19.4 GB, 390 B per tick).
IN_MEMORY_RUN_BYTES_PER_TICK = 400
# Keep this much memory available after those arrays would be allocated.
MEMORY_RESERVE_BYTES = 256 * 2**20
# Bytes per log.csv row and column, an upper estimate (17 significant digits, sign,
# exponent, separator), used to check the free disk before a run starts.
LOG_BYTES_PER_VALUE = 25
# Keep this much disk free after the log would be written.
DISK_RESERVE_BYTES = 100 * 2**20
# Figures of a run are drawn from its log.csv: every row up to this many rows, beyond
# it the log's min/max envelope in this many points per line.
FIGURE_MAX_POINTS = 2_000  # one min/max pair per pixel column of a 3.5 in figure at 300 dpi
# A saved table drawn again (`plot`) may hold no value beyond this: far past anything a run logs
# (a loop stops at the divergence bounds below), well inside what a figure's axis can span.
FIGURE_MAX_ABS = 1e12

# Divergence: a loop whose logged values leave these bounds (or become non-finite) has
# left physics by orders of magnitude (the twin reaches about 100 deg and 500 kPa).
DIVERGED_ABS_DEG = 1e4  # every column in deg: angles, reference, error
DIVERGED_ABS_KPA = 1e5  # every column in kPa: pressures, their reference and increments
# A study (sweep, robust) of more runs than this asks for --yes; past the hard limit it is refused
# (about an hour of 30 s runs on two cores at the evaluation path's speed).
CONFIRM_STUDY_RUNS = 2_000
MAX_STUDY_RUNS = 100_000
