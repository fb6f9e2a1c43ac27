"""Reference generators, each returning angles sampled at the control rate from t = 0."""

import numpy as np

from pneubend_cli.core.smoothing import moving_average
from pneubend_cli.references.config import (
    CsvReference,
    MultiSineReference,
    ReferenceConfig,
    SineReference,
    TriangleReference,
    WaypointsReference,
)

# Validation samples a generated reference to check its range only up to this many ticks;
# a longer one is left to the run's own size limit, and checked when it is built.
RANGE_CHECK_MAX_TICKS = 10_000_000


def generate(config: ReferenceConfig, dt_s: float) -> np.ndarray:
    """The angles of a generated (not CSV) reference, one per control tick from t = 0."""
    return _GENERATORS[type(config)](config, dt_s)


def outside_working_range(config: ReferenceConfig, dt_s: float, theta_max_deg: float) -> str | None:
    """What is wrong if a generated reference leaves [0, theta_max_deg]; None if it stays inside
    (or is a CSV, or too long to sample here)."""
    if isinstance(config, CsvReference) or config.duration_s / dt_s > RANGE_CHECK_MAX_TICKS:
        return None
    return range_problem(config, generate(config, dt_s), dt_s, theta_max_deg)


def range_problem(config: ReferenceConfig, angle_deg: np.ndarray, dt_s: float, theta_max_deg: float) -> str | None:
    """The first tick of a generated reference outside [0, theta_max_deg], as a message; None if none."""
    outside = np.flatnonzero((angle_deg < 0.0) | (angle_deg > theta_max_deg))
    if not outside.size:
        return None
    k = outside[0]
    return (
        f"reference {config.name!r} ({config.kind}): angle {angle_deg[k]:.3f} deg at t = {k * dt_s:.3f} s is "
        f"outside [0, {theta_max_deg:g}] deg (controller.tuner.theta_max_deg); {outside.size} samples outside"
    )


def sample_times_s(duration_s: float, dt_s: float) -> np.ndarray:
    """Tick times 0, dt, ..., up to and including duration_s (to within rounding)."""
    count = int(round(duration_s / dt_s)) + 1
    return np.arange(count) * dt_s


def sine(config: SineReference, dt_s: float) -> np.ndarray:
    t = sample_times_s(config.duration_s, dt_s)
    return config.offset_deg + config.amplitude_deg * np.sin(
        2 * np.pi * config.frequency_hz * t + np.radians(config.phase_deg)
    )


def multisine(config: MultiSineReference, dt_s: float) -> np.ndarray:
    t = sample_times_s(config.duration_s, dt_s)
    angle = np.full_like(t, config.offset_deg)
    for c in config.components:
        angle += c.amplitude_deg * np.sin(2 * np.pi * c.frequency_hz * t + np.radians(c.phase_deg))
    return angle


def smoothed_triangle(config: TriangleReference, dt_s: float) -> np.ndarray:
    """Triangle from low to high and back, corners rounded by a moving average of `smoothing_s`.

    It opens with a hold of half the window at low_deg, so it starts at rest.
    """
    t = sample_times_s(config.duration_s, dt_s)
    half_window = int(round(config.smoothing_s / dt_s / 2))
    window = 2 * half_window + 1  # odd, so the average is centred and a ramp passes unchanged
    ramp_t = np.maximum(t - half_window * dt_s, 0.0)
    phase = (ramp_t / config.period_s) % 1.0
    triangle = 1.0 - np.abs(2.0 * phase - 1.0)  # 0 -> 1 -> 0 over one period
    angle = config.low_deg + (config.high_deg - config.low_deg) * triangle
    return moving_average(angle, window)


def random_waypoints(config: WaypointsReference, dt_s: float) -> np.ndarray:
    times_s, angles_deg = waypoint_schedule(config)
    t = sample_times_s(config.duration_s, dt_s)
    segment = np.clip(np.searchsorted(times_s, t, side="right") - 1, 0, len(times_s) - 2)
    t0, t1 = times_s[segment], times_s[segment + 1]
    a0, a1 = angles_deg[segment], angles_deg[segment + 1]
    progress = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return a0 + (a1 - a0) * (1.0 - np.cos(np.pi * progress)) / 2.0


def waypoint_schedule(config: WaypointsReference) -> tuple[np.ndarray, np.ndarray]:
    """The U-turn times and angles, alternating up and down from the start angle."""
    rng = np.random.default_rng(config.seed)
    durations: list[float] = []
    angles = [config.start_deg]
    going_up = True
    while sum(durations) < config.duration_s:
        durations.append(rng.uniform(config.segment_min_s, config.segment_max_s))
        current = angles[-1]
        if going_up:
            angles.append(rng.uniform(max(current, config.low_deg) + config.min_swing_deg, config.high_deg))
        else:
            angles.append(rng.uniform(config.low_deg, current - config.min_swing_deg))
        going_up = not going_up
    scale = config.duration_s / sum(durations)
    times = np.concatenate([[0.0], np.cumsum(durations) * scale])
    return times, np.asarray(angles)


_GENERATORS = {
    SineReference: sine,
    MultiSineReference: multisine,
    TriangleReference: smoothed_triangle,
    WaypointsReference: random_waypoints,
}
