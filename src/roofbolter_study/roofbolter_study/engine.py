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
The fast engine: the closed loop of :func:`roofbolter_study.run.run_one`, compiled with numba.

:func:`run_many` returns exactly the rows ``run_one`` returns (same keys and values; only
``wall_time`` differs) and :func:`trace` the per-step signals of one run.

Why numba, one run at a time (measured on this 2-core machine)
--------------------------------------------------------------
* The scalar loop costs 0.47 s a 20 s default run on a quiet core (0.9 s with the machine
  shared); under cProfile the plant step is 61 % of it (RK4: 400 000 calls of its rate
  function), the scenario's per-step inputs 17 %, ``Controller.update`` 8 %.
* numpy vectorised across N runs of one controller and scenario: the plant's RK4 alone, at
  N = 1000, cost 16.5 ms a run before any controller (whose branches would all become
  ``np.where`` over every element); it pays off only for large batches of one controller
  and scenario, and numpy's SIMD functions are not libm's: on 200 000 random arguments
  ``np.exp`` differs from ``math.exp`` in 4.6 %, ``np.tanh`` in 27 %, ``np.power`` from
  ``**`` in 5 % of the results, so it could not reproduce the scalar loop bit for bit.
* numba, the same RK4 compiled: 16 ms a run for any batch size, bit-identical to
  ``HydraulicPlant`` (the same operations in the same order, the same libm ``exp``,
  ``tanh`` and ``pow``, no fast-math, no FMA contraction).  The whole loop (plant, session,
  controller) compiled this way is this module: about 9 ms of loop and 5 ms of preparation
  (``run.prepare``) a default run, 25-30 times faster than the scalar loop in the same
  process (``python -m roofbolter_study.bench_engine``, run by ``scripts/bench.sh``).

One source for each equation
----------------------------
The compiled loop calls the scalar modules' own functions wherever they are pure, compiled
by numba from the same source (``numba.extending.register_jitable``): Han's ``fhan``
(transition), ``implicit_step3`` and ``NonlinearESO.gains`` (observers), ``sat`` and the
three reaching laws (sliding), ``DeadZoneCompensator.current`` (deadzone) and
``spool_position`` (hydraulics).  Every constant comes from the objects ``run.prepare``
built (controller, observer, adaptation laws, plant, session); only ``h ** 3`` of the ILESO
step is computed here.  What is written a second time, because the scalar code keeps it in
stateful methods or closures, is pinned to ``run_one`` by ``test/test_engine.py``: the RK4
loop of ``HydraulicPlant._integrate`` with ``equations.right_hand_side``, the session's command
validation and the delay line,
the step updates of the tracking differentiator, the observers (the SMC family's observer
input ``obs_gain f_hat u``, k4_form), the INESO gain (Eq. 17), the adaptation laws and
``Controller.update``, the lagged load torque of ``Scenario.load_torque_at``, and the RK4 of
``ReducedPlant.step`` (the reduced model Eq. 11 of ``model: reduced`` scenarios such as
``paper``) with the smoothed load torque and the two formulas of ``Scenario.reduced_gain_at``
and ``reduced_disturbance_at`` at its stage times (the torque disturbance and drift profiles
there by the scenario's own code, cached per scenario).  The tests ask for more than the
contract's 1e-9 relative: the per-step applied current and true speed and every row value
(wall_time aside) equal to run_one's, for all nine controllers on all packaged scenarios
(``paper`` with its preset), sampled plants, delay, noise and the gain variants that take the
other branches.  The flow and torque disturbances, the
bulk-modulus drift and the setpoint schedule are evaluated by the scenario's and the
session's own code (cached per scenario); the noise is drawn by the session's generator.

The core's guards (issue 7)
---------------------------
A measurement outside ``[-measurement_max, measurement_max]`` (NaN, inf, or beyond 10 x
setpoint_max) is rejected by the core: the compiled loop holds the last current and keeps
x_d1, u and the saturation flag, as ``Controller.update`` does, and the first *accepted*
measurement starts the transition process and the observer.  A step after which the state
``Controller._state_finite`` sums is not finite ends the run as diverged, where run_one
stops on the core's ``divergences`` counter.

Fallback
--------
Wherever the core's step would raise inside ``Controller.update`` (an observer state that is
not finite, ``exp`` or ``**`` overflowing; the core then resets itself and run_one stops
with a diverged row), where the plant or the scenario would raise (a division by zero, a
drift profile <= 0, a non-finite scenario input), or for a controller or observer class this
module does not know, the run is handed to ``run_one``: its row (or its exception) is the
engine's.  :data:`FALLBACKS` counts them.

