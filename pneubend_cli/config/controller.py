"""Controller configuration: the paper's Table I (PID gains) and Table II (adaptive tuner).

Every default is the paper's value in the paper's unit; the unit is in the field name.
"""

from enum import Enum
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from pneubend_cli.core.models import FieldsError, FilePath, StrictModel


class Method(str, Enum):
    """The five control methods compared in the paper (Sec. IV), and the model-based alternative it cites.

    `inverse_model`: the reference passed through the inverse of an identified hysteresis
    model gives the feedforward pressure, the paper's outer PID corrects around it;
    `inverse_model_fb_adaptive` adds the paper's adaptive feedback gain (control.cascade).
    """

    PID = "pid"
    FF_STATIC = "ff_static"
    FF_ADAPTIVE = "ff_adaptive"
    FB_ADAPTIVE = "fb_adaptive"
    TWO_DOF = "two_dof"
    INVERSE_MODEL = "inverse_model"
    INVERSE_MODEL_FB_ADAPTIVE = "inverse_model_fb_adaptive"

    @property
    def label(self) -> str:
        """The method's name as the paper prints it."""
        return _LABELS[self]

    @property
    def feedforward_on(self) -> bool:
        """The paper's feedforward D (eq. 1) is on."""
        return self not in (Method.PID, *INVERSE_METHODS)

    @property
    def inverse_feedforward(self) -> bool:
        """The feedforward is the inverse hysteresis model's pressure (needs a model file)."""
        return self in INVERSE_METHODS

    @property
    def feedforward_adaptive(self) -> bool:
        return self in (Method.FF_ADAPTIVE, Method.TWO_DOF)

    @property
    def feedback_adaptive(self) -> bool:
        return self in (Method.FB_ADAPTIVE, Method.TWO_DOF, Method.INVERSE_MODEL_FB_ADAPTIVE)


# The paper's comparison, what `compare`, `sweep`, `tune` and `robust` run by default.
PAPER_METHODS = (Method.PID, Method.FF_STATIC, Method.FF_ADAPTIVE, Method.FB_ADAPTIVE, Method.TWO_DOF)
INVERSE_METHODS = (Method.INVERSE_MODEL, Method.INVERSE_MODEL_FB_ADAPTIVE)

_LABELS = {
    Method.PID: "PID",
    Method.FF_STATIC: "FF-static",
    Method.FF_ADAPTIVE: "FF-adaptive",
    Method.FB_ADAPTIVE: "FB-adaptive",
    Method.TWO_DOF: "2DoF",
    Method.INVERSE_MODEL: "Inverse-FF",
    Method.INVERSE_MODEL_FB_ADAPTIVE: "Inverse-FF+FB-adaptive",
}


class OuterLoopConfig(StrictModel):
    """Outer (bending angle -> pressure reference) PID, incremental form (paper eq. 2)."""

    kp_kpa_per_deg: float = Field(0.1, gt=0, description="Outer P gain K_P(0), Table I")
    ki_kpa_per_deg_s: float = Field(1.0e-5, ge=0, description="Outer I gain, Table I")
    kd_kpa_s_per_deg: float = Field(0.0, ge=0, description="Outer D gain, Table I")
    pressure_ref_max_kpa: float = Field(
        250.0, gt=0, description="P_d is clamped to [0, this]; accumulation stops at the clamp"
    )


class InnerLoopConfig(StrictModel):
    """Inner (pressure -> valve voltage) PID, positional form around the valve neutral."""

    kp_v_per_kpa: float = Field(8.0e-2, gt=0, description="Inner P gain, Table I")
    ki_v_per_kpa_s: float = Field(2.0e-5, ge=0, description="Inner I gain, Table I")
    kd_v_s_per_kpa: float = Field(0.0, ge=0, description="Inner D gain, Table I")
    valve_neutral_v: float = Field(5.0, ge=0, le=10, description="Voltage the controller assumes holds")
    valve_min_v: float = Field(0.0, ge=0, le=10, description="Lowest valve command")
    valve_max_v: float = Field(10.0, ge=0, le=10, description="Highest valve command")

    @model_validator(mode="after")
    def _neutral_inside_range(self) -> "InnerLoopConfig":
        if not self.valve_min_v < self.valve_neutral_v < self.valve_max_v:
            raise FieldsError(
                "expected valve_min_v < valve_neutral_v < valve_max_v", "valve_min_v", "valve_neutral_v", "valve_max_v"
            )
        return self


class FeedforwardConfig(StrictModel):
    """Feedforward D element (paper eq. 1): dP_ff = K_ff * thd1."""

    kff_kpa_s_per_deg: float = Field(5.0e-3, gt=0, description="Feedforward D gain K_ff(0), Table I")


class PseudoDifferentialConfig(StrictModel):
    """First-order filtered derivative s / (tau s + 1) giving thd1 and thd2.

    The paper gives no cut-off. 10 Hz (tau = 15.9 ms) keeps the derivative's lag small
    against U-turns lasting a second or more while rejecting reference rounding noise.
    """

    cutoff_hz: float = Field(10.0, gt=0, description="Cut-off 1/(2 pi tau)")
    discretisation: Literal["tustin", "backward_euler"] = Field(
        "tustin", description="How the filtered derivative is discretised (the paper does not say)"
    )


