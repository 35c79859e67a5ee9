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
Eq. 1-6 of the paper as plain functions of :class:`~roofbolter_plant.params.HydraulicParams`.

The valve (Eq. 3-6: saturation, dead zone, spool position, load flow, the gain f of Eq. 11),
steady states, and the plant step written once: the right-hand side of Eq. 1-3
(:func:`rates`), its RK4 (:func:`rk4`) and :func:`plant_step`, which both
:class:`roofbolter_plant.hydraulics.HydraulicPlant` and the study engine's compiled loop call
(plain floats and ``math``: numba compiles the same source); the python-control style
:func:`rotation_dynamics` evaluates the same :func:`rates`.
"""

import math
from typing import Any
from typing import Callable
from typing import Tuple

import numpy as np
from numpy.typing import ArrayLike
from roofbolter_plant.params import HydraulicParams


# ---------------------------------------------------------------------------------------------
# Eq. 3-6 as plain functions


def saturate_current(i: float, p: HydraulicParams) -> float:
    """
    Return the current clipped to ``[i_min, i_max]`` (A): what the valve driver applies.

    Parameters
    ----------
    i : float
        The commanded current (A).
    p : HydraulicParams
        The plant's parameters.
    """
    return min(max(i, p.i_min), p.i_max)


def dead_zone(i: float, p: HydraulicParams) -> float:
    """
    Dead-zone function ``d(i)`` of Eq. 6 (A).

    Parameters
    ----------
    i : float
        The current (A).
    p : HydraulicParams
        The plant's parameters (``delta_l``, ``delta_r``).
    """
    if i <= p.delta_l:
        return p.delta_l
    if i >= p.delta_r:
        return p.delta_r
    return i


def spool_position(i: float, p: HydraulicParams) -> float:
    """
    Spool displacement ``x_v`` of Eq. 5-6 (m) for the current ``i`` (A).

    ``x_v = k_v (i - d(i))`` for ``i_min <= i <= i_max``, ``-+x_vmax`` beyond, and never more
    than ``x_vmax`` in magnitude.  Exactly 0 for ``delta_l <= i <= delta_r``.

    Parameters
    ----------
    i : float
        The current (A).
    p : HydraulicParams
        The plant's parameters.
    """
    return spool_of(i, p.i_min, p.i_max, p.delta_l, p.delta_r, p.k_v, p.x_vmax)


def spool_of(i: float, i_min: float, i_max: float, delta_l: float, delta_r: float,
             k_v: float, x_vmax: float) -> float:
    """
    :func:`spool_position` of the valve's numbers: ``x_v`` (m) for the current ``i`` (A).

    ``i_min``, ``i_max``, ``delta_l``, ``delta_r`` in A, ``k_v`` in m/A, ``x_vmax`` in m (the
    fields of :class:`HydraulicParams`); the lagged valve's right-hand side calls it with the
    numbers it carries (:func:`step_constants`).

    Parameters
    ----------
    i : float
        The current (A).
    i_min, i_max, delta_l, delta_r, k_v, x_vmax : float
        The valve's numbers (above).
    """
    i = min(max(i, i_min), i_max)
    if i > delta_r:
        x_v = k_v * (i - delta_r)
    elif i < delta_l:
        x_v = k_v * (i - delta_l)
    else:
        return 0.0
    return min(max(x_v, -x_vmax), x_vmax)


def spool_lag(target: float, start: float, t: float, inv_tau: float) -> float:
    """
    Spool stroke (A) ``t`` seconds (s) after it was ``start`` (A), ``target`` (A) held.

    The first-order spool lag ``d stroke/dt = (target - stroke) / tau`` solved exactly:
    ``target + (start - target) exp(-t / tau)``, ``inv_tau = 1 / tau`` (1/s).  The stroke
    is the spool's travel expressed as the steady current that holds it, so the dead zone
    of Eq. 6 (the spool's overlap) acts on the moving spool: ``x_v = spool_position(stroke)``.

    Parameters
    ----------
    target : float
        The stroke held as the target (A).
    start : float
        The stroke at t = 0 (A).
    t : float
        The time since (s).
    inv_tau : float
        The inverse time constant (1/s).
    """
    return target + (start - target) * math.exp(-t * inv_tau)


def spool_motion(target: float, start: float, rate: float, t: float,
                 lag: Tuple[float, float, float]) -> Tuple[float, float]:
    """
    Spool stroke (A) and its rate (A/s) ``t`` (s) after ``(start, rate)``, ``target`` (A) held.

    ``lag = (inv_tau, omega, zeta)``: with ``omega`` (rad/s) > 0 the second-order valve
    ``s'' + 2 zeta omega s' + omega^2 s = omega^2 target`` (``zeta`` the damping,
    dimensionless, > 0), solved exactly (under-, critically or over-damped); otherwise the
    first-order lag of :func:`spool_lag` with ``inv_tau`` (1/s), its rate
    ``(target - stroke) inv_tau``.

    Parameters
    ----------
    target : float
        The stroke held as the target (A).
    start, rate : float
        The stroke (A) and its rate (A/s) at t = 0.
    t : float
        The time since (s).
    lag : tuple of float
        ``(inv_tau, omega, zeta)`` (above).
    """
    inv_tau, omega, zeta = lag
    if omega > 0.0:
        e0 = start - target
        a = zeta * omega
        ex = math.exp(-a * t)
        if zeta < 1.0:
            wd = omega * math.sqrt(1.0 - zeta * zeta)
            c = (rate + a * e0) / wd
            cs = math.cos(wd * t)
            sn = math.sin(wd * t)
            return (target + ex * (e0 * cs + c * sn),
                    ex * (rate * cs - (e0 * wd + a * c) * sn))
        if zeta == 1.0:
            c = rate + a * e0
            return target + ex * (e0 + c * t), ex * (rate - a * c * t)
        q = omega * math.sqrt(zeta * zeta - 1.0)
        r1 = q - a
        r2 = -a - q
        c1 = (rate - r2 * e0) / (2.0 * q)
        c2 = e0 - c1
        e1 = math.exp(r1 * t)
        e2 = math.exp(r2 * t)
        return target + c1 * e1 + c2 * e2, r1 * c1 * e1 + r2 * c2 * e2
    stroke = spool_lag(target, start, t, inv_tau)
    return stroke, (target - stroke) * inv_tau


DELAY_TOLERANCE = 1e-12
"""A delay's rest within this of 0 or of h is a whole number of periods (s)."""


