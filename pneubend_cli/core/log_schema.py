"""The columns of log.csv, in order (design reference §4), and how one tick fills a row.

Units: angles deg, rates deg/s and deg/s^2, pressures kPa gauge, valve V,
kp_fb kPa/deg, kff kPa s/deg, direction is the tuner's D(t) in {-1, 0, +1}.
"""

from pneubend_cli.core.compiled import njit

LOG_COLUMNS = (
    "t_s",
    "ref_deg",
    "thd1_deg_s",
    "thd2_deg_s2",
    "angle_deg",
    "err_deg",
    "pressure_kpa",
    "pressure_ref_kpa",
    "dp_ff_kpa",
    "dp_fb_kpa",
    "valve_v",
    "kp_fb",
    "kff",
    "direction",
)
# Backend-specific columns (the sim's true angle and pressure, say) follow these.
EXTRA_START = len(LOG_COLUMNS)
# The pressure loop's log (identification's probes), backend columns after them likewise.
PRESSURE_LOG_COLUMNS = ("t_s", "pressure_ref_kpa", "pressure_kpa", "angle_deg", "valve_v")
PRESSURE_EXTRA_START = len(PRESSURE_LOG_COLUMNS)


@njit(cache=True)
def record_tick(row, t_s, ref_deg, angle_deg, pressure_kpa, out):
    """Fill the standard columns of one log row from a tick's inputs and the controller output."""
    row[0] = t_s
    row[1] = ref_deg
    row[2] = out.thd1_deg_s
    row[3] = out.thd2_deg_s2
    row[4] = angle_deg
    row[5] = out.error_deg
    row[6] = pressure_kpa
    row[7] = out.pressure_ref_kpa
    row[8] = out.dp_ff_kpa
    row[9] = out.dp_fb_kpa
    row[10] = out.valve_v
    row[11] = out.kp_fb
    row[12] = out.kff
    row[13] = out.direction