class FeedbackTunerConfig(StrictModel):
    """Adaptive rule for the feedback P gain (eqs. 3-8). Table II, symmetric by default."""

    m1_kpa_per_deg_s: float = Field(1.4, ge=0, description="M_1 (thd2 < 0 branch)")
    m2_kpa_per_deg_s: float = Field(1.4, ge=0, description="M_2 (thd2 > 0 branch)")
    b1_deg_s: float = Field(20.0, gt=0, description="b_1: velocity offset in the denominator (thd2 < 0 branch)")
    b2_deg_s: float = Field(20.0, gt=0, description="b_2: velocity offset in the denominator (thd2 > 0 branch)")
    c1_deg_s2: float = Field(3.5e5, gt=0, description="c_1: acceleration offset in the denominator (thd2 < 0)")
    c2_deg_s2: float = Field(3.5e5, gt=0, description="c_2: acceleration offset in the denominator (thd2 > 0)")
    kappa: float = Field(1.0, ge=0, description="Error-driven exponent of f (eq. 7)")
    lambda_: float = Field(0.20, ge=0, alias="lambda", description="Gain-central exponent of g (eq. 8)")


class FeedforwardTunerConfig(StrictModel):
    """Adaptive rule for the feedforward D gain (eqs. 3-5, 9-10). Table II, symmetric by default."""

    m1_kpa_per_deg: float = Field(0.15, ge=0, description="M_1 (thd2 < 0 branch)")
    m2_kpa_per_deg: float = Field(0.15, ge=0, description="M_2 (thd2 > 0 branch)")
    b1_deg_s: float = Field(30.0, gt=0, description="b_1: velocity offset in the denominator (thd2 < 0 branch)")
    b2_deg_s: float = Field(30.0, gt=0, description="b_2: velocity offset in the denominator (thd2 > 0 branch)")
    c1_deg_s2: float = Field(2.0e5, gt=0, description="c_1: acceleration offset in the denominator (thd2 < 0)")
    c2_deg_s2: float = Field(2.0e5, gt=0, description="c_2: acceleration offset in the denominator (thd2 > 0)")
    mu: float = Field(0.60, ge=0, description="Natural-gain-decreasing factor of h (eq. 10)")


class TunerConfig(StrictModel):
    theta_max_deg: float = Field(60.0, gt=0, description="Theta of eq. 4, the top of the working range")
    feedback: FeedbackTunerConfig = FeedbackTunerConfig()
    feedforward: FeedforwardTunerConfig = FeedforwardTunerConfig()


# The rate at which the paper ran and at which Tables I and II define the gains. At any
# other rate the per-tick increments are rescaled (control.cascade), the gains are not.
REFERENCE_SAMPLE_RATE_HZ = 500.0
# Below this the rescaling cannot help: the inner pressure loop (positional, Table I),
# sampled this slowly and a tick late, no longer behaves as at 500 Hz. On the twin each
# method's RMSE stays within 3 % of its 500 Hz value from 100 Hz to 5 kHz, within 6 %
# at 50 Hz, and is 2-4 times as large at 25 Hz.
MIN_SAMPLE_RATE_HZ = 100.0


class InverseModelConfig(StrictModel):
    """The hysteresis model whose inverse gives the inverse-model methods' feedforward pressure."""

    path: FilePath | None = Field(
        None,
        description="A hysteresis_model.json from `identify` (any family with an inverse), relative to the config; "
        "unset: the twin is identified first (cached by plant and identify settings)",
    )

    @field_validator("path")
    @classmethod
    def _relative_to_the_config(cls, path: Path | None, info: ValidationInfo) -> Path | None:
        base_dir = (info.context or {}).get("base_dir")  # the config file's directory, when loaded from one
        return path if path is None or path.is_absolute() or base_dir is None else base_dir / path


class ControllerConfig(StrictModel):
    method: Method = Field(Method.TWO_DOF, description="The control method a run uses (compare runs several)")
    sample_rate_hz: float = Field(
        500.0,
        gt=0,
        description=f"Control rate; the gains stay defined at {REFERENCE_SAMPLE_RATE_HZ:g} Hz, the paper's rate",
    )
    outer: OuterLoopConfig = OuterLoopConfig()
    inner: InnerLoopConfig = InnerLoopConfig()
    feedforward: FeedforwardConfig = FeedforwardConfig()
    pseudo_differential: PseudoDifferentialConfig = PseudoDifferentialConfig()
    tuner: TunerConfig = TunerConfig()
    inverse_model: InverseModelConfig = InverseModelConfig()

    @field_validator("sample_rate_hz")
    @classmethod
    def _fast_enough_for_the_gains(cls, rate_hz: float) -> float:
        if rate_hz < MIN_SAMPLE_RATE_HZ:
            raise ValueError(
                f"{rate_hz:g} Hz is below {MIN_SAMPLE_RATE_HZ:g} Hz: so slowly sampled and a tick late, the inner "
                f"pressure loop no longer behaves as with the paper's gains (defined at "
                f"{REFERENCE_SAMPLE_RATE_HZ:g} Hz), and tracking degrades several-fold"
            )
        return rate_hz

    @property
    def dt_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    @property
    def increment_scale(self) -> float:
        """dt / dt_ref: what a per-tick increment defined at the reference rate is multiplied by; exactly 1 there."""
        return REFERENCE_SAMPLE_RATE_HZ / self.sample_rate_hz
