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
The fast engine: the closed loop of :func:`.scalar_loop.run_one`, compiled with numba.

:func:`run_many` returns exactly the rows ``run_one`` returns (only ``wall_time``
differs): every law it runs is the scalar code's own function, compiled from the same
source, so the fast engine cannot drift from the scalar reference loop.

Details: docs/modules.md, ``roofbolter_study.compiled_loop``.
"""

import collections
import time
import types
from typing import Any
from typing import Dict
from typing import List
from typing import Sequence
from typing import Tuple

from numba.extending import register_jitable
import numpy as np
from roofbolter_control import adaptation
from roofbolter_control import deadzone
from roofbolter_control import laws
from roofbolter_control import observers
from roofbolter_control import sliding
from roofbolter_control import transition
from roofbolter_control.base import Controller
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
from roofbolter_study.compiled_inputs import cache_dir  # noqa: F401 (the API: .cache_dir)
from roofbolter_study.compiled_inputs import disturbances
from roofbolter_study.compiled_inputs import jit
from roofbolter_study.compiled_inputs import load_torque_grid
from roofbolter_study.compiled_inputs import reduced_inputs_of
from roofbolter_study.compiled_inputs import setpoints
from roofbolter_study.compiled_inputs import Unsupported
from roofbolter_study.indices import compute_indices
from roofbolter_study.scalar_loop import make_row
from roofbolter_study.scalar_loop import prepare
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import run_one

#: The modules whose functions the compiled loop calls (registered below, compiled on use).
LAW_MODULES = (transition, observers, adaptation, sliding, deadzone, laws, equations,
               reduced_model)
#: Inlined in numba's IR: the glue of a control step, whose arguments are the law's records
#: (as fast as one hand-written loop; the leaves, e.g. the gains, stay calls).
_INLINE = (laws.control_step, laws.observer_input, laws.law_output, laws.state_finite,
           laws.accepts, laws.start_state, observers.observer_step, observers.observer_gains,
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
    'C_tm', 'P_s', 'inv_j', 'k_p', 'inv_eps', 'Delta_r', 'substeps', 'inv_tau', 'omega_v',
    'zeta_v', 'delay_steps', 'delay_rest'))
_DeadZone = collections.namedtuple('_DeadZone', ('delta_l', 'delta_r', 'i_max', 'smoothing'))


class _Fallback(Exception):
    """Raised by the compiled loop where the scalar loop would raise: run it with run_one."""


# ---------------------------------------------------------------------------------------------
# compiled parts


@jit(nogil=True)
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
    buf = delay0.copy()                       # the FIFO scalar_loop.prepare filled, as a ring
    steps = 0
    clipped = 0
    diverged = False
    pending = True
    saturated = False
    held = 0.0                                # Controller.current after reset (A)
    # the plant's own input delay (HydraulicPlant: ring of m + 2 commands, 0 A before)
    history = np.zeros(pp.delay_steps + 2)
    delayed = pp.delay_rest > 0.0 or pp.delay_steps > 0
    stroke = 0.0                              # the spool stroke (A), HydraulicPlant.reset
    stroke_rate = 0.0                         # and its rate (A/s)
    lag = (pp.inv_tau, pp.omega_v, pp.zeta_v)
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
            early = current
            if delayed:
                early, current = equations.delayed_commands(history, k, current,
                                                            pp.delay_steps, 0.0)
            _, _, _, th, w, pl, stroke, stroke_rate = plant_step(
                pp, current, early, pp.delay_rest, h, th, w, pl, stroke, stroke_rate, load[k],
                (load[k + 1] - load[k]) / h, flow[k], torque[k] + pp.Delta_r,
                (torque[k + 1] - torque[k]) / h, pp.k_p * beta[k], pp.c_valve, pp.inv_j,
                pp.inv_eps, lag)
        measured = w + noise_std * z[k]
    return steps, clipped, diverged


# ---------------------------------------------------------------------------------------------
# preparation (Python): constants from the objects scalar_loop.prepare built


def _constants(c: Controller) -> Tuple[tuple, tuple]:
    """Return the law's and the observer's constants of the fresh controller ``c`` (tuples)."""
    law = getattr(c, '_law', None)
    o = c.observer
    if not isinstance(law, LawRecord) or o is None or o.kind not in (
            observers.LESO, observers.NESO, observers.INESO, observers.ILESO) \
            or type(c)._step is not Controller._step \
            or type(o).update is not observers.ExtendedStateObserver.update:
        raise Unsupported('controller %s' % type(c).__name__)    # a step of its own
    if not c._start_pending or c._has_output:
        raise Unsupported('controller not fresh')
    return law.as_tuple(), o.constants.as_tuple()


def _plant(plant: Any) -> _Plant:
    p = plant.params
    f = float
    return _Plant(i_min=f(p.i_min), i_max=f(p.i_max), delta_l=f(p.delta_l),
                  delta_r=f(p.delta_r), k_v=f(p.k_v), x_vmax=f(p.x_vmax),
                  c_valve=f(plant._c_valve), D_m=f(p.D_m), B_t=f(p.B_t), G_t=f(p.G_t),
                  C_tm=f(p.C_tm), P_s=f(p.P_s), inv_j=f(plant._inv_j), k_p=f(plant._k_p),
                  inv_eps=f(plant._inv_eps), Delta_r=f(p.Delta_r), substeps=int(p.substeps),
                  inv_tau=f(plant._inv_tau), omega_v=f(p.valve_natural_frequency),
                  zeta_v=f(p.valve_damping), delay_steps=int(plant._delay_steps),
                  delay_rest=f(plant._delay_rest))


_NO_REDUCED = np.zeros((1, 1, 3))
_NO_REDUCED.flags.writeable = False


def _reduced_plant(p: Any) -> _Plant:
    # the reduced plant's input range (PlantSession.validate); the hydraulic fields unused
    v = dict.fromkeys(_Plant._fields, 0.0)
    v.update(i_min=float(p.i_min), i_max=float(p.i_max), substeps=int(p.substeps),
             delay_steps=0)
    return _Plant(**v)


def _simulate(run: Run) -> Tuple[Any, Dict[str, np.ndarray], int, int, bool]:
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
        flow, torque, beta = disturbances(scenario)
        if reduced:
            red_f, red_g, red_h = reduced_inputs_of(scenario, plant)
    except ScenarioError as err:          # drift <= 0: session.apply raises, run_one handles it
        raise Unsupported('scenario input: %s' % err) from None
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
        raise Unsupported('non-finite scenario input')
    setpoint = setpoints(session, n + 1)     # steps 0..n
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
    except (Unsupported, _Fallback, ArithmeticError) as err:
        raise ValueError('compiled_loop.trace: not compiled for this run (%s: %s)'
                         % (type(err).__name__, err)) from None
    out: Dict[str, Any] = {key: value[:steps] for key, value in arrays.items()}
    out['current'] = arrays['current'][:min(steps, arrays['current'].shape[0] - 1)]
    out.update(steps=int(steps), clipped=int(clipped), diverged=bool(diverged))
    return out


def run_fast(run: Run) -> dict:
    """Row of ``run`` (:func:`roofbolter_study.scalar_loop.make_row`), compiled, or run_one's."""
    start = time.perf_counter()
    try:
        prep, arrays, steps, clipped, diverged = _simulate(run)
    except (Unsupported, _Fallback, ArithmeticError) as err:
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


def run_many(runs: Sequence[Run]) -> List[dict]:
    """
    Rows of ``runs``, in order: exactly :func:`roofbolter_study.scalar_loop.run_one`'s rows.

    Each run is compiled-looped (numba; the first call in a process compiles, a few
    seconds) or, where the scalar loop would raise or the controller is unknown here, run by
    ``run_one`` itself.  ``wall_time`` is this engine's time for the run (s).

    Parameters
    ----------
    runs : sequence of Run
        The runs.

    Returns
    -------
    list of dict
        One row per run, in order (:data:`roofbolter_study.scalar_loop.ROW_KEYS`).
    """
    return [run_fast(run) for run in runs]
