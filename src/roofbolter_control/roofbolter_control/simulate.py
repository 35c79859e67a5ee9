"""In-process closed-loop runner (no ROS); the paper's indices via roofbolter_analysis.scoring.

``run_closed_loop(controller, plant, scenario_or_setpoint_fn, steps, dt)`` runs the lockstep
loop of DESIGN.md in a plain loop: at step k (t = k dt) the controller gets the setpoint and
the measured speed ``y_k`` (plus optional seeded Gaussian noise) and returns the current,
which the plant holds over ``[t_k, t_k + dt]``.
"""

import inspect
import math

import numpy as np

_SIGNALS = ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'e_int', 's', 'x2_hat', 'x3_hat', 'x4_hat',
            'observer_gain', 'e4_hat', 'f_hat', 'u0', 'u')

_STEP_KWARGS = ('load_torque', 'flow_disturbance', 'torque_disturbance', 'load_torque_rate',
                'torque_disturbance_rate', 'beta_scale')


def _step_kwargs_of(plant):
    try:
        params = inspect.signature(plant.step).parameters
    except (TypeError, ValueError):
        return ()
    return tuple(k for k in _STEP_KWARGS if k in params)


def _disturbance_kwargs(scenario, t, accepted):
    """Keyword arguments of ``plant.step`` from a Scenario at ``t`` (s)."""
    kw = {}
    if 'load_torque' in accepted and hasattr(scenario, 'load_torque_at'):
        kw['load_torque'] = float(scenario.load_torque_at(t))
    if 'load_torque_rate' in accepted and hasattr(scenario, 'load_torque_rate_at'):
        kw['load_torque_rate'] = float(scenario.load_torque_rate_at(t))
    if 'beta_scale' in accepted and hasattr(scenario, 'beta_scale_at'):
        kw['beta_scale'] = float(scenario.beta_scale_at(t))
    if hasattr(scenario, 'disturbances_at'):
        d = scenario.disturbances_at(t)
        if isinstance(d, dict):
            items = d
        elif isinstance(d, (tuple, list)) and len(d) == 2:
            items = {'flow_disturbance': d[0], 'torque_disturbance': d[1]}
        else:
            items = {}
        for k, v in items.items():
            if k in accepted and k not in kw:
                kw[k] = float(v)
    return kw


def run_closed_loop(controller, plant, scenario_or_setpoint_fn, steps, dt, noise_std=0.0,
                    seed=0):
    """Run ``steps`` control periods of ``dt`` seconds and return a dict of numpy arrays.

    ``plant``: anything with ``step(current, dt, ...)`` and ``speed`` (HydraulicPlant,
    ReducedPlant); the current goes to the plant as it is (for the ReducedPlant use a
    controller with zero dead-zone estimates so that current = u). ``scenario_or_setpoint_fn``:
    a Scenario (``setpoint_at``, ``load_torque_at``, ``disturbances_at``) or a function
    ``t -> setpoint`` (rad/s). ``noise_std`` (rad/s): Gaussian measurement noise from
    ``numpy.random.default_rng(seed)``.

    Keys: t (s), x_d, x_d1 (rad/s), x_d2, y (measured), speed (true, rad/s), e (= x_d1 -
    speed), current (A), u (A), u0, s, x2_hat, x3_hat, x4_hat, observer_gain, e4_hat, f_hat,
    x_d1_ddot, e_int, saturated (bool), total_disturbance (rad/s^3), gain_f, load_torque.
    Quantities a plant or controller lacks are NaN. A controller whose ``h`` differs from
    ``dt`` (relative 1e-9) raises ValueError: pass the loop's period when building it.
    """
    steps = int(steps)
    h = getattr(controller, 'params', {}).get('h')
    if h is not None and not abs(h - dt) <= 1e-9 * dt:
        raise ValueError('the controller is designed for h = %r s but the loop runs with dt = '
                         '%r s: build it with h=dt' % (h, dt))
    if hasattr(scenario_or_setpoint_fn, 'setpoint_at'):
        scenario = scenario_or_setpoint_fn
        setpoint = scenario.setpoint_at
    else:
        scenario = None
        setpoint = scenario_or_setpoint_fn
    accepted = _step_kwargs_of(plant)
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, noise_std, steps) if noise_std > 0.0 else np.zeros(steps)
    out = {k: np.full(steps, np.nan) for k in _SIGNALS}
    t_arr = np.arange(steps) * dt
    y_arr = np.empty(steps)
    speed = np.empty(steps)
    cur = np.empty(steps)
    sat = np.zeros(steps, dtype=bool)
    dist = np.full(steps, np.nan)
    gain = np.full(steps, np.nan)
    load = np.full(steps, np.nan)
    has_dist = hasattr(plant, 'total_disturbance')
    has_gain = hasattr(plant, 'gain_f')
    for k in range(steps):
        t = k * dt
        v = plant.speed
        y = v + noise[k]
        i = controller.update(setpoint(t), y, dt)
        c = controller.components
        for name in _SIGNALS:
            out[name][k] = c[name]
        sat[k] = c['saturated']
        y_arr[k] = y
        speed[k] = v
        cur[k] = i
        if has_dist:
            dist[k] = plant.total_disturbance
        if has_gain:
            gain[k] = plant.gain_f
        if scenario is not None:
            kw = _disturbance_kwargs(scenario, t, accepted)
            load[k] = kw.get('load_torque', math.nan)
            plant.step(i, dt, **kw)
        else:
            plant.step(i, dt)
    out.update({'t': t_arr, 'y': y_arr, 'speed': speed, 'current': cur, 'saturated': sat,
                'total_disturbance': dist, 'gain_f': gain, 'load_torque': load,
                'e': out['x_d1'] - speed})
    return out


def performance_indices(result, start=0):
    """Return the paper's eight indices (Tables 2-5) of a :func:`run_closed_loop` result.

    Computed by :func:`roofbolter_analysis.scoring.compute_indices`, the project's one
    definition (the same that scores bags): of the error ``e = x_d1 - x2`` (true speed,
    rad/s) and of the control input ``u`` (A, before dead-zone compensation), ITAE by the
    trapezoid rule with t0 the first sample. ``start`` skips the first samples.
    """
    from roofbolter_analysis.scoring import compute_indices

    return compute_indices(result['t'][start:], result['e'][start:], result['u'][start:])
