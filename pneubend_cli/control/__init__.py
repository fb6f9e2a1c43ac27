"""The cascade controller of the paper: pseudo-differentials, adaptive tuner, outer and inner loops.

Controllers take a fixed `dt_s` and never read a clock; only the experiment loop does.
"""
