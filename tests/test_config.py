"""Config loading: the paper's file equals the built-in defaults; every error names file, line and field."""

import pytest

from pneubend_cli.config.controller import ControllerConfig, Method
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.config.identify import IdentifyConfig
from pneubend_cli.config.loading import apply_override, load_config
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.core.errors import InputError

from conftest import PAPER_CONFIG, ROOT


def test_paper_config_is_exactly_the_builtin_defaults(paper_config):
    assert paper_config.controller == ControllerConfig()
    assert paper_config.plant == PlantConfig()
    assert paper_config.identify == IdentifyConfig()
    assert paper_config.daq == DaqConfig()
    assert paper_config.backend == "sim"


def test_daq_defaults_are_the_papers_rig(paper_config):
    daq = paper_config.daq
    assert (daq.input.device, daq.input.range, daq.output.device, daq.output.range) == (
        "AIO000",
        "pm10",
        "AIO001",
        "pm10",
    )
    pressure = daq.input.pressure  # SMC PSE540: 1-5 V for 0-1 MPa
    assert (pressure.zero_v, pressure.zero_v + 1000.0 / pressure.kpa_per_v) == (1.0, 5.0)
    assert daq.output.vent_v == 0.0 and (daq.limits.valve_min_v, daq.limits.valve_max_v) == (0.0, 10.0)
    rig = load_config(ROOT / "configs" / "rig_example.yaml")
    assert rig.backend == "daq" and rig.daq.limits.pressure_max_kpa == 200.0


@pytest.mark.parametrize(
    "override, message",
    [
        ("daq.input.pressure.channel=0", "angle and pressure are both on channel 0"),
        ("daq.input.range=p5", "angle: [0.8, 5.6] V does not fit the p5 range"),
        ("daq.output.vent_v=-1", "output.vent_v must lie within [limits.valve_min_v, limits.valve_max_v]"),
        ("daq.output.range=p5", "limits: valve [0.0, 10.0] V is outside the p5 range"),
        ("daq.input.angle.zero_v=6", "expected min_v < zero_v < max_v"),
        ("daq.pacing.realtime_priority=0", "daq.pacing.realtime_priority: Input should be greater than or equal to 1"),
        ("daq.pacing.spin_us=2500", "daq.pacing.spin_us: Input should be less than or equal to 1900"),
        ("daq.sanity.stuck_after_s=0", "daq.sanity.stuck_after_s: Input should be greater than 0"),
        ("daq.vent.below_kpa=400", "vent.below_kpa must be below limits.pressure_max_kpa"),
        ("daq.limits.pressure_max=3", "daq.limits.pressure_max: Extra inputs are not permitted"),
    ],
)
def test_daq_section_is_strict(override, message):
    with pytest.raises(InputError) as error:
        load_config(PAPER_CONFIG, [override])
    assert message in str(error.value)


def test_paper_tables_i_and_ii_values(paper_config):
    c = paper_config.controller
    assert (c.inner.kp_v_per_kpa, c.inner.ki_v_per_kpa_s, c.inner.kd_v_s_per_kpa) == (8.0e-2, 2.0e-5, 0.0)
    assert (c.outer.kp_kpa_per_deg, c.outer.ki_kpa_per_deg_s, c.outer.kd_kpa_s_per_deg) == (0.1, 1.0e-5, 0.0)
    assert c.feedforward.kff_kpa_s_per_deg == 5.0e-3
    fb, ff = c.tuner.feedback, c.tuner.feedforward
    assert (fb.m1_kpa_per_deg_s, fb.b1_deg_s, fb.c1_deg_s2) == (1.4, 20.0, 3.5e5)
    assert (ff.m1_kpa_per_deg, ff.b1_deg_s, ff.c1_deg_s2) == (0.15, 30.0, 2.0e5)
    assert (c.tuner.theta_max_deg, fb.kappa, fb.lambda_, ff.mu) == (60.0, 1.0, 0.2, 0.6)
    assert c.sample_rate_hz == 500


def config_file(tmp_path, body):
    path = tmp_path / "exp.yaml"
    path.write_text(body)
    return path


REFS = "references:\n  - {name: a, kind: sine, duration_s: 5}\n"


def test_unknown_key_names_file_line_and_field(tmp_path):
    path = config_file(tmp_path, REFS + "controller:\n  outer:\n    kp_kpa_per_dg: 0.2\n")
    with pytest.raises(InputError) as error:
        load_config(path)
    assert f"{path}:5: controller.outer.kp_kpa_per_dg: Extra inputs are not permitted" in str(error.value)