Compilation
-----------
The first call in a process compiles the loop (about 3 s on a quiet core, 10 s on a loaded
one) or loads it from the on-disk cache of this code version (:func:`cache_dir`, under
0.5 s).  The loop is single-threaded and releases the GIL while it runs (``nogil``); the
parallelism is the study's (Dask worker processes).
"""

import collections
import math
import os
import threading
import time
from typing import Sequence

import numba
from numba.extending import register_jitable
import numpy as np
from roofbolter_control import adrc
from roofbolter_control import observers as obs
from roofbolter_control import smc
from roofbolter_control.deadzone import DeadZoneCompensator
from roofbolter_control.sliding import asmc_reaching
from roofbolter_control.sliding import exponential_power_reaching
from roofbolter_control.sliding import power_reaching
from roofbolter_control.sliding import sat
from roofbolter_control.transition import fhan
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.hydraulics import spool_position
from roofbolter_plant.session import PlantSession
from roofbolter_plant.session import SAFE_CURRENT
from roofbolter_study.indices import compute_indices
from roofbolter_study.run import code_version
from roofbolter_study.run import make_row
from roofbolter_study.run import prepare
from roofbolter_study.run import Run
from roofbolter_study.run import run_one

# The scalar modules' pure functions, compiled from their own source when the loop calls them.
for _fn in (fhan, obs.implicit_step3, obs.NonlinearESO.gains, sat, power_reaching,
            exponential_power_reaching, asmc_reaching, DeadZoneCompensator.current,
            spool_position):
    register_jitable(_fn)
_implicit_step3 = obs.implicit_step3
_neso_gains = obs.NonlinearESO.gains
_dz_current = DeadZoneCompensator.current

FALLBACKS = collections.Counter()
"""Runs handed to ``run_one`` in this process, by reason (count)."""

# law kinds
_SMC, _ASMC, _LINEAR = 0, 1, 2
# observer kinds
_LESO, _NESO, _INESO, _ILESO = 1, 2, 3, 4

_OBSERVER_KIND = {obs.LinearESO: _LESO, obs.NonlinearESO: _NESO, obs.ImprovedNESO: _INESO,
                  obs.ImprovedLinearESO: _ILESO}
_LAW_KIND = {smc.SlidingModeINESO: _SMC, smc.SlidingModeINESOLinearSurface: _SMC,
             smc.SlidingModeINESOPowerReaching: _SMC, smc.SlidingModeLESO: _SMC,
             smc.SlidingModeNESO: _SMC, smc.SlidingModeINESONoAdaptation: _SMC,
             smc.AdaptiveSMC: _ASMC, adrc.ActiveDisturbanceRejection: _LINEAR,
             adrc.PDImprovedLESO: _LINEAR}

# Attribute holders handed to the compiled loop (numba reads namedtuple fields by name, so
# the scalar methods compiled above see the attributes they read on ``self``).
_Plant = collections.namedtuple('_Plant', (
    'i_min', 'i_max', 'delta_l', 'delta_r', 'k_v', 'x_vmax', 'c_valve', 'D_m', 'B_t', 'G_t',
    'C_tm', 'P_s', 'inv_j', 'k_p', 'inv_eps', 'Delta_r', 'substeps'))
_Observer = collections.namedtuple('_Observer', (
    'kind', 'implicit', 'substeps', 'l1', 'l2', 'l3', 'l4', 'b1', 'b2', 'b3', 'alphas',
    'delta', 'inv_s', 'k', 'alpha1', 'alpha2', 'literal', 'exponent_max'))
_DeadZone = collections.namedtuple('_DeadZone', ('delta_l', 'delta_r', 'i_max', 'smoothing'))
_Law = collections.namedtuple('_Law', (
    'kind', 'integral_surface', 'exp_reaching', 'adaptation', 'anti_windup', 'setpoint_max',
    'measurement_max',
    'td_r', 'td_h0', 'td_literal', 'u_min', 'u_max', 'sigma', 'speed_scale', 'scale_u0',
    'tau1', 'tau2', 'a', 'b', 'phi', 'k4', 'k5', 'exp_max', 'e_gain', 'f_gain', 'f_min',
    'f_max', 'f_literal', 'f_norm', 'kp', 'kd', 'f0', 'bias', 'obs_gain'))


def cache_dir() -> str:
    """
    Directory of the compiled loop's on-disk cache, one per :func:`run.code_version`.

    numba checks a cached function against its own source file only, not against the
    functions it calls in other files (fhan, the reaching laws, ...); keying the directory by
    the hash of every plant, controller and run source makes a change anywhere compile
    afresh.  ``$ROOFBOLTER_NUMBA_CACHE`` or ``$XDG_CACHE_HOME/roofbolter_study/numba``
    (default ``~/.cache/...``) holds one subdirectory per code version.
    """
    base = os.environ.get('ROOFBOLTER_NUMBA_CACHE')
    if not base:
        home = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'),
                                                                '.cache')
        base = os.path.join(home, 'roofbolter_study', 'numba')
    return os.path.join(base, code_version())


def _jit(**options):
    """numba.njit, cached in :func:`cache_dir` when it is writable (no fast-math: IEEE)."""
    def wrap(fn):
        folder = cache_dir()
        try:
            os.makedirs(folder, exist_ok=True)
            writable = os.access(folder, os.W_OK | os.X_OK)
        except OSError:
            writable = False
        if not writable:    # never numba's other cache places (beside this file, unversioned)
            return numba.njit(cache=False, **options)(fn)
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = folder       # read once, when the cache locator is made
        try:
            return numba.njit(cache=True, **options)(fn)
        finally:
            numba.config.CACHE_DIR = saved
    return wrap


class _Fallback(Exception):
    """Raised by the compiled loop where the scalar loop would raise: run it with run_one."""


# ---------------------------------------------------------------------------------------------
# compiled parts


@_jit(nogil=True)
def load_torque_grid(n, h, points, values, targets, inv_tau):
    """
    ``Scenario.load_torque_at(k h)`` (N m) for k = 0 .. n, from the scenario's segments.

    ``points`` (s), ``values`` and ``targets`` (N m) are the scenario's breakpoints, lagged
    values and targets there, ``inv_tau`` (1/s) the inverse lag time constant.
    """
    out = np.empty(n + 1)
    m = points.shape[0]
    j = 0
    for k in range(n + 1):
        t = k * h
        while j + 1 < m and points[j + 1] <= t:     # bisect_right(points, t) - 1, t rising
            j += 1
        if t <= points[j]:
            out[k] = values[j]
        else:
            out[k] = targets[j] + (values[j] - targets[j]) * \
                math.exp(-(t - points[j]) * inv_tau)
    return out


@_jit(inline='always')
def _rates(th, w, pl, s, load0, load_rate, resist, inv_eps, d_m, b_t, g_t, d_r0, d_r_rate,
           inv_j, sg, k_q, k_c, k_d, p_s, a_v, k_p):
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


@_jit()
def _plant_step(pp, current, dt, th, w, pl, load0, load_rate, q, d_r0, d_r_rate, beta):
    # HydraulicPlant.step + _integrate; returns the new (theta, omega, p_L).
    applied = min(max(current, pp.i_min), pp.i_max)
    x_v = spool_position(applied, pp)
    k_p = pp.k_p * beta
    n = pp.substeps
    h = dt / n
    half = 0.5 * h
    sixth = h / 6.0
    d_m = pp.D_m
    b_t = pp.B_t
    g_t = pp.G_t
    p_s = pp.P_s
    inv_j = pp.inv_j
    inv_eps = pp.inv_eps
    if x_v > 0.0:
        a_v = pp.c_valve * x_v
        sg = 1.0
    elif x_v < 0.0:
        a_v = pp.c_valve * x_v
        sg = -1.0
    else:
        a_v = 0.0
        sg = 0.0
    k_q = k_p * q
    k_c = k_p * pp.C_tm
    k_d = k_p * d_m
    resist = inv_eps > 0.0
    s = 0.0
    for _ in range(n):
        dw1, dp1 = _rates(th, w, pl, s, load0, load_rate, resist, inv_eps, d_m, b_t, g_t,
                          d_r0, d_r_rate, inv_j, sg, k_q, k_c, k_d, p_s, a_v, k_p)
        w1 = w + half * dw1
        dw2, dp2 = _rates(th + half * w, w1, pl + half * dp1, s + half, load0, load_rate,
                          resist, inv_eps, d_m, b_t, g_t, d_r0, d_r_rate, inv_j, sg, k_q,
                          k_c, k_d, p_s, a_v, k_p)
        w2 = w + half * dw2
        dw3, dp3 = _rates(th + half * w1, w2, pl + half * dp2, s + half, load0, load_rate,
                          resist, inv_eps, d_m, b_t, g_t, d_r0, d_r_rate, inv_j, sg, k_q,
                          k_c, k_d, p_s, a_v, k_p)
        w3 = w + h * dw3
        dw4, dp4 = _rates(th + h * w2, w3, pl + h * dp3, s + h, load0, load_rate, resist,
                          inv_eps, d_m, b_t, g_t, d_r0, d_r_rate, inv_j, sg, k_q, k_c, k_d,
                          p_s, a_v, k_p)
        th += sixth * (w + 2.0 * (w1 + w2) + w3)
        w += sixth * (dw1 + 2.0 * (dw2 + dw3) + dw4)
        pl += sixth * (dp1 + 2.0 * (dp2 + dp3) + dp4)
        if pl > p_s:
            pl = p_s
        elif pl < -p_s:
            pl = -p_s
        s += h
    return th, w, pl


@_jit()
def _reduced_step(u, x1, x2, x3, fk, gk, h):
    # ReducedPlant.step (time-varying branch), f and gamma at the stage times precomputed:
    # fk[j, 0..2], gk[j, 0..2] at t, t + h/2, t + h of sub-step j; returns (x1, x2, x3).
    for j in range(fk.shape[0]):
        c1 = fk[j, 0] * u + gk[j, 0]
        c2 = fk[j, 1] * u + gk[j, 1]
        c4 = fk[j, 2] * u + gk[j, 2]
        k10, k11, k12 = x2, x3, c1
        k20, k21, k22 = x2 + 0.5 * h * k11, x3 + 0.5 * h * k12, c2
        k30, k31, k32 = x2 + 0.5 * h * k21, x3 + 0.5 * h * k22, c2
        k40, k41, k42 = x2 + h * k31, x3 + h * k32, c4
        x1 += h / 6.0 * (k10 + 2.0 * (k20 + k30) + k40)
        x2 += h / 6.0 * (k11 + 2.0 * (k21 + k31) + k41)
        x3 += h / 6.0 * (k12 + 2.0 * (k22 + k32) + k42)
    return x1, x2, x3


@_jit()
def _ineso_gains(o, e2):
    # ImprovedNESO.gains (Eq. 17); raises _Fallback where the scalar raises or overflows.
    en = abs(e2) * o.inv_s
    if en < 1.0:
        g = en ** o.alpha1 if en > 0.0 else math.inf
    else:
        g = en ** o.alpha2
    if g == math.inf and en > 0.0:
        raise _Fallback()                     # the scalar ** overflows (OverflowError)
    k1, k2, k3 = o.k
    if o.literal:
        if not k3 * g < 709.0:
            raise _Fallback()                 # ObserverDivergenceError in the scalar
    elif g > o.exponent_max:
        g = o.exponent_max
    if k1 * g > 709.0 or k2 * g > 709.0 or k3 * g > 709.0:
        raise _Fallback()                     # math.exp may overflow
    lam1 = math.exp(k1 * g)
    return o.b1 * lam1, o.b2 * math.exp(k2 * g), o.b3 * math.exp(k3 * g), lam1


@_jit()
def _observer_gains(o, e2):
    if o.kind == _NESO:
        return _neso_gains(o, e2)
    if o.kind == _INESO:
        return _ineso_gains(o, e2)
    return o.l1, o.l2, o.l3, 1.0


@_jit()
def _observer_update(o, z2, z3, z4, z5, y, bu, h, h3):
    # ExtendedStateObserver.update and the LESO / ILESO overrides; returns (z2, z3, z4, z5).
    if o.kind == _ILESO:
        l1 = o.l1
        l2 = o.l2
        l3 = o.l3
        l4 = o.l4
        if o.implicit:
            d0 = z2 - y + h * z3 + h * h * (bu + z4) + h3 * z5
            d = d0 / (1.0 + h * (l1 + h * (l2 + h * (l3 + h * l4))))
            z5n = z5 - h * l4 * d
            z4n = z4 + h * (z5n - l3 * d)
            z3n = z3 + h * (bu + z4n - l2 * d)
            z2n = y + d
        else:
            n = o.substeps
            hs = h / n
            for _ in range(n):
                e2 = z2 - y
                z2, z3, z4, z5 = (z2 + hs * (z3 - l1 * e2),
                                  z3 + hs * (bu + z4 - l2 * e2),
                                  z4 + hs * (z5 - l3 * e2),
                                  z5 - hs * l4 * e2)
            z2n, z3n, z4n, z5n = z2, z3, z4, z5
    elif o.implicit:
        if o.kind == _LESO:
            l1, l2, l3 = o.l1, o.l2, o.l3
        else:
            e2 = z2 - y + h * z3 + h * h * (bu + z4)
            l1, l2, l3, g = _observer_gains(o, e2)
        z2n, z3n, z4n = _implicit_step3(z2, z3, z4, y, bu, h, l1, l2, l3)
        z5n = z5
    else:
        n = o.substeps
        hs = h / n
        for _ in range(n):
            e2 = z2 - y
            l1, l2, l3, g = _observer_gains(o, e2)
            z2, z3, z4 = (z2 + hs * (z3 - l1 * e2),
                          z3 + hs * (bu + z4 - l2 * e2),
                          z4 - hs * l3 * e2)
        z2n, z3n, z4n, z5n = z2, z3, z4, z5
    if not (z2n - z2n == 0.0 and z3n - z3n == 0.0 and z4n - z4n == 0.0
            and z5n - z5n == 0.0):
        raise _Fallback()                     # ObserverDivergenceError in the scalar
    return z2n, z3n, z4n, z5n


@_jit(nogil=True)
def _loop(law, o, dz, pp, h, h3, setpoint, load, flow, torque, beta, noise_std, z,
          measured0, state0, f_init, g_init, delay0, safe_current, limit,
          reduced, red_f, red_g, red_h, e_out, u_out, current_out, speed_out):
    """
    Run the loop; fill e, u, applied current, speed; return (steps, clipped, diverged).

    Steps 0..n with n = ``setpoint.shape[0] - 1`` (PlantSession.run): step n is answered and
    recorded but not integrated (its applied current stays 0).
    """
    n = setpoint.shape[0] - 1
    th, w, pl = state0
    measured = measured0
    # controller state after Controller.reset (the start is pending: first measurement)
    x_d1 = 0.0
    x_d2 = 0.0
    z2 = 0.0
    z3 = 0.0
    z4 = 0.0
    z5 = 0.0
    e_int = 0.0
    u = 0.0
    sat_side = 0
    e4 = 0.0
    f = f_init
    g_hat = g_init
    bias = law.bias
    sig = law.sigma
    S = law.speed_scale
    delay_steps = delay0.shape[0]
    buf = delay0.copy()                       # the FIFO run.prepare filled, as a ring
    steps = 0
    clipped = 0
    diverged = False
    pending = True                    # Controller._start_pending
    saturated = False
    held = 0.0                        # Controller.current after reset (A)
    mm = law.measurement_max
    for k in range(n + 1):
        y = measured
        if not (-mm <= y <= mm):      # Controller.update rejects it (NaN, inf, implausible):
            current = held            # the last current held; x_d1, u, saturated unchanged
        else:
            if pending:           # Controller._start_at(y), the first valid measurement
                pending = False
                x_d1 = y
                x_d2 = 0.0
                z2 = y
                z3 = 0.0
                z4 = 0.0
                z5 = 0.0
            x_d = setpoint[k]
            sm = law.setpoint_max
            if x_d > sm:
                x_d = sm
            elif x_d < -sm:
                x_d = -sm
            # TrackingDifferentiator.update
            u1 = fhan(x_d1 - x_d + law.td_h0 * x_d2, x_d2, law.td_r, law.td_h0, law.td_literal)
            x_d1, x_d2 = x_d1 + h * x_d2, x_d2 + h * u1
            x_d1_ddot = u1
            # _step_states
            if law.kind == _LINEAR:
                bu = law.f0 * u
            else:
                bu = law.obs_gain * f * u     # SlidingModeINESO: obs_gain f_hat u (k4_form)
            z2, z3, z4, z5 = _observer_update(o, z2, z3, z4, z5, y, bu, h, h3)
            e = x_d1 - z2
            e_dot = x_d2 - z3
            if law.kind == _ASMC or (law.kind == _SMC and law.integral_surface):
                if not sat_side * e > 0.0:
                    e_int += h * e
            # _output
            s = 0.0
            if law.kind == _SMC:
                if law.integral_surface:
                    s = e + sig * e_int + e_dot / sig
                    lin = sig * e_dot + sig * sig * e
                else:
                    s = law.k5 * e + e_dot / sig
                    lin = law.k5 * sig * e_dot
                if law.exp_reaching:
                    r = exponential_power_reaching(s / S, law.tau1, law.tau2, law.a, law.b,
                                                   law.phi, law.exp_max)
                else:
                    r = power_reaching(s / S, law.tau1, law.a)
                if not r - r == 0.0:
                    raise _Fallback()         # exp overflow (OverflowError) or inf in the scalar
                u0 = x_d1_ddot + lin + law.scale_u0 * r + e4 + bias
                u_new = (u0 - z4) / (law.k4 * f)
            elif law.kind == _ASMC:
                s = e + sig * e_int + e_dot / sig
                u0 = (x_d1_ddot + law.scale_u0 * asmc_reaching(s / S, law.tau1, law.tau2, law.a,
                                                               law.b, law.phi) + bias)
                u_new = (u0 - g_hat) / f
            else:
                u0 = law.kp * e + law.kd * e_dot + bias
                u_new = (u0 - z4) / law.f0
            # limits and anti-windup
            u_new0 = u_new
            if u_new > law.u_max:
                u_new = law.u_max
                sat_side = 1
            elif u_new < law.u_min:
                u_new = law.u_min
                sat_side = -1
            else:
                sat_side = 0
            saturated = sat_side != 0
            if not law.anti_windup:
                sat_side = 0
            u_unclipped = u_new0
            u = u_new
            # _adapt: ErrorAdaptation.update and GainAdaptation.update
            if law.kind == _ASMC or (law.kind == _SMC and law.adaptation):
                side = sat_side
                e_side = side if law.kind == _SMC else -side
                rate = law.e_gain * s
                if not e_side * rate > 0.0:
                    if law.kind == _SMC:
                        e4 += h * rate
                    else:
                        g_hat += h * rate
                f_side = side * (1 if u * side > 0 else 0)
                rate = law.f_gain * u * s
                if not law.f_literal:
                    rate = -rate
                    if law.f_norm != 0.0:
                        un = law.f_norm * u
                        rate /= 1.0 + un * un
                if not (f_side != 0 and rate < 0.0):
                    fn = f + h * rate
                    if fn < law.f_min:
                        fn = law.f_min
                    elif fn > law.f_max:
                        fn = law.f_max
                    f = fn
            if bias != 0.0:
                bias *= math.exp(-sig * h)
            current = _dz_current(dz, u)
            # Controller._state_finite: a failed step resets the core; run_one stops there
            if law.kind == _LINEAR:
                law_sum = 0.0
            elif law.kind == _ASMC:
                law_sum = g_hat + f
            else:
                law_sum = e4 + f
            t = x_d1 + x_d2 + e_int + u_unclipped + bias + law_sum
            t += z2 + z3 + z4 + z5
            if not t - t == 0.0:
                diverged = True
                break
            held = current
        # run_one: divergence check and recording
        error = x_d1 - w
        if not abs(error) <= limit:
            diverged = True
            break
        e_out[k] = error
        u_out[k] = u
        speed_out[k] = w
        if saturated:
            clipped += 1
        steps = k + 1
        if k == n:                    # PlantSession.run: step N is not integrated
            break
        if delay_steps > 0:
            slot = k % delay_steps
            queued = buf[slot]
            buf[slot] = current
            current = queued
        # PlantSession.apply: validate, then the plant step
        if not current - current == 0.0:
            current = safe_current
        elif current < pp.i_min or current > pp.i_max:
            current = min(max(current, pp.i_min), pp.i_max)
        current_out[k] = current
        if reduced:
            th, w, pl = _reduced_step(current, th, w, pl, red_f[k], red_g[k], red_h)
        else:
            th, w, pl = _plant_step(pp, current, h, th, w, pl, load[k],
                                    (load[k + 1] - load[k]) / h, flow[k], torque[k] + pp.Delta_r,
                                    (torque[k + 1] - torque[k]) / h, beta[k])
        measured = w + noise_std * z[k]
    return steps, clipped, diverged


# ---------------------------------------------------------------------------------------------
# preparation (Python): constants from the objects run.prepare built


class _Unsupported(Exception):
    """A run this module does not compile (handed to run_one)."""


_DISTURBANCES = collections.OrderedDict()
_DISTURBANCES_LOCK = threading.Lock()


def _disturbances(scenario):
    """Flow (m^3/s), torque disturbance (N m, k = 0..n) and beta multiplier per step, cached.

    Evaluated by the scenario's own methods (as ``step_inputs``); they do not depend on the
    plant factors, so runs of one scenario share them.
    """
    h = scenario.period
    n = scenario.total_steps
    key = (h, n, repr(scenario.flow_profile), repr(scenario.torque_profile),
           repr(scenario.beta_profile), tuple((e.start, e.duration, e.flow)
                                              for e in scenario.events))
    with _DISTURBANCES_LOCK:
        hit = _DISTURBANCES.get(key)
        if hit is not None:
            _DISTURBANCES.move_to_end(key)
            return hit
    flow = np.empty(n)
    torque = np.empty(n + 1)
    beta = np.empty(n)
    for k in range(n):
        t0 = k * h
        flow[k], torque[k] = scenario.disturbances_at(t0)
        beta[k] = scenario.beta_scale_at(t0)
    torque[n] = scenario.torque_profile(n * h)
    for a in (flow, torque, beta):
        a.flags.writeable = False
    with _DISTURBANCES_LOCK:
        _DISTURBANCES[key] = (flow, torque, beta)
        while len(_DISTURBANCES) > 8:
            _DISTURBANCES.popitem(last=False)
    return flow, torque, beta


def _setpoints(session, n):
    """Return the session's step-indexed setpoint schedule as n values (rad/s)."""
    out = np.empty(n)
    changes = session.setpoint_changes()
    for j, (k, value) in enumerate(changes):
        end = changes[j + 1][0] if j + 1 < len(changes) else n
        out[max(k, 0):max(min(end, n), 0)] = value
    return out


