"""How close a twin's five-method comparison is to the paper's (Tables III, IV).

For each reference the paper's ordering is checked: PID > FF-static > FF-adaptive,
FF-static > FB-adaptive, and both one-DoF adaptive methods > 2DoF (FF-adaptive vs
FB-adaptive is left open, as the paper has them within 3 %). The distance to the
paper is the rms over methods and shipped references of ln(RMSE_m / RMSE_PID) minus
the paper's same ratio, plus the PID level ln(RMSE_PID / paper's PID).
"""

import math

import pandas as pd

from pneubend_cli.analysis.paper_tables import PAPER_TABLES
from pneubend_cli.config.controller import PAPER_METHODS, Method

PID, FFS, FFA, FBA, TWO = (m.value for m in PAPER_METHODS)
SHIPPED = ("short_30s", "long_120s")
KINDS = {"short": "short_s", "long": "long_s"}


def paper_order(values: dict[str, float]) -> bool:
    """The paper's ordering of one metric over the five methods on one reference."""
    v = values
    return v[PID] > v[FFS] > v[FFA] and v[FFS] > v[FBA] and v[FFA] > v[TWO] and v[FBA] > v[TWO]


def by_method(rows: pd.DataFrame, metric: str) -> dict[str, float]:
    return dict(zip(rows["method"], rows[metric]))


def point_fidelity(point: pd.DataFrame) -> dict[str, object]:
    """Fidelity figures of one sweep point (its rows for every reference and method)."""
    out: dict[str, object] = {}
    distance_terms = []
    for reference in SHIPPED:
        rows = point[point["reference"] == reference]
        rmse, var = by_method(rows, "rmse_deg"), by_method(rows, "var_deg2")
        paper = {m.value: PAPER_TABLES[reference][m] for m in PAPER_METHODS}
        out[f"{reference} order RMSE"] = paper_order(rmse)
        out[f"{reference} order Var"] = paper_order(var)
        out[f"{reference} PID RMSE"] = round(rmse[PID], 3)
        out[f"{reference} PID/paper"] = round(rmse[PID] / paper[PID].rmse_deg, 2)
        for method in (FFS, FFA, FBA, TWO):
            out[f"{reference} {Method(method).label}/PID"] = round(rmse[method] / rmse[PID], 3)
            twin = math.log(rmse[method] / rmse[PID])
            distance_terms.append(twin - math.log(paper[method].rmse_deg / paper[PID].rmse_deg))
        distance_terms.append(math.log(rmse[PID] / paper[PID].rmse_deg))
    for kind, prefix in KINDS.items():
        fresh = point[point["reference"].str.startswith(prefix)]
        counts = [paper_order(by_method(rows, "rmse_deg")) for _, rows in fresh.groupby("reference")]
        out[f"{kind} fresh order RMSE"] = f"{sum(counts)}/{len(counts)}"
    out["distance to paper"] = round(math.sqrt(sum(t * t for t in distance_terms) / len(distance_terms)), 3)
    return out


def fidelity_table(summary: pd.DataFrame, settings: list[str]) -> pd.DataFrame:
    """One row per sweep point: its settings and `point_fidelity`."""
    if not settings:
        return pd.DataFrame([point_fidelity(summary)])
    rows = []
    for values, point in summary.groupby(settings, sort=False):
        values = values if isinstance(values, tuple) else (values,)
        rows.append({**dict(zip(settings, values)), **point_fidelity(point)})
    return pd.DataFrame(rows)
