"""Plant variation for `robust`: distributions on plant parameters, and seeded samples of valid plants.

A variation is `PATH=DIST` on a numeric plant parameter (`plant.valve.neutral_v`), or on
a list of them (`plant.hysteresis.weights`: every element drawn independently), or on
one element (`plant.hysteresis.weights.0`). DIST is one of

- `normal(mean,sd)`: mean + sd * N(0, 1)
- `uniform(lo,hi)`: uniform on [lo, hi)
- `lognormal(mu,sigma)`: exp(mu + sigma * N(0, 1)), so mu and sigma are those of the
  parameter's logarithm (numpy's parametrisation; the median is exp(mu))
- relative to the nominal value x0 of the config: `+-20%` or `uniform(+-20%)` is
  x0 * (1 + U(-0.2, 0.2)); `normal(+-5%)` is x0 * (1 + 0.05 N(0, 1));
  `lognormal(+-10%)` is x0 * exp(0.10 N(0, 1)) (median x0, never changes sign).

Each sample is validated by the plant's own models. A draw that is not a valid plant
(a negative damping ratio from a wide normal, a band fraction past 1) is drawn again,
so each distribution is in effect truncated to the valid plants; the redraws are
counted and reported, and a sample that finds no valid plant in MAX_DRAWS draws stops
the command with the reason (the distribution lies mostly outside the valid range).

Sample i draws from its own generator, `SeedSequence(seed, spawn_key=(i,))`: its noise
seed first, then its parameters, so sample i is the same whatever the number of
samples and wherever it is evaluated.
"""

import copy
import math
import re
import sys
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import ValidationError

from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.core.errors import InputError

# Draws a sample may take to find a valid plant before the command stops.
MAX_DRAWS = 100

# The default variation: what changes between two builds of the paper's actuator, or
# one build over months (bladders age, tubes are cut to other lengths, temperature
# drifts). Assumed spreads, not measured ones; replace them with your rig's.
DEFAULT_VARIATIONS = (
    # The play bands and their weights shape the hysteresis loop: a silicone bladder's
    # loss changes with temperature and ageing. +-10 % keeps the widest band (0.9) below
    # 1, where the model is valid; weights +-20 % change the loop's shape, not just its size.
    "plant.hysteresis.band_fractions=+-10%",
    "plant.hysteresis.weights=+-20%",
    # Stiffness of bladder and plate: the angle per kPa differs between builds.
    "plant.hysteresis.angle_gain_deg_per_kpa=+-10%",
    # Valve-to-valve spread and fittings: +-20 % of sonic conductance, both ports.
    "plant.valve.fill_conductance_dm3_per_s_bar=+-20%",
    "plant.valve.exhaust_conductance_dm3_per_s_bar=+-20%",
    # The spool's true neutral is offset from 5 V and drifts with temperature: +-0.1 V
    # around the twin's 5.04 V (the controller assumes 5.0 V).
    "plant.valve.neutral_v=uniform(4.94,5.14)",
    # Tube length and fittings change the dead volume; the bladder's growth per degree
    # differs between builds.
    "plant.chamber.dead_volume_cm3=+-20%",
    "plant.chamber.volume_per_deg_cm3=+-20%",
    # Payload and plate change the mechanical resonance and its damping.
    "plant.mechanics.natural_frequency_hz=+-20%",
    "plant.mechanics.damping_ratio=+-25%",
)

_NUMBER = r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*"
# ASCII digits only, as every number the project reads (re's \d alone would take any script's digits).
_ABSOLUTE = re.compile(rf"(normal|uniform|lognormal)\({_NUMBER},{_NUMBER}\)", re.ASCII)
_RELATIVE = re.compile(rf"(?:\+-{_NUMBER}%)|(?:(normal|uniform|lognormal)\(\+-{_NUMBER}%\))", re.ASCII)
DIST_FORMS = "normal(mean,sd), uniform(lo,hi), lognormal(mu,sigma), +-P% (uniform), normal(+-P%), lognormal(+-P%)"


