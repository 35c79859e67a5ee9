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
Drilling scenario: rock strata (Table 1 of the paper), load torque, events, setpoints (no ROS).

A scenario is a YAML file (``scenarios/*.yaml``, keys described in
``scenarios/default.yaml``) loaded with :meth:`Scenario.load`; its parts are
:mod:`roofbolter_plant.scenario_parts`, its parser :mod:`roofbolter_plant.scenario_parser`.

Details: docs/modules.md, ``roofbolter_plant.scenario``.
"""

import bisect
import copy
import math
import os
from typing import Any
from typing import Callable
from typing import cast
from typing import List
from typing import Optional
from typing import Tuple
from typing import Union

import numpy as np
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.hydraulics import HydraulicPlant
from roofbolter_plant.hydraulics import load_pressure_for
from roofbolter_plant.params import MAX_VALVE_TIME_CONSTANT
from roofbolter_plant.reduced import ReducedPlant
from roofbolter_plant.scenario_parser import parse
from roofbolter_plant.scenario_parts import Event
from roofbolter_plant.scenario_parts import InitialState
from roofbolter_plant.scenario_parts import LoadModel
from roofbolter_plant.scenario_parts import MAX_PERIOD
from roofbolter_plant.scenario_parts import MAX_STEPS
from roofbolter_plant.scenario_parts import MIN_PERIOD
from roofbolter_plant.scenario_parts import MODELS
from roofbolter_plant.scenario_parts import PRESETS
from roofbolter_plant.scenario_parts import REPLACEABLE
from roofbolter_plant.scenario_parts import scenarios_dir
from roofbolter_plant.scenario_parts import StepInputs
from roofbolter_plant.scenario_parts import Stratum
from roofbolter_ros import yamlio as _yamlio

__all__ = ('Event', 'InitialState', 'LoadModel', 'MAX_PERIOD', 'MAX_STEPS', 'MIN_PERIOD',
           'MODELS', 'PRESETS', 'REPLACEABLE', 'Scenario', 'ScenarioError', 'StepInputs',
           'Stratum', 'available_scenarios', 'make_plant', 'scenarios_dir', 'simulate_step',
           'step_inputs')


class Scenario:
    """
    A validated drilling scenario: build it with from_yaml, from_dict or load.

    Attributes (read-only by convention): ``name``, ``description``, ``source`` (file or ''),
    ``period`` = ``h`` (s), ``duration`` (s), ``total_steps`` (count, duration / h),
    ``seed`` (int), ``noise_std`` (rad/s), ``feed_rate`` (m/s), ``strata`` (tuple of
    :class:`Stratum`), ``events`` (tuple of :class:`Event`), ``load_model``
    (:class:`LoadModel`), ``initial`` (:class:`InitialState`), ``setpoint_schedule`` (tuple
    of (s, rad/s) or None), ``hydraulics`` (path of the hydraulic parameter file),
    ``params`` (its :class:`~roofbolter_plant.hydraulics.HydraulicParams`, overrides applied;
    :class:`~roofbolter_plant.reduced.ReducedParams` for ``model`` 'reduced', and
    ``hydraulics`` is then ''), ``model`` ('hydraulic' or 'reduced'), ``preset`` (the
    controller preset it is meant for), ``input_delay`` (s, the valve's input delay: it
    applies at t the command given at t - input_delay; 0 = none).

    Parameters
    ----------
    parsed : dict
        The validated fields (:func:`roofbolter_plant.scenario_parser.parse`); use the
        class methods rather than the constructor.
    """

    name: str
    description: str
    source: str
    period: float
    duration: float
    total_steps: int
    seed: int
    noise_std: float
    feed_rate: float
    model: str
    preset: str
    input_delay: float
    hydraulics: str
    params: Any
    load_model: LoadModel
    strata: Tuple[Stratum, ...]
    events: Tuple[Event, ...]
    initial: InitialState
    setpoint_schedule: Optional[tuple]
    _data: Optional[dict]
    _base_dir: Optional[str]
    flow_profile: Callable[[float], float]
    torque_profile: Callable[[float], float]
    beta_profile: Callable[[float], float]
    # -- construction ------------------------------------------------------------------------

    @classmethod
    def from_yaml(cls, path: 'str | os.PathLike') -> 'Scenario':
        """
        Load a scenario file.

        Parameters
        ----------
        path : str or os.PathLike
            The YAML file.

        Returns
        -------
        Scenario
            The validated scenario.

        Raises
        ------
        ScenarioError
            A bad file or field (one line naming it).
        """
        path = os.fspath(path)
        data = _yamlio.load_yaml(path, ScenarioError)
        return cls.from_dict(data, source=path)

    @classmethod
    def load(cls, name_or_path: 'str | os.PathLike') -> 'Scenario':
        """
        Load a file path, or the name of a packaged scenario ('default').

        Parameters
        ----------
        name_or_path : str or os.PathLike
            File path or packaged scenario name.

        Returns
        -------
        Scenario
            The validated scenario.

        Raises
        ------
        ScenarioError
            No such file or scenario, or a bad field.
        """
        text = os.fspath(name_or_path)
        if os.path.exists(text):
            return cls.from_yaml(text)
        candidate = os.path.join(scenarios_dir(), text if text.endswith('.yaml')
                                 else text + '.yaml')
        if os.sep not in text and os.path.exists(candidate):
            return cls.from_yaml(candidate)
        raise ScenarioError('scenario: no such file or packaged scenario %r (packaged: %s)'
                            % (text, ', '.join(available_scenarios())), field='scenario')

    @classmethod
    def from_dict(cls, data: dict, source: str = '',
                  base_dir: Optional[str] = None) -> 'Scenario':
        """
        Build from a dict as read from YAML.

        Parameters
        ----------
        data : dict
            The scenario mapping (keys: ``scenarios/default.yaml``).
        source : str, optional
            Names the file in error messages.
        base_dir : str, optional
            Where a relative ``hydraulics`` path is looked up first (default: the file's
            directory).

        Returns
        -------
        Scenario
            The validated scenario.

        Raises
        ------
        ScenarioError
            The first bad field.
        """
        if base_dir is None and source:
            base_dir = os.path.dirname(os.path.abspath(source))
        scenario = cls(parse(data, source, base_dir))
        scenario._data = copy.deepcopy(data)
        scenario._base_dir = base_dir
        return scenario

    def __init__(self, parsed: dict) -> None:
        for key, value in parsed.items():
            setattr(self, key, value)
        self._data = None
        self._base_dir = None
        self._prepare()

    def replace(self, **changes: Any) -> 'Scenario':
        """
        Return a new scenario with some of :data:`REPLACEABLE` changed, validated like a file.

        ``noise_std`` (rad/s, >= 0), ``duration`` (s, a whole number of periods; events that
        would start at or after the new end are dropped), ``seed`` (int >= 0), ``hydraulics``
        (a hydraulic parameter file, path or name, for the true plant; hydraulic scenarios
        only), ``input_delay`` (s, >= 0), ``valve_time_constant`` (s, >= 0: the plant's
        ``valve_time_constant``, written into ``hydraulics_overrides``; hydraulic scenarios
        only); a value of None keeps the field.  Errors raise :class:`ScenarioError` naming
        the field.
        """
        unknown = sorted(set(changes) - set(REPLACEABLE))
        if unknown:
            raise ScenarioError('%s: cannot be replaced (replaceable: %s)'
                                % (', '.join(unknown), ', '.join(REPLACEABLE)),
                                field=unknown[0], source=self.source)
        if self._data is None:
            raise ScenarioError('replace: this scenario was not built from a mapping',
                                field='replace', source=self.source)
        data = copy.deepcopy(self._data)
        for key, value in changes.items():
            if value is None:
                continue
            if key == 'valve_time_constant':
                value = _yamlio.check_number(value, key, ScenarioError, 's', self.source,
                                             low=0.0, high=MAX_VALVE_TIME_CONSTANT)
                if data.get('model', 'hydraulic') == 'reduced' and value == 0.0:
                    continue                    # off: nothing to change on Eq. 11
                if data.get('model', 'hydraulic') == 'reduced':
                    raise ScenarioError('valve_time_constant: only for the hydraulic plant '
                                        "(model 'reduced' has no valve), got %r s" % (value,),
                                        field=key, source=self.source)
                overrides = data.get('hydraulics_overrides')
                data['hydraulics_overrides'] = dict(overrides or {}, valve_time_constant=value)
            else:
                data[key] = os.fspath(value) if key == 'hydraulics' else value
        duration = data['duration']
        if changes.get('duration') is not None and isinstance(data.get('events'), list) \
                and _yamlio.is_number(duration):
            data['events'] = [e for e in data['events']
                              if not (isinstance(e, dict) and _yamlio.is_number(e.get('start'))
                                      and e['start'] >= duration)]
        return Scenario.from_dict(data, source=self.source, base_dir=self._base_dir)

    def _prepare(self):
        # stratum start times and top depths
        starts, tops = [], []
        t = depth = 0.0
        for stratum in self.strata:
            starts.append(t)
            tops.append(depth)
            feed = stratum.feed_rate if stratum.feed_rate is not None else self.feed_rate
            t += stratum.thickness / feed
            depth += stratum.thickness
        self._starts = tuple(starts)
        self._tops = tuple(tops)
        self.drilling_time = t
        self.total_thickness = depth
        self._stratum_torque = tuple(self.load_model.torque(s) for s in self.strata)
        # breakpoints of the load torque target and its lagged values there
        point_set = set(starts)
        for event in self.events:
            point_set.add(event.start)
            point_set.add(event.end)
        points = sorted(b for b in point_set if b >= 0.0)
        targets = [self.target_load_torque_at(b) for b in points]
        tau = self.load_model.time_constant
        first = self.initial.load_torque
        values = [targets[0] if first is None else first]
        for j in range(1, len(points)):
            decay = math.exp(-(points[j] - points[j - 1]) / tau)
            values.append(targets[j - 1] + (values[j - 1] - targets[j - 1]) * decay)
        self._load_points = tuple(points)
        self._load_targets = tuple(targets)
        self._load_values = tuple(values)
        self._inv_tau = 1.0 / tau
        if self.setpoint_schedule is not None:
            self._sp_times = tuple(t for t, _ in self.setpoint_schedule)

    # -- lookups -----------------------------------------------------------------------------

    @property
    def h(self) -> float:
        """Control period (s), same as ``period``."""
        return self.period

    def time_of_step(self, k: int) -> float:
        """Start time ``k h`` (s) of control step ``k``."""
        return k * self.period

    def stratum_index_at(self, t: float) -> int:
        """0-based index of the stratum drilled at time ``t`` (s)."""
        _check_time(t)
        return max(0, min(bisect.bisect_right(self._starts, t) - 1, len(self.strata) - 1))

    def stratum_at(self, t: float) -> Tuple[int, Stratum]:
        """``(index, Stratum)`` drilled at ``t`` (s); the new stratum from its start time on."""
        index = self.stratum_index_at(t)
        return index, self.strata[index]

    def stratum_times(self) -> List[Tuple[float, float]]:
        """``[(t_start, t_end)]`` (s) of every stratum."""
        ends = self._starts[1:] + (self.drilling_time,)
        return list(zip(self._starts, ends))

    def depth_at(self, t: float) -> float:
        """Drilled depth into the roof (m) at ``t`` (s): 0 at t <= 0, the total at the end."""
        _check_time(t)
        if t <= 0.0:
            return 0.0
        if t >= self.drilling_time:
            return self.total_thickness
        index = self.stratum_index_at(t)
        stratum = self.strata[index]
        feed = stratum.feed_rate if stratum.feed_rate is not None else self.feed_rate
        return min(self._tops[index] + feed * (t - self._starts[index]),
                   self._tops[index] + stratum.thickness)

    def setpoint_at(self, t: float) -> float:
        """Speed setpoint x_d (rad/s) at ``t`` (s)."""
        if self.setpoint_schedule is None:
            return self.strata[self.stratum_index_at(t)].setpoint
        _check_time(t)
        index = max(0, bisect.bisect_right(self._sp_times, t) - 1)
        return self.setpoint_schedule[index][1]

    def setpoint_changes(self) -> List[Tuple[float, float]]:
        """Return the x_d step schedule ``[(t s, setpoint rad/s)]`` from t = 0 (changes only)."""
        if self.setpoint_schedule is not None:
            pairs = list(self.setpoint_schedule)
        else:
            pairs = [(t, s.setpoint) for t, s in zip(self._starts, self.strata)]
        changes: List[Tuple[float, float]] = []
        for t, value in pairs:
            if t >= self.duration and changes:
                break
            if not changes or value != changes[-1][1]:
                changes.append((float(t), float(value)))
        return changes

    def active_events(self, t: float) -> List[Event]:
        """Events active at ``t`` (s), in file order."""
        return [e for e in self.events if e.start <= t < e.end]

    def active_event(self, t: float) -> str:
        """Name of the event active at ``t`` (s), '' if none (the earliest-listed if several)."""
        for event in self.events:
            if event.start <= t < event.end:
                return event.name
        return ''

    def stratum_torque(self, index: int) -> float:
        """Load torque target (N m) of stratum ``index`` without events."""
        return self._stratum_torque[index]

    def target_load_torque_at(self, t: float) -> float:
        """Unsmoothed load torque target (N m): stratum torque + active events, floored at 0."""
        torque = self._stratum_torque[self.stratum_index_at(t)]
        for event in self.events:
            if event.start <= t < event.end:
                torque += event.torque
        return max(0.0, torque)

    def _load_segment(self, t):
        _check_time(t)
        j = max(0, bisect.bisect_right(self._load_points, t) - 1)
        if t <= self._load_points[j]:
            return self._load_values[j], self._load_targets[j]
        value = self._load_targets[j] + (self._load_values[j] - self._load_targets[j]) * \
            math.exp(-(t - self._load_points[j]) * self._inv_tau)
        return value, self._load_targets[j]

    def load_torque_at(self, t: float) -> float:
        """Smoothed load torque T_t (N m) at ``t`` (s): first-order lag of the target."""
        return self._load_segment(t)[0]

    def load_torque_rate_at(self, t: float) -> float:
        """dT_t/dt (N m/s) at ``t`` (s) (right derivative at a breakpoint)."""
        value, target = self._load_segment(t)
        return (target - value) * self._inv_tau

    def disturbances_at(self, t: float) -> Tuple[float, float]:
        """``(flow disturbance q (m^3/s), torque disturbance Delta_r (N m))`` at ``t`` (s)."""
        _check_time(t)
        flow = self.flow_profile(t)
        for event in self.events:
            if event.flow and event.start <= t < event.end:
                flow += event.flow
        return flow, self.torque_profile(t)

    def reduced_disturbance_at(self, t: float) -> float:
        """
        Total disturbance gamma(t) of the reduced plant (rad/s^3), ``model`` 'reduced' only.

        ``disturbance_offset - disturbance_per_torque * (T_t(t) + Delta_r(t))`` with the
        smoothed load torque T_t and the torque disturbance Delta_r (N m).
        """
        p = self.params
        return p.disturbance_offset - p.disturbance_per_torque * (
            self.load_torque_at(t) + self.torque_profile(t))

    def reduced_gain_at(self, t: float) -> float:
        """
        Gain f(t) of the reduced plant ((rad/s^3)/A), ``model`` 'reduced' only.

        ``gain * beta(t) * sqrt(max(0, 1 - (T_t + Delta_r) / stall_torque))`` (without the
        square root when ``stall_torque`` is None): f goes with beta sqrt(P_s - P_L) in the
        paper's Eq. 11, and the load pressure P_L with the load torque.
        """
        p = self.params
        value = p.gain * self.beta_scale_at(t)
        if p.stall_torque is not None:
            load = self.load_torque_at(t) + self.torque_profile(t)
            value *= math.sqrt(max(0.0, 1.0 - load / p.stall_torque))
        return value

    def beta_scale_at(self, t: float) -> float:
        """Bulk-modulus multiplier (dimensionless) at ``t`` (s)."""
        value = self.beta_profile(t)
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError('drift.beta: must stay > 0, got %r at t = %g s' % (value, t),
                                field='drift.beta', source=self.source)
        return value

    def initial_state(self) -> Tuple[float, float, float]:
        """
        Return the initial state for the plant.

        ``(theta rad, omega rad/s, p_L Pa)`` for the hydraulic plant, ``(x1 rad, x2 rad/s,
        x3 rad/s^2)`` for the reduced one.
        """
        init = self.initial
        if self.model == 'reduced':
            return (init.angle, init.speed, init.acceleration)
        p_l = init.load_pressure
        if p_l is None:
            p_l = load_pressure_for(init.speed, self.load_torque_at(0.0), self.params,
                                    self.disturbances_at(0.0)[1], init.angle)
            p_l = min(max(p_l, -self.params.P_s), self.params.P_s)
        return (init.angle, init.speed, p_l)

    def noise_rng(self) -> np.random.Generator:
        """Return a fresh ``numpy.random.default_rng(seed)`` for the measurement noise."""
        return np.random.default_rng(self.seed)

    def measure(self, speed: float, rng: np.random.Generator) -> float:
        """
        Measured speed (rad/s): ``speed + N(0, noise_std)``; draws exactly one normal.

        Parameters
        ----------
        speed : float
            The true speed (rad/s).
        rng : numpy.random.Generator
            The session's generator.
        """
        return speed + self.noise_std * rng.standard_normal()

    def describe(self) -> str:
        """Return a few lines of text: strata with times, torques and setpoints; events."""
        lines = ['scenario %r: h = %g s, %d steps, %g s, feed %g m/s, noise %g rad/s, seed %d'
                 % (self.name, self.period, self.total_steps, self.duration, self.feed_rate,
                    self.noise_std, self.seed)]
        reduced = self.model == 'reduced'
        if reduced:
            lines.append('  reduced plant (Eq. 11), controller preset %r' % self.preset)
        for j, ((t0, t1), s) in enumerate(zip(self.stratum_times(), self.strata)):
            line = ('  [%d] %-17s %6.2f m  %7.3f-%7.3f s  T %6.1f N m  x_d %5.4g rad/s'
                    % (j, s.name, s.thickness, t0, t1, self.stratum_torque(j), s.setpoint))
            if reduced:
                p = self.params
                torque = self.stratum_torque(j)
                gain = p.gain if p.stall_torque is None else \
                    p.gain * math.sqrt(max(0.0, 1.0 - torque / p.stall_torque))
                line += '  f %.4g  gamma %.4g (steady, beta 1)' % (
                    gain, p.disturbance_offset - p.disturbance_per_torque * torque)
            lines.append(line)
        for e in self.events:
            lines.append('  event %-6s %7.3f-%7.3f s  torque %+7.1f N m  flow %+.2e m^3/s'
                         % (e.name, e.start, e.end, e.torque, e.flow))
        return '\n'.join(lines)

    def __repr__(self) -> str:
        return 'Scenario(name=%r, source=%r)' % (self.name, self.source)


def available_scenarios() -> List[str]:
    """Names of the packaged scenarios."""
    folder = scenarios_dir()
    if not os.path.isdir(folder):
        return []
    return sorted(f[:-5] for f in os.listdir(folder) if f.endswith('.yaml'))


def _check_time(t):
    if not math.isfinite(t):
        raise ValueError('time must be finite, got %r s' % (t,))


# ---------------------------------------------------------------------------------------------
# stepping helpers


def make_plant(scenario: Scenario) -> Union[HydraulicPlant, ReducedPlant]:
    """
    Return the scenario's plant at its initial state.

    A :class:`HydraulicPlant` with the scenario's parameters, or for ``model`` 'reduced' a
    :class:`~roofbolter_plant.reduced.ReducedPlant` whose f(t) and gamma(t) are
    :meth:`Scenario.reduced_gain_at` and :meth:`Scenario.reduced_disturbance_at`.
    """
    if scenario.model == 'reduced':
        return ReducedPlant(f=scenario.reduced_gain_at, gamma=scenario.reduced_disturbance_at,
                            x0=scenario.initial_state(), substeps=scenario.params.substeps,
                            load_torque=scenario.load_torque_at)
    return HydraulicPlant(scenario.params, scenario.initial_state(),
                          input_delay=scenario.input_delay, period=scenario.period)


def step_inputs(scenario: Scenario, k: int) -> StepInputs:
    """
    Return the :class:`StepInputs` of control step ``k`` (interval ``[k h, (k + 1) h]``).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    k : int
        The control step.
    """
    h = scenario.period
    t0 = k * h
    t1 = (k + 1) * h
    load0 = scenario.load_torque_at(t0)
    load1 = scenario.load_torque_at(t1)
    flow, d_r0 = scenario.disturbances_at(t0)
    d_r1 = scenario.torque_profile(t1)
    return StepInputs(t0, t1, load0, load1, (load1 - load0) / h, flow, d_r0, d_r1,
                      (d_r1 - d_r0) / h, scenario.beta_scale_at(t0))


def simulate_step(plant: Union[HydraulicPlant, ReducedPlant], scenario: Scenario, k: int,
                  current: float) -> StepInputs:
    """
    Advance ``plant`` over control step ``k`` with ``current`` (A) and the scenario's loads.

    Returns the :class:`StepInputs` used.  Validation of ``current`` is the plant's (NaN/inf
    raise ValueError; out-of-range values saturate).

    Parameters
    ----------
    plant : HydraulicPlant or ReducedPlant
        The plant, advanced in place.
    scenario : Scenario
        The scenario.
    k : int
        The control step.
    current : float
        The command (A).
    """
    inputs = step_inputs(scenario, k)
    if scenario.model == 'reduced':
        # the load enters through f(t) and gamma(t), evaluated inside the step; the input
        # saturates to [i_min, i_max] like the hydraulic plant's current
        p = scenario.params
        if math.isfinite(current):
            current = min(max(current, p.i_min), p.i_max)
        cast(ReducedPlant, plant).step(current, scenario.period, start=k * scenario.period)
        return inputs
    cast(HydraulicPlant, plant).step(
        current, scenario.period, load_torque=inputs.load_torque,
        flow_disturbance=inputs.flow_disturbance,
        torque_disturbance=inputs.torque_disturbance,
        load_torque_rate=inputs.load_torque_rate,
        torque_disturbance_rate=inputs.torque_disturbance_rate,
        beta_scale=inputs.beta_scale)
    return inputs