def test_bad_value_names_field_and_value(tmp_path):
    path = config_file(tmp_path, REFS + "controller:\n  method: lqr\n  outer:\n    kp_kpa_per_deg: -1\n")
    with pytest.raises(InputError) as error:
        load_config(path)
    text = str(error.value)
    assert f"{path}:4: controller.method: Input should be 'pid', 'ff_static'" in text
    assert f"{path}:6: controller.outer.kp_kpa_per_deg: Input should be greater than 0 (got -1)" in text


def test_reference_errors_point_into_the_list(tmp_path):
    path = config_file(tmp_path, "references:\n  - {name: a, kind: sine, duration_s: 5}\n  - {name: b, kind: spiral}\n")
    with pytest.raises(InputError, match=r"exp.yaml:3: references.1: Input tag 'spiral'"):
        load_config(path)
    path = config_file(tmp_path, "references:\n  - name: a\n    kind: waypoints\n    duration_s: -3\n")
    with pytest.raises(InputError, match=r"exp.yaml:4: references.0.duration_s: Input should be greater than 0"):
        load_config(path)


def test_missing_references_and_duplicate_names(tmp_path):
    with pytest.raises(InputError, match=r"exp.yaml: references: Field required"):
        load_config(config_file(tmp_path, "seed: 1\n"))
    with pytest.raises(InputError, match=r"repeated: a"):
        load_config(config_file(tmp_path, REFS + "  - {name: a, kind: sine, duration_s: 6}\n"))


def test_invalid_yaml_names_line_and_column(tmp_path):
    with pytest.raises(InputError, match=r"exp.yaml:2:\d+: invalid YAML"):
        load_config(config_file(tmp_path, "seed: 1\n\tcontroller: 2\n"))


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="nope.yaml: config file not found"):
        load_config(tmp_path / "nope.yaml")


def test_hysteresis_bank_lengths_must_agree(tmp_path):
    path = config_file(tmp_path, REFS + "plant:\n  hysteresis:\n    band_fractions: [0.1, 0.2]\n    weights: [1]\n")
    with pytest.raises(InputError, match="band_fractions has 2 entries but weights has 1"):
        load_config(path)


def test_overrides_are_validated_like_the_file():
    config = load_config(
        PAPER_CONFIG, ["controller.method=pid", "plant.mechanics.damping_ratio=0.6", "references.0.name=x"]
    )
    assert config.controller.method is Method.PID
    assert config.plant.mechanics.damping_ratio == 0.6
    assert config.references[0].name == "x"
    with pytest.raises(InputError, match=r"controller.outer.kp_kpa_per_deg: Input should be greater than 0"):
        load_config(PAPER_CONFIG, ["controller.outer.kp_kpa_per_deg=0"])
    with pytest.raises(InputError, match="expected PATH=VALUE"):
        apply_override({}, "controller.method")
    with pytest.raises(InputError, match="references.5 is not an index"):
        apply_override({"references": []}, "references.5.name=x")


def test_plant_fragment_merges_key_by_key_before_overrides(tmp_path):
    fragment = tmp_path / "plant_fit.yaml"
    fragment.write_text("plant:\n  mechanics:\n    damping_ratio: 0.5\n  hysteresis:\n    weights: [1, 1, 1, 1]\n")
    config = load_config(PAPER_CONFIG, ["plant.mechanics.natural_frequency_hz=6"], [fragment])
    assert config.plant.mechanics.damping_ratio == 0.5
    assert config.plant.mechanics.natural_frequency_hz == 6.0
    assert config.plant.hysteresis.weights == [1, 1, 1, 1]
    assert config.plant.hysteresis.band_fractions == PlantConfig().hysteresis.band_fractions
    assert config.plant.valve == PlantConfig().valve


def test_plant_fragment_must_be_a_plant_section(tmp_path):
    fragment = tmp_path / "bad.yaml"
    fragment.write_text("mechanics:\n  damping_ratio: 0.5\n")
    with pytest.raises(InputError, match=r"bad.yaml: expected a single top-level 'plant:' section"):
        load_config(PAPER_CONFIG, [], [fragment])
    fragment.write_text("plant:\n  mechanics:\n    dampng: 0.5\n")
    with pytest.raises(InputError, match=r"plant.mechanics.dampng: Extra inputs are not permitted"):
        load_config(PAPER_CONFIG, [], [fragment])
