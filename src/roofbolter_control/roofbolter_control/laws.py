"""One step of every controller as plain functions: the one definition of each control law.

The scalar controllers (:meth:`roofbolter_control.base.Controller.update`) and the study's
compiled loop (``roofbolter_study.compiled_loop``, which compiles these same functions with
numba) both call :func:`control_step`.  So they take floats, flags and named tuples of
constants only, use ``math`` only, and report a failure as a status code where Python would
raise (numba cannot raise formatted exceptions).  No numba import here: the control core does
not depend on the study.

A controller family is a ``kind`` (:data:`SMC`, :data:`ASMC`, :data:`LINEAR`), its constants
in :data:`LawConstants` and its branch of :func:`law_output`; a new controller within a family
needs only its class, a new family one more branch here and nowhere else.
"""

import collections
import math
from typing import Any
from typing import Dict
from typing import Tuple

from roofbolter_control.adaptation import error_adaptation
from roofbolter_control.adaptation import gain_adaptation
from roofbolter_control.deadzone import dead_zone_current
from roofbolter_control.observers import observer_step
from roofbolter_control.observers import OK
from roofbolter_control.records import Constants
from roofbolter_control.sliding import asmc_reaching
from roofbolter_control.sliding import exponential_power_reaching
from roofbolter_control.sliding import integral_surface
from roofbolter_control.sliding import linear_surface
from roofbolter_control.sliding import power_reaching
from roofbolter_control.transition import td_step

#: Law families: the sliding-mode family of SMC-INESO (Eq. 29-45), ASMC (Eq. 52-55), and the
#: linear ``u = (kp e + kd e' - x4_hat) / f0`` of ADRC and PD-ILESO (Eq. 56-59).
SMC, ASMC, LINEAR = 0, 1, 2

#: Status of :func:`law_output` / :func:`control_step` beyond the observer's (observers.OK,
#: NOT_FINITE, LITERAL_GAIN, OVERFLOW): the reaching term is not finite.
LAW_NOT_FINITE = 4
#: The state after the step is not finite (the controller diverged).
STATE_NOT_FINITE = 5

#: The constants of a control step, one record type for every controller (unused fields 0):
#: ``kind``, flags ``integral_surface`` (Eq. 29, else 49), ``exp_reaching`` (Eq. 32-33, else
#: 51), ``adaptation``, ``anti_windup``, ``td_literal``, ``f_literal``; ``setpoint_max``,
#: ``measurement_max`` (rad/s), ``td_r`` (rad/s^3), ``td_h0`` (s), ``u_min``, ``u_max`` (A),
#: ``sigma`` (1/s), ``speed_scale`` (rad/s), ``scale_u0`` (rad/s^3 per unit of R), the
#: reaching law's ``tau1``, ``tau2``, ``a``, ``b``, ``phi``, ``exp_max`` (paper units; ASMC's
#: tau21, tau22, a21, b21 in the same fields), ``k4``, ``k5``, ``obs_gain`` (dimensionless),
#: ``d_sign`` (+1: e4_hat of Eq. 43, -1: gamma_hat of Eq. 54), ``e_gain`` (rad/s^3 per
#: (rad/s) per s), ``f_gain``, ``f_norm`` (1/A), ``f_min``, ``f_max``, ``f0``
#: ((rad/s^3)/A), ``kp`` (1/s^2), ``kd`` (1/s).
LawConstants = collections.namedtuple('LawConstants', (
    'kind', 'integral_surface', 'exp_reaching', 'adaptation', 'anti_windup', 'td_literal',
    'f_literal', 'setpoint_max', 'measurement_max', 'td_r', 'td_h0', 'u_min', 'u_max',
    'sigma', 'speed_scale', 'scale_u0', 'tau1', 'tau2', 'a', 'b', 'phi', 'exp_max', 'k4',
    'k5', 'obs_gain', 'd_sign', 'e_gain', 'f_gain', 'f_norm', 'f_min', 'f_max', 'f0', 'kp',
    'kd'))


class LawRecord(Constants):
    """The fields of :data:`LawConstants`, slotted (see records.Constants)."""

    __slots__ = LawConstants._fields
    tuple_type = LawConstants


_FLAGS = ('integral_surface', 'exp_reaching', 'adaptation', 'anti_windup', 'td_literal',
          'f_literal')


def law_constants(**fields: Any) -> LawRecord:
    """
    Return the law's constants (:class:`LawRecord`): ``fields``, the rest 0 or False.

    ``kind`` an int, the flags bools, every other field a float: one record type for every
    controller, so the compiled loop is compiled once.
    """
    values: Dict[str, Any] = {}
    for name in LawConstants._fields:
        value = fields.pop(name, 0)
        if name == 'kind':
            values[name] = int(value)
        elif name in _FLAGS:
            values[name] = bool(value)
        else:
            values[name] = float(value)
    if fields:
        raise TypeError('law_constants: unknown fields %s' % ', '.join(sorted(fields)))
    return LawRecord(**values)