def delay_split(input_delay: float, h: float) -> Tuple[int, float]:
    """
    Split an input delay (s) into whole control periods and a rest: ``D = m h + r``.

    Parameters
    ----------
    input_delay : float
        The delay D (s), >= 0.
    h : float
        The control period (s), > 0.

    Returns
    -------
    tuple
        ``(m, r)``: m (count) and r (s) with ``0 <= r < h``; a rest within
        :data:`DELAY_TOLERANCE` of h counts as the next whole period and one within it of 0
        as 0, so ``D = 3 h`` computed in floating point gives ``(3, 0.0)``.
    """
    m = int(math.floor(input_delay / h))
    r = input_delay - m * h
    if r >= h - DELAY_TOLERANCE:
        m += 1
        r = 0.0
    elif r < DELAY_TOLERANCE:
        r = 0.0
    return m, r


def delayed_commands(history: Any, k: int, current: float, m: int,
                     initial: float) -> Tuple[float, float]:
    """
    Store command ``k`` in the ring ``history`` and return what the valve applies over step k.

    With the input delay ``D = m h + r`` (:func:`delay_split`) the valve applies over step k
    the command of step ``k - m - 1`` for ``s`` in ``[0, r)`` and the command of step
    ``k - m`` over ``[r, h)``; before step 0 it had ``initial`` (A).  ``history`` is a
    mutable sequence of ``m + 2`` currents (A; a list, or a numpy array in the compiled
    loop), owned by the caller; ``current`` is command k (A).  Calling it again for the same
    k (a ``dt = 0`` step) replaces command k.

    Parameters
    ----------
    history : mutable sequence of float
        The ring of the last ``m + 2`` commands (A).
    k : int
        The step.
    current : float
        Command k (A).
    m : int
        The whole steps of the delay.
    initial : float
        The current before step 0 (A).

    Returns
    -------
    tuple
        ``(early, late)``: the currents (A) of steps ``k - m - 1`` and ``k - m``.
    """
    size = len(history)
    history[k % size] = current
    late = history[(k - m) % size] if k >= m else initial
    early = history[(k - m - 1) % size] if k > m else initial
    return early, late


