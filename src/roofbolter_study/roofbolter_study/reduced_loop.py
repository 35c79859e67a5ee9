"""
The reduced-model loop (no ROS, no scenario): a controller core on a bare plant object.

:func:`run_closed_loop` steps a controller against anything with ``step(current, dt)`` and
``speed`` under a setpoint function ``t -> rad/s``: the ``reduced`` set-up of DEVIATIONS.md
(:class:`roofbolter_plant.reduced.ReducedPlant` with a constant f and a stepped gamma, paper
units) and the control tests on Eq. 11.  Why it is separate from the project's one loop
(:meth:`roofbolter_plant.session.PlantSession.run`, used by everything that runs a
scenario): a session needs a :class:`~roofbolter_plant.scenario.Scenario` (its loads, noise
and step-indexed schedule), and these set-ups have none: f and gamma are given directly, the
setpoint is a function of time.  Every run of a scenario goes through the session
(:func:`roofbolter_study.batch.run_in_process`).
"""

from typing import Any
from typing import Callable
from typing import cast
from typing import Protocol

import numpy as np
from roofbolter_control.base import Controller
_SIGNALS = ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'e_int', 's', 'x2_hat', 'x3_hat', 'x4_hat',
            'observer_gain', 'e4_hat', 'f_hat', 'u0', 'u')


class SteppedPlant(Protocol):
    """What :func:`run_closed_loop` needs of a plant (e.g. ReducedPlant)."""

    @property
    def speed(self) -> float:
        """Return the true rotation speed at the end of the last step, in rad/s."""

    def step(self, current: float, dt: float, /) -> Any:
        """
        Advance the plant by ``dt`` (s) with ``current`` (A) held.

        Parameters
        ----------
        current : float
            The current (A), held.
        dt : float
            The step (s).
        """


def run_closed_loop(controller: Controller, plant: SteppedPlant,
                    setpoint: Callable[[float], float], steps: int,
                    dt: float, noise_std: float = 0.0, seed: int = 0) -> dict:
    """
    Run ``steps`` control periods of ``dt`` seconds; return a dict of numpy arrays.

    At step k (t = k dt) the controller gets ``setpoint(t)`` and the speed plus optional
    seeded Gaussian noise, and its current goes to ``plant.step(current, dt)`` as it is (for
    the ReducedPlant use a controller with zero dead-zone estimates so that current = u).

    Parameters
    ----------
    controller : roofbolter_control.base.Controller
        The core (``update``, ``components``), designed for ``h = dt``.
    plant : object
        Anything with ``step(current, dt)`` and ``speed`` (rad/s), e.g. ReducedPlant.
    setpoint : callable
        ``t -> x_d`` (s -> rad/s).
    steps : int
        Number of control steps.
    dt : float
        Control period (s).
    noise_std : float, optional
        Std of the measurement noise (rad/s), drawn up front from
        ``numpy.random.default_rng(seed)``.
    seed : int, optional
        Noise seed.

    Returns
    -------
    dict
        t (s), x_d, x_d1 (rad/s), x_d2, y (measured), speed (true, rad/s), e (= x_d1 -
        speed), current (A), u (A), u0, s, x2_hat, x3_hat, x4_hat, observer_gain, e4_hat,
        f_hat, x_d1_ddot, e_int, saturated (bool), total_disturbance (rad/s^3), gain_f:
        quantities a plant or controller lacks are NaN.

    Raises
    ------
    ValueError
        The controller's ``h`` differs from ``dt`` (relative 1e-9).
    """
    steps = int(steps)
    h = getattr(controller, 'params', {}).get('h')
    if h is not None and not abs(h - dt) <= 1e-9 * dt:
        raise ValueError('the controller is designed for h = %r s but the loop runs with dt = '
                         '%r s: build it with h=dt' % (h, dt))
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
            dist[k] = cast(Any, plant).total_disturbance   # optional (hasattr above)
        if has_gain:
            gain[k] = cast(Any, plant).gain_f
        plant.step(i, dt)
    out.update({'t': t_arr, 'y': y_arr, 'speed': speed, 'current': cur, 'saturated': sat,
                'total_disturbance': dist, 'gain_f': gain, 'e': out['x_d1'] - speed})
    return out
