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
The compiled per-step inputs of a run and the numba plumbing of :mod:`.compiled_loop`.

The scenario's flow and torque disturbances, drift and setpoints are evaluated by the
scenario's and the session's own code (cached per scenario: they do not depend on the plant
factors); the load torque and the reduced model's stage inputs by compiled copies of the
scenario's closed forms (pinned by ``test/test_compiled_loop.py``).  :func:`jit` is numba's njit,
cached in :func:`cache_dir` (one directory per code version), IEEE (no fast-math).
"""

import collections
import math
import os
import threading
from typing import Any
from typing import Callable
from typing import Tuple

import numba
import numpy as np
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_study.scalar_loop import code_version

#: numba's settings module (its attributes are set at import, unknown to a type checker).
_NUMBA_CONFIG: Any = numba.config


class Unsupported(Exception):
    """A run the engine does not compile (handed to run_one)."""


def cache_dir() -> str:
    """
    Directory of the compiled loop's on-disk cache, one per :func:`scalar_loop.code_version`.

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


def jit(**options: Any) -> Callable[[Callable], Callable]:
    """
    numba.njit, cached in :func:`cache_dir` when it is writable (no fast-math: IEEE).

    Parameters
    ----------
    **options
        numba.njit's options (e.g. ``nogil=True``); ``cache`` is this function's.

    Returns
    -------
    callable
        The decorator: a function to its compiled dispatcher.
    """
    def wrap(fn: Callable) -> Callable:
        folder = cache_dir()
        try:
            os.makedirs(folder, exist_ok=True)
            writable = os.access(folder, os.W_OK | os.X_OK)
        except OSError:
            writable = False
        if not writable:    # never numba's other cache places (beside this file, unversioned)
            return numba.njit(cache=False, **options)(fn)
        saved = _NUMBA_CONFIG.CACHE_DIR
        _NUMBA_CONFIG.CACHE_DIR = folder      # read once, when the cache locator is made
        try:
            return numba.njit(cache=True, **options)(fn)
        finally:
            _NUMBA_CONFIG.CACHE_DIR = saved
    return wrap


