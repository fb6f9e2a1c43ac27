"""A model file (identify's hysteresis_model.json, read by the inverse-model methods and `--plant`) is read through
its pydantic models: every field of the wrong type, every number not finite or beyond the bound, refused naming the
file and the field; never a traceback, never a feedforward silently off."""

import copy
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from pneubend_cli.cli import app
from pneubend_cli.config.plant import HysteresisConfig
from pneubend_cli.core.errors import InputError
from pneubend_cli.identification.modelfile import MAX_PARAMETER_MAGNITUDE, load_model, write_model_file
from pneubend_cli.identification.models import FAMILIES

PARAMETERS = {
    "linear": {"gain": 0.5, "offset": 1.0},
    "pi": {"radii": [0.0, 10.0, 20.0], "weights": [0.2, 0.1, 0.05], "offset": 0.0},
    "gpi": {"threshold": 5.0, "radii": [0.0, 10.0], "weights": [0.3, 0.1], "saturation": 100.0, "offset": 0.0},
    "preisach": {"input_min": 0.0, "input_max": 200.0, "levels": 3, "relay_weights": [1.0] * 6, "linear_weight": 0.1,
                 "offset": 0.0},
    "twin": {"hysteresis": HysteresisConfig().model_dump(), "pressure_offset": 0.0, "natural_frequency_hz": None,
             "damping_ratio": None},
}  # fmt: skip
BAD_VALUES = [1e300, -1e300, 10 * MAX_PARAMETER_MAGNITUDE, "x", True, {"a": 1.0}, [1e300]]


def _model_file(tmp_path, family):
    path = tmp_path / f"{family}.json"
    write_model_file(path, FAMILIES[family].from_parameters(copy.deepcopy(PARAMETERS[family])), {})
    return path


def _places(node, prefix=()):
    """Every place (a key path) in a model's parameters: each scalar, each list and each list item."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _places(value, (*prefix, key))
        return
    if node is not None:
        yield prefix
    if isinstance(node, list):
        for index, value in enumerate(node):
            yield from _places(value, (*prefix, index))


@pytest.mark.parametrize("family", list(PARAMETERS))
def test_every_parameter_of_the_wrong_type_or_beyond_the_bound_is_refused_at_its_field(tmp_path, family):
    source = json.loads(_model_file(tmp_path, family).read_text())
    tampered = tmp_path / "tampered.json"
    places = [p for p in _places(source["parameters"]) if p != ("relay_order",)]
    assert places
    for place in places:
        for value in BAD_VALUES:
            content = copy.deepcopy(source)
            node = content["parameters"]
            for key in place[:-1]:
                node = node[key]
            if isinstance(node[place[-1]], list) and isinstance(value, list):
                continue  # a list for a list: only its items are checked, by the item places
            node[place[-1]] = value
            tampered.write_text(json.dumps(content))
            field = ".".join(map(str, ("parameters", *place)))
            with pytest.raises(InputError) as refused:
                load_model(tampered)
            assert str(refused.value).startswith(f"{tampered}: {field}"), (place, value, str(refused.value))


@pytest.mark.parametrize("family", list(PARAMETERS))
def test_a_model_within_the_bounds_loads_and_its_inverse_is_finite(tmp_path, family):
    model, _ = load_model(_model_file(tmp_path, family))
    assert model.parameters() == FAMILIES[family].from_parameters(copy.deepcopy(PARAMETERS[family])).parameters()
    if model.has_inverse:
        assert np.all(np.isfinite(model.inverse(np.linspace(0.0, 60.0, 50))))


@pytest.mark.parametrize(
    ("field", "value"),
    [("family", 3), ("family", ["pi"]), ("has_inverse", "yes"), ("input", "kPa"), ("output", {"unit": 3}),
     ("parameters", [1.0])],
)  # fmt: skip
def test_a_model_files_own_fields_of_the_wrong_type_are_refused_naming_them(tmp_path, field, value):
    path = _model_file(tmp_path, "pi")
    content = json.loads(path.read_text())
    content[field] = value
    path.write_text(json.dumps(content))
    with pytest.raises(InputError, match=rf"^{path}: {field}"):
        load_model(path)


@pytest.mark.parametrize("value", [1e300, "heavy"])
def test_compare_with_a_model_of_overflowing_or_mistyped_weights_exits_2_naming_file_and_field(tmp_path, value):
    path = _model_file(tmp_path, "pi")
    content = json.loads(path.read_text())
    content["parameters"]["weights"][1] = value
    path.write_text(json.dumps(content))
    out = tmp_path / "out"
    done = CliRunner().invoke(app, ["compare", "paper", "-m", "inverse_model", "--model", str(path), "--out", str(out)])
    assert done.exit_code == 2, done.output
    assert f"{path}: parameters.weights.1" in done.stderr and "Traceback" not in done.output
    assert not out.exists()