def accepts(k: Any, x_d: float, y: float) -> bool:
    """
    Return True when the setpoint ``x_d`` is finite and ``|y| <= measurement_max`` (rad/s).

    Parameters
    ----------
    k : LawRecord
        The law's constants.
    x_d : float
        The setpoint (rad/s).
    y : float
        The measurement (rad/s).
    """
    return x_d - x_d == 0.0 and -k.measurement_max <= y <= k.measurement_max


def start_state(y: float) -> Tuple[float, float, float, float, float, float]:
    """
    Return the state a controller starts from at the measurement ``y`` (rad/s).

    As ``Controller._start_at``:

    ``(x_d1, x_d2, x2_hat, x3_hat, x4_hat, x5_hat)``: the transition process and the observer
    at rest at ``y`` (rad/s, rad/s^2, rad/s, rad/s^2, rad/s^3, rad/s^4).
    """
    return y, 0.0, y, 0.0, 0.0, 0.0


def law_output(k: Any, e: float, e_dot: float, e_int: float, x_d1_ddot: float, z4: float,
               d: float, f: float, bias: float) -> Tuple[float, float, float, int]:
    """
    Evaluate the law of ``k.kind`` on the present errors, without stepping (Eq. 42-57).

    ``e`` (rad/s), ``e_dot`` (rad/s^2), ``e_int`` (rad), ``x_d1_ddot`` (rad/s^3), ``z4`` the
    observer's x4_hat (rad/s^3), ``d`` the disturbance estimate (e4_hat or gamma_hat,
    rad/s^3), ``f`` the gain estimate f_hat ((rad/s^3)/A), ``bias`` the bumpless-transfer term
    (rad/s^3).

    Parameters
    ----------
    k : LawRecord
        The law's constants.
    e, e_dot, e_int, x_d1_ddot, z4, d, f, bias : float
        As above.

    Returns
    -------
    tuple
        ``(u unclipped (A), u0 (rad/s^3), s (rad/s, 0 for LINEAR), status)``: status
        :data:`LAW_NOT_FINITE` when the reaching term is not finite, else observers.OK.
    """
    kind = k.kind
    if kind == SMC:
        sig = k.sigma
        if k.integral_surface:
            s = integral_surface(e, e_int, e_dot, sig)
            lin = sig * e_dot + sig * sig * e
        else:
            s = linear_surface(e, e_dot, k.k5, sig)
            lin = k.k5 * sig * e_dot
        if k.exp_reaching:
            r = exponential_power_reaching(s / k.speed_scale, k.tau1, k.tau2, k.a, k.b, k.phi,
                                           k.exp_max)
        else:
            r = power_reaching(s / k.speed_scale, k.tau1, k.a)
        u0 = x_d1_ddot + lin + k.scale_u0 * r + d + bias
        return (u0 - z4) / (k.k4 * f), u0, s, (OK if r - r == 0.0 else LAW_NOT_FINITE)
    if kind == ASMC:
        s = integral_surface(e, e_int, e_dot, k.sigma)
        u0 = (x_d1_ddot + k.scale_u0 * asmc_reaching(s / k.speed_scale, k.tau1, k.tau2, k.a,
                                                     k.b, k.phi) + bias)
        return (u0 - d) / f, u0, s, OK
    u0 = k.kp * e + k.kd * e_dot + bias
    return (u0 - z4) / k.f0, u0, 0.0, OK


def state_finite(k: Any, x_d1: float, x_d2: float, e_int: float, u_unclipped: float,
                 bias: float, d: float, f: float, z2: float, z3: float, z4: float,
                 z5: float) -> bool:
    """
    Return True when the state carried to the next step is finite (one cheap sum).

    Parameters
    ----------
    k : LawRecord
        The law's constants.
    x_d1, x_d2, e_int, u_unclipped, bias, d, f, z2, z3, z4, z5 : float
        The state (as :func:`control_step`'s).
    """
    t = x_d1 + x_d2 + e_int + u_unclipped + bias
    if k.kind != LINEAR:
        t += d + f
    t += z2 + z3 + z4 + z5
    return t - t == 0.0