def load_flow(x_v: float, p_L: float, p: HydraulicParams) -> float:
    """
    Load flow ``Q_L`` of Eq. 3 (m^3/s) through the valve for spool ``x_v`` (m), ``p_L`` (Pa).

    ``Q_L = C_d W x_v sqrt(max(0, P_s - sgn(x_v) p_L) / rho)``: positive ``x_v`` feeds the
    motor from supply (flow falls to 0 as ``p_L`` reaches ``P_s``), negative reverses it.

    Parameters
    ----------
    x_v : float
        The spool position (m).
    p_L : float
        The load pressure (Pa).
    p : HydraulicParams
        The plant's parameters.
    """
    if x_v == 0.0:
        return 0.0
    arg = p.P_s - p_L if x_v > 0.0 else p.P_s + p_L
    if arg <= 0.0:
        return 0.0
    return p.C_d * p.W * x_v * math.sqrt(arg / p.rho)


def gain_factor(p: HydraulicParams, beta_scale: float = 1.0) -> float:
    """
    Return f / sqrt(dP) = 4 beta C_d W k_v D_m / (V_r J_t sqrt(rho)), (rad/s^3)/(A sqrt(Pa)).

    Parameters
    ----------
    p : HydraulicParams
        The plant's parameters.
    beta_scale : float, optional
        The multiplier of the bulk modulus beta.
    """
    return (4.0 * p.beta * beta_scale * p.C_d * p.W * p.k_v * p.D_m
            / (p.V_r * p.J_t * math.sqrt(p.rho)))


def gain_f(x_v: float, p_L: float, p: HydraulicParams, beta_scale: float = 1.0) -> float:
    """
    Uncertain gain ``f(t)`` of Eq. 11 ((rad/s^3)/A) at spool ``x_v`` (m) and ``p_L`` (Pa).

    ``f = 4 beta C_d W k_v D_m / (V_r J_t sqrt(rho)) * sqrt(max(0, P_s - sgn(x_v) p_L))``;
    ``sgn(0) = 0`` (Eq. 4), so at a closed spool the argument is ``P_s``.

    Parameters
    ----------
    x_v : float
        The spool position (m).
    p_L : float
        The load pressure (Pa).
    p : HydraulicParams
        The plant's parameters.
    beta_scale : float, optional
        The multiplier of the bulk modulus beta.
    """
    if x_v > 0.0:
        arg = p.P_s - p_L
    elif x_v < 0.0:
        arg = p.P_s + p_L
    else:
        arg = p.P_s
    return gain_factor(p, beta_scale) * math.sqrt(max(0.0, arg))


def gain_bounds(p: HydraulicParams, p_low: float, p_high: float,
                uncertainty: float = 0.2) -> Tuple[float, float]:
    """
    Range ``(f_min, f_max)`` of f ((rad/s^3)/A) for forward flow over ``p_L`` in [p_low, p_high].

    ``uncertainty`` is the relative uncertainty of beta and of k_v each (0.2 = +-20 %).

    Parameters
    ----------
    p : HydraulicParams
        The plant's parameters.
    p_low, p_high : float
        The load pressure range (Pa).
    uncertainty : float, optional
        The relative uncertainty of beta and of k_v.
    """
    low = (1.0 - uncertainty) ** 2 * gain_factor(p) * math.sqrt(max(0.0, p.P_s - p_high))
    high = (1.0 + uncertainty) ** 2 * gain_factor(p) * math.sqrt(max(0.0, p.P_s - p_low))
    return low, high


def stall_torque(p: HydraulicParams) -> float:
    """Largest torque the motor can hold, ``D_m P_s`` (N m)."""
    return p.D_m * p.P_s


def load_pressure_for(speed: float, load_torque: float, p: HydraulicParams,
                      torque_disturbance: float = 0.0, angle: float = 0.0) -> float:
    """
    Load pressure (Pa) that balances Eq. 2 at constant ``speed`` (rad/s), i.e. domega/dt = 0.

    Parameters
    ----------
    speed : float
        The speed (rad/s).
    load_torque : float
        The load torque (N m).
    p : HydraulicParams
        The plant's parameters.
    torque_disturbance : float, optional
        The torque disturbance (N m).
    angle : float, optional
        The angle (rad), for the spring term ``G_t``.
    """
    torque = load_torque
    if p.load_speed_epsilon > 0.0:
        torque = load_torque * math.tanh(speed / p.load_speed_epsilon)
    return (p.B_t * speed + p.G_t * angle + torque + torque_disturbance + p.Delta_r) / p.D_m


