"""The adaptive anti-hysteresis tuner (paper eqs. 3-11), shared by K_P and K_ff.

The same direction-driven rule raises a gain while the reference decelerates toward a
U-turn and lowers it while the reference accelerates away; each gain then has its own
stabiliser: the error-driven f * g for the feedback gain, the natural-gain-decreasing
h for the feedforward gain. Every function here is pure and works on plain floats, so a
test can check each branch against a hand computation.

Sample rate. Eq. 11 adds dG every tick, and Table II's M is set for the paper's 500 Hz:
dG is a change per reference period Ts_ref, so the gain moves at dG / Ts_ref. The
factors of dG are rate-free (thd0, thd1, thd2 are a filter's continuous-time estimates;
f, g and h depend on the error, the gain and D alone), so at a period Ts the change
applied is r dG with r = Ts / Ts_ref (`increment_scale`, exactly 1 at 500 Hz): the gain
then follows the same trajectory in time at any rate. The floor G(0) is a gain, not an
increment, and is not scaled.
"""

from typing import NamedTuple

from pneubend_cli.core.compiled import njit


class AdaptationRule(NamedTuple):
    """The parameters of eqs. 3-4 for one gain (M in the gain's unit per second of the rule)."""

    m1: float
    m2: float
    b1_deg_s: float
    b2_deg_s: float
    c1_deg_s2: float
    c2_deg_s2: float
    theta_max_deg: float


@njit(cache=True)
def direction(thd1, thd2):
    """D(t) = -sign(thd1 * thd2) (eq. 5): +1 decelerating toward a U-turn, -1 accelerating away, 0 else."""
    product = thd1 * thd2
    if product > 0.0:
        return -1.0
    if product < 0.0:
        return 1.0
    return 0.0


@njit(cache=True)
def raw_gain_change(rule, thd0, thd1, thd2, direction_d):
    """dG of eq. 3 (thd2 < 0, weighted by the reference angle) or eq. 4 (thd2 > 0, by its
    distance below Theta); zero when thd2 = 0."""
    if thd2 < 0.0:
        return rule.m1 * thd0 * abs(thd2) / ((rule.b1_deg_s + abs(thd1)) * (rule.c1_deg_s2 + abs(thd2))) * direction_d
    if thd2 > 0.0:
        return (
            rule.m2
            * (rule.theta_max_deg - thd0)
            * abs(thd2)
            / ((rule.b2_deg_s + abs(thd1)) * (rule.c2_deg_s2 + abs(thd2)))
            * direction_d
        )
    return 0.0


@njit(cache=True)
def error_driven_factor(error_deg, direction_d, kappa):
    """f(e, D, kappa) = max(1, |e|)^(-kappa D) (eq. 7); |e| is the error in degrees as a bare number."""
    return max(1.0, abs(error_deg)) ** (-kappa * direction_d)


@njit(cache=True)
def gain_central_factor(gain_initial, gain_previous, direction_d, lam):
    """g(K_P, D, lambda) = (K_P(0) / K_P(t-1))^(lambda D) (eq. 8)."""
    return (gain_initial / gain_previous) ** (lam * direction_d)


@njit(cache=True)
def natural_decrease_factor(direction_d, mu):
    """h(D, mu) = 1 + (1 - D)/2 * mu.

    Eq. 10 as printed ends in an extra factor D(t). Applied to the already signed dG of
    eqs. 3-4, that factor would flip every decrease into an increase, contradicting the
    paper's own text ("magnifies any negative adjustments by 1 + mu", a "natural
    decremental tendency"). This reading drops it: h = 1 when the gain rises (D = +1)
    and 1 + mu when it falls (D = -1).
    """
    return 1.0 + (1.0 - direction_d) / 2.0 * mu


@njit(cache=True)
def apply_floor(gain_initial, gain_previous, change):
    """G(t) = max(G(0), G(t-1) + dG(t)) (eq. 11): a gain never falls below its initial value."""
    return max(gain_initial, gain_previous + change)


@njit(cache=True)
def adapt_feedback_gain(rule, kappa, lam, kp_initial, kp_previous, thd0, thd1, thd2, error_deg, increment_scale):
    """K_P(t) from K_P(t-1): eqs. 3-5, stabilised by f * g (eqs. 6-8), times Ts / Ts_ref, floored by eq. 11."""
    d = direction(thd1, thd2)
    change = raw_gain_change(rule, thd0, thd1, thd2, d)
    change *= error_driven_factor(error_deg, d, kappa) * gain_central_factor(kp_initial, kp_previous, d, lam)
    return apply_floor(kp_initial, kp_previous, increment_scale * change)


@njit(cache=True)
def adapt_feedforward_gain(rule, mu, kff_initial, kff_previous, thd0, thd1, thd2, increment_scale):
    """K_ff(t) from K_ff(t-1): eqs. 3-5, stabilised by h (eqs. 9-10), times Ts / Ts_ref, floored by eq. 11."""
    d = direction(thd1, thd2)
    change = raw_gain_change(rule, thd0, thd1, thd2, d) * natural_decrease_factor(d, mu)
    return apply_floor(kff_initial, kff_previous, increment_scale * change)
