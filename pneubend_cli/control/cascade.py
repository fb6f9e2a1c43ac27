"""The cascade controller (paper Sec. III, as fixed in the design reference §1).

Outer loop, incremental (eq. 2):  P_d(t) = P_d(t-1) + dP_ff(t) + dP_fb(t), with
  dP_ff = K_ff(t) thd1(t)                                   (eq. 1, feedforward D)
  dP_fb = K_P(t) e + K_I sum(e) Ts + K_D (e(t) - e(t-1)) / Ts
P_d is clamped to [0, pressure_ref_max_kpa]; past the clamp the error sum stops
accumulating. Inner loop, positional around the valve neutral:
  u = u_neutral + Kp (P_d - P) + Ki integral(P_d - P) dt + Kd d(P_d - P)/dt,
clipped to the valve range, the integral frozen while clipped (no wind-up).

Gains at any sample rate. Tables I and II define the gains at the paper's 500 Hz
(config.controller.REFERENCE_SAMPLE_RATE_HZ, period Ts_ref). Eq. 2 adds an increment
every tick, so P_d moves at (increment) / Ts: the same gains at another period Ts would
change every rate of the loop by Ts_ref / Ts. Each increment is therefore multiplied
by r = Ts / Ts_ref (`increment_scale`, exactly 1 at 500 Hz), which keeps dP_d/dt, the
continuous-time behaviour, the paper's. Term by term, for smooth signals:
  K_ff thd1          ~ K_ff dtheta_d/dt           per tick: rate-free, so times r;
  K_P e              ~ K_P e                      per tick: rate-free, so times r;
  K_I sum(e) Ts      ~ K_I integral(e) dt         (sum(e) ~ integral / Ts): rate-free, so times r;
  K_D (e - e') / Ts  ~ K_D de/dt                  rate-free, so times r.
The whole increment dP_ff + dP_fb is scaled alike; the log's dp_ff_kpa and dp_fb_kpa
are the increments applied at this tick (scaled), kp_fb and kff the gains in the
paper's (500 Hz) units. The adaptive gains' own per-tick changes dG are scaled the
same way in control.tuner. Already rate-consistent, and not scaled: the
pseudo-differential (a filter discretised with the actual Ts) and the inner loop
(positional, its integral and derivative in dt).

Inverse-model feedforward (methods `inverse_model`, `inverse_model_fb_adaptive`). The
inverse-hysteresis compensator (Kuhnen & Janocha 2001, "Inverse feedforward controller
for complex hysteretic nonlinearities in smart-material systems"; Al Janaideh, Rakheja
& Su 2011, "An analytical generalized Prandtl-Ishlinskii model inversion for hysteresis
compensation in micropositioning control", IEEE/ASME Trans. Mechatronics 16(4)) drives
the actuator with P_inv(t) = H^-1[theta_d](t), the pressure that the identified model H
says gives the reference. It enters in positional form (design reference §1: the
model's offset must survive clamps of P_d):
  F(t)   = F(t-1) + dP_fb(t)                    (the feedback part, incremental as eq. 2)
  P_d(t) = clamp(P_inv(t) + F(t), 0, pressure_ref_max_kpa)
with F's own anti-wind-up: while P_inv + F lies past a clamp, an increment that pushes
further past it is not added to F (and the error sum stops, as in the paper's methods).
So when P_d leaves the clamp it is again the model's pressure plus the feedback part it
had, whatever happened meanwhile; an increment form dP_ff = P_inv(t) - P_inv(t-1) would
lose the part of P_inv cut off by the clamp until the feedback won it back. The run starts from
F = 0, so P_d(0) = P_inv(0): a reference that starts away from rest is asked for at
once. The log's dp_ff_kpa is P_inv(t) - P_inv(t-1) (P_inv(-1) = 0, so they sum to P_inv)
and dp_fb_kpa the increment of F. P_inv is a pressure, not a rate, so it is not rescaled
by `increment_scale`; dP_fb is, as in the paper's methods. The reference is sampled
before a run, so P_inv is computed for the whole reference in advance from the model
file (`control.inverse_feedforward`), exactly for any family with an inverse (play-
operator states and all), and the compiled loop only reads it:
`feedforward_pressure_kpa` (one value per tick of the reference, held past its end;
empty for the other methods), the state's `tick` counting the ticks done. The D
feedforward of eq. 1 is off in these methods: the inverse model is the feedforward.
"""