def steady_state(current: float, p: HydraulicParams, load_torque: float = 0.0,
                 torque_disturbance: float = 0.0,
                 flow_disturbance: float = 0.0) -> Tuple[float, float]:
    """
    Steady speed and load pressure ``(omega, p_L)`` (rad/s, Pa) for a constant current (A).

    Solves ``Q_L(x_v, p_L) + q = D_m omega + C_tm p_L`` with
    ``D_m p_L = B_t omega + T(omega) + Delta_r`` by bisection on omega (needs ``G_t = 0``:
    with a spring there is no steady rotation).  ``T(omega)`` is the (resistive) load of
    Eq. 2.  If the valve cannot overcome the load the drill stalls and ``omega`` is 0 (or the
    speed at which the load is balanced if the load is active, ``load_speed_epsilon = 0``).

    Parameters
    ----------
    current : float
        The constant current (A).
    p : HydraulicParams
        The plant's parameters.
    load_torque : float, optional
        The load torque (N m).
    torque_disturbance : float, optional
        The torque disturbance (N m).
    flow_disturbance : float, optional
        The flow disturbance q (m^3/s).
    """
    if p.G_t != 0.0:
        raise ValueError('steady_state: needs G_t = 0 (no steady rotation with a spring)')
    x_v = spool_position(current, p)

    def residual(omega):
        p_l = load_pressure_for(omega, load_torque, p, torque_disturbance)
        p_l = min(max(p_l, -p.P_s), p.P_s)
        return load_flow(x_v, p_l, p) + flow_disturbance - p.D_m * omega - p.C_tm * p_l

    span = 10.0 * (p.C_d * p.W * p.x_vmax * math.sqrt(2.0 * p.P_s / p.rho)
                   + abs(flow_disturbance)) / p.D_m + 10.0
    low, high = -span, span
    r_low, r_high = residual(low), residual(high)
    if r_low * r_high > 0.0:
        raise ValueError('steady_state: no steady speed within +-%g rad/s' % span)
    if p.load_speed_epsilon > 0.0 and load_torque > 0.0:
        # Resistive load: sticks at omega = 0 when the net flow cannot overcome it.
        r_plus, r_minus = residual(1e-12), residual(-1e-12)
        if r_plus <= 0.0 <= r_minus:
            return 0.0, load_pressure_for(0.0, load_torque, p, torque_disturbance)
    for _ in range(200):
        mid = 0.5 * (low + high)
        r_mid = residual(mid)
        if r_mid == 0.0:
            low = high = mid
            break
        if (r_mid > 0.0) == (r_low > 0.0):
            low, r_low = mid, r_mid
        else:
            high = mid
    omega = 0.5 * (low + high)
    p_l = load_pressure_for(omega, load_torque, p, torque_disturbance)
    return omega, min(max(p_l, -p.P_s), p.P_s)


# ---------------------------------------------------------------------------------------------
# the one right-hand side of Eq. 1-3 (the plant's RK4 evaluates it; so does rotation_dynamics)


def plant_constants(p: HydraulicParams) -> Tuple[float, float, float, float]:
    """
    Return the loop-invariant constants of the right-hand side of ``p``.

    Returns
    -------
    tuple of float
        ``(c_valve, inv_j, k_p, inv_eps)``: C_d W / sqrt(rho) (m^2/sqrt(kg/m^3)),
        1 / J_t (1/(kg m^2)), 4 beta / V_r (Pa/m^3, before ``beta_scale``) and
        1 / load_speed_epsilon (s/rad; 0 when epsilon is 0: the load is not resistive).
    """
    c_valve = p.C_d * p.W / math.sqrt(p.rho)
    inv_j = 1.0 / p.J_t
    k_p = 4.0 * p.beta / p.V_r
    inv_eps = 1.0 / p.load_speed_epsilon if p.load_speed_epsilon > 0.0 else 0.0
    return c_valve, inv_j, k_p, inv_eps


