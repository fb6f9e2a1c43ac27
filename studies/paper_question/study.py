"""The paper's question under equal tuning: does 2DoF beat the other four methods once every method is tuned
with the same budget, on the default twin and on the twin fitted by `identify`?

    python studies/paper_question/study.py [--trials N] [--repeats N] [--jobs N] [--plant-fit FILE]

1. `identify` on the default twin (seed 0) gives the fitted twin, `results/plant_fit.yaml`
   (`--plant-fit FILE` uses that fitted twin instead, without identifying).
2. On each twin, `tune` gives each of the paper's five methods the same budget, both ways:
   equal trials (`--trials` per study), then equal wall time (each study gets the mean wall
   time of a study of the equal-trials run); `--repeats` independent studies per method,
   sampler seeds derived from seed 0; trained on `train_short_30s` (tune.train's fresh 30 s
   random-waypoint reference), judged on the shipped `short_30s` and `long_120s` with
   another noise seed.
3. Writes `results/table.csv` (per twin, budget, reference and method: the twin with the
   paper's gains, the tuned mean and its 95 % t interval across repeats, the same as ratios
   to PID, the paper's hardware value and ratio), `results/table.md`, the figure
   `results/ratios.png` and `results/run.json` (budgets, seeds, wall times, tune's lines).
"""

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

import pneubend_cli as pb
from pneubend_cli.analysis.paper_tables import PAPER_LABEL, PAPER_TABLES
from pneubend_cli.config.controller import PAPER_METHODS
from pneubend_cli.tuning.repeats import t_interval

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CONFIG = ROOT / "configs" / "paper.yaml"
RESULTS = HERE / "results"
SEED = 0
TRAIN = ["train_short_30s"]
TEST = ["short_30s", "long_120s"]
# The reduced budget this study is run at: 40 trials per study, 5 studies per method and twin.
TRIALS, REPEATS = 40, 5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=TRIALS)
    parser.add_argument("--repeats", type=int, default=REPEATS)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--plant-fit", type=Path, help="a plant_fit.yaml from identify: skip the identification")
    parser.add_argument("--render-only", action="store_true", help="table.md and ratios.png from results/table.csv")
    args = parser.parse_args()
    if args.render_only:
        render(pd.read_csv(RESULTS / "table.csv"), args.repeats)
        return
    RESULTS.mkdir(exist_ok=True)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="paper-question-") as work:
        work_dir = Path(work)
        if args.plant_fit is None:
            identified = pb.identify(CONFIG, out=work_dir, seed=SEED)
            shutil.copy(identified.run_dir / "plant_fit.yaml", RESULTS / "plant_fit.yaml")
        elif args.plant_fit.resolve() != (RESULTS / "plant_fit.yaml").resolve():
            shutil.copy(args.plant_fit, RESULTS / "plant_fit.yaml")
        identify_s = time.perf_counter() - started
        tables, runs = [], {}
        for twin, plant in (("default", None), ("fitted", RESULTS / "plant_fit.yaml")):
            per_study_s = None
            for budget in ("trials", "time"):
                began = time.perf_counter()
                amount = {"trials": args.trials} if budget == "trials" else {"budget_s": per_study_s}
                result = pb.tune(CONFIG, methods=[m.value for m in PAPER_METHODS], repeats=args.repeats, train=TRAIN,
                                 test=TEST, seed=SEED, jobs=args.jobs, out=work_dir, study=f"{twin}_{budget}",
                                 plant=plant, **amount)  # fmt: skip
                per_study_s = float(result.studies["wall_s"].mean())
                label = f"{args.trials} trials" if budget == "trials" else f"{amount['budget_s']:.3g} s"
                rows = pd.read_csv(result.directory / "comparison.csv")
                tables.append(reference_table(rows).assign(twin=twin, equal=budget, budget=label))
                studies = result.studies.groupby("method", sort=False)[["wall_s", "trials", "completed"]].mean()
                runs[f"{twin}, {label}"] = {"wall_s": round(time.perf_counter() - began, 1), "lines": result.lines,
                                            "per_study": studies.round(3).reset_index().to_dict("records")}  # fmt: skip
    table = pd.concat(tables, ignore_index=True)
    table.to_csv(RESULTS / "table.csv", index=False, float_format="%.4g")
    render(table, args.repeats)
    run = {"trials": args.trials, "repeats": args.repeats, "jobs": args.jobs, "seed": SEED, "train": TRAIN,
           "test": TEST, "identify_s": round(identify_s, 1), "wall_s": round(time.perf_counter() - started, 1),
           "twins": runs}  # fmt: skip
    (RESULTS / "run.json").write_text(json.dumps(run, indent=2) + "\n")
    print((RESULTS / "table.md").read_text())
    print(f"wall time {run['wall_s']:.0f} s (identify {identify_s:.0f} s)")


def render(table: pd.DataFrame, repeats: int) -> None:
    (RESULTS / "table.md").write_text(markdown(table, repeats))
    ratio_figure(table).savefig(RESULTS / "ratios.png", dpi=150)