def _observer(o):
    kind = _OBSERVER_KIND.get(type(o))
    if kind is None:
        raise _Unsupported('observer %s' % type(o).__name__)
    f = float
    return _Observer(
        kind=kind, implicit=o.method == 'implicit', substeps=int(o.substeps),
        l1=f(getattr(o, 'l1', 0.0)), l2=f(getattr(o, 'l2', 0.0)), l3=f(getattr(o, 'l3', 0.0)),
        l4=f(getattr(o, 'l4', 0.0)), b1=f(getattr(o, 'b1', 0.0)), b2=f(getattr(o, 'b2', 0.0)),
        b3=f(getattr(o, 'b3', 0.0)),
        alphas=tuple(f(a) for a in getattr(o, 'alphas', (0.0, 0.0, 0.0))),
        delta=f(getattr(o, 'delta', 0.0)), inv_s=f(getattr(o, 'inv_s', 1.0)),
        k=tuple(f(a) for a in getattr(o, 'k', (0.0, 0.0, 0.0))),
        alpha1=f(getattr(o, 'alpha1', 0.0)), alpha2=f(getattr(o, 'alpha2', 0.0)),
        literal=bool(getattr(o, 'literal', False)),
        exponent_max=f(getattr(o, 'exponent_max', 0.0)))


