"""The top-level experiment config: backend, seed, controller, plant (the sim), daq (the rig), references, identify."""

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, ValidationInfo, model_validator

from pneubend_cli.config.base import FieldsError, StrictModel
from pneubend_cli.config.controller import ControllerConfig
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.config.identify import IdentifyConfig
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.config.references import ReferenceConfig
from pneubend_cli.config.tune import TuneConfig


def _inside_the_working_range(reference: ReferenceConfig, info: ValidationInfo) -> ReferenceConfig:
    """A generated reference must stay inside [0, theta_max] at every tick (a CSV is checked row by row
    when it is read). Checked here, so that the error points at the reference's line in the config."""
    controller = info.data.get("controller")
    if controller is None:  # invalid itself, and reported
        return reference
    from pneubend_cli.references.generators import outside_working_range  # numpy, only once a config is read

    problem = outside_working_range(reference, controller.dt_s, controller.tuner.theta_max_deg)
    if problem:
        raise ValueError(problem)
    return reference


# Seeds are 32-bit (numpy's legacy seeding and Optuna's samplers take no more).
SEED_LIMIT = 2**32


class ExperimentConfig(StrictModel):
    backend: Literal["sim", "daq"] = Field("sim", description="sim: the twin; daq: the rig through its boards")
    seed: int = Field(
        0,
        ge=0,
        lt=SEED_LIMIT,
        description="Seeds the sim's sensor noise (and tune's sampler); recorded in every manifest",
    )
    controller: ControllerConfig = ControllerConfig()
    plant: PlantConfig = PlantConfig()
    daq: DaqConfig = DaqConfig()
    references: list[Annotated[ReferenceConfig, AfterValidator(_inside_the_working_range)]] = Field(
        min_length=1, description="`run` tracks the first unless told otherwise; `compare` tracks all"
    )
    identify: IdentifyConfig = IdentifyConfig()
    tune: TuneConfig = TuneConfig()

    @model_validator(mode="after")
    def _names_unique(self) -> "ExperimentConfig":
        names = [r.name for r in self.references]
        duplicated = sorted({n for n in names if names.count(n) > 1})
        if duplicated:
            raise FieldsError(f"reference names must be unique; repeated: {', '.join(duplicated)}", "references")
        return self

    @model_validator(mode="after")
    def _identify_inside_the_safety_clamp(self) -> "ExperimentConfig":
        # The clamp on P_d is the rig's pressure limit; identification must respect it too.
        limit = self.controller.outer.pressure_ref_max_kpa
        if self.identify.max_pressure_kpa > limit:
            raise FieldsError(
                f"identify.max_pressure_kpa ({self.identify.max_pressure_kpa:g}) exceeds "
                f"controller.outer.pressure_ref_max_kpa ({limit:g})",
                "identify.max_pressure_kpa",
                "controller.outer.pressure_ref_max_kpa",
            )
        return self