def step_constants(p: Any, x_v: float, load0: float, load_rate: float, d_r0: float,
                   d_r_rate: float, q: float, k_p: float, c_valve: float, inv_j: float,
                   inv_eps: float, target: float, stroke0: float, rate0: float, s0: float,
                   lag: Tuple[float, float, float]) -> Tuple[Any, ...]:
    """
    Return the constants of the right-hand side over one segment of a step (for :func:`rates`).

    Parameters
    ----------
    p : HydraulicParams
        The plant (or any object with its fields ``D_m``, ``B_t``, ``G_t``, ``C_tm``, ``P_s``,
        ``i_min``, ``i_max``, ``delta_l``, ``delta_r``, ``k_v``, ``x_vmax``: the compiled loop
        passes a named tuple).
    x_v : float
        Spool position (m) at the start of the segment (Eq. 5-6); held over it for the
        static valve (``lag`` all 0).
    load0, load_rate : float
        Load torque at the start of the step, s = 0 (N m), and its rate (N m/s).
    d_r0, d_r_rate : float
        Torque disturbance plus ``p.Delta_r`` at the start of the step (N m) and its rate
        (N m/s).
    q : float
        Flow disturbance (m^3/s).
    k_p : float
        4 beta beta_scale / V_r (Pa/m^3).
    c_valve, inv_j, inv_eps : float
        :func:`plant_constants` of ``p``.
    target : float
        The current the valve applies over the segment (A), the spool lag's target.
    stroke0, rate0 : float
        The spool stroke (A, :func:`spool_motion`) and its rate (A/s) at the start of the
        segment.
    s0 : float
        Time into the step where the segment starts (s).
    lag : tuple of 3 floats
        The valve's dynamics ``(1 / valve_time_constant (1/s), valve_natural_frequency
        (rad/s), valve_damping)``; ``inv_tau`` and ``omega`` both 0 is the static valve of
        Eq. 5-6: ``x_v`` held and ``target``, ``stroke0``, ``rate0``, ``s0`` unused.

    Returns
    -------
    tuple
        The constants, in the order :func:`rates` unpacks them.
    """
    d_m = p.D_m
    if x_v > 0.0:
        a_v = c_valve * x_v
        sg = 1.0
    elif x_v < 0.0:
        a_v = c_valve * x_v
        sg = -1.0
    else:
        a_v = 0.0
        sg = 0.0
    valve = (p.i_min, p.i_max, p.delta_l, p.delta_r, p.k_v, p.x_vmax)
    return (load0, load_rate, inv_eps > 0.0, inv_eps, d_m, p.B_t, p.G_t, d_r0, d_r_rate,
            inv_j, sg, k_p * q, k_p * p.C_tm, k_p * d_m, p.P_s, a_v, k_p,
            lag[0] > 0.0 or lag[1] > 0.0, target, stroke0, s0, lag, c_valve, valve, rate0)


def lagged_spool(s: float, c: Tuple[Any, ...]) -> float:
    """
    Spool position ``x_v`` (m) at ``s`` (s) into the step of a lagged valve's segment ``c``.

    ``spool_position`` of :func:`spool_motion`'s stroke at ``s - s0`` with the segment's
    constants (:func:`step_constants`).

    Parameters
    ----------
    s : float
        The time into the step (s).
    c : tuple
        The segment's constants (:func:`step_constants`).
    """
    target, stroke0, s0, lag, valve, rate0 = c[18], c[19], c[20], c[21], c[23], c[24]
    stroke, _ = spool_motion(target, stroke0, rate0, s - s0, lag)
    return spool_of(stroke, valve[0], valve[1], valve[2], valve[3], valve[4], valve[5])


