"""`Controller`: the cascade controller as an object another control loop can step, one tick per call.

It holds the compiled step (`control.cascade.controller_step`) and its state, so a ROS 2
node, a bridge to LabVIEW or another simulator can run any of the methods without
threading state tuples by hand. It never reads a clock: call it once every `dt_s`.
"""

import math
from collections.abc import Sequence

from pneubend_cli.api.arguments import validated
from pneubend_cli.api.configs import ConfigSource, loaded_config, method_of
from pneubend_cli.config.controller import Method
from pneubend_cli.control.cascade import (
    ControllerOutput,
    ControllerState,
    controller_params,
    controller_step,
    initial_controller_state,
)
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import DIVERGED_ABS_DEG, DIVERGED_ABS_KPA


class Controller:
    """The cascade controller of a config, for one method, stepped once per control tick.

    Parameters
    ----------
    config : str, path, dict, ExperimentConfig or None
        As `load_config` takes it; only its ``controller`` section is used. None: the
        paper's Tables I and II at 500 Hz.
    method : str or Method, optional
        The control method; the config's if not given.
    overrides : sequence of str
        ``PATH=VALUE`` settings, as ``--set``.

    Attributes
    ----------
    dt_s : float
        The sample period the gains and filters assume (s): call `step` this often.
    method : Method
        The control method.
    last : ControllerOutput or None
        The last tick's outputs (None before the first): ``valve_v``, ``thd1_deg_s`` and
        ``thd2_deg_s2`` (the reference's pseudo-differentials, thd1 and thd2),
        ``error_deg``, ``dp_ff_kpa`` and ``dp_fb_kpa`` (dP_ff and dP_fb, the increments of
        eq. 2), ``pressure_ref_kpa`` (P_d), ``kp_fb`` (K_P), ``kff`` (K_ff) and
        ``direction`` (the tuner's D, -1, 0 or +1).

    Examples
    --------
    >>> import pneubend_cli as pb
    >>> controller = pb.Controller(method="ff_static")
    >>> controller.dt_s
    0.002
    >>> controller.reset(10.0)
    >>> round(controller.step(10.0, 0.0, 0.0), 4)   # 10 deg short, at 0 kPa: the valve opens to fill
    5.08
    >>> last = controller.last                      # P_d = 0 + dP_fb = K_P e + K_I e Ts
    >>> last.pressure_ref_kpa, last.kp_fb, last.kff, last.direction
    (1.0000002, 0.1, 0.005, 0.0)
    """

    @validated
    def __init__(
        self, config: ConfigSource = None, *, method: Method | str | None = None, overrides: Sequence[str] = ()
    ):
        controller_config = loaded_config(config, overrides).config.controller
        self.method = method_of(method or controller_config.method)
        if self.method.inverse_feedforward:
            # Its feedforward is the inverse model of the whole reference, computed before the run.
            raise InputError(
                f"method {self.method.value}: the inverse-model feedforward needs the reference in advance; "
                "use simulate() for it, or one of the paper's five methods in a tick-by-tick loop"
            )
        self._params = controller_params(controller_config, self.method)
        self.dt_s = self._params.dt_s
        self._state: ControllerState | None = None
        self.last: ControllerOutput | None = None

    @validated
    def reset(self, first_ref_deg: float | None = None) -> None:
        """Back to rest: pressure reference 0, the gains at their initial values, the differentiators primed.

        Parameters
        ----------
        first_ref_deg : float, optional
            The reference at the first tick to come (no start-up kick of thd1, thd2); if
            not given, the first `step`'s reference is taken, as the experiment loop does.
        """
        if first_ref_deg is not None:
            _check_inputs((("first_ref_deg", first_ref_deg, DIVERGED_ABS_DEG),))
        self.last = None
        self._state = None if first_ref_deg is None else initial_controller_state(self._params, first_ref_deg)

    @validated
    def step(self, ref_deg: float, angle_deg: float, pressure_kpa: float) -> float:
        """One control tick: the reference and the measured angle and pressure in, the valve voltage out.

        Parameters
        ----------
        ref_deg : float
            The reference angle theta_d at this tick (deg).
        angle_deg : float
            The measured bending angle (deg).
        pressure_kpa : float
            The measured chamber pressure (kPa, gauge).

        Returns
        -------
        float
            The valve voltage to hold until the next tick (V, inside the valve's range).

        Raises
        ------
        InputError
            An input that is not a real number (True and False are not, nor an int too large
            for a float), before it reaches the state.
        ValueError
            An input that is not a finite number, or beyond the bounds a run's loop calls
            divergence (|angle| > 1e4 deg, |pressure| > 1e5 kPa): a failed sensor. The state
            is left as it was, and the caller should vent.
        """
        _check_inputs((("ref_deg", ref_deg, DIVERGED_ABS_DEG), ("angle_deg", angle_deg, DIVERGED_ABS_DEG),
                       ("pressure_kpa", pressure_kpa, DIVERGED_ABS_KPA)))  # fmt: skip
        if self._state is None:
            self._state = initial_controller_state(self._params, ref_deg)
        self._state, self.last = controller_step(self._params, self._state, ref_deg, angle_deg, pressure_kpa)
        return self.last.valve_v

    def __repr__(self) -> str:
        return f"<Controller {self.method.value} at {1.0 / self.dt_s:g} Hz>"


def _check_inputs(values: Sequence[tuple[str, float, float]]) -> None:
    """Refuse a reading or reference that no sensor or actuator could give (its type is checked by
    `validated`), before it reaches the state."""
    for name, value, bound in values:
        if not math.isfinite(value) or abs(value) > bound:
            raise ValueError(
                f"{name} = {value!r}: not a finite number within +-{bound:g}; the controller state is unchanged"
            )
