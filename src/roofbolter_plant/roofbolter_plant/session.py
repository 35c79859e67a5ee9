"""One run of a drilling scenario on the hydraulic plant, one control step at a time (no ROS).

The plant node is glue around :class:`PlantSession` and the command gate; the session
decides what an applied valve current does, so its rules are tested without ROS and the
in-process loops (``batch``, the study) run the same code as the node.

Details: docs/modules.md, ``roofbolter_plant.session``.
"""

import bisect
import math
from typing import Any
from typing import Callable
from typing import Dict
from typing import List
from typing import Optional
from typing import Tuple

import numpy as np
from roofbolter_plant.scenario import make_plant
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.scenario import simulate_step

SAFE_CURRENT = 0.0
"""Valve current of the safe position (A): inside the dead zone, spool centred, no flow."""


class PlantSession:
    """
    A scenario stepped by valve commands.

    ``measured`` is y_k; :meth:`apply` integrates ``[t_k, t_k + h]`` with a current held
    constant (zero-order hold) and moves to k + 1; :meth:`run` is the closed loop over all
    steps.

    ``last_status`` is the validation status of the last applied current ('ok', 'rejected',
    'saturated'); the gate counts the commands.

    Parameters
    ----------
    scenario : Scenario
        The drilling scenario (plant, loads, setpoints, noise).
    seed : int, optional
        Seed of the measurement noise generator; None = ``scenario.seed``.
    """

    def __init__(self, scenario: 'Scenario', seed: Optional[int] = None) -> None:
        self.scenario = scenario
        self.params = scenario.params
        self._seed = scenario.seed if seed is None else int(seed)
        self.reset()

    def reset(self) -> None:
        """Back to step 0 with the scenario's initial state and a fresh noise generator."""
        self.plant = make_plant(self.scenario)
        self._rng = np.random.default_rng(self._seed)
        self.k = 0
        self.override: Optional[float] = None
        self.last_status = 'ok'
        self._schedule = self.setpoint_changes()
        self._schedule_steps = [k for k, _ in self._schedule]
        self._draw()

    @property
    def period(self) -> float:
        """Control period h (s)."""
        return self.scenario.period

    @property
    def total_steps(self) -> int:
        """Number of control steps of the scenario (count)."""
        return self.scenario.total_steps

    @property
    def time(self) -> float:
        """Simulated time t_k = k h of the current step (s)."""
        return self.k * self.scenario.period

    @property
    def finished(self) -> bool:
        """True once the last step has been integrated."""
        return self.k >= self.scenario.total_steps

    @property
    def setpoint(self) -> float:
        """Speed setpoint x_d in force at t_k (rad/s): the override if set, else the schedule."""
        if self.override is not None:
            return self.override
        index = bisect.bisect_right(self._schedule_steps, self.k) - 1
        return self._schedule[max(index, 0)][1]

    def set_override(self, speed: float) -> float:
        """Set a user setpoint (rad/s), clamped to [0, speed_max]; returns the value used."""
        speed = float(speed)
        if not math.isfinite(speed):
            raise ValueError('setpoint must be finite, got %r' % speed)
        self.override = min(max(speed, 0.0), self.params.speed_max)
        return self.override

    def validate(self, current: Any) -> Tuple[float, str]:
        """Return ``(current to apply (A), status)``; status is 'ok', 'rejected', 'saturated'."""
        try:
            current = float(current)
        except (TypeError, ValueError):
            return SAFE_CURRENT, 'rejected'
        if not math.isfinite(current):
            return SAFE_CURRENT, 'rejected'
        low, high = self.params.i_min, self.params.i_max
        if current < low or current > high:
            return min(max(current, low), high), 'saturated'
        return current, 'ok'

    def apply(self, current: float) -> str:
        """
        Integrate step k with ``current`` held over ``[t_k, t_k + h]``, then move to k + 1.

        Parameters
        ----------
        current : float
            Valve current (A); validated first (:meth:`validate`).

        Returns
        -------
        str
            The validation status: 'ok', 'rejected' or 'saturated'.

        Raises
        ------
        RuntimeError
            The scenario has ended (every step integrated).
        """
        if self.finished:
            raise RuntimeError('PlantSession.apply: the scenario has ended (step %d of %d)'
                               % (self.k, self.total_steps))
        value, status = self.validate(current)
        self.last_status = status
        simulate_step(self.plant, self.scenario, self.k, value)
        self.k += 1
        self._draw()
        return status

    def run(self, answer: Callable[['PlantSession'], Optional[float]],
            observe: Optional[Callable[['PlantSession', float], bool]] = None) -> bool:
        """
        Run the closed loop from the current step to the end, as the lockstep graph runs it.

        At each step k = ``self.k`` .. N (N = :attr:`total_steps`): ``current =
        answer(self)`` (the controller's answer to ``self.measured``, y_k), then
        ``observe(self, current)`` (record what step k shows: the plant is still at t_k), then
        :meth:`apply` integrates ``[t_k, t_(k+1)]``.  Step N is answered and observed but not
        integrated: the graph's plant publishes measurement N, the controller answers it and
        the run ends, so a bag holds steps 0..N and so does what ``observe`` sees.

        Parameters
        ----------
        answer : callable
            ``answer(session) -> current`` (A), or None to stop the run at this step.
        observe : callable, optional
            ``observe(session, current) -> stop``: a true return stops the run after step k
            is observed (before it is integrated).

        Returns
        -------
        bool
            True when every step 0..N was answered, False when ``answer`` or ``observe``
            stopped the run.

        Raises
        ------
        Exception
            Whatever ``answer``, ``observe`` or :meth:`apply` raise (the plant raises
            ValueError on a non-finite state, ArithmeticError on an overflow).
        """
        n = self.scenario.total_steps
        while True:
            current = answer(self)
            if current is None:
                return False
            if observe is not None and observe(self, current):
                return False
            if self.k >= n:
                return True
            self.apply(current)

    def _draw(self):
        self.measured = self.scenario.measure(self.plant.speed, self._rng)

    def truth(self) -> Dict[str, Any]:
        """Return the ground truth at t_k as a dict of PlantTruth field names (SI units)."""
        p = self.plant
        t = self.time
        index, stratum = self.scenario.stratum_at(t)
        return {
            'step': self.k, 'time': t, 'angle': p.angle, 'speed': p.speed,
            'acceleration': p.acceleration, 'jerk': p.jerk,
            'load_pressure': p.load_pressure, 'spool_position': p.spool_position,
            'current': p.current, 'load_torque': p.load_torque, 'gain_f': p.gain_f,
            'total_disturbance': p.total_disturbance, 'setpoint': self.setpoint,
            'stratum_index': index, 'stratum': stratum.name,
            'depth': self.scenario.depth_at(t), 'event': self.scenario.active_event(t),
        }

    def setpoint_changes(self) -> List[Tuple[int, float]]:
        """
        Return the scheduled setpoint steps as ``[(step k, rad/s), ...]``, first at k = 0.

        A change at time t applies from step ``round(t / h)``; :attr:`setpoint` follows this
        step-indexed schedule, so what the node publishes and what the truth reports agree.
        """
        h = self.scenario.period
        out: List[Tuple[int, float]] = []
        for t, value in self.scenario.setpoint_changes():
            k = int(round(t / h))
            if out and out[-1][0] == k:
                out[-1] = (k, value)
            else:
                out.append((k, value))
        if not out or out[0][0] != 0:
            out.insert(0, (0, self.scenario.setpoint_at(0.0)))
        return out