def _law(c):
    kind = _LAW_KIND.get(type(c))
    if kind is None:
        raise _Unsupported('controller %s' % type(c).__name__)
    if not c._start_pending or c._has_output:
        raise _Unsupported('controller not fresh')
    f = float
    v = dict.fromkeys(_Law._fields, 0.0)
    v.update(integral_surface=False, exp_reaching=False, adaptation=False, f_literal=False)
    if kind == _SMC:
        v.update(integral_surface=c.surface == 'integral',
                 exp_reaching=c.reaching == 'exponential_power', adaptation=bool(c.adaptation),
                 tau1=f(c.tau1), tau2=f(c.tau2), a=f(c.a), b=f(c.b_pow), phi=f(c.phi),
                 k4=f(c.k4), k5=f(c.k5), obs_gain=f(getattr(c, 'obs_gain', 1.0)),
                 exp_max=math.inf if c.exp_max is None else f(c.exp_max),
                 e_gain=f(c.e4_adapt.gain))
    elif kind == _ASMC:
        t21, t22, a21, b21, phi = c.law
        v.update(tau1=f(t21), tau2=f(t22), a=f(a21), b=f(b21), phi=f(phi),
                 e_gain=f(c.g_adapt.gain), obs_gain=1.0)
    else:
        v.update(kp=f(c.kp_si), kd=f(c.kd_si), f0=f(c.f0))
    if kind != _LINEAR:
        fa = c.f_adapt
        v.update(f_gain=f(fa.gain), f_min=f(fa.f_min), f_max=f(fa.f_max),
                 f_literal=bool(fa.literal), f_norm=f(fa.normalization))
    td = c.td
    v.update(kind=kind, anti_windup=bool(c.anti_windup), setpoint_max=f(c.setpoint_max),
             measurement_max=f(c.measurement_max),
             td_r=f(td.r), td_h0=f(td.h0), td_literal=bool(td.literal), u_min=f(c.u_min),
             u_max=f(c.u_max), sigma=f(c.sigma), speed_scale=f(c.S), scale_u0=f(c.scale_u0),
             bias=f(c.bias))
    return _Law(**v)


