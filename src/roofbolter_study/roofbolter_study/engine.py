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
``wall_time`` differs), :func:`trace` the per-step signals of one run.  This module is only
the orchestration of a compiled run: every law it runs is the scalar code's own function,
compiled from the same source (``numba.extending.register_jitable`` on every function of the
law modules): the plant step (``roofbolter_plant.equations.plant_step``, the reduced model's
``reduced.chain_rk4``), the controller step (``roofbolter_control.laws.control_step``: the
transition process, observers, gains, laws, adaptation, dead zone) on the constants the
scalar objects built (their records' named tuples).  Same operations in the same order,
the same libm, no fast-math: ``test/test_engine.py`` pins rows and per-step signals to
``run_one`` with exact equality.  The scenario's inputs are evaluated by the scenario's own
code (cached per scenario) or, for the load torque, compiled here.

Where the scalar core would raise (a status other than OK from the step), where the plant or
the scenario would raise, or for a controller without the law records, the run is handed to
``run_one`` (:data:`FALLBACKS` counts them).  The first call in a process compiles the loop or
loads it from the on-disk cache of this code version (:func:`cache_dir`); the loop releases
the GIL (``nogil``), the parallelism is the study's.  Figures: ``bench_engine``.
"""

import collections
import math
import os
import threading
import time
import types
from typing import Sequence

import numba
from numba.extending import register_jitable
import numpy as np
from roofbolter_control import adaptation
from roofbolter_control import deadzone
from roofbolter_control import laws
from roofbolter_control import observers
from roofbolter_control import sliding
from roofbolter_control import transition
from roofbolter_control.laws import accepts
from roofbolter_control.laws import control_step
from roofbolter_control.laws import LawRecord
from roofbolter_control.laws import start_state
from roofbolter_control.laws import STATE_NOT_FINITE
from roofbolter_control.observers import OK
from roofbolter_plant import equations
from roofbolter_plant import reduced as reduced_model
from roofbolter_plant.equations import plant_step
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.reduced import chain_rk4
from roofbolter_plant.session import PlantSession
from roofbolter_plant.session import SAFE_CURRENT
from roofbolter_study.indices import compute_indices
from roofbolter_study.run import code_version
from roofbolter_study.run import make_row
from roofbolter_study.run import prepare
from roofbolter_study.run import Run
from roofbolter_study.run import run_one

#: The modules whose functions the compiled loop calls (registered below, compiled on use).
LAW_MODULES = (transition, observers, adaptation, sliding, deadzone, laws, equations,
               reduced_model)
#: Inlined in numba's IR: the glue of a control step, whose arguments are the law's records
#: (as fast as one hand-written loop; the leaves, e.g. the gains, stay calls).
_INLINE = (laws.control_step, laws.law_output, laws.state_finite, laws.accepts,
           laws.start_state, observers.observer_step, observers.observer_gains,
           transition.td_step, adaptation.error_adaptation, adaptation.gain_adaptation,
           deadzone.dead_zone_current)
for _module in LAW_MODULES:
    for _fn in list(vars(_module).values()):
        if isinstance(_fn, types.FunctionType) and _fn.__module__ == _module.__name__:
            if _fn in _INLINE:
                register_jitable(inline='always')(_fn)
            else:
                register_jitable(_fn)

FALLBACKS: collections.Counter = collections.Counter()
"""Runs handed to ``run_one`` in this process, by reason (count)."""

# Attribute holders handed to the compiled loop (numba reads namedtuple fields by name, so
# the scalar functions compiled above see the attributes they read on the plant or the
# dead-zone compensator).
_Plant = collections.namedtuple('_Plant', (
    'i_min', 'i_max', 'delta_l', 'delta_r', 'k_v', 'x_vmax', 'c_valve', 'D_m', 'B_t', 'G_t',
    'C_tm', 'P_s', 'inv_j', 'k_p', 'inv_eps', 'Delta_r', 'substeps'))
_DeadZone = collections.namedtuple('_DeadZone', ('delta_l', 'delta_r', 'i_max', 'smoothing'))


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


@_jit(nogil=True)
def _loop(law, o, dz, pp, h, h3, setpoint, load, flow, torque, beta, noise_std, z,
          measured0, state0, d_init, f_init, bias0, delay0, safe_current, limit,
          reduced, red_f, red_g, red_h, e_out, u_out, current_out, speed_out):
    """
    Run the loop; fill e, u, applied current, speed; return (steps, clipped, diverged).

    Steps 0..n with n = ``setpoint.shape[0] - 1`` (PlantSession.run): step n is answered and
    recorded but not integrated (its applied current stays 0).
    """
    n = setpoint.shape[0] - 1
    th, w, pl = state0
    measured = measured0
    # the controller after Controller.reset (its start pending: the first measurement)
    x_d1 = x_d2 = z2 = z3 = z4 = z5 = e_int = u = 0.0
    sat_side = 0
    d = d_init
    f = f_init
    bias = bias0
    delay_steps = delay0.shape[0]
    buf = delay0.copy()                       # the FIFO run.prepare filled, as a ring
    steps = 0
    clipped = 0
    diverged = False
    pending = True
    saturated = False
    held = 0.0                                # Controller.current after reset (A)
    for k in range(n + 1):
        y = measured
        if not accepts(law, setpoint[k], y):  # Controller.update rejects it: the last
            current = held                    # current held, the state unchanged
        else:
            if pending:                       # Controller._start_at(y)
                pending = False
                x_d1, x_d2, z2, z3, z4, z5 = start_state(y)
            (_, _, x_d1, x_d2, _, z2, z3, z4, z5, _, _, _, _, e_int, _, _, _, u, sat_side,
             saturated, d, f, bias, current, status) = control_step(
                law, o, dz, setpoint[k], y, h, h3, x_d1, x_d2, z2, z3, z4, z5, e_int, u,
                sat_side, d, f, bias)
            if status == STATE_NOT_FINITE:    # the core resets itself; run_one stops there
                diverged = True
                break
            if status != OK:
                raise _Fallback()             # the scalar core raises here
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
        if k == n:                            # PlantSession.run: step N is not integrated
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
            fk = red_f[k]                     # ReducedPlant.step: f and gamma at the stage
            gk = red_g[k]                     # times of each sub-step, precomputed
            for j in range(fk.shape[0]):
                th, w, pl = chain_rk4(th, w, pl, fk[j, 0] * current + gk[j, 0],
                                      fk[j, 1] * current + gk[j, 1],
                                      fk[j, 2] * current + gk[j, 2], red_h)
        else:
            _, _, _, th, w, pl = plant_step(
                pp, current, h, th, w, pl, load[k], (load[k + 1] - load[k]) / h, flow[k],
                torque[k] + pp.Delta_r, (torque[k + 1] - torque[k]) / h, pp.k_p * beta[k],
                pp.c_valve, pp.inv_j, pp.inv_eps)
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


def _constants(c):
    """The law's and the observer's constants of the fresh controller ``c``, as named tuples."""
    law = getattr(c, '_law', None)
    o = c.observer
    if not isinstance(law, LawRecord) or o is None or o.kind not in (
            observers.LESO, observers.NESO, observers.INESO, observers.ILESO):
        raise _Unsupported('controller %s' % type(c).__name__)
    if not c._start_pending or c._has_output:
        raise _Unsupported('controller not fresh')
    return law.as_tuple(), o.constants.as_tuple()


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
    law, o = _constants(c)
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
    steps, clipped, diverged = _loop(
        law, o, dz, pp, h, h ** 3, setpoint, load, flow, torque, beta,
        float(scenario.noise_std), z, float(session.measured),
        tuple(float(x) for x in plant.state), float(c._d), float(c._f), float(c.bias),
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