def rates(th: float, w: float, pl: float, s: float,
          c: Tuple[Any, ...]) -> Tuple[float, float]:
    """
    Right-hand side of Eq. 1-3: ``(domega/dt, dp_L/dt)`` (rad/s^2, Pa/s); dtheta/dt is ``w``.

    At angle ``th`` (rad), speed ``w`` (rad/s), load pressure ``pl`` (Pa) and ``s`` (s) into
    the step, with the segment's constants ``c`` (:func:`step_constants`)::

        domega/dt = (D_m p_L - B_t w - G_t th - T(s) tanh(w / eps) - Delta_r(s)) / J_t  (Eq. 2)
        dp_L/dt   = k_p (Q_L(x_v, p_L) + q - C_tm p_L - D_m w)                        (Eq. 1)
        Q_L       = C_d W x_v sqrt(max(0, P_s - sgn(x_v) p_L) / rho)                  (Eq. 3)

    with ``T(s) = load0 + load_rate s``, ``Delta_r(s) = d_r0 + d_r_rate s``, tanh replaced by
    1 when ``inv_eps`` is 0, and dp_L/dt projected to 0 at the relief bounds ``+-P_s``.
    ``x_v`` is held over the segment (the static valve), or with a valve time constant
    :func:`lagged_spool` at ``s``.
    Plain floats and ``math`` only: the study engine compiles this same function (numba).

    Parameters
    ----------
    th, w, pl : float
        The state: angle (rad), speed (rad/s), load pressure (Pa).
    s : float
        The time into the step (s).
    c : tuple
        The segment's constants (:func:`step_constants`).
    """
    (load0, load_rate, resist, inv_eps, d_m, b_t, g_t, d_r0, d_r_rate, inv_j, sg, k_q, k_c,
     k_d, p_s, a_v, k_p, lag, _, _, _, _, c_valve, _, _) = c
    if lag:
        x_v = lagged_spool(s, c)
        a_v = c_valve * x_v
        sg = 1.0 if x_v > 0.0 else (-1.0 if x_v < 0.0 else 0.0)
    load = load0 + load_rate * s
    if resist:
        load *= math.tanh(w * inv_eps)
    dw = (d_m * pl - b_t * w - g_t * th - load - d_r0 - d_r_rate * s) * inv_j
    if sg == 0.0:
        dp = k_q - k_c * pl - k_d * w
    else:
        arg = p_s - sg * pl
        flow = a_v * math.sqrt(arg) if arg > 0.0 else 0.0
        dp = k_p * flow + k_q - k_c * pl - k_d * w
    if pl >= p_s:
        if dp > 0.0:
            dp = 0.0
    elif pl <= -p_s and dp < 0.0:
        dp = 0.0
    return dw, dp


def rk4(th: float, w: float, pl: float, s0: float, dt: float, n: int, p_s: float,
        c: Tuple[Any, ...]) -> Tuple[float, float, float]:
    """
    Integrate Eq. 1-3 over ``[s0, s0 + dt]`` (s into the step): classic RK4, ``n`` sub-steps.

    ``th`` (rad), ``w`` (rad/s), ``pl`` (Pa) is the state at ``s0``, ``c`` the segment's
    constants (:func:`step_constants`); ``p_L`` is kept in ``+-p_s`` (Pa); returns the state
    at the end.

    Parameters
    ----------
    th, w, pl : float
        The state at ``s0``: angle (rad), speed (rad/s), load pressure (Pa).
    s0 : float
        The start (s into the step).
    dt : float
        The length (s).
    n : int
        The sub-steps.
    p_s : float
        The bound of the load pressure (Pa).
    c : tuple
        The segment's constants (:func:`step_constants`).
    """
    h = dt / n
    half = 0.5 * h
    sixth = h / 6.0
    s = s0
    for _ in range(n):
        dw1, dp1 = rates(th, w, pl, s, c)
        w1 = w + half * dw1
        dw2, dp2 = rates(th + half * w, w1, pl + half * dp1, s + half, c)
        w2 = w + half * dw2
        dw3, dp3 = rates(th + half * w1, w2, pl + half * dp2, s + half, c)
        w3 = w + h * dw3
        dw4, dp4 = rates(th + h * w2, w3, pl + h * dp3, s + h, c)
        th += sixth * (w + 2.0 * (w1 + w2) + w3)
        w += sixth * (dw1 + 2.0 * (dw2 + dw3) + dw4)
        pl += sixth * (dp1 + 2.0 * (dp2 + dp3) + dp4)
        if pl > p_s:
            pl = p_s
        elif pl < -p_s:
            pl = -p_s
        s += h
    return th, w, pl


def segment_substeps(n: int, split: float, dt: float) -> Tuple[int, int]:
    """
    RK4 sub-steps ``(n1, n2)`` (count) of the segments ``[0, split)`` and ``[split, dt)`` (s).

    ``n`` (count) split in proportion to the lengths, rounded, at least one each (so a
    plant of one sub-step takes two when the delay switches inside the step).

    Parameters
    ----------
    n : int
        The sub-steps of the step.
    split : float
        The end of the first segment (s).
    dt : float
        The step (s).
    """
    n1 = int(n * split / dt + 0.5)
    if n1 < 1:
        n1 = 1
    n2 = n - n1
    if n2 < 1:
        n2 = 1
    return n1, n2