def reference_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per held-out reference and method: RMSE with the paper's gains, the tuned mean and t interval across
    repeats, both as ratios to PID (each repeat's tuned ratio to that repeat's tuned PID), and the paper's."""
    test = rows[rows["set"] == "test"].copy()
    test["rmse_deg"] = test["rmse_deg"].fillna(np.inf)  # a diverged run is the worst, never dropped
    out = []
    for reference, one in test.groupby("reference", sort=False):
        wide = one.pivot_table(index=["gains", "repeat"], columns="method", values="rmse_deg")
        paper_gains = wide.loc["paper"].iloc[0]
        tuned = wide.loc["tuned"]
        for method in PAPER_METHODS:
            values = tuned[method.value].to_numpy()
            ratios = values / tuned["pid"].to_numpy()
            low, high = t_interval(values)
            ratio_low, ratio_high = t_interval(ratios)
            published = PAPER_TABLES.get(reference, {})
            hardware = published[method].rmse_deg if method in published else np.nan
            out.append({
                "reference": reference, "method": method.label,
                "rmse_paper_gains_deg": paper_gains[method.value],
                "rmse_tuned_deg": values.mean(), "rmse_tuned_low_deg": low, "rmse_tuned_high_deg": high,
                "ratio_paper_gains": paper_gains[method.value] / paper_gains["pid"],
                "ratio_tuned": ratios.mean(), "ratio_tuned_low": ratio_low, "ratio_tuned_high": ratio_high,
                "rmse_hardware_deg": hardware,
                "ratio_hardware": hardware / published[PAPER_METHODS[0]].rmse_deg if published else np.nan,
                "tuned_beats_paper_gains": int((values < paper_gains[method.value]).sum()),
                "repeats": len(values),
            })  # fmt: skip
    return pd.DataFrame(out)


def markdown(table: pd.DataFrame, repeats: int) -> str:
    lines = [
        f"Budget per study: equal trials, or equal wall time (the mean of a study at equal trials); {repeats} "
        f"studies per method, twin and budget (sampler seeds from {SEED}); trained on {', '.join(TRAIN)}, judged "
        f"on {', '.join(TEST)} with another noise seed. RMSE in deg; "
        "tuned: mean [95 % t interval] across the repeats; ratio: to PID (tuned: each repeat's to its PID). "
        f"{PAPER_LABEL}: the paper's Tables III (short_30s) and IV (long_120s).",
        "",
    ]
    for (twin, budget, reference), part in table.groupby(["twin", "budget", "reference"], sort=False):
        header = ["method", "RMSE paper gains", "RMSE tuned", "tuned < paper gains", "ratio paper gains",
                  "ratio tuned", f"RMSE {PAPER_LABEL}", f"ratio {PAPER_LABEL}"]  # fmt: skip
        lines += [
            f"### {twin} twin, {budget} per study, {reference}",
            "",
            "| " + " | ".join(header) + " |",
            "|---" + "|---:" * 7 + "|",
        ]
        for row in part.itertuples():
            lines.append(
                f"| {row.method} | {row.rmse_paper_gains_deg:.3g} | {_interval(row, 'rmse_tuned', '_deg')} | "
                f"{row.tuned_beats_paper_gains}/{row.repeats} | {row.ratio_paper_gains:.2f} | "
                f"{_interval(row, 'ratio_tuned', '', 2)} | {row.rmse_hardware_deg:.3g} | {row.ratio_hardware:.2f} |"
            )
        ranked = " < ".join(part.sort_values("rmse_tuned_deg")["method"])
        lines += ["", f"Tuned ranking (mean RMSE): {ranked}", ""]
    return "\n".join(lines)


def _interval(row, name: str, unit: str, digits: int = 3) -> str:
    mean, low, high = (getattr(row, f"{name}{part}{unit}") for part in ("", "_low", "_high"))
    style = f".{digits}g" if digits == 3 else f".{digits}f"
    return f"{mean:{style}} [{low:{style}}, {high:{style}}]"


def ratio_figure(table: pd.DataFrame):
    """RMSE / PID on short_30s per method: hardware (the paper), the twin with the paper's gains, and tuned at
    each budget with its interval, for each twin."""
    import matplotlib

    matplotlib.use("Agg")  # a script run without a display
    import matplotlib.pyplot as plt

    short = table[table["reference"] == "short_30s"]
    twins, equal = list(dict.fromkeys(short["twin"])), list(dict.fromkeys(short["equal"]))
    width = 0.8 / (2 + len(equal))
    fig, axes = plt.subplots(1, len(twins), figsize=(7.0, 2.8), sharey=True, layout="constrained")
    for ax, twin in zip(np.atleast_1d(axes), twins):
        mine = short[short["twin"] == twin]
        first = mine[mine["equal"] == equal[0]]
        x = np.arange(len(first))
        ax.bar(x - 1.5 * width, first["ratio_hardware"], width, color="0.6", label=PAPER_LABEL)
        ax.bar(x - 0.5 * width, first["ratio_paper_gains"], width, color="C0", label="twin, paper gains")
        for k, kind in enumerate(equal):
            part = mine[mine["equal"] == kind]
            errors = np.vstack([part["ratio_tuned"] - part["ratio_tuned_low"], part["ratio_tuned_high"] -
                                part["ratio_tuned"]])  # fmt: skip
            ax.bar(x + (0.5 + k) * width, part["ratio_tuned"], width, color=f"C{3 + k}", yerr=np.nan_to_num(errors),
                   capsize=2, label=f"tuned, equal {kind} (95 % interval)")  # fmt: skip
        ax.axhline(1.0, color="black", linewidth=0.5)
        ax.set_xticks(x, first["method"], rotation=30, fontsize=7)
        ax.set_title(f"{twin} twin, short_30s", fontsize=8)
    np.atleast_1d(axes)[0].set_ylabel("RMSE / RMSE of PID")
    np.atleast_1d(axes)[0].legend(fontsize=6, loc="lower left")
    return fig


if __name__ == "__main__":
    sys.exit(main())
