"""Where each method's error sits: after top U-turns, after bottom U-turns, and elsewhere.

    python studies/twin_fidelity/u_turns.py [--set PATH=VALUE ...]

Runs the five methods on the shipped references with the default twin (or with the
given settings) and writes results/u_turns.csv: for each window, the mean and peak
|e| and the mean pressure-reference difference from FF-static (kPa), which shows
whether an adaptive gain leaves pressure higher or lower around the turns.
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.controller import PAPER_METHODS, Method
from pneubend_cli.config.loading import load_config
from pneubend_cli.control.cascade import controller_params
from pneubend_cli.core.log_schema import LOG_COLUMNS
from pneubend_cli.evaluation.closed_loop import run_closed_loop
from pneubend_cli.references.generators import waypoint_schedule
from pneubend_cli.references.resolve import build_reference

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
WINDOW_S = 0.8
COL = {name: i for i, name in enumerate(LOG_COLUMNS)}


def windows(t: np.ndarray, turns_s: np.ndarray, angles: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of the WINDOW_S after each top and bottom U-turn, and of the rest."""
    top, bottom = np.zeros(t.size, bool), np.zeros(t.size, bool)
    for k in range(1, len(turns_s) - 1):
        after = (t >= turns_s[k]) & (t < turns_s[k] + WINDOW_S)
        if angles[k] > angles[k - 1]:
            top |= after
        else:
            bottom |= after
    return {"after top U-turn": top, "after bottom U-turn": bottom, "elsewhere": ~(top | bottom)}


def u_turn_table(overrides: list[str]) -> pd.DataFrame:
    config = load_config(ROOT / "configs" / "paper.yaml", overrides)
    spec = load_config(ROOT / "trajectories" / "shipped.yaml")
    rows = []
    for ref_config, schedule in zip(config.references, spec.references):
        reference = build_reference(ref_config, config.controller.dt_s, 60.0, ROOT / "configs").angle_deg
        turns_s, angles = waypoint_schedule(schedule)
        dt_s = config.controller.dt_s
        logs = {
            m: run_closed_loop(
                SimBackend(config.plant, dt_s), controller_params(config.controller, m), reference, config.seed, _ignore
            )
            for m in PAPER_METHODS
        }
        masks = windows(logs[Method.PID][:, COL["t_s"]], turns_s, angles)
        baseline_pd = logs[Method.FF_STATIC][:, COL["pressure_ref_kpa"]]
        for method, log in logs.items():
            error = np.abs(log[:, COL["err_deg"]])
            row = {"reference": ref_config.name, "method": method.label, "RMSE": np.sqrt(np.mean(error**2))}
            for name, mask in masks.items():
                row[f"{name} mean|e|"] = error[mask].mean()
                row[f"{name} peak|e|"] = error[mask].max()
                row[f"{name} P_d - FF-static P_d"] = (log[mask, COL["pressure_ref_kpa"]] - baseline_pd[mask]).mean()
            rows.append(row)
    return pd.DataFrame(rows).round(3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    table = u_turn_table(parser.parse_args().overrides)
    print(table.T.to_string(header=False))


def _ignore(*_args) -> None:
    pass


if __name__ == "__main__":
    main()
