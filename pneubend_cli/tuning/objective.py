"""The value a trial minimises: a tracking metric averaged over the training references, plus penalties."""

from collections.abc import Sequence

from pneubend_cli.config.tune import TuneConfig
from pneubend_cli.evaluation import Outcome


def metric_values(outcome: Outcome) -> dict[str, float]:
    """The metrics an objective may use: rmse (deg), var (deg^2), max_abs_e (deg)."""
    m = outcome.metrics
    return {"rmse": m.rmse_deg, "var": m.var_deg2, "max_abs_e": max(abs(m.e_max_deg), abs(m.e_min_deg))}


# The metrics an objective may use, as tables and trial lines name them (with their units).
METRIC_NAMES = {"rmse": "RMSE [deg]", "var": "Var [deg^2]", "max_abs_e": "max |e| [deg]"}


def objective_name(tune: TuneConfig) -> str:
    """What a trial's value is, in words: ``"mean RMSE [deg] + penalties"``, or the weighted sum's terms."""
    if tune.objective != "weighted":
        return f"mean {METRIC_NAMES[tune.objective]} + penalties"
    terms = " + ".join(f"{weight:g} {METRIC_NAMES[name]}" for name, weight in tune.weights.items())
    return f"mean ({terms}) + penalties"


def objective_value(outcomes: Sequence[Outcome], tune: TuneConfig) -> float:
    """Mean over the references of the chosen metric plus the penalties; `penalties.diverged` if any diverged."""
    if any(o.diverged or o.metrics is None for o in outcomes):
        return tune.penalties.diverged
    weights = tune.weights if tune.objective == "weighted" else {tune.objective: 1.0}
    penalties = tune.penalties
    total = 0.0
    for outcome in outcomes:
        values = metric_values(outcome)
        total += sum(weight * values[name] for name, weight in weights.items())
        over = max(0.0, outcome.clamp_fraction - penalties.clamp_fraction_max) + max(
            0.0, outcome.valve_saturated_fraction - penalties.saturated_fraction_max
        )
        total += penalties.weight * over
    return total / len(outcomes)
