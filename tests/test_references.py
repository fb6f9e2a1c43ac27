"""Reference generators, CSV validation (line-precise errors), resampling, and the shipped files."""

import numpy as np
import pytest

from pneubend_cli.config.loading import load_config
from pneubend_cli.core.errors import InputError
from pneubend_cli.references.config import (
    CsvReference,
    MultiSineReference,
    SineComponent,
    SineReference,
    TriangleReference,
    WaypointsReference,
)
from pneubend_cli.references.generators import waypoint_schedule
from pneubend_cli.references.resolve import build_reference, load_csv_reference, select_references

from conftest import ROOT

DT = 0.002


def test_waypoints_alternate_stay_in_range_and_stop_at_each_u_turn():
    config = WaypointsReference(kind="waypoints", name="w", duration_s=60, seed=7)
    times, angles = waypoint_schedule(config)
    assert times[0] == 0 and times[-1] == pytest.approx(60.0)
    swings = np.diff(angles)
    assert np.all(np.sign(swings[:-1]) == -np.sign(swings[1:]))  # alternate up and down
    assert np.all(np.abs(swings) >= 10.0 - 1e-9)
    angle = build_reference(config, DT, 60.0, ROOT).angle_deg
    assert angle.size == 30001 and angle[0] == 0.0
    velocity = np.gradient(angle, DT)
    for t in times[1:-1]:
        assert abs(velocity[int(round(t / DT))]) < 0.2  # zero at the U-turn, to within a sample (peaks ~30 deg/s)
    assert angle.min() >= 0 and angle.max() <= 55.0


def test_waypoints_are_reproducible_by_seed():
    a = build_reference(WaypointsReference(kind="waypoints", name="w", duration_s=20, seed=3), DT, 60, ROOT)
    b = build_reference(WaypointsReference(kind="waypoints", name="w", duration_s=20, seed=3), DT, 60, ROOT)
    c = build_reference(WaypointsReference(kind="waypoints", name="w", duration_s=20, seed=4), DT, 60, ROOT)
    assert np.array_equal(a.angle_deg, b.angle_deg) and not np.array_equal(a.angle_deg, c.angle_deg)


def test_sine_multisine_triangle():
    sine = build_reference(SineReference(kind="sine", name="s", duration_s=10, frequency_hz=0.5), DT, 60, ROOT)
    assert sine.angle_deg[0] == pytest.approx(10.0) and sine.angle_deg[500] == pytest.approx(50.0)
    multi = build_reference(
        MultiSineReference(
            kind="multisine",
            name="m",
            duration_s=4,
            components=[
                SineComponent(amplitude_deg=10, frequency_hz=0.25),
                SineComponent(amplitude_deg=5, frequency_hz=1),
            ],
        ),
        DT,
        60,
        ROOT,
    )
    assert multi.angle_deg[500] == pytest.approx(30 + 10 * np.sin(np.pi / 2) + 5 * np.sin(2 * np.pi), abs=1e-9)
    tri = build_reference(
        TriangleReference(kind="triangle", name="t", duration_s=20, period_s=10, smoothing_s=0.5), DT, 60, ROOT
    )
    assert tri.angle_deg[0] == pytest.approx(5.0)  # starts at rest
    assert tri.angle_deg[1] - tri.angle_deg[0] < 1e-3  # ... with zero velocity: its corner is rounded too
    top = int(round((5.0 + 0.25) / DT))
    assert tri.angle_deg[top] == pytest.approx(55.0 - 50 / 5 * 0.25 / 2, abs=0.01)  # corner rounded
    assert tri.angle_deg[int(round((2.5 + 0.25) / DT))] == pytest.approx(30.0, abs=1e-6)  # mid-ramp untouched


def test_generator_outside_range_is_refused():
    with pytest.raises(InputError, match=r"outside \[0, 60\] deg"):
        build_reference(
            SineReference(kind="sine", name="s", duration_s=5, offset_deg=50, amplitude_deg=20), DT, 60, ROOT
        )


def write(tmp_path, text):
    path = tmp_path / "ref.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, message",
    [
        ("t_s,angle\n0,1\n", r"ref.csv:1: missing column\(s\) angle_deg"),
        ("t_s,angle_deg\n0,1\n0.002,nan\n", r"ref.csv:3: angle_deg='nan' is not finite"),
        ("t_s,angle_deg\n0,1\n0.002,abc\n", r"ref.csv:3: angle_deg='abc' is not a number"),
        ("t_s,angle_deg\n0,1\n0.004,2\n0.002,3\n", r"ref.csv:4: t_s=0.002 is not after the previous 0.004"),
        ("t_s,angle_deg\n0,1\n0.002,2\n0.004,75\n", r"ref.csv:4: angle_deg=75 is outside \[0, 60\] deg"),
        ("t_s,angle_deg\n0,1\n0.002\n", r"ref.csv:3: no value for angle_deg"),
        ("", r"ref.csv: empty file"),
        ("t_s,angle_deg\n0,1\n", r"needs at least two data rows"),
    ],
)
def test_bad_csv_names_the_line(tmp_path, text, message):
    with pytest.raises(InputError, match=message):
        load_csv_reference(write(tmp_path, text), DT, 60.0)


def test_csv_at_another_rate_is_resampled_to_500_hz(tmp_path):
    t = np.arange(0, 2.01, 0.01)  # 100 Hz, starting at an offset time
    lines = "".join(f"{10 + ti:.2f},{5 + 10 * ti:.4f}\n" for ti in t)
    angle = load_csv_reference(write(tmp_path, "t_s,angle_deg\n" + lines), DT, 60.0)
    assert angle.size == 1001
    np.testing.assert_allclose(angle, 5 + 10 * np.arange(1001) * DT, atol=1e-9)


def test_csv_at_500_hz_is_taken_as_is(tmp_path):
    lines = "".join(f"{k * DT:.3f},{k % 7}\n" for k in range(50))
    angle = load_csv_reference(write(tmp_path, "t_s,angle_deg\n" + lines), DT, 60.0)
    np.testing.assert_array_equal(angle, [k % 7 for k in range(50)])


def test_selecting_an_unknown_reference_lists_the_known_ones(paper_config):
    with pytest.raises(InputError, match=r"unknown reference 'medium'.*short_30s, long_120s"):
        select_references(paper_config.references, ROOT / "configs", ["medium"])
    with pytest.raises(InputError, match="missing.csv: reference CSV file not found"):
        select_references(paper_config.references, ROOT / "configs", ["missing.csv"])


def test_selected_csv_paths_are_absolute(paper_config):
    selected = select_references(paper_config.references, ROOT / "configs", None)
    assert [r.name for r in selected] == ["short_30s", "long_120s"]
    assert all(isinstance(r, CsvReference) and r.path.is_absolute() and r.path.is_file() for r in selected)


def test_shipped_csvs_are_what_their_generator_spec_gives():
    spec = load_config(ROOT / "trajectories" / "shipped.yaml")
    for reference in spec.references:
        generated = build_reference(reference, DT, 60.0, ROOT).angle_deg
        shipped = load_csv_reference(ROOT / "trajectories" / f"{reference.name}.csv", DT, 60.0)
        np.testing.assert_allclose(shipped, generated, atol=5e-7)  # the CSV keeps 6 decimals
    assert spec.references[0].duration_s == 30 and spec.references[1].duration_s == 120