@dataclass(frozen=True)
class Distribution:
    kind: Literal["normal", "uniform", "lognormal"]
    a: float  # mean, lo or mu; 0 for a relative form
    b: float  # sd, hi or sigma; the fraction (0.2 for 20 %) for a relative form
    relative: bool

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        if self.relative:
            if self.kind == "uniform":
                return nominal * (1.0 + rng.uniform(-self.b, self.b))
            if self.kind == "normal":
                return nominal * (1.0 + self.b * rng.standard_normal())
            return nominal * math.exp(self.b * rng.standard_normal())
        if self.kind == "uniform":
            return rng.uniform(self.a, self.b)
        if self.kind == "normal":
            return self.a + self.b * rng.standard_normal()
        return math.exp(self.a + self.b * rng.standard_normal())


@dataclass(frozen=True)
class Variation:
    path: str  # as given: plant.SECTION.FIELD[.INDEX]
    text: str  # the distribution as given
    distribution: Distribution


@dataclass(frozen=True)
class PlantSample:
    index: int
    plant: PlantConfig
    values: dict[str, float]  # each varied parameter (list elements as PATH.INDEX) -> its value
    noise_seed: int
    draws: int  # 1 when the first draw was a valid plant


def parse_variation(text: str) -> Variation:
    """`PATH=DIST`, e.g. `plant.valve.neutral_v=normal(5.04,0.03)` or `plant.chamber.dead_volume_cm3=+-20%`."""
    path, sep, dist_text = text.partition("=")
    path, dist_text = path.strip(), dist_text.strip()
    if not sep or not path or not dist_text:
        raise InputError(f"--vary {text!r}: expected PATH=DIST, e.g. plant.chamber.dead_volume_cm3=+-20%")
    return Variation(path, dist_text, _parse_distribution(text, dist_text))


def default_variations() -> list[Variation]:
    return [parse_variation(text) for text in DEFAULT_VARIATIONS]


def check_variations(variations: list[Variation], nominal: PlantConfig) -> list[str]:
    """Check every path names a numeric parameter of the plant; returns the varied columns (list elements expanded).

    A parameter may be varied once: a list and one of its elements may not both be given.
    """
    plant = nominal.model_dump()
    columns: list[str] = []
    for variation in variations:
        for column in _leaf_columns(variation, plant):
            if column in columns:
                raise InputError(f"--vary {variation.path}: {column} is varied twice; give it once")
            columns.append(column)
    return columns


def sample_plants(nominal: PlantConfig, variations: list[Variation], seed: int, samples: int) -> list[PlantSample]:
    """`samples` valid plants drawn around `nominal`, sample i from its own seeded generator."""
    plant = nominal.model_dump()
    leaves = [(column, v.distribution) for v in variations for column in _leaf_columns(v, plant)]
    return [_sample(plant, leaves, seed, i) for i in range(samples)]


def _sample(plant: dict, leaves: list[tuple[str, Distribution]], seed: int, index: int) -> PlantSample:
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
    noise_seed = int(rng.integers(2**63 - 1))
    problem = ""
    for draw in range(1, MAX_DRAWS + 1):
        values = {column: float(dist.draw(rng, _get(plant, column))) for column, dist in leaves}
        raw = copy.deepcopy(plant)
        for column, value in values.items():
            _set(raw, column, value)
        try:
            return PlantSample(index, PlantConfig.model_validate(raw), values, noise_seed, draw)
        except ValidationError as exc:
            error = exc.errors()[0]
            problem = f"{'.'.join(str(p) for p in ('plant', *error['loc']))}: {error['msg']}"
    raise InputError(
        f"--vary: sample {index} found no valid plant in {MAX_DRAWS} draws (last: {problem}); "
        "the distributions lie mostly outside the valid range"
    )


