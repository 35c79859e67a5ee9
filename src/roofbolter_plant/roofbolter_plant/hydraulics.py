# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.
"""
Valve-controlled hydraulic rotation drive of a roofbolter: Eq. 1-6 of the paper (no ROS).

State ``x = [theta, omega, p_L]`` (rad, rad/s, Pa), input the valve current ``i`` (A); the
plant node, the plant session and the study loops all integrate it through this module.

Details: docs/modules.md, ``roofbolter_plant.hydraulics``.
"""

import math
from typing import Optional
from typing import Sequence
from typing import Tuple

from roofbolter_plant.equations import dead_zone
from roofbolter_plant.equations import delay_split
from roofbolter_plant.equations import delayed_commands
from roofbolter_plant.equations import gain_bounds
from roofbolter_plant.equations import gain_f
from roofbolter_plant.equations import gain_factor
from roofbolter_plant.equations import load_flow
from roofbolter_plant.equations import load_pressure_for
from roofbolter_plant.equations import plant_constants
from roofbolter_plant.equations import plant_step
from roofbolter_plant.equations import rates
from roofbolter_plant.equations import right_hand_side
from roofbolter_plant.equations import rotation_dynamics
from roofbolter_plant.equations import saturate_current
from roofbolter_plant.equations import spool_position
from roofbolter_plant.equations import stall_torque
from roofbolter_plant.equations import steady_state
from roofbolter_plant.equations import step_constants
from roofbolter_plant.params import default_params_path
from roofbolter_plant.params import field_names
from roofbolter_plant.params import HydraulicParams
from roofbolter_plant.params import load_params

__all__ = ('HydraulicParams', 'HydraulicPlant', 'dead_zone', 'default_params_path',
           'field_names', 'gain_bounds', 'gain_f', 'gain_factor', 'load_flow', 'load_params',
           'load_pressure_for', 'plant_constants', 'right_hand_side', 'rotation_dynamics',
           'saturate_current', 'spool_position', 'stall_torque', 'steady_state')

# ---------------------------------------------------------------------------------------------
# the plant

MAX_INPUT_DELAY = 10.0
"""Longest input delay of the valve (s)."""

MAX_DELAY_PERIODS = 100000
"""Most control periods an input delay may span (count): the command history it keeps."""


