"""The `tune:` section: what `pneubend tune` searches per method, what it minimises, and on what.

Every search parameter is a controller config path with bounds (log scale for gains
spanning decades). The defaults cover the outer PID gains for every method, K_ff for
the methods with feedforward, and the adaptive rules' M, b, c with kappa and lambda
(feedback) or mu (feedforward) for the methods that adapt; the bounds bracket the
paper's Table I/II values by about a decade either way.
"""

from typing import Literal

from pydantic import Field, field_validator, model_validator

from pneubend_cli.config.controller import Method
from pneubend_cli.core.models import FieldsError, StrictModel
from pneubend_cli.references.config import ReferenceConfig
from pneubend_cli.references.shipped import SHIPPED_REFERENCES


class SearchParameter(StrictModel):
    path: str = Field(pattern=r"^controller\.[A-Za-z0-9_.]+$", description="A controller config path")
    low: float = Field(description="Lowest value tried")
    high: float = Field(description="Highest value tried")
    log: bool = Field(False, description="Sample on a log scale")

    @model_validator(mode="after")
    def _bounds(self) -> "SearchParameter":
        if not self.low < self.high:
            raise FieldsError(f"{self.path}: expected low < high, got {self.low:g} and {self.high:g}", "low", "high")
        if self.log and self.low <= 0:
            raise FieldsError(f"{self.path}: a log-scale range needs low > 0, got {self.low:g}", "low", "log")
        return self


class PenaltyConfig(StrictModel):
    """What a rig would not tolerate, added to the objective (in its unit) per unit fraction over the limit."""

    clamp_fraction_max: float = Field(0.05, ge=0, le=1, description="Ticks with P_d at its clamp, tolerated")
    saturated_fraction_max: float = Field(0.2, ge=0, le=1, description="Ticks with the valve saturated, tolerated")
    weight: float = Field(20.0, ge=0, description="Added per unit fraction over either limit")
    diverged: float = Field(1.0e3, gt=0, description="The objective of a trial whose twin diverged")


def _p(path: str, low: float, high: float, log: bool = True) -> SearchParameter:
    return SearchParameter(path=path, low=low, high=high, log=log)


OUTER = [
    _p("controller.outer.kp_kpa_per_deg", 0.01, 1.0),
    _p("controller.outer.ki_kpa_per_deg_s", 1e-7, 1e-3),
    _p("controller.outer.kd_kpa_s_per_deg", 0.0, 2e-3, log=False),
]
KFF = [_p("controller.feedforward.kff_kpa_s_per_deg", 5e-4, 5e-2)]
FEEDBACK_RULE = [
    *(_p(f"controller.tuner.feedback.m{i}_kpa_per_deg_s", 0.1, 15.0) for i in (1, 2)),
    *(_p(f"controller.tuner.feedback.b{i}_deg_s", 2.0, 200.0) for i in (1, 2)),
    *(_p(f"controller.tuner.feedback.c{i}_deg_s2", 3.5e4, 3.5e6) for i in (1, 2)),
    _p("controller.tuner.feedback.kappa", 0.0, 3.0, log=False),
    _p("controller.tuner.feedback.lambda", 0.0, 1.0, log=False),
]
FEEDFORWARD_RULE = [
    *(_p(f"controller.tuner.feedforward.m{i}_kpa_per_deg", 0.015, 1.5) for i in (1, 2)),
    *(_p(f"controller.tuner.feedforward.b{i}_deg_s", 3.0, 300.0) for i in (1, 2)),
    *(_p(f"controller.tuner.feedforward.c{i}_deg_s2", 2e4, 2e6) for i in (1, 2)),
    _p("controller.tuner.feedforward.mu", 0.0, 3.0, log=False),
]
DEFAULT_SPACE = {
    Method.PID: OUTER,
    Method.FF_STATIC: OUTER + KFF,
    Method.FF_ADAPTIVE: OUTER + KFF + FEEDFORWARD_RULE,
    Method.FB_ADAPTIVE: OUTER + KFF + FEEDBACK_RULE,
    Method.TWO_DOF: OUTER + KFF + FEEDBACK_RULE + FEEDFORWARD_RULE,
}


# Training references: the shipped references (trajectories/shipped.yaml) with other seeds, so tuned gains are
# judged on the shipped ones they never saw.
DEFAULT_TRAIN = [
    ref.model_copy(update={"name": f"train_{ref.name}", "seed": 101 + i}) for i, ref in enumerate(SHIPPED_REFERENCES)
]


class TuneConfig(StrictModel):
    objective: Literal["rmse", "var", "max_abs_e", "weighted"] = Field(
        "rmse", description="Per reference, averaged over the training references"
    )
    weights: dict[Literal["rmse", "var", "max_abs_e"], float] = Field(
        {"rmse": 1.0, "max_abs_e": 0.1}, description="objective: weighted -> sum of weight * metric"
    )
    penalties: PenaltyConfig = PenaltyConfig()
    sampler: Literal["tpe", "cmaes"] = Field("tpe", description="Optuna's TPE or CMA-ES sampler")
    trials: int = Field(100, ge=1, le=100_000, description="Trials per method unless --trials or --budget-s")
    pieces: int = Field(4, ge=1, le=100, description="Intermediate values per trial, for the pruner")
    train: list[ReferenceConfig] = Field(DEFAULT_TRAIN, min_length=1)
    test_plants: int = Field(
        0, ge=0, le=100, description="Held-out plants drawn from robust's default variation of the twin; 0: the "
        "config's plant. Each held-out reference runs on each, with the plant's own noise seed",
    )  # fmt: skip
    search_space: dict[Method, list[SearchParameter]] = DEFAULT_SPACE

    @field_validator("search_space")
    @classmethod
    def _every_method_and_unique_paths(cls, space: dict) -> dict:
        for method, parameters in space.items():
            paths = [p.path for p in parameters]
            if not paths:
                raise ValueError(f"{method.value}: no parameters to tune")
            if len(set(paths)) != len(paths):
                raise ValueError(f"{method.value}: a path is listed twice")
        return {**DEFAULT_SPACE, **space}