def _plant(plant):
    p = plant.params
    f = float
    return _Plant(i_min=f(p.i_min), i_max=f(p.i_max), delta_l=f(p.delta_l),
                  delta_r=f(p.delta_r), k_v=f(p.k_v), x_vmax=f(p.x_vmax),
                  c_valve=f(plant._c_valve), D_m=f(p.D_m), B_t=f(p.B_t), G_t=f(p.G_t),
                  C_tm=f(p.C_tm), P_s=f(p.P_s), inv_j=f(plant._inv_j), k_p=f(plant._k_p),
                  inv_eps=f(plant._inv_eps), Delta_r=f(p.Delta_r), substeps=int(p.substeps))


_NO_REDUCED = np.zeros((1, 1, 3))
_NO_REDUCED.flags.writeable = False


def _reduced_plant(p):
    # the reduced plant's input range (PlantSession.validate); the hydraulic fields unused
    v = dict.fromkeys(_Plant._fields, 0.0)
    v.update(i_min=float(p.i_min), i_max=float(p.i_max), substeps=int(p.substeps))
    return _Plant(**v)


_REDUCED = collections.OrderedDict()


@_jit(nogil=True)
def reduced_stage_times(n, period, m, hs):
    """
    Return the times (s) at which ``ReducedPlant.step`` evaluates f and gamma, (n, m, 3).

    Step k starts at ``t = k period``; sub-step j evaluates ``t``, ``t + hs/2``, ``t + hs``
    and then ``t += hs`` (the scalar's own expressions, in its order).
    """
    out = np.empty((n, m, 3))
    for k in range(n):
        t = k * period
        for j in range(m):
            out[k, j, 0] = t
            out[k, j, 1] = t + 0.5 * hs
            out[k, j, 2] = t + hs
            t += hs
    return out