@jit(nogil=True)
def load_torque_grid(n: int, h: float, points: np.ndarray, values: np.ndarray,
                     targets: np.ndarray, inv_tau: float) -> np.ndarray:
    """
    ``Scenario.load_torque_at(k h)`` (N m) for k = 0 .. n, from the scenario's segments.

    Parameters
    ----------
    n : int
        The last step (the grid has n + 1 values).
    h : float
        The step (s).
    points, values, targets : numpy.ndarray
        The scenario's breakpoints (s), the lagged values and the targets there (N m).
    inv_tau : float
        The inverse lag time constant (1/s).

    Returns
    -------
    numpy.ndarray
        The load torque (N m) at ``k h``, shape (n + 1,).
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


_DISTURBANCES: 'collections.OrderedDict[tuple, Tuple[np.ndarray, np.ndarray, np.ndarray]]' = \
    collections.OrderedDict()
_DISTURBANCES_LOCK = threading.Lock()


def disturbances(scenario: Scenario) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flow (m^3/s), torque disturbance (N m, k = 0..n) and beta multiplier per step, cached.

    Evaluated by the ``scenario``'s own methods (as ``step_inputs``); they do not depend on
    the plant factors, so runs of one scenario share them.  The arrays are read-only.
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


def setpoints(session: PlantSession, n: int) -> np.ndarray:
    """
    Return the session's step-indexed setpoint schedule as n values (rad/s).

    Parameters
    ----------
    session : roofbolter_plant.session.PlantSession
        The run's session (its ``setpoint_changes``).
    n : int
        The number of steps (values) wanted.

    Returns
    -------
    numpy.ndarray
        The setpoint of steps 0 .. n - 1 (rad/s).
    """
    out = np.empty(n)
    changes = session.setpoint_changes()
    for j, (k, value) in enumerate(changes):
        end = changes[j + 1][0] if j + 1 < len(changes) else n
        out[max(k, 0):max(min(end, n), 0)] = value
    return out


_REDUCED: 'collections.OrderedDict[tuple, Tuple[np.ndarray, np.ndarray]]' = \
    collections.OrderedDict()


@jit(nogil=True)
def reduced_stage_times(n: int, period: float, m: int, hs: float) -> np.ndarray:
    """
    Return the times (s) at which ``ReducedPlant.step`` evaluates f and gamma, (n, m, 3).

    Step k starts at ``t = k period``; sub-step j evaluates ``t``, ``t + hs/2``, ``t + hs``
    and then ``t += hs`` (the scalar's own expressions, in its order).

    Parameters
    ----------
    n : int
        The number of steps.
    period : float
        The control period (s).
    m : int
        The RK4 sub-steps per step.
    hs : float
        The sub-step (s), ``period / m``.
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


@jit(nogil=True)
def reduced_inputs(times: np.ndarray, points: np.ndarray, values: np.ndarray,
                   targets: np.ndarray, inv_tau: float, torque: np.ndarray, beta: np.ndarray,
                   gain: float, stall: float, per_torque: float,
                   offset: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return ``Scenario.reduced_gain_at`` and ``reduced_disturbance_at`` at ``times``.

    The smoothed load torque T_t is ``Scenario._load_segment`` (bisect per time);
    ``torque`` (N m, the torque disturbance) and ``beta`` (the drift multiplier) are given at
    the same times; ``stall`` <= 0 means no stall torque.  Returns (f, gamma) like times.

    Parameters
    ----------
    times : numpy.ndarray
        The evaluation times (s), any shape.
    points, values, targets : numpy.ndarray
        The load torque's breakpoints (s), lagged values and targets there (N m).
    inv_tau : float
        The inverse lag time constant of the load torque (1/s).
    torque, beta : numpy.ndarray
        The torque disturbance (N m) and the drift multiplier at ``times``.
    gain, stall, per_torque, offset : float
        The reduced model's ``gain``, ``stall_torque`` (N m, <= 0: none),
        ``disturbance_per_torque`` and ``disturbance_offset``.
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


def reduced_profiles(scenario: Scenario,
                     times: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Torque disturbance (N m) and drift multiplier at ``times``, by the scenario (cached).

    Parameters
    ----------
    scenario : roofbolter_plant.scenario.Scenario
        The run's scenario (its ``torque_profile`` and ``beta_scale_at``).
    times : numpy.ndarray
        The stage times (s), shape (n, m, 3) (:func:`reduced_stage_times`).

    Returns
    -------
    tuple of numpy.ndarray
        The torque disturbance and the drift multiplier, shaped like ``times``, read-only.
    """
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


def reduced_inputs_of(scenario: Scenario,
                      plant: Any) -> Tuple[np.ndarray, np.ndarray, float]:
    """
    Return f ((rad/s^3)/A) and gamma (rad/s^3) of the reduced plant at its RK4 stage times.

    Parameters
    ----------
    scenario : roofbolter_plant.scenario.Scenario
        The run's (reduced-model) scenario.
    plant : roofbolter_plant.reduced.ReducedPlant
        The session's plant, built by ``make_plant`` from ``scenario``.

    The times ``ReducedPlant.step`` evaluates them at (:func:`reduced_stage_times`); the
    torque disturbance and the drift come from the scenario's own profiles (cached per
    scenario: they do not depend on the plant factors), T_t and the two formulas of
    ``reduced_gain_at`` / ``reduced_disturbance_at`` compiled (:func:`reduced_inputs`).
    Returns ``(f, gamma, hs)`` with f and gamma of shape (n, substeps, 3).

    Raises
    ------
    Unsupported
        The plant was not built by ``make_plant`` from the scenario's profiles.
    """
    if getattr(plant, '_constant', True) or plant._f != scenario.reduced_gain_at \
            or plant._gamma != scenario.reduced_disturbance_at:
        raise Unsupported('reduced plant not built by make_plant')
    period = float(scenario.period)
    m = int(plant._substeps)
    hs = period / m
    times = reduced_stage_times(scenario.total_steps, period, m, hs)
    torque, beta = reduced_profiles(scenario, times)
    p = scenario.params
    f, g = reduced_inputs(times, np.asarray(scenario._load_points, dtype=float),
                          np.asarray(scenario._load_values, dtype=float),
                          np.asarray(scenario._load_targets, dtype=float),
                          float(scenario._inv_tau), torque, beta, float(p.gain),
                          -1.0 if p.stall_torque is None else float(p.stall_torque),
                          float(p.disturbance_per_torque), float(p.disturbance_offset))
    return f, g, hs
