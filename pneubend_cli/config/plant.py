"""Parameters of the simulated actuator (the `sim` backend), every one with its unit in its name.

Defaults describe a digital twin of the paper's rig: a Festo MPYE-5-M5 proportional
valve on a 500 kPa supply, a PAM bladder of a few tens of cm^3, asymmetric
pressure-widening hysteresis, a second-order mechanical lag, a bend sensor and a
1-5 V pressure sensor read by 16-bit boards. Nothing here knows which controller runs.
"""

from typing import Annotated, Any, Literal

from pydantic import Field, NonNegativeFloat, model_validator

from pneubend_cli.core.models import FieldsError, StrictModel


class ValveConfig(StrictModel):
    """5/3 proportional flow valve: spool lag, overlap, offset neutral, leakage, ISO 6358 flow."""

    supply_pressure_kpa: float = Field(500.0, gt=0, description="Supply, gauge")
    fill_conductance_dm3_per_s_bar: float = Field(0.4, gt=0, description="ISO 6358 C, supply->chamber, full opening")
    exhaust_conductance_dm3_per_s_bar: float = Field(
        0.4, gt=0, description="ISO 6358 C, chamber->exhaust, full opening"
    )
    critical_pressure_ratio: float = Field(0.30, gt=0, lt=1, description="ISO 6358 b")
    laminar_pressure_ratio: float = Field(
        0.995, gt=0, lt=1, description="Above this downstream/upstream ratio the flow is taken linear (laminar)"
    )
    neutral_v: float = Field(5.04, gt=0, lt=10, description="Voltage at which the spool is centred")
    overlap_v: float = Field(0.10, ge=0, lt=5, description="Half-width of the closed band around neutral")
    leakage_fraction: float = Field(
        0.004, ge=0, lt=1, description="Leakage conductance at neutral, as a fraction of full opening, to each port"
    )
    spool_time_constant_s: float = Field(0.004, gt=0, description="First-order lag of the spool")
    full_stroke_v: float = Field(5.0, gt=0, description="Voltage from neutral to full opening")
    opening_exponent: float = Field(
        1.0,
        ge=0.5,
        le=4.0,
        description="Flow opening = (spool travel past the overlap)^this; >1: low gain near neutral",
    )


class ChamberConfig(StrictModel):
    """Bladder air: polytropic, volume growing with bending."""

    dead_volume_cm3: float = Field(20.0, gt=0, description="Volume at 0 deg, tube included")
    volume_per_deg_cm3: float = Field(0.40, ge=0, description="Volume growth per degree of bending")
    polytropic_index: float = Field(
        1.2, ge=1.0, le=1.4, description="n of the chamber air: 1 isothermal, 1.4 adiabatic"
    )
    air_temperature_k: float = Field(293.15, gt=0, description="Temperature of the supply air")
    atmospheric_pressure_kpa: float = Field(101.325, gt=0, description="Exhaust and gauge reference, absolute")
    line_volume_cm3: float = Field(
        0.0, ge=0, description="Tube and fittings between valve and bladder as a separate volume; 0: none (lumped)"
    )
    line_conductance_dm3_per_s_bar: float = Field(0.3, gt=0, description="ISO 6358 C of the tube into the bladder")
    pressure_sensor_at: Literal["chamber", "valve"] = Field(
        "chamber", description="Where the pressure sensor taps: the bladder, or the valve end of the line"
    )

    @model_validator(mode="after")
    def _line_integrable(self) -> "ChamberConfig":
        if 0 < self.line_volume_cm3 < 2.0:
            raise FieldsError(
                "line_volume_cm3 must be 0 (no line) or at least 2 (smaller is too stiff to integrate)",
                "line_volume_cm3",
            )
        if self.pressure_sensor_at == "valve" and self.line_volume_cm3 == 0:
            raise FieldsError(
                "pressure_sensor_at: valve needs a line (line_volume_cm3 > 0)", "pressure_sensor_at", "line_volume_cm3"
            )
        return self


