"""Orchestration: run directories, the closed loop over a backend, logs, compare."""
