"""The `daq` backend's settings: the real rig through CONTEC's CAIO driver, paced on the host at the control rate.

Defaults describe the paper's rig (Sec. II.B): an AI-1616L-LPE input board and an AO-1608L-LPE output
board (16-bit, ±10 V), named as CONTEC's device tool names them (AIO000, AIO001); the boards, sensors,
limits and vent are the shared rig settings (config/rig.py). The defaults assume the bend sensor reaches
the board through a converter giving 1 V at 0 deg and 20 deg/V: calibrate `input.angle` for your rig, and
check it with `pneubend check-daq`.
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
