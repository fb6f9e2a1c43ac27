"""The formats a run's log is written in, and the file each is written to in a run directory.

Names only (no pandas or pyarrow), so that config validation and the endings can use them
without loading the readers and writers (`saved_logs`, `experiment.logfile`).
"""

LOG_FILES = {"csv": "log.csv", "csv.gz": "log.csv.gz", "parquet": "log.parquet"}
LOG_FORMATS = tuple(LOG_FILES)