@_jit(nogil=True)
def reduced_inputs(times, points, values, targets, inv_tau, torque, beta, gain, stall,
                   per_torque, offset):
    """
    Return ``Scenario.reduced_gain_at`` and ``reduced_disturbance_at`` at ``times``.

    The smoothed load torque T_t is ``Scenario._load_segment`` (bisect per time);
    ``torque`` (N m, the torque disturbance) and ``beta`` (the drift multiplier) are given at
    the same times; ``stall`` <= 0 means no stall torque.  Returns (f, gamma) like times.
    """
    flat = times.reshape(-1)
    tq = torque.reshape(-1)
    bt = beta.reshape(-1)
    f = np.empty(flat.shape[0])
    g = np.empty(flat.shape[0])
    m = points.shape[0]
    for i in range(flat.shape[0]):
        t = flat[i]
        lo = 0                            # bisect_right(points, t)
        hi = m
        while lo < hi:
            mid = (lo + hi) // 2
            if t < points[mid]:
                hi = mid
            else:
                lo = mid + 1
        j = lo - 1
        if j < 0:
            j = 0
        if t <= points[j]:
            load = values[j]
        else:
            load = targets[j] + (values[j] - targets[j]) * math.exp(-(t - points[j]) * inv_tau)
        value = gain * bt[i]
        if stall > 0.0:
            x = 1.0 - (load + tq[i]) / stall
            value *= math.sqrt(x if x > 0.0 else 0.0)    # max(0.0, x)
        f[i] = value
        g[i] = offset - per_torque * (load + tq[i])
    return f.reshape(times.shape), g.reshape(times.shape)


