"""`pneubend identify`: the pressure waveform that probes the hysteresis, dead-zone measurement, the fit.

As in the paper (Sec. II.B) the inner pressure loop alone follows a slow triangle over
the full pressure range (the major loop, which is fitted); first-order reversal curves at
chosen angles follow it (held out of the fit, so they test the fitted model).
"""

from typing import Literal

from pydantic import Field, PositiveFloat, field_validator, model_validator

from pneubend_cli.core.models import FieldsError, StrictModel

# A measured signal turns once it has come back this fraction of its range.
DEFAULT_MIN_SWING_FRACTION = 0.02


class ReversalCurvesConfig(StrictModel):
    """First-order reversal curves run after the major loop, at each angle and each rate.

    For each angle the pressure rises from 0 kPa along the loading curve to the pressure
    that reached that angle in the major loop, then falls back to 0 (an `up_to_down`
    reversal at that angle); then it rises to the full range and falls along the unloading
    branch to that angle's unloading pressure before rising again (`down_to_up` there).
    An empty `angles_deg` leaves the paper's triangle alone.
    """

    angles_deg: list[PositiveFloat] = Field(
        default=[15.0, 30.0, 45.0], description="Angles at which the pressure reverses (inside the major loop)"
    )
    rates_kpa_s: list[PositiveFloat] = Field(
        default=[10.0, 20.0], min_length=1, description="Ramp rates; every reversal curve is run at each"
    )


class PlayRadiiConfig(StrictModel):
    """Where the classical Prandtl-Ishlinskii family (`pi`) places its play radii, in the input's units.

    data: from the record itself. A fine grid of radii from 0 to half the input's range
    is fitted first; each group of neighbouring radii that took weight becomes one radius
    at their weight-averaged value, and the heaviest `count` (with 0) are fitted again.
    A record made by one play of radius r gives back r. even: `count` radii 0, s, 2 s, ...
    with s = range / count, or s = `spacing_input_units` when given.
    """

    placement: Literal["data", "even"] = Field("data", description="data: from the record; even: a fixed grid")
    count: int = Field(10, ge=2, le=60, description="Radii including 0 (data: at most this many)")
    spacing_input_units: float | None = Field(
        None,
        gt=0,
        description="even only: the grid's spacing in the input's units; every radius below the range (replaces count)",
    )

    @model_validator(mode="after")
    def _spacing_is_for_even(self) -> "PlayRadiiConfig":
        if self.spacing_input_units is not None and self.placement != "even":
            raise FieldsError("spacing_input_units sets an even grid: set placement: even", "spacing_input_units")
        return self


class HysteresisFitConfig(StrictModel):
    """Least-squares fit of the twin's hysteresis family (play bank and static map) to the major loop.

    The fitted model is the twin's own: play operators with bands band_i p/(1 + p/p_sat),
    weighted, through angle = gain S (1 - exp(-z/S)), then the second-order mechanical lag;
    plus the pressure sensor's zero error, which shifts the whole loop. `pi_radii` sets the
    classical Prandtl-Ishlinskii family's radii.
    """

    operators: int = Field(4, ge=1, le=12, description="Number of play operators fitted")
    pi_radii: PlayRadiiConfig = PlayRadiiConfig()
    mechanical_lag: Literal["fit", "config", "none"] = Field(
        "fit",
        description=(
            "fit: fit the lag's natural frequency (damping from plant.mechanics; slow sweeps only reveal the "
            "lag's delay); config: use plant.mechanics as it is; none: a rate-independent model"
        ),
    )


class IdentifyConfig(StrictModel):
    """What `identify` drives (the triangle and reversal curves), and how it analyses the record."""

    max_pressure_kpa: float = Field(200.0, gt=0, description="Top of the triangle: the full range, ~0 -> 60 deg")
    rate_kpa_s: float = Field(10.0, gt=0, description="Ramp rate of the triangle")
    cycles: int = Field(2, ge=1, description="Full cycles; two give both kinds of reversal after the first rise")
    reversal_curves: ReversalCurvesConfig = ReversalCurvesConfig()
    model: Literal["auto", "twin", "pi", "gpi", "preisach"] = Field(
        "auto",
        description="Model family: auto fits every family and keeps the best on held-out data (or branch-wise "
        "cross-validation); twin is the only one that writes plant_fit.yaml",
    )
    dead_zone_threshold_fraction: float = Field(
        0.02,
        gt=0,
        lt=1,
        description="A dead zone ends once the output has moved back this fraction of its range after a reversal",
    )
    dead_zone_threshold: float | None = Field(
        None, gt=0, description="The same threshold in the output's units (deg on a backend); replaces the fraction"
    )
    smoothing_samples: int | Literal["auto"] = Field(
        "auto",
        description="Moving-average width over input and output before extremes are taken and before the input "
        "drives the models (1: none); auto: from the samples per branch, never moving a reversal",
    )

    @field_validator("smoothing_samples")
    @classmethod
    def _width(cls, value: int | str) -> int | str:
        if value != "auto" and value < 1:
            raise ValueError("a moving-average width is at least 1 (1: no smoothing), or auto")
        return value

    min_reversal_swing_fraction: float = Field(
        DEFAULT_MIN_SWING_FRACTION,
        gt=0,
        lt=1,
        description="Measured signals (a CSV, a tracking run) turn only once they have come back this "
        "fraction of their range",
    )
    fit: HysteresisFitConfig = HysteresisFitConfig()