def _parse_distribution(text: str, dist: str) -> Distribution:
    compact = dist.replace(" ", "")
    relative = _RELATIVE.fullmatch(compact)
    if relative:
        bare, kind, wrapped = relative.groups()
        percent = float(bare or wrapped)
        if not 0.0 < percent < 100.0:
            raise InputError(f"--vary {text!r}: the relative spread must lie in (0, 100) %")
        return Distribution(kind or "uniform", 0.0, percent / 100.0, relative=True)
    absolute = _ABSOLUTE.fullmatch(compact)
    if absolute is None:
        raise InputError(f"--vary {text!r}: {dist!r} is not a distribution; expected one of {DIST_FORMS}")
    kind, a, b = absolute.group(1), float(absolute.group(2)), float(absolute.group(3))
    if kind == "uniform" and not a < b:
        raise InputError(f"--vary {text!r}: uniform(lo,hi) needs lo < hi")
    if kind in ("normal", "lognormal") and not b > 0:
        raise InputError(f"--vary {text!r}: {kind}'s second parameter (the spread) must be positive")
    if not _draws_finite(kind, a, b):
        raise InputError(
            f"--vary {text!r}: its values reach past the largest float (a uniform's range, or {_REACH_SPREADS:g} "
            "spreads from a normal's or lognormal's centre); give a narrower distribution"
        )
    return Distribution(kind, a, b, relative=False)


_REACH_SPREADS = 10.0  # a normal draw beyond 10 sd has probability 1.5e-23
_LOG_MAX_FLOAT = math.log(sys.float_info.max)


def _draws_finite(kind: str, a: float, b: float) -> bool:
    """Whether every value `kind(a, b)` draws in practice is a finite float (lognormal: exp of its normal)."""
    if kind == "uniform":
        return math.isfinite(b - a)
    if kind == "lognormal":
        return a + _REACH_SPREADS * b <= _LOG_MAX_FLOAT  # exp of a very negative number is only 0
    return math.isfinite(abs(a) + _REACH_SPREADS * b)


def _leaf_columns(variation: Variation, plant: dict) -> list[str]:
    """The columns `variation` varies, each spelled canonically (a list index as its non-negative decimal), so
    one parameter under two spellings (`weights.1`, `weights.+1`, `weights.-1` of three) is one column."""
    path = variation.path
    head, _, rest = path.partition(".")
    if head != "plant" or not rest:
        raise InputError(f"--vary {path}: only plant parameters vary; expected plant.SECTION.FIELD")
    path, value = _canonical(path, plant)
    if _is_real(value):
        return [path]
    if isinstance(value, list) and value and all(_is_real(v) for v in value):
        return [f"{path}.{i}" for i in range(len(value))]
    if isinstance(value, dict):
        raise InputError(
            f"--vary {variation.path}: a section, not a parameter; name one of its fields ({', '.join(value)})"
        )
    raise InputError(
        f"--vary {variation.path}: a {type(value).__name__}, not a real-valued parameter (or a list of them)"
    )


def _canonical(path: str, plant: dict) -> tuple[str, Any]:
    """`path` with every list index as its non-negative decimal, and the value there."""
    node: Any = plant
    keys = ["plant"]
    for key in path.split(".")[1:]:
        if isinstance(node, list):
            try:
                index = int(key)
            except ValueError:
                index = None
            if index is None or not -len(node) <= index < len(node):
                raise InputError(
                    f"--vary {path}: no such plant parameter ({key!r} is not an index of a list of {len(node)}, "
                    f"0..{len(node) - 1})"
                )
            index %= len(node)
            keys.append(str(index))
            node = node[index]
        elif isinstance(node, dict) and key in node:
            keys.append(key)
            node = node[key]
        else:
            raise InputError(f"--vary {path}: no such plant parameter (see the plant section of the config)")
    return ".".join(keys), node


def _is_real(value: Any) -> bool:
    return isinstance(value, float)  # int fields (bits, sub-steps) and flags do not vary continuously


def _get(plant: dict, column: str) -> Any:
    node: Any = plant
    for key in column.split(".")[1:]:
        node = node[int(key)] if isinstance(node, list) else node[key]
    return node


def _set(plant: dict, column: str, value: float) -> None:
    *parents, last = column.split(".")[1:]
    node: Any = plant
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    node[int(last) if isinstance(node, list) else last] = value