from typing import NamedTuple

import numpy as np

from pneubend_cli.config.controller import ControllerConfig, FeedbackTunerConfig, FeedforwardTunerConfig, Method
from pneubend_cli.control.pseudo_differential import (
    DifferentiatorCoefficients,
    differentiate,
    differentiator_coefficients,
)
from pneubend_cli.control.tuner import AdaptationRule, adapt_feedback_gain, adapt_feedforward_gain, direction
from pneubend_cli.core.compiled import njit


class PidGains(NamedTuple):
    kp: float
    ki: float
    kd: float


class ControllerParams(NamedTuple):
    dt_s: float
    increment_scale: float  # Ts / Ts_ref: the outer loop's and the tuner's per-tick increments are multiplied by it
    outer: PidGains  # kPa/deg, kPa/(deg s), kPa s/deg; outer.kp is K_P(0)
    inner: PidGains  # V/kPa, V/(kPa s), V s/kPa
    kff_initial: float  # kPa s/deg
    pressure_ref_max_kpa: float
    valve_neutral_v: float
    valve_min_v: float
    valve_max_v: float
    differentiator: DifferentiatorCoefficients
    feedback_rule: AdaptationRule
    kappa: float
    lam: float
    feedforward_rule: AdaptationRule
    mu: float
    feedforward_on: bool
    feedforward_adaptive: bool
    feedback_adaptive: bool
    inverse_feedforward: bool
    feedforward_pressure_kpa: np.ndarray  # P_inv per tick of the reference (inverse-model methods), else empty


class ControllerState(NamedTuple):
    ref_previous_deg: float
    thd1_deg_s: float
    thd2_deg_s2: float
    pressure_ref_kpa: float
    error_previous_deg: float
    error_sum_deg: float
    inner_integral_kpa_s: float
    inner_error_previous_kpa: float
    kp_fb: float
    kff: float
    tick: float  # ticks done (a float, as the evaluation path stores states in float arrays)
    feedback_part_kpa: float  # F, the accumulated feedback of the inverse-model methods (positional form)


class ControllerOutput(NamedTuple):
    valve_v: float
    thd1_deg_s: float
    thd2_deg_s2: float
    error_deg: float
    dp_ff_kpa: float
    dp_fb_kpa: float
    pressure_ref_kpa: float
    kp_fb: float
    kff: float
    direction: float


