"""How reference rounding disturbs the tuner's direction D(t) at each pseudo-differential cut-off.

A user's reference CSV is stored to a few decimals. The rounding is a small noise that
the pseudo-differentials amplify, thd2 most (a double derivative), and the tuner acts
on the sign of thd1 * thd2. This counts the ticks where D(t) from the rounded shipped
30 s reference differs from D(t) from the exact one.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from pneubend_cli.control.pseudo_differential import differentiate, differentiator_coefficients
from pneubend_cli.control.tuner import direction

ROOT = Path(__file__).resolve().parents[2]
DT_S = 0.002


def directions(reference: np.ndarray, cutoff_hz: float) -> np.ndarray:
    coefficients = differentiator_coefficients(cutoff_hz, DT_S, "tustin")
    previous, thd1, thd2, out = reference[0], 0.0, 0.0, []
    for value in reference:
        new_thd1 = differentiate(coefficients, value, previous, thd1)
        thd2 = differentiate(coefficients, new_thd1, thd1, thd2)
        previous, thd1 = value, new_thd1
        out.append(direction(thd1, thd2))
    return np.array(out)


def cutoff_noise_table(cutoffs_hz=(2.0, 5.0, 10.0, 20.0, 50.0), decimals=(2, 3, 4)) -> pd.DataFrame:
    reference = np.loadtxt(ROOT / "trajectories" / "short_30s.csv", delimiter=",", skiprows=1)[:, 1]
    rows = []
    for cutoff in cutoffs_hz:
        exact = directions(reference, cutoff)
        row = {"cutoff_hz": cutoff}
        for d in decimals:
            wrong = np.mean(directions(np.round(reference, d), cutoff) != exact) * 100
            row[f"D(t) wrong, reference to {d} decimals [% of ticks]"] = round(float(wrong), 2)
        rows.append(row)
    return pd.DataFrame(rows)


if __name__ == "__main__":
    print(cutoff_noise_table().to_string(index=False))
