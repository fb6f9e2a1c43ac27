"""One conformance test of the Backend contract, run against every backend (backends/base.py).

The daq backend runs against the rig emulator in its own process, in real time: real
ctypes calls, real pacing, real interlocks.
"""

import math

import numpy as np
import pytest

from pneubend_cli.backends.base import Backend, SensorReading, VentOutcome
from pneubend_cli.backends.daq import DaqBackend
from pneubend_cli.backends.sim import SimBackend
from pneubend_cli.config.daq import DaqConfig
from pneubend_cli.config.plant import PlantConfig
from pneubend_cli.hil.library import SHM_ENV
from pneubend_cli.plant.sensors import draw_noise

DT = 0.002
# Filling at 6 V for 0.1 s gives the twin about 130 kPa and 35 deg: inside a real rig's interlocks.
VENT_V, FILL_V, FILL_S = 0.0, 6.0, 0.1


def sim_backend(request):
    return SimBackend(PlantConfig(), DT)


def daq_backend(request):
    rig = request.getfixturevalue("start_rig")()
    request.getfixturevalue("monkeypatch").setenv(SHM_ENV, str(rig.shm_path))
    library = request.getfixturevalue("emulator_library")
    # A machine that cannot keep time misses deadlines, and its stalls prolong a fill: neither may stop this test
    # (missed deadlines and interlocks have tests of their own).
    config = DaqConfig.model_validate(
        {
            "library_path": str(library),
            "pacing": {"max_overruns": 10**6},
            "input": {"angle": {"max_v": 9.9}},
            "limits": {"pressure_max_kpa": 490.0, "angle_max_deg": 170.0},
        }
    )
    return DaqBackend(config, DT, 5.0)


BACKENDS = {"sim": sim_backend, "daq": daq_backend}


@pytest.fixture(params=sorted(BACKENDS))
def backend(request):
    made = BACKENDS[request.param](request)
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
    filled = hold(backend, FILL_V, FILL_S)
    assert filled[-1].pressure_kpa > 20.0
    bent = hold(backend, 5.0, 1.0)
    assert bent[-1].angle_deg > 1.0
    relaxed = hold(backend, VENT_V, 3.0)
    assert abs(relaxed[-1].pressure_kpa) < 3.0 and abs(relaxed[-1].angle_deg) < 1.0
    values = backend.extra_values()
    assert len(values) == len(backend.extra_columns) and all(math.isfinite(v) for v in values)

    hold(backend, FILL_V, FILL_S)
    outcome = backend.vent()  # from tens of kPa: the pressure must read low again, in bounded time
    assert isinstance(outcome, VentOutcome) and outcome.reached, outcome
    assert outcome.pressure_kpa < 5.0 and 0.0 < outcome.waited_s < 5.0
    assert isinstance(backend.run_report(), dict)

    again = backend.reset(seed=0)
    assert abs(again.angle_deg) < 0.5 and abs(again.pressure_kpa) < 2.0
    backend.close()
    backend.close()  # closing twice is harmless


def test_sim_is_deterministic_per_seed():
    a, b = sim_backend(None), sim_backend(None)
    readings_a = [a.reset(3)] + hold(a, 7.0, 0.2)
    readings_b = [b.reset(3)] + hold(b, 7.0, 0.2)
    assert readings_a == readings_b


def test_sim_noise_is_one_pair_per_reading():
    """Drawing noise for n readings at once equals drawing it one reading at a time."""
    rms = np.array([0.05, 0.4])
    a, b = np.random.default_rng(11), np.random.default_rng(11)
    block = draw_noise(a, rms, 50)
    singles = np.vstack([draw_noise(b, rms, 1) for _ in range(50)])
    np.testing.assert_array_equal(block, singles)