def _reduced_profiles(scenario, times):
    """Torque disturbance (N m) and drift multiplier at ``times``, by the scenario (cached)."""
    key = (times.shape, float(times[0, 0, 1]), float(times[-1, -1, -1]),
           repr(scenario.torque_profile),
           repr(scenario.beta_profile))
    with _DISTURBANCES_LOCK:
        hit = _REDUCED.get(key)
        if hit is not None:
            _REDUCED.move_to_end(key)
            return hit
    flat = times.reshape(-1)
    torque = np.array([scenario.torque_profile(t) for t in flat.tolist()]).reshape(times.shape)
    beta = np.array([scenario.beta_scale_at(t) for t in flat.tolist()]).reshape(times.shape)
    for a in (torque, beta):
        a.flags.writeable = False
    with _DISTURBANCES_LOCK:
        _REDUCED[key] = (torque, beta)
        while len(_REDUCED) > 4:
            _REDUCED.popitem(last=False)
    return torque, beta


def _reduced_inputs(scenario, plant):
    """
    Return f ((rad/s^3)/A) and gamma (rad/s^3) of the reduced plant at its RK4 stage times.

    The times ``ReducedPlant.step`` evaluates them at (:func:`reduced_stage_times`); the
    torque disturbance and the drift come from the scenario's own profiles (cached per
    scenario: they do not depend on the plant factors), T_t and the two formulas of
    ``reduced_gain_at`` / ``reduced_disturbance_at`` compiled (:func:`reduced_inputs`).
    Returns ``(f, gamma, hs)`` with f and gamma of shape (n, substeps, 3).
    """
    if getattr(plant, '_constant', True) or plant._f != scenario.reduced_gain_at \
            or plant._gamma != scenario.reduced_disturbance_at:
        raise _Unsupported('reduced plant not built by make_plant')
    period = float(scenario.period)
    m = int(plant._substeps)
    hs = period / m
    times = reduced_stage_times(scenario.total_steps, period, m, hs)
    torque, beta = _reduced_profiles(scenario, times)
    p = scenario.params
    f, g = reduced_inputs(times, np.asarray(scenario._load_points, dtype=float),
                          np.asarray(scenario._load_values, dtype=float),
                          np.asarray(scenario._load_targets, dtype=float),
                          float(scenario._inv_tau), torque, beta, float(p.gain),
                          -1.0 if p.stall_torque is None else float(p.stall_torque),
                          float(p.disturbance_per_torque), float(p.disturbance_offset))
    return f, g, hs