def observer_input(k: Any, f: float, u: float) -> float:
    """
    Return the input term b u (rad/s^3) the extended-state observer is fed over a step.

    ``f`` is the gain estimate ((rad/s^3)/A) and ``u`` the clipped control (A) of the
    previous step (held over this one). A linear observer (ADRC, PD-ILESO) is fed ``f0 u``,
    the SMC family ``obs_gain f u`` (obs_gain = k4 with ``k4_form`` consistent, else 1), so
    its x4_hat estimates ``jerk - observer_input``: Fig. 10 compares it with that.

    Parameters
    ----------
    k : LawRecord
        The law's constants.
    f : float
        The gain estimate ((rad/s^3)/A).
    u : float
        The previous step's clipped control (A).
    """
    if k.kind == LINEAR:
        return k.f0 * u
    return k.obs_gain * f * u


def control_step(k: Any, o: Any, dz: Any, x_d: float, y: float, h: float, h3: float,
                 x_d1: float, x_d2: float, z2: float, z3: float, z4: float, z5: float,
                 e_int: float, u: float, sat_side: int, d: float, f: float,
                 bias: float) -> Tuple[Any, ...]:
    """
    One control step of ``h`` seconds (the one definition of every controller's update).

    Parameters
    ----------
    k : LawRecord or LawConstants
        The law's constants.
    o : ObserverRecord or ObserverConstants
        The observer's (:func:`roofbolter_control.observers.observer_step`).
    dz : roofbolter_control.deadzone.DeadZoneCompensator
        Or any object with its fields (the compiled loop passes a named tuple).
    x_d, y : float
        Setpoint (rad/s, finite, clamped to ``+-setpoint_max`` here) and accepted
        measurement (rad/s, see :func:`accepts`).
    h, h3 : float
        The step (s) and ``h ** 3`` (s^3, computed by the caller; the ILESO uses it).
    x_d1, x_d2, z2, z3, z4, z5, e_int, u, sat_side, d, f, bias
        The state after the previous step: transition process (rad/s, rad/s^2), observer
        (rad/s .. rad/s^4), integral of e (rad), the clipped u (A), its saturation side (-1,
        0, +1; 0 without anti-windup), disturbance and gain estimates, bias (rad/s^3).

    Returns
    -------
    tuple
        ``(x_d, clamped, x_d1, x_d2, x_d1_ddot, z2, z3, z4, z5, e2, gain, e, e_dot, e_int, s,
        u0, u_unclipped, u, sat_side, saturated, d, f, bias, current, status)``: the clamped
        setpoint and whether it was clamped, the new state and signals (units as above; e2
        the observer's error, gain its gain factor, current the valve current in A) and the
        status: observers.OK, an observer status (the step did not happen),
        :data:`LAW_NOT_FINITE` or :data:`STATE_NOT_FINITE` (the state is not to be kept).
    """
    sm = k.setpoint_max
    clamped = True
    if x_d > sm:
        x_d = sm
    elif x_d < -sm:
        x_d = -sm
    else:
        clamped = False
    x_d1, x_d2, x_d1_ddot = td_step(x_d1, x_d2, x_d, h, k.td_r, k.td_h0, k.td_literal)
    kind = k.kind
    bu = observer_input(k, f, u)
    z2, z3, z4, z5, e2, gain, status = observer_step(o, z2, z3, z4, z5, y, bu, h, h3)
    if status != OK:
        return (x_d, clamped, x_d1, x_d2, x_d1_ddot, z2, z3, z4, z5, e2, gain, 0.0, 0.0, e_int,
                0.0, 0.0, 0.0, u, sat_side, False, d, f, bias, 0.0, status)
    e = x_d1 - z2
    e_dot = x_d2 - z3
    if kind != LINEAR and k.integral_surface and not sat_side * e > 0.0:
        e_int += h * e
    u_unclipped, u0, s, status = law_output(k, e, e_dot, e_int, x_d1_ddot, z4, d, f, bias)
    u = u_unclipped
    if u > k.u_max:
        u = k.u_max
        sat_side = 1
    elif u < k.u_min:
        u = k.u_min
        sat_side = -1
    else:
        sat_side = 0
    saturated = sat_side != 0
    if not k.anti_windup:
        sat_side = 0
    if status == OK:
        if kind != LINEAR and k.adaptation:
            side = sat_side
            d = error_adaptation(d, k.e_gain, s, h, side if k.d_sign > 0.0 else -side)
            f = gain_adaptation(f, k.f_gain, u, s, h, side * (1 if u * side > 0 else 0),
                                k.f_literal, k.f_norm, k.f_min, k.f_max)
        if bias != 0.0:
            bias *= math.exp(-k.sigma * h)
        if not state_finite(k, x_d1, x_d2, e_int, u_unclipped, bias, d, f, z2, z3, z4, z5):
            status = STATE_NOT_FINITE
    current = dead_zone_current(dz, u)
    return (x_d, clamped, x_d1, x_d2, x_d1_ddot, z2, z3, z4, z5, e2, gain, e, e_dot, e_int, s,
            u0, u_unclipped, u, sat_side, saturated, d, f, bias, current, status)