def plant_step(p: Any, current: float, early: float, split: float, dt: float, th: float,
               w: float, pl: float, stroke: float, stroke_rate: float, load0: float,
               load_rate: float, q: float, d_r0: float, d_r_rate: float, k_p: float,
               c_valve: float, inv_j: float, inv_eps: float,
               lag: Tuple[float, float, float]) -> Tuple[Any, ...]:
    """
    One step of the plant (the one definition): the valve applies ``current`` (A) over ``dt``.

    :class:`~roofbolter_plant.hydraulics.HydraulicPlant` and the study engine's compiled loop
    both call it.  ``p`` is the plant (a HydraulicParams, or a named tuple with its fields
    ``i_min``, ``i_max``, ``delta_l``, ``delta_r``, ``k_v``, ``x_vmax``, ``D_m``, ``B_t``,
    ``G_t``, ``C_tm``, ``P_s``, ``substeps``); ``th`` (rad), ``w`` (rad/s), ``pl`` (Pa) the
    state; the other inputs as in :func:`step_constants`.  ``dt = 0`` applies the current
    only.

    With an input delay whose rest ``split`` (s, :func:`delay_split`) is not 0, the valve
    applies ``early`` (A) over ``[0, split)`` and ``current`` over ``[split, dt)``
    (:func:`delayed_commands`): two segments one after the other, the sub-steps split in
    proportion (:func:`segment_substeps`); ``split = 0`` is one segment and ``early`` unused.
    With a valve lag (``lag = (1 / valve_time_constant (1/s), valve_natural_frequency
    (rad/s), valve_damping)``, not both of the first two 0) the spool follows the applied
    current (:func:`spool_motion`) from ``stroke`` (A) and ``stroke_rate`` (A/s), the
    spool's state at the start of the step; both 0 is the static valve of Eq. 5-6 (the
    spool at ``spool_position(current)`` at once, ``stroke`` and ``stroke_rate`` unused).

    Parameters
    ----------
    p : HydraulicParams or named tuple
        The plant (above).
    current : float
        The command applied over ``[split, dt)`` (A).
    early : float
        The command applied over ``[0, split)`` (A).
    split : float
        The delay's rest (s).
    dt : float
        The step (s).
    th, w, pl : float
        The state: angle (rad), speed (rad/s), load pressure (Pa).
    stroke, stroke_rate : float
        The spool's state (A, A/s) at the start of the step.
    load0, load_rate, q, d_r0, d_r_rate, k_p, c_valve, inv_j, inv_eps : float
        As :func:`step_constants`.
    lag : tuple of float
        The valve lag (above).

    Returns
    -------
    tuple
        ``(applied current (A), spool position x_v (m), the last segment's rate constants,
        theta (rad), omega (rad/s), p_L (Pa), spool stroke (A), its rate (A/s))`` at the end
        of the step.
    """
    applied = min(max(current, p.i_min), p.i_max)
    n = p.substeps
    s0 = 0.0
    dynamic = lag[0] > 0.0 or lag[1] > 0.0
    if split > 0.0 and dt > 0.0:
        first = min(max(early, p.i_min), p.i_max)
        n1, n = segment_substeps(n, split, dt)
        if dynamic:
            c = step_constants(p, spool_position(stroke, p), load0, load_rate, d_r0,
                               d_r_rate, q, k_p, c_valve, inv_j, inv_eps, first, stroke,
                               stroke_rate, 0.0, lag)
            th, w, pl = rk4(th, w, pl, 0.0, split, n1, p.P_s, c)
            stroke, stroke_rate = spool_motion(first, stroke, stroke_rate, split, lag)
        else:
            c = step_constants(p, spool_position(first, p), load0, load_rate, d_r0,
                               d_r_rate, q, k_p, c_valve, inv_j, inv_eps, first, first, 0.0,
                               0.0, lag)
            th, w, pl = rk4(th, w, pl, 0.0, split, n1, p.P_s, c)
        s0 = split
    if dynamic:
        c = step_constants(p, spool_position(stroke, p), load0, load_rate, d_r0, d_r_rate, q,
                           k_p, c_valve, inv_j, inv_eps, applied, stroke, stroke_rate, s0,
                           lag)
        if dt > 0.0:
            th, w, pl = rk4(th, w, pl, s0, dt - s0, n, p.P_s, c)
            stroke, stroke_rate = spool_motion(applied, stroke, stroke_rate, dt - s0, lag)
        x_v = spool_position(stroke, p)
    else:
        x_v = spool_position(applied, p)
        c = step_constants(p, x_v, load0, load_rate, d_r0, d_r_rate, q, k_p, c_valve, inv_j,
                           inv_eps, applied, applied, 0.0, s0, lag)
        if dt > 0.0:
            th, w, pl = rk4(th, w, pl, s0, dt - s0, n, p.P_s, c)
        stroke = applied
        stroke_rate = 0.0
    return applied, x_v, c, th, w, pl, stroke, stroke_rate


