"""One conformance test of the Backend contract, run against every backend (backends/base.py)."""

import math

import numpy as np
import pytest

from pneubend_cli.backends.base import Backend, SensorReading
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.plant import PlantConfig

DT = 0.002
VENT_V, FILL_V = 0.0, 10.0


def sim_backend():
    return SimBackend(PlantConfig(), DT)


BACKENDS = {"sim": sim_backend}


@pytest.fixture(params=sorted(BACKENDS))
def backend(request):
    made = BACKENDS[request.param]()
    yield made
    made.close()


def hold(backend, valve_v, seconds):
    return [backend.step(valve_v) for _ in range(int(round(seconds / DT)))]


def test_backend_honours_the_contract(backend):
    assert isinstance(backend, Backend)
    assert backend.dt_s == DT
    reading = backend.reset(seed=0)
    assert isinstance(reading, SensorReading)
    assert all(isinstance(v, float) and math.isfinite(v) for v in reading)
    assert abs(reading.angle_deg) < 0.5 and abs(reading.pressure_kpa) < 2.0  # at rest, vented
    assert len(backend.extra_values()) == len(backend.extra_columns)

    vented = hold(backend, VENT_V, 0.5)
    assert max(abs(r.pressure_kpa) for r in vented) < 2.0
    filled = hold(backend, FILL_V, 0.1)
    assert filled[-1].pressure_kpa > 20.0
    bent = hold(backend, 5.0, 1.0)
    assert bent[-1].angle_deg > 1.0
    relaxed = hold(backend, VENT_V, 3.0)
    assert abs(relaxed[-1].pressure_kpa) < 3.0 and abs(relaxed[-1].angle_deg) < 1.0

    again = backend.reset(seed=0)
    assert abs(again.angle_deg) < 0.5 and abs(again.pressure_kpa) < 2.0
    backend.close()
    backend.close()  # closing twice is harmless


def test_sim_is_deterministic_per_seed():
    a, b = sim_backend(), sim_backend()
    readings_a = [a.reset(3)] + hold(a, 7.0, 0.2)
    readings_b = [b.reset(3)] + hold(b, 7.0, 0.2)
    assert readings_a == readings_b


def test_sim_noise_is_one_pair_per_reading():
    """Drawing noise for n readings at once equals drawing it one reading at a time."""
    a, b = sim_backend(), sim_backend()
    a.reset(11)
    b.reset(11)
    block = a.draw_noise(50)
    singles = np.vstack([b.draw_noise(1) for _ in range(50)])
    np.testing.assert_array_equal(block, singles)
