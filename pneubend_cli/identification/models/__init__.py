"""Hysteresis model families behind one interface (`base.HysteresisModel`), by the name a model file gives.

Families: `twin` (the digital twin's own), `pi` (classical Prandtl-Ishlinskii), `gpi`
(generalised PI with input dead band and saturating envelope), `preisach` (discrete
Preisach), and the `linear` baseline without hysteresis.
"""

from pneubend_cli.identification.models.base import FitData, Fitted, HysteresisModel
from pneubend_cli.identification.models.linear import LinearModel
from pneubend_cli.identification.models.prandtl_ishlinskii import GeneralisedPIModel, PrandtlIshlinskiiModel
from pneubend_cli.identification.models.preisach import PreisachModel
from pneubend_cli.identification.models.twin import TwinModel

FAMILIES: dict[str, type[HysteresisModel]] = {
    model.family: model for model in (TwinModel, PrandtlIshlinskiiModel, GeneralisedPIModel, PreisachModel, LinearModel)
}
HYSTERESIS_FAMILIES = ("twin", "pi", "gpi", "preisach")  # what `--model` chooses among; linear is the baseline

__all__ = ["FAMILIES", "HYSTERESIS_FAMILIES", "FitData", "Fitted", "HysteresisModel"]