class HysteresisConfig(StrictModel):
    """Generalised Prandtl-Ishlinskii pressure -> angle map.

    Each play operator i holds a state z_i (kPa) inside the band p -+ r_i(p), with
    r_i(p) = band_i * p / (1 + p / band_saturation_pressure_kpa): zero at 0 kPa, so
    every loop closes at atmosphere, widening with pressure and levelling off. The
    weighted mean z of the states goes through the monotone output map
    angle = gain * saturation * (1 - exp(-z / saturation)).
    """

    band_fractions: list[Annotated[float, Field(ge=0, lt=1)]] = Field(
        default=[0.2, 0.5, 0.7, 0.9],
        min_length=1,
        description="Half-width of each play operator's band relative to pressure, at low pressure",
    )
    band_saturation_pressure_kpa: float = Field(
        120.0, gt=0, description="Pressure at which the bands' widening has halved"
    )
    weights: list[NonNegativeFloat] = Field(
        default=[0.35, 0.2, 0.2, 0.25], min_length=1, description="Weight of each operator"
    )
    angle_gain_deg_per_kpa: float = Field(0.47, gt=0, description="Slope of the output map at 0 kPa")
    saturation_pressure_kpa: float = Field(400.0, gt=0, description="Pressure scale of the map's saturation")
    creep_fraction: float = Field(
        0.0, ge=0, lt=1, description="Share of the bank output reached only through viscoelastic creep; 0: none"
    )
    creep_time_constant_s: float = Field(0.3, gt=0, description="Time constant of the bladder's creep")

    @model_validator(mode="after")
    def _bank_is_consistent(self) -> "HysteresisConfig":
        if len(self.band_fractions) != len(self.weights):
            raise FieldsError(
                f"band_fractions has {len(self.band_fractions)} entries but weights has {len(self.weights)}",
                "band_fractions",
                "weights",
            )
        if sum(self.weights) <= 0:
            raise FieldsError("weights must have a positive sum", "weights")
        return self


class MechanicsConfig(StrictModel):
    """Second-order lag from the hysteretic static angle to the actual bending angle."""

    natural_frequency_hz: float = Field(
        4.0, gt=0, description="Of the second-order lag from the hysteresis output to the angle"
    )
    damping_ratio: float = Field(0.8, gt=0, description="Of the same lag")
    static_friction_deg_per_kpa: float = Field(
        0.0, ge=0, description="Stick band of bladder/plate/sheath friction, in deg of drive per kPa; 0: none"
    )
    kinetic_friction_ratio: float = Field(0.8, ge=0, le=1, description="Sliding over sticking friction")


class SensorsConfig(StrictModel):
    """Bend sensor, pressure sensor and the analog boards (paper Sec. II.B)."""

    angle_resolution_deg: float = Field(1.0 / 64.0, gt=0, description="Bend sensor quantisation step")
    angle_noise_rms_deg: float = Field(0.05, ge=0, description="Bend sensor noise")
    angle_time_constant_s: float = Field(0.0, ge=0, description="First-order lag of the bend sensor; 0: none")
    angle_backlash_deg: float = Field(0.0, ge=0, description="Half-width of the bend sensor's own hysteresis")
    pressure_zero_v: float = Field(1.0, description="Sensor output at 0 kPa gauge (1-5 V for 0-1 MPa)")
    pressure_kpa_per_v: float = Field(250.0, gt=0, description="Pressure sensor scale")
    pressure_offset_kpa: float = Field(0.5, description="Sensor zero error, unknown to the controller")
    pressure_noise_rms_kpa: float = Field(0.2, ge=0, description="Pressure sensor noise")
    adc_bits: int = Field(16, ge=8, le=24, description="Input board resolution")
    adc_min_v: float = Field(-10.0, description="Input board range, low end")
    adc_max_v: float = Field(10.0, description="Input board range, high end")
    dac_bits: int = Field(16, ge=8, le=24, description="Output board resolution")
    dac_min_v: float = Field(0.0, description="Output board range, low end")
    dac_max_v: float = Field(10.0, description="Output board range, high end")

    @model_validator(mode="after")
    def _ranges_ordered(self) -> "SensorsConfig":
        if not self.adc_min_v < self.adc_max_v:
            raise FieldsError("expected adc_min_v < adc_max_v", "adc_min_v", "adc_max_v")
        if not self.dac_min_v < self.dac_max_v:
            raise FieldsError("expected dac_min_v < dac_max_v", "dac_min_v", "dac_max_v")
        return self


class PlantConfig(StrictModel):
    valve: ValveConfig = ValveConfig()
    chamber: ChamberConfig = ChamberConfig()
    hysteresis: HysteresisConfig = HysteresisConfig()
    mechanics: MechanicsConfig = MechanicsConfig()
    sensors: SensorsConfig = SensorsConfig()
    max_substep_s: float = Field(
        2.0e-4,
        ge=1.0e-6,
        le=1.0e-3,
        description="Longest integration sub-step; each control tick is split into equal sub-steps no longer than this",
    )

    @model_validator(mode="before")
    @classmethod
    def _renamed_substeps(cls, data: Any) -> Any:
        if isinstance(data, dict) and "substeps_per_tick" in data:
            raise ValueError(
                "substeps_per_tick is replaced by max_substep_s, the longest sub-step in s "
                "(2.0e-4 gives the former 10 sub-steps per 500 Hz tick)"
            )
        return data
