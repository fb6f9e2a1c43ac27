"""The `daq` backend's settings: the real rig through CONTEC's CAIO driver, paced on the host at the control rate.

Defaults describe the paper's rig (Sec. II.B): an AI-1616L-LPE input board (16-bit,
±10 V) reading the bend sensor and an SMC PSE540 pressure sensor (1-5 V for 0-1 MPa),
and an AO-1608L-LPE output board (16-bit, ±10 V) driving a Festo MPYE-5-M5-010B valve
(0-10 V, 5 V neutral, 0 V full exhaust). Device names are the ones CONTEC's device
configuration tool assigns (AIO000, AIO001, ...). The boards, sensors, limits and vent
are the shared rig settings (config/rig.py).

The paper's bend sensor (BendLabs 1-axis) has no analog output of its own; the
defaults assume it reaches the input board through a converter giving 1 V at 0 deg
and 20 deg/V. Calibrate and set `input.angle` for your rig; `pneubend check-daq`
prints what each channel reads before any experiment.
"""

from pydantic import Field

from pneubend_cli.config.rig import BoardRigConfig
from pneubend_cli.core.models import FileName, StrictModel


class PacingConfig(StrictModel):
    """The real-time loop: ticks paced against absolute deadlines, sleeping until `spin_us` before each, then spinning.

    A tick overruns when its valve write lands after the next tick's deadline (a missed
    deadline); past `max_overruns` of them the run stops safely (fault).
    """

    spin_us: float = Field(300.0, ge=0, le=1900, description="Busy-wait this long before each deadline")
    max_overruns: int = Field(10, ge=0, description="Missed deadlines tolerated in one run")
    realtime_priority: int | None = Field(
        None, ge=1, le=99, description="SCHED_FIFO priority for the loop, if the system allows; null: normal"
    )
    lock_memory: bool = Field(False, description="mlockall the process during the loop, if the system allows")
    freeze_gc: bool = Field(True, description="Freeze and disable Python's garbage collector during the loop")


class DaqConfig(BoardRigConfig):
    library_path: FileName = Field(
        "libcaio.so", min_length=1, description="CONTEC's CAIO library: a path, or a name the dynamic loader finds"
    )
    pacing: PacingConfig = PacingConfig()
