"""What `identify` prints: the dead-zone table, the fit's RMSE and its parameters beside the twin's."""

import math

from rich.table import Table

from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.identification.deadzones import DeadZone
from pneubend_cli.identification.fit import HysteresisFit


def dead_zone_console_table(zones: list[DeadZone], threshold_deg: float) -> Table:
    table = Table(title=f"dead zones (angle moved back {threshold_deg:g} deg)", title_justify="left")
    for name in ("direction", "angle_deg", "pressure_kpa", "width_kpa"):
        table.add_column(name, justify="left" if name == "direction" else "right")
    for zone in zones:
        width = "-" if math.isnan(zone.width_kpa) else f"{zone.width_kpa:.2f}"
        table.add_row(zone.direction, f"{zone.angle_deg:.2f}", f"{zone.pressure_kpa:.2f}", width)
    return table


def fit_console_table(fit: HysteresisFit, twin: PlantConfig | None) -> Table:
    """Fitted parameters; with the sim, the twin's true values beside them."""
    table = Table(title="fitted hysteresis family", title_justify="left")
    table.add_column("parameter")
    table.add_column("fitted", justify="right")
    if twin is not None:
        table.add_column("twin (true)", justify="right")
    h, true = fit.hysteresis, twin.hysteresis if twin else None
    rows = []
    for i, (band, weight) in enumerate(zip(h.band_fractions, h.weights)):
        # Operators are sorted by band in both; the twin may have another count.
        known = true is not None and i < len(true.band_fractions)
        rows.append((f"band_fractions[{i}]", f"{band:.3f}", known and f"{true.band_fractions[i]:.3f}"))
        rows.append((f"weights[{i}] (normalised)", f"{weight:.3f}", known and f"{_normalised(true.weights)[i]:.3f}"))
    for field in ("band_saturation_pressure_kpa", "angle_gain_deg_per_kpa", "saturation_pressure_kpa"):
        rows.append((field, f"{getattr(h, field):.4g}", true and f"{getattr(true, field):.4g}"))
    offset = twin and f"{twin.sensors.pressure_offset_kpa:.3g}"
    rows.append(("sensors.pressure_offset_kpa", f"{fit.pressure_offset_kpa:.3g}", offset))
    if fit.natural_frequency_hz is not None:
        kind = "fitted" if fit.mechanical_lag == "fit" else "config"
        frequency = twin and f"{twin.mechanics.natural_frequency_hz:.3g}"
        rows.append((f"mechanics.natural_frequency_hz ({kind})", f"{fit.natural_frequency_hz:.3g}", frequency))
    for name, fitted, known in rows:
        table.add_row(name, fitted, *([known or "-"] if twin is not None else []))
    return table


def _normalised(weights: list[float]) -> list[float]:
    total = sum(weights)
    return [w / total for w in weights]