def _simulate(run):
    """Prepare ``run``, run the compiled loop; return (prep, arrays, steps, clipped, diverged)."""
    prep = prepare(run)
    scenario = prep.scenario
    c = prep.controller
    law = _law(c)
    o = _observer(c.observer)
    d = c.dz
    dz = _DeadZone(float(d.delta_l), float(d.delta_r), float(d.i_max), float(d.smoothing))
    session = PlantSession(scenario, seed=run.seed)
    plant = session.plant
    h = float(scenario.period)
    n = scenario.total_steps
    reduced = getattr(scenario, 'model', 'hydraulic') == 'reduced'
    try:
        flow, torque, beta = _disturbances(scenario)
        if reduced:
            red_f, red_g, red_h = _reduced_inputs(scenario, plant)
    except ScenarioError as err:          # drift <= 0: session.apply raises, run_one handles it
        raise _Unsupported('scenario input: %s' % err) from None
    if reduced:
        pp = _reduced_plant(scenario.params)
    else:
        pp = _plant(plant)
        red_f = red_g = _NO_REDUCED
        red_h = 0.0
    load = load_torque_grid(n, h, np.asarray(scenario._load_points, dtype=float),
                            np.asarray(scenario._load_values, dtype=float),
                            np.asarray(scenario._load_targets, dtype=float),
                            float(scenario._inv_tau))
    if not (np.isfinite(load).all() and np.isfinite(flow).all() and np.isfinite(torque).all()
            and np.isfinite(beta).all()
            and (not reduced or (np.isfinite(red_f).all() and np.isfinite(red_g).all()))):
        raise _Unsupported('non-finite scenario input')
    setpoint = _setpoints(session, n + 1)     # steps 0..n
    z = session._rng.standard_normal(n)       # the draws of measurements 1..n, in order
    e = np.zeros(n + 1)
    u = np.zeros(n + 1)
    current = np.zeros(n + 1)
    speed = np.zeros(n + 1)
    f_init = float(getattr(c, '_f', 0.0))
    g_init = float(getattr(c, '_g', 0.0))
    steps, clipped, diverged = _loop(
        law, o, dz, pp, h, h ** 3, setpoint, load, flow, torque, beta,
        float(scenario.noise_std), z, float(session.measured),
        tuple(float(x) for x in plant.state), f_init, g_init,
        np.array(prep.delay, dtype=float).reshape(-1), float(SAFE_CURRENT), float(prep.limit),
        reduced, red_f, red_g, red_h, e, u, current, speed)
    arrays = {'e': e, 'u': u, 'current': current, 'speed': speed}
    return prep, arrays, steps, clipped, diverged


def trace(run: Run) -> dict:
    """
    Per-step signals of ``run`` from the compiled loop (no fallback).

    Returns
    -------
    dict
        ``e`` (x_d1 - true speed, rad/s), ``u`` (A, before dead-zone compensation),
        ``speed`` (true speed x2 at t_k, rad/s), each of the ``steps`` steps run (0..N for a
        whole run), ``current`` (A, the command the valve received after the delay line and
        the session's validation) of each step integrated (0..N-1 for a whole run: step N
        is answered, not integrated), plus ``steps`` (count),
        ``clipped`` (count of steps with u clipped) and ``diverged`` (bool).

    Raises
    ------
    ValueError
        The run is one the compiled loop hands to run_one (see the module doc).
    """
    try:
        _, arrays, steps, clipped, diverged = _simulate(run)
    except (_Unsupported, _Fallback, ArithmeticError) as err:
        raise ValueError('engine.trace: not compiled for this run (%s: %s)'
                         % (type(err).__name__, err)) from None
    out = {key: value[:steps] for key, value in arrays.items()}
    out['current'] = arrays['current'][:min(steps, arrays['current'].shape[0] - 1)]
    out.update(steps=int(steps), clipped=int(clipped), diverged=bool(diverged))
    return out


def run_fast(run: Run) -> dict:
    """Row of ``run`` (:func:`roofbolter_study.run.make_row`), compiled, or run_one's."""
    start = time.perf_counter()
    try:
        prep, arrays, steps, clipped, diverged = _simulate(run)
    except (_Unsupported, _Fallback, ArithmeticError) as err:
        FALLBACKS[type(err).__name__] += 1
        return run_one(run)
    indices = None
    if not diverged:
        n = prep.scenario.total_steps
        indices = compute_indices(np.arange(n + 1) * prep.scenario.period, arrays['e'],
                                  arrays['u'])
    fraction = clipped / steps if steps else 0.0
    return make_row(run, prep.scenario, indices, fraction, diverged,
                    time.perf_counter() - start)


def run_many(runs: Sequence[Run]) -> list:
    """
    Rows of ``runs``, in order: exactly :func:`roofbolter_study.run.run_one`'s rows.

    Each run is compiled-looped (numba; the first call in a process compiles, a few
    seconds) or, where the scalar loop would raise or the controller is unknown here, run by
    ``run_one`` itself.  ``wall_time`` is this engine's time for the run (s).
    """
    return [run_fast(run) for run in runs]
