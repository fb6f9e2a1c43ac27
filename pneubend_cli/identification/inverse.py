"""The inverse-model methods' feedforward: the reference through the inverse of an identified hysteresis model.

P_inv = H^-1[theta_d], computed for the whole reference before the run (references are
sampled in advance), from a `hysteresis_model.json` of any family with an inverse
(`identification.models`); the compiled loop adds it to the accumulated feedback, in
positional form (control.cascade, which documents the formulation). Each run's reference starts the model at rest, as
the actuator does.
"""

from pathlib import Path

import numpy as np

from pneubend_cli.config.controller import Method
from pneubend_cli.config.experiment import ExperimentConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.modelfile import load_model
from pneubend_cli.identification.models import HysteresisModel


def load_inverse_model(path: Path) -> HysteresisModel:
    """The model in `path`, checked to be one with an inverse that maps an angle (deg) to a pressure (kPa)."""
    model, content = load_model(path)
    if not model.has_inverse:
        raise InputError(f"{path}: the {model.family} family has no inverse; identify with another family")
    units = {side: (content.get(side) or {}).get("unit") for side in ("input", "output")}
    if units["input"] not in (None, "kPa") or units["output"] not in (None, "deg"):
        raise InputError(
            f"{path}: the model maps {units['input']} to {units['output']}; the controller needs kPa to deg"
        )
    try:  # parameters that load can still admit no inverse (a linear model of zero gain, say)
        model.inverse(np.array([0.0, 1.0]))
    except (ValueError, ZeroDivisionError, FloatingPointError) as exc:
        raise InputError(f"{path}: the model cannot be inverted ({exc})") from None
    return model


def configured_model(config: ExperimentConfig) -> HysteresisModel:
    """The model file named by `controller.inverse_model.path`, loaded; InputError if unset or unusable."""
    path = config.controller.inverse_model.path
    if path is None:
        raise InputError("controller.inverse_model.path: the inverse-model methods need a hysteresis model file")
    return load_inverse_model(path)


def feedforward_pressure_kpa(model: HysteresisModel, reference_deg: np.ndarray) -> np.ndarray:
    """P_inv for each tick of `reference_deg`, the model starting at rest."""
    pressure = np.ascontiguousarray(model.inverse(np.asarray(reference_deg, dtype=float)), dtype=np.float64)
    if pressure.shape != np.shape(reference_deg) or not np.all(np.isfinite(pressure)):
        raise InputError(f"the {model.family} model's inverse is not finite on this reference")
    return pressure


def method_feedforward(
    config: ExperimentConfig, method: Method, reference_deg: np.ndarray, model: HysteresisModel | None = None
) -> np.ndarray | None:
    """What `controller_params` needs for `method` on this reference: P_inv, or None for the paper's methods."""
    if not method.inverse_feedforward:
        return None
    return feedforward_pressure_kpa(model or configured_model(config), reference_deg)