def controller_params(
    config: ControllerConfig, method: Method | None = None, feedforward_pressure_kpa: np.ndarray | None = None
) -> ControllerParams:
    """Compile a validated config into the tuple the compiled step reads; `method` overrides config's.

    An inverse-model method needs `feedforward_pressure_kpa`, its P_inv for each tick of
    the reference it will track (`identification.inverse.feedforward_pressure_kpa`).
    """
    method = Method(method or config.method)
    if method.inverse_feedforward and feedforward_pressure_kpa is None:
        raise ValueError(f"method {method.value} needs the inverse model's pressure for its reference")
    pressure_ff = np.zeros(0) if not method.inverse_feedforward else feedforward_pressure_kpa
    dt_s = config.dt_s
    tuner = config.tuner
    fb, ff = tuner.feedback, tuner.feedforward
    return ControllerParams(
        dt_s=dt_s,
        increment_scale=config.increment_scale,
        outer=PidGains(config.outer.kp_kpa_per_deg, config.outer.ki_kpa_per_deg_s, config.outer.kd_kpa_s_per_deg),
        inner=PidGains(config.inner.kp_v_per_kpa, config.inner.ki_v_per_kpa_s, config.inner.kd_v_s_per_kpa),
        kff_initial=config.feedforward.kff_kpa_s_per_deg,
        pressure_ref_max_kpa=config.outer.pressure_ref_max_kpa,
        valve_neutral_v=config.inner.valve_neutral_v,
        valve_min_v=config.inner.valve_min_v,
        valve_max_v=config.inner.valve_max_v,
        differentiator=differentiator_coefficients(
            config.pseudo_differential.cutoff_hz, dt_s, config.pseudo_differential.discretisation
        ),
        feedback_rule=_rule(fb, fb.m1_kpa_per_deg_s, fb.m2_kpa_per_deg_s, tuner.theta_max_deg),
        kappa=fb.kappa,
        lam=fb.lambda_,
        feedforward_rule=_rule(ff, ff.m1_kpa_per_deg, ff.m2_kpa_per_deg, tuner.theta_max_deg),
        mu=ff.mu,
        feedforward_on=method.feedforward_on,
        feedforward_adaptive=method.feedforward_adaptive,
        feedback_adaptive=method.feedback_adaptive,
        inverse_feedforward=method.inverse_feedforward,
        feedforward_pressure_kpa=np.ascontiguousarray(pressure_ff, dtype=np.float64),
    )


def _rule(rule: FeedbackTunerConfig | FeedforwardTunerConfig, m1: float, m2: float, theta_max_deg: float):
    """A tuner config's adaptation rule: its M_1, M_2 (in the gain's units), then the offsets both rules share."""
    return AdaptationRule(m1, m2, rule.b1_deg_s, rule.b2_deg_s, rule.c1_deg_s2, rule.c2_deg_s2, theta_max_deg)


@njit(cache=True)
def initial_controller_state(params: ControllerParams, first_ref_deg: float) -> ControllerState:
    """At rest, with the differentiators primed on the first reference value (no start-up kick)."""
    return ControllerState(
        ref_previous_deg=first_ref_deg,
        thd1_deg_s=0.0,
        thd2_deg_s2=0.0,
        pressure_ref_kpa=0.0,
        error_previous_deg=0.0,
        error_sum_deg=0.0,
        inner_integral_kpa_s=0.0,
        inner_error_previous_kpa=0.0,
        kp_fb=params.outer.kp,
        kff=params.kff_initial,
        tick=0.0,
        feedback_part_kpa=0.0,
    )


