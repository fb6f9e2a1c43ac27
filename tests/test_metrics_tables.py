"""Metrics against hand computations; tables render best values in bold and escape what needs it."""

import numpy as np
import pytest

from pneubend_cli.analysis.metrics import TrackingMetrics, best_values, tracking_metrics
from pneubend_cli.analysis.paper_tables import PAPER_TABLES
from pneubend_cli.analysis.tables import format_value, latex_table, markdown_table
from pneubend_cli.config.controller import Method


def test_metrics_by_hand():
    reference = np.array([10.0, 20.0, 30.0, 40.0])
    angle = np.array([11.0, 18.0, 30.0, 40.5])  # e = -1, 2, 0, -0.5
    m = tracking_metrics(reference, angle)
    assert m.e_max_deg == 2.0 and m.e_min_deg == -1.0
    assert m.e_abs_ave_pct == pytest.approx((3.5 / 4) / 25.0 * 100)
    assert m.rmse_deg == pytest.approx(np.sqrt((1 + 4 + 0 + 0.25) / 4))
    assert m.var_deg2 == pytest.approx(np.mean((np.array([-1, 2, 0, -0.5]) - 0.125) ** 2))


def test_paper_abs_ave_is_consistent_with_a_mean_reference_near_30_deg():
    """The |e|_ave normalisation: for normally distributed zero-mean errors mean|e| = 0.8 RMSE."""
    for table in PAPER_TABLES.values():
        for m in table.values():
            implied_mean_reference = 0.8 * m.rmse_deg / (m.e_abs_ave_pct / 100)
            assert 20 < implied_mean_reference < 40


def test_best_values_take_errors_closest_to_zero():
    rows = [TrackingMetrics(3.0, -5.0, 4.0, 2.0, 3.0), TrackingMetrics(4.0, -2.0, 5.0, 1.0, 1.0)]
    assert best_values(rows) == TrackingMetrics(3.0, -2.0, 4.0, 1.0, 1.0)


def test_format_keeps_three_significant_figures():
    assert [format_value(v) for v in (3.0, 0.846, -8.123, 12.34)] == ["3.00", "0.846", "-8.12", "12.3"]


def test_markdown_and_latex_tables():
    rows = {Method.PID: TrackingMetrics(5, -8, 7, 2.5, 6.7), Method.TWO_DOF: TrackingMetrics(3, -3, 2.6, 0.85, 0.7)}
    md = markdown_table("short_30s", rows, PAPER_TABLES["short_30s"])
    assert r"\|e\|_ave [%]" in md
    assert "| 2DoF | **3.00** | **-3.00** | **2.60** | **0.850** | **0.700** |" in md
    assert "paper (hardware)" in md and "| PID | 5.55 | -8.12 | 7.15 | 2.59 | 6.69 |" in md
    tex = latex_table("short_30s", rows, PAPER_TABLES["short_30s"])
    assert r"\toprule" in tex and r"\bottomrule" in tex and r"short\_30s" in tex
    assert r"2DoF & \textbf{2.83} & \textbf{-2.70}" in tex
