"""The top-level experiment config: backend, seed, controller, plant (the sim), daq (the rig), references, identify.

Besides its own sections, a config may hold one section per registered backend that has
settings of its own (`serial:`, `nidaqmx:`, a plug-in's): each is validated by the model
its backend registers (backends/plugin.py), when the config is loaded.
"""

from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from pneubend_cli.config.controller import ControllerConfig
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.config.identify import IdentifyConfig
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.config.tune import TuneConfig
from pneubend_cli.core.log_formats import LOG_FORMATS
from pneubend_cli.core.models import FieldsError, StrictModel
from pneubend_cli.core.plugins import BACKENDS_GROUP, registered
from pneubend_cli.references.config import ReferenceConfig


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


class LogConfig(StrictModel):
    """What a run directory keeps of the loop's ticks. The metrics use every tick, whatever is kept."""

    every: int = Field(1, ge=1, description="Keep every n-th tick in the log (1: every tick)")
    format: Literal[LOG_FORMATS] = Field(
        "csv", description="csv (log.csv), csv.gz (log.csv.gz, gzip) or parquet (log.parquet, zstd)"
    )


class MetricsConfig(StrictModel):
    """What the tracking metrics cover (analysis.metrics)."""

    skip_s: float = Field(
        0.0,
        ge=0,
        description="Leave the first seconds of every run out of every metric (a settling window); 0: none",
    )


# Seeds are 32-bit (numpy's legacy seeding and Optuna's samplers take no more).
SEED_LIMIT = 2**32


class ExperimentConfig(StrictModel):
    # Extra top-level keys are allowed only as registered backends' sections (checked in `_sections_known`).
    model_config = ConfigDict(StrictModel.model_config, extra="allow")

    backend: str = Field(
        "sim", description="The registered backend to drive: sim (the twin), daq (CAIO), or an installed plug-in's"
    )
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
    log: LogConfig = LogConfig()
    metrics: MetricsConfig = MetricsConfig()

    @model_validator(mode="before")
    @classmethod
    def _sections_known(cls, data: Any) -> Any:
        if isinstance(data, dict):
            sections = _plugin_sections(cls)
            for key in data:
                if key not in cls.model_fields and key not in sections:
                    raise FieldsError(
                        f"unknown section; expected one of {', '.join(cls.model_fields)}, or the section of a "
                        f"registered backend that takes settings ({', '.join(sections) or 'none installed'})",
                        str(key),
                    )
        return data

    @field_validator("backend")
    @classmethod
    def _backend_registered(cls, name: str) -> str:
        backends = registered(BACKENDS_GROUP)
        if name not in backends:
            raise ValueError(f"no backend {name!r} is installed; registered: {', '.join(backends)}")
        return name

    @model_validator(mode="after")
    def _backend_sections_valid(self) -> "ExperimentConfig":
        """Each backend section given (and the chosen backend's, defaults filled) validated by its model."""
        extra = self.__pydantic_extra__
        for section, (name, model) in _plugin_sections(type(self)).items():
            if section not in extra and name != self.backend:
                continue
            raw = extra.get(section)
            try:
                extra[section] = model.model_validate({} if raw is None else raw)
            except ValidationError as exc:
                problems = exc.errors()
                fields = [".".join(map(str, (section, *p["loc"]))) for p in problems]
                message = "; ".join(f"{where}: {p['msg']}" for where, p in zip(fields, problems))
                raise FieldsError(f"{name} backend settings: {message}", *fields) from None
        return self

    def backend_settings(self, name: str | None = None) -> Any:
        """The settings of backend `name` (default: the chosen one): its section, validated by the model it
        registers, defaults filled if the config has none; None for a backend without settings."""
        name = self.backend if name is None else name
        plugin = registered(BACKENDS_GROUP)[name]
        section = plugin.section or name
        if section in type(self).model_fields:
            return getattr(self, section)
        given = (self.__pydantic_extra__ or {}).get(section)
        if given is None and plugin.settings_model is not None:
            return plugin.settings_model()
        return given

    def drives_hardware(self) -> bool:
        """Whether the chosen backend is a rig (real time, a real actuator) rather than a simulation."""
        return not registered(BACKENDS_GROUP)[self.backend].simulated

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


def _plugin_sections(model: type[StrictModel]) -> dict[str, tuple[str, Any]]:
    """Top-level sections that registered backends read (section -> (backend, settings model)), besides the
    config's own fields (the built-ins' `plant` and `daq`)."""
    sections = {}
    for name, plugin in registered(BACKENDS_GROUP).items():
        section = plugin.section or name
        if plugin.settings_model is not None and section not in model.model_fields:
            sections[section] = (name, plugin.settings_model)
    return sections