# Inlined into the compiled loops that call it every tick (numba IR), as actuator.advance is.
@njit(cache=True, inline="always")
def controller_step(
    params: ControllerParams, state: ControllerState, ref_deg: float, angle_deg: float, pressure_kpa: float
) -> tuple[ControllerState, ControllerOutput]:
    """One control tick: measured angle and pressure in, valve voltage out. Returns (state, output)."""
    dt = params.dt_s
    scale = params.increment_scale
    thd1 = differentiate(params.differentiator, ref_deg, state.ref_previous_deg, state.thd1_deg_s)
    thd2 = differentiate(params.differentiator, thd1, state.thd1_deg_s, state.thd2_deg_s2)
    error = ref_deg - angle_deg

    # Gains for this tick, G(t), from G(t-1) (eq. 11 uses the previous value).
    kp = state.kp_fb
    if params.feedback_adaptive:
        kp = adapt_feedback_gain(
            params.feedback_rule, params.kappa, params.lam, params.outer.kp, state.kp_fb, ref_deg, thd1, thd2, error,
            scale,
        )  # fmt: skip
    kff = state.kff
    if params.feedforward_adaptive:
        kff = adapt_feedforward_gain(
            params.feedforward_rule, params.mu, params.kff_initial, state.kff, ref_deg, thd1, thd2, scale
        )

    # Outer loop, incremental; the increments rescaled to the reference rate (module docstring).
    dp_ff = scale * (kff * thd1) if params.feedforward_on else 0.0
    error_sum = state.error_sum_deg + error
    dp_fb = scale * (
        kp * error + params.outer.ki * error_sum * dt + params.outer.kd * (error - state.error_previous_deg) / dt
    )
    feedback_part = state.feedback_part_kpa
    if params.inverse_feedforward:
        pressure_inv = _inverse_pressure(params.feedforward_pressure_kpa, int(state.tick))
        dp_ff = pressure_inv - _inverse_pressure(params.feedforward_pressure_kpa, int(state.tick) - 1)
        feedback_part = state.feedback_part_kpa + dp_fb
        pressure_ref = pressure_inv + feedback_part
    else:
        pressure_ref = state.pressure_ref_kpa + dp_ff + dp_fb
    if pressure_ref > params.pressure_ref_max_kpa:
        pressure_ref = params.pressure_ref_max_kpa
        if error > 0.0:  # Avoid wind-up: the clamp holds, so this error is not accumulated
            error_sum = state.error_sum_deg
        if dp_fb > 0.0:  # nor is feedback that pushes past the clamp
            feedback_part = state.feedback_part_kpa
    elif pressure_ref < 0.0:
        pressure_ref = 0.0
        if error < 0.0:
            error_sum = state.error_sum_deg
        if dp_fb < 0.0:
            feedback_part = state.feedback_part_kpa

    valve_v, integral, pressure_error = pressure_loop_step(
        params, state.inner_integral_kpa_s, state.inner_error_previous_kpa, pressure_ref, pressure_kpa
    )

    new_state = ControllerState(
        ref_previous_deg=ref_deg,
        thd1_deg_s=thd1,
        thd2_deg_s2=thd2,
        pressure_ref_kpa=pressure_ref,
        error_previous_deg=error,
        error_sum_deg=error_sum,
        inner_integral_kpa_s=integral,
        inner_error_previous_kpa=pressure_error,
        kp_fb=kp,
        kff=kff,
        tick=state.tick + 1.0,
        feedback_part_kpa=feedback_part,
    )
    output = ControllerOutput(
        valve_v=valve_v,
        thd1_deg_s=thd1,
        thd2_deg_s2=thd2,
        error_deg=error,
        dp_ff_kpa=dp_ff,
        dp_fb_kpa=dp_fb,
        pressure_ref_kpa=pressure_ref,
        kp_fb=kp,
        kff=kff,
        direction=direction(thd1, thd2),
    )
    return new_state, output


@njit(cache=True)
def _inverse_pressure(pressure_kpa, tick):
    """P_inv at `tick`: 0 before the first tick, held at its last value past the end."""
    if tick < 0 or pressure_kpa.size == 0:
        return 0.0
    return pressure_kpa[min(tick, pressure_kpa.size - 1)]


@njit(cache=True)
def pressure_loop_step(params, integral_kpa_s, error_previous_kpa, pressure_ref_kpa, pressure_kpa):
    """The inner loop alone: valve voltage for a pressure reference. Returns (valve_v, integral, error).

    Positional PID around the valve neutral, clipped to the valve range; while clipped
    in the direction the error pushes, the integral is frozen (no wind-up).
    """
    dt = params.dt_s
    error = pressure_ref_kpa - pressure_kpa
    integral = integral_kpa_s + error * dt
    unclipped = (
        params.valve_neutral_v
        + params.inner.kp * error
        + params.inner.ki * integral
        + params.inner.kd * (error - error_previous_kpa) / dt
    )
    valve_v = min(max(unclipped, params.valve_min_v), params.valve_max_v)
    if valve_v != unclipped and (unclipped > valve_v) == (error > 0.0):
        integral = integral_kpa_s  # Avoid wind-up while the valve is saturated
    return valve_v, integral, error