class HydraulicPlant:
    """
    Valve-controlled hydraulic motor turning the drill (Eq. 1-6), integrated with RK4.

    Per :meth:`step` (ZOH of the current ``i`` over ``dt``; ``params.substeps`` RK4 sub-steps)::

        dtheta/dt = omega
        domega/dt = (D_m p_L - B_t omega - G_t theta - T(t) s(omega) - Delta_r(t)) / J_t  (Eq. 2)
        dp_L/dt   = 4 beta/V_r (Q_L(x_v, p_L) - C_tm p_L - D_m omega + q)               (Eq. 1)
        Q_L       = C_d W x_v sqrt(max(0, P_s - sgn(x_v) p_L) / rho)                    (Eq. 3)
        x_v       = k_v (i - d(i)), saturated                                           (Eq. 5-6)

    with ``s(omega) = tanh(omega / load_speed_epsilon)`` (1 if epsilon is 0),
    ``p_L`` kept in ``[-P_s, P_s]``, ``T(t) = load_torque + load_torque_rate (t - t_k)`` and
    ``Delta_r(t)`` likewise.

    After each step the properties give the state at the end of the step: ``angle`` (rad),
    ``speed`` (rad/s), ``acceleration`` (rad/s^2), ``jerk`` (rad/s^3, analytic d/dt of the
    acceleration), ``load_pressure`` (Pa), ``spool_position`` (m), ``current`` (A, applied,
    after saturation), ``gain_f`` ((rad/s^3)/A, f of Eq. 11),
    ``total_disturbance = jerk - gain_f * spool_position / k_v`` (rad/s^3, gamma of Eq. 11
    w.r.t. the dead-zone-free current ``u = x_v / k_v``), ``load_flow`` (m^3/s), ``time`` (s).

    Parameters
    ----------
    params : HydraulicParams
        The plant's parameters.
    x0 : sequence of 3 floats, optional
        Initial state ``[theta (rad), omega (rad/s), p_L (Pa)]``; default at rest.
    input_delay : float, optional
        Input delay D of the valve (s), >= 0 (default 0: none): the valve applies at t the
        command given at t - D.  Needs ``period``.
    period : float, optional
        The control period h (s) the plant is stepped with, > 0; with an input delay every
        :meth:`step` must have ``dt = period`` (or 0).

    Raises
    ------
    TypeError
        ``params`` is not a HydraulicParams.
    ValueError
        ``x0`` is not 3 finite numbers, ``input_delay`` is negative, not finite, beyond
        :data:`MAX_INPUT_DELAY` or :data:`MAX_DELAY_PERIODS` periods, or given without a
        positive ``period``.
    """

    def __init__(self, params: HydraulicParams,
                 x0: Optional[Sequence[float]] = None, input_delay: float = 0.0,
                 period: Optional[float] = None) -> None:
        if not isinstance(params, HydraulicParams):
            raise TypeError('HydraulicPlant: params must be HydraulicParams, got %s'
                            % type(params).__name__)
        self._params = params
        p = params
        self._c_valve, self._inv_j, self._k_p, self._inv_eps = plant_constants(p)
        tau = p.valve_time_constant
        self._inv_tau = 1.0 / tau if tau > 0.0 else 0.0
        self._lag = (self._inv_tau, float(p.valve_natural_frequency), float(p.valve_damping))
        self._gain_factor = gain_factor(p)
        self._x0 = self._check_state(x0)
        self._input_delay, self._period, self._delay_steps, self._delay_rest = \
            self._check_delay(input_delay, period)
        self.reset()

    @staticmethod
    def _check_delay(input_delay, period):
        if isinstance(input_delay, bool) or not isinstance(input_delay, (int, float)) \
                or not math.isfinite(input_delay) or not 0.0 <= input_delay <= MAX_INPUT_DELAY:
            raise ValueError('input_delay must be a number of seconds in [0, %g], got %r'
                             % (MAX_INPUT_DELAY, input_delay))
        input_delay = float(input_delay)
        if period is not None:
            if isinstance(period, bool) or not isinstance(period, (int, float)) \
                    or not math.isfinite(period) or not period > 0.0:
                raise ValueError('period must be a number of seconds > 0, got %r' % (period,))
            period = float(period)
        if input_delay == 0.0:
            return 0.0, period, 0, 0.0
        if period is None:
            raise ValueError('input_delay = %r s needs the control period (period, s)'
                             % input_delay)
        if input_delay > MAX_DELAY_PERIODS * period:
            raise ValueError('input_delay = %r s spans more than %d periods of %r s'
                             % (input_delay, MAX_DELAY_PERIODS, period))
        m, r = delay_split(input_delay, period)
        return input_delay, period, m, r

    @staticmethod
    def _check_state(x0):
        if x0 is None:
            return (0.0, 0.0, 0.0)
        values = tuple(float(v) for v in x0)
        if len(values) != 3 or not all(math.isfinite(v) for v in values):
            raise ValueError('x0 must be 3 finite numbers [theta rad, omega rad/s, p_L Pa], '
                             'got %r' % (x0,))
        return values

    def reset(self, x0: Optional[Sequence[float]] = None) -> None:
        """Return to ``x0`` (or the constructor's ``x0``), time 0, current 0, no loads."""
        x = self._x0 if x0 is None else self._check_state(x0)
        p_s = self._params.P_s
        self._theta = x[0]
        self._omega = x[1]
        self._p = min(max(x[2], -p_s), p_s)
        self._time = 0.0
        self._steps = 0
        self._current = 0.0
        self._saturated = False
        self._x_v = 0.0
        self._stroke = 0.0
        self._stroke_rate = 0.0
        self._history = [0.0] * (self._delay_steps + 2)
        self._load = 0.0
        self._load_rate = 0.0
        self._d_r = 0.0
        self._d_r_rate = 0.0
        self._q = 0.0
        self._beta_scale = 1.0
        self._rhs = step_constants(self._params, 0.0, 0.0, 0.0, self._params.Delta_r, 0.0,
                                   0.0, self._k_p, self._c_valve, self._inv_j,
                                   self._inv_eps, 0.0, 0.0, 0.0, 0.0, self._lag)
        self._rhs_s = 0.0
        self._update_outputs()

    # -- stepping ----------------------------------------------------------------------------

    def step(self, current: float, dt: float, load_torque: float = 0.0,
             flow_disturbance: float = 0.0, torque_disturbance: float = 0.0,
             load_torque_rate: float = 0.0, torque_disturbance_rate: float = 0.0,
             beta_scale: float = 1.0) -> None:
        """
        Advance by ``dt`` (s) holding ``current`` (A).

        A current outside ``[i_min, i_max]`` is saturated (see :attr:`saturated`); ``dt = 0``
        only applies the current.  With an input delay the valve applies the delayed
        commands instead (see the module doc) and ``dt`` must be the plant's ``period``
        (or 0).

        Parameters
        ----------
        current : float
            Valve current (A), held over the step (zero-order hold).
        dt : float
            Step length (s), >= 0.
        load_torque : float, optional
            Load torque T_t at the start of the step (N m).
        flow_disturbance : float, optional
            Flow disturbance q (m^3/s), held.
        torque_disturbance : float, optional
            Torque disturbance Delta_r at the start of the step (N m).
        load_torque_rate, torque_disturbance_rate : float, optional
            Their rates over the step (N m/s).
        beta_scale : float, optional
            Bulk-modulus multiplier (dimensionless, > 0), held.

        Raises
        ------
        ValueError
            ``dt < 0``, a non-finite input, ``beta_scale <= 0``, or with an input delay a
            ``dt`` other than ``period`` and 0.
        """
        values = (current, dt, load_torque, flow_disturbance, torque_disturbance,
                  load_torque_rate, torque_disturbance_rate, beta_scale)
        for value in values:
            if not math.isfinite(value):
                raise ValueError('HydraulicPlant.step: non-finite input in (current, dt, '
                                 'load_torque, flow_disturbance, torque_disturbance, rates, '
                                 'beta_scale) = %r' % (values,))
        if dt < 0.0:
            raise ValueError('HydraulicPlant.step: dt must be >= 0 s, got %r' % dt)
        if beta_scale <= 0.0:
            raise ValueError('HydraulicPlant.step: beta_scale must be > 0, got %r'
                             % beta_scale)
        if self._input_delay > 0.0 and dt != 0.0 and dt != self._period:
            raise ValueError('HydraulicPlant.step: with input_delay = %r s, dt must be the '
                             'period %r s (or 0), got %r'
                             % (self._input_delay, self._period, dt))
        p = self._params
        current = float(current)
        q = float(flow_disturbance)
        t0_load = float(load_torque)
        t0_d_r = float(torque_disturbance) + p.Delta_r
        load_rate = float(load_torque_rate)
        d_r_rate = float(torque_disturbance_rate)
        early = late = current
        if self._input_delay > 0.0:
            early, late = delayed_commands(self._history, self._steps, current,
                                           self._delay_steps, 0.0)
        (applied, x_v, self._rhs, self._theta, self._omega, self._p, self._stroke,
         self._stroke_rate) = plant_step(
            p, late, early, self._delay_rest, float(dt), self._theta, self._omega, self._p,
            self._stroke, self._stroke_rate, t0_load, load_rate, q, t0_d_r, d_r_rate,
            self._k_p * beta_scale, self._c_valve, self._inv_j, self._inv_eps, self._lag)
        self._saturated = saturate_current(current, p) != current
        self._current = applied
        self._x_v = x_v
        self._q = q
        self._beta_scale = float(beta_scale)
        self._load_rate = load_rate
        self._d_r_rate = d_r_rate
        self._rhs_s = float(dt)
        if dt > 0.0:
            self._time += dt
            self._steps += 1
        self._load = t0_load + load_rate * dt
        self._d_r = t0_d_r + d_r_rate * dt - p.Delta_r
        self._update_outputs()

    def _update_outputs(self):
        p = self._params
        th, w, pl, x_v = self._theta, self._omega, self._p, self._x_v
        flow = load_flow(x_v, pl, p)
        load = self._load
        sat = math.tanh(w * self._inv_eps) if self._inv_eps > 0.0 else 1.0
        # Eq. 1-2 at the end of the step: the right-hand side the RK4 integrated, at s = dt
        acc, dp = rates(th, w, pl, self._rhs_s, self._rhs)
        load_dot = self._load_rate * sat
        if self._inv_eps > 0.0:
            load_dot += load * (1.0 - sat * sat) * self._inv_eps * acc
        jerk = (p.D_m * dp - p.B_t * acc - p.G_t * w - load_dot - self._d_r_rate) * self._inv_j
        if x_v > 0.0:
            arg = p.P_s - pl
        elif x_v < 0.0:
            arg = p.P_s + pl
        else:
            arg = p.P_s
        gain = self._gain_factor * self._beta_scale * math.sqrt(max(0.0, arg))
        self._flow = flow
        self._acc = acc
        self._dp = dp
        self._jerk = jerk
        self._gain = gain
        self._gamma = jerk - gain * (x_v / p.k_v)

    # -- read-only results -------------------------------------------------------------------

    @property
    def params(self) -> HydraulicParams:
        """The :class:`HydraulicParams` of this plant."""
        return self._params

    @property
    def state(self) -> Tuple[float, float, float]:
        """State (theta rad, omega rad/s, p_L Pa) at the end of the last step."""
        return (self._theta, self._omega, self._p)

    @property
    def time(self) -> float:
        """Simulated time since reset, the sum of the ``dt`` of all steps (s)."""
        return self._time

    @property
    def steps(self) -> int:
        """Number of steps with ``dt > 0`` since reset (count)."""
        return self._steps

    @property
    def angle(self) -> float:
        """Motor angle theta = x1 (rad)."""
        return self._theta

    @property
    def speed(self) -> float:
        """Rotation speed omega = x2 (rad/s), true value (no sensor noise)."""
        return self._omega

    @property
    def acceleration(self) -> float:
        """Angular acceleration x3 = domega/dt (rad/s^2) at the end of the step."""
        return self._acc

    @property
    def jerk(self) -> float:
        """Angular jerk dx3/dt (rad/s^3), analytic, with the held/ramped inputs of the step."""
        return self._jerk

    @property
    def load_pressure(self) -> float:
        """Load pressure p_L across the motor (Pa), within [-P_s, P_s]."""
        return self._p

    @property
    def load_pressure_rate(self) -> float:
        """Rate dp_L/dt (Pa/s) at the end of the step."""
        return self._dp

    @property
    def spool_position(self) -> float:
        """Spool displacement x_v after dead zone and saturation (m)."""
        return self._x_v

    @property
    def current(self) -> float:
        """Valve current applied over (the end of) the last step, after saturation (A).

        With an input delay, the delayed command the valve applied at the end of the step.
        """
        return self._current

    @property
    def spool_stroke(self) -> float:
        """Spool stroke at the end of the step, as the current that would hold it (A).

        The applied current itself for the static valve (``valve_time_constant`` 0).
        """
        return self._stroke

    @property
    def spool_stroke_rate(self) -> float:
        """Rate of the spool stroke at the end of the step (A/s); 0 for the static valve."""
        return self._stroke_rate

    @property
    def input_delay(self) -> float:
        """Input delay of the valve (s); 0 when none."""
        return self._input_delay

    @property
    def saturated(self) -> bool:
        """True if the last commanded current was outside [i_min, i_max] and was clipped."""
        return self._saturated

    @property
    def load_flow(self) -> float:
        """Valve load flow Q_L of Eq. 3 (m^3/s) at the end of the step."""
        return self._flow

    @property
    def load_torque(self) -> float:
        """Load torque T_t at the end of the step (N m), magnitude before tanh(omega/eps)."""
        return self._load

    @property
    def gain_f(self) -> float:
        """Gain f(t) of Eq. 11 at the current state ((rad/s^3)/A)."""
        return self._gain

    @property
    def total_disturbance(self) -> float:
        """Total disturbance gamma of Eq. 11: jerk - gain_f * spool_position / k_v (rad/s^3)."""
        return self._gamma
