"""What `identify` prints: the dead-zone table, the family table, the twin fit's parameters beside the twin's."""

import math

from rich.markup import escape
from rich.table import Table

from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.identification.deadzones import DeadZone
from pneubend_cli.identification.families import FamilyFits, Signals
from pneubend_cli.identification.fit import HysteresisFit


def _with_unit(name: str, unit: str | None) -> str:
    """A column heading with its unit, escaped: rich would take a bare ``[deg]`` for a style and drop it."""
    return escape(f"{name} [{unit}]") if unit else name


def dead_zone_console_table(zones: list[DeadZone], threshold: float, signals: Signals) -> Table:
    out_unit = f" {signals.output_unit}" if signals.output_unit else ""
    title = f"dead zones ({signals.output_name} moved back {threshold:.3g}{out_unit})"
    table = Table(title=title, title_justify="left")
    rate_unit = f"{signals.input_unit}/s" if signals.input_unit else "per s"
    names = ("direction", _with_unit(signals.output_name, signals.output_unit),
             _with_unit(signals.input_name, signals.input_unit), _with_unit("width", signals.input_unit),
             _with_unit("rate", rate_unit))  # fmt: skip
    for name in names:
        table.add_column(name, justify="left" if name == "direction" else "right")
    for zone in zones:
        width = "-" if math.isnan(zone.width_kpa) else f"{zone.width_kpa:.4g}"
        rate = "-" if math.isnan(zone.rate_kpa_s) else f"{zone.rate_kpa_s:.3g}"
        table.add_row(zone.direction, f"{zone.angle_deg:.4g}", f"{zone.pressure_kpa:.4g}", width, rate)
    return table


def family_console_table(fitting: FamilyFits, signals: Signals) -> Table:
    """Fitted and validation RMSE of every family, absolute and in % of the output's range."""
    unit = escape(f" [{signals.output_unit}]") if signals.output_unit else ""
    validation = fitting.chosen.validation
    title = f"model families (val.: {validation}; % of the output's range; * chosen)"
    table = Table(title=title, title_justify="left")
    for name in ("family", f"fit RMSE{unit}", "fit %", f"val. RMSE{unit}", "val. %", f"val. max{unit}", "s",
                 "warn."):  # fmt: skip
        table.add_column(name, justify="left" if name == "family" else "right")
    for row in fitting.table.itertuples():
        table.add_row(
            f"{row.family}{' *' if row.chosen else ''}", f"{row.rmse_fitted:.3g}", f"{row.rmse_fitted_percent:.2f}",
            f"{row.rmse_validation:.3g}", f"{row.rmse_validation_percent:.2f}", f"{row.max_error_validation:.3g}",
            f"{row.fit_time_s:.2f}", str(row.warnings),
        )  # fmt: skip
    return table


def fit_console_table(fit: HysteresisFit, twin: PlantConfig | None) -> Table:
    """Fitted parameters; with the sim, the twin's true values beside them."""
    table = Table(title="fitted twin family", title_justify="left")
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