def right_hand_side(p: HydraulicParams, x_v: float, load0: float, load_rate: float,
                    d_r0: float, d_r_rate: float, q: float, k_p: float, c_valve: float,
                    inv_j: float, inv_eps: float) -> Callable[[float, float, float, float],
                                                              Tuple[float, float]]:
    """
    Return the right-hand side of Eq. 1-3 for one control step: ``rates(th, w, pl, s)``.

    :func:`rates` with the constants :func:`step_constants` makes of these arguments (see
    there for their units); ``rates(th, w, pl, s)`` returns ``(domega/dt, dp_L/dt)``
    (rad/s^2, Pa/s).

    Parameters
    ----------
    p : HydraulicParams
        The plant's parameters.
    x_v : float
        The spool position (m), held.
    load0, load_rate, d_r0, d_r_rate, q, k_p, c_valve, inv_j, inv_eps : float
        As :func:`step_constants`.
    """
    c = step_constants(p, x_v, load0, load_rate, d_r0, d_r_rate, q, k_p, c_valve, inv_j,
                       inv_eps, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0))

    def bound(th, w, pl, s):
        return rates(th, w, pl, s, c)

    return bound


# ---------------------------------------------------------------------------------------------
# python-control style right-hand side (slow, general; the plant's RK4 is the fast path)


def _lookup(params, name, default):
    if isinstance(params, dict):
        return params.get(name, default)
    return getattr(params, name, default)


def rotation_dynamics(t: float, x: ArrayLike, u: ArrayLike, params: Any) -> np.ndarray:
    """
    Right-hand side ``dx/dt`` of Eq. 1-6 in python-control's ``(t, x, u, params)`` form.

    The same right-hand side the plant integrates (:func:`right_hand_side`), at the start
    of a step (no load ramp).

    Parameters
    ----------
    t : float
        Time (s), unused (the inputs are constant).
    x : array_like
        ``[theta (rad), omega (rad/s), p_L (Pa)]``.
    u : float or array_like
        The valve current (A), scalar or 1-element sequence.
    params : HydraulicParams, dict or object
        A :class:`HydraulicParams` (no loads) or a dict / object with ``hydraulics`` (a
        HydraulicParams) and optionally ``T_t`` (load torque, N m), ``T_t_dot`` (its rate,
        N m/s, unused here), ``q`` (flow disturbance, m^3/s), ``Delta_r`` (modelling-error
        torque, N m, added to ``hydraulics.Delta_r``) and ``beta_scale`` (bulk-modulus
        multiplier).

    Returns
    -------
    numpy.ndarray
        ``[dtheta/dt, domega/dt, dp_L/dt]`` (rad/s, rad/s^2, Pa/s).

    Raises
    ------
    TypeError
        ``params`` has no HydraulicParams.
    """
    if isinstance(params, HydraulicParams):
        hp, load, q, d_r, b_s = params, 0.0, 0.0, 0.0, 1.0
    else:
        hp = _lookup(params, 'hydraulics', None)
        if not isinstance(hp, HydraulicParams):
            raise TypeError('rotation_dynamics: params needs a HydraulicParams under '
                            "'hydraulics'")
        load = float(_lookup(params, 'T_t', 0.0))
        q = float(_lookup(params, 'q', 0.0))
        d_r = float(_lookup(params, 'Delta_r', 0.0))
        b_s = float(_lookup(params, 'beta_scale', 1.0))
    current = float(np.asarray(u, dtype=float).reshape(-1)[0])
    theta, omega, p_l = (float(v) for v in np.asarray(x, dtype=float).reshape(-1)[:3])
    c_valve, inv_j, k_p, inv_eps = plant_constants(hp)
    rates = right_hand_side(hp, spool_position(current, hp), load, 0.0, d_r + hp.Delta_r, 0.0,
                            q, k_p * b_s, c_valve, inv_j, inv_eps)
    d_omega, d_p = rates(theta, omega, p_l, 0.0)
    return np.array([omega, d_omega, d_p])
