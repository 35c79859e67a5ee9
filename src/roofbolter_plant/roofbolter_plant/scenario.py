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

A scenario is a YAML file (``scenarios/*.yaml``; the keys are described in
``scenarios/default.yaml``) loaded with :meth:`Scenario.from_yaml` or :meth:`Scenario.load`.
Every validation error is a :class:`ScenarioError` whose message starts with the field,
e.g. ``strata[2].thickness: must be > 0 m, got -1.0``.  Beyond each field's own range:
``period`` in [``MIN_PERIOD``, ``MAX_PERIOD``] = [1e-6, 1] s, at most ``MAX_STEPS`` = 1e9
steps, every number finite and within +-1e12 of its SI unit (``_yamlio.MAX_MAGNITUDE``, so no
sum or product of them overflows), and the file limits of :func:`_yamlio.load_yaml` (1 MiB,
UTF-8, nesting, node count).

Model
-----
* The bit feeds upward at ``feed_rate`` (m/s; a stratum may override it) through the strata in
  the listed order, from the roadway roof upward (coal first).  Stratum ``j`` is drilled from
  ``t_j`` to ``t_j + thickness_j / feed_j``; at a boundary time the new stratum applies.
  After the last stratum the depth stays at the total thickness and the last stratum's
  load goes on.
* Load torque of a stratum (N m): ``T = T_0 + c_f * strength + c_p * pressure`` (strength:
  Protodyakonov f; pressure: Pa).  Events add ``torque`` while active (a jam adds, a void
  subtracts); the sum is floored at 0.  The resulting piecewise-constant target is smoothed
  by a first-order lag with ``load_model.time_constant`` tau (s), evaluated in closed form::

      T(t) = T*_j + (T(b_j) - T*_j) exp(-(t - b_j) / tau),   dT/dt = (T*_j - T(t)) / tau

  on the segment ``[b_j, b_(j+1))`` with target ``T*_j``; so ``T`` is continuous with a
  derivative everywhere except a jump of the derivative at the breakpoints.  The plant
  applies it as a resistive torque (see ``hydraulics.py``).
* Setpoint: the stratum's ``setpoint`` (rad/s), or an explicit ``setpoint_schedule``.
* Disturbances: ``disturbances.flow`` q(t) (m^3/s) and ``disturbances.torque`` Delta_r(t)
  (N m) are profiles (``reduced.make_profile``); events may add ``flow``.  ``drift.beta`` is
  a profile of the bulk-modulus multiplier (dimensionless, default 1).
* Noise: Gaussian on the measured speed, ``noise_std`` (rad/s), from
  ``numpy.random.default_rng(seed)`` (:meth:`Scenario.noise_rng`, :meth:`Scenario.measure`).
* Plant model (``model``): ``hydraulic`` (default, Eq. 1-6) or ``reduced`` (Eq. 11 in the
  paper's units, ``scenarios/paper.yaml``): the same strata, load model, events and setpoints,
  the load setting f(t) and gamma(t) through the ``reduced:`` mapping
  (:class:`~roofbolter_plant.reduced.ReducedParams`, :meth:`Scenario.reduced_gain_at`,
  :meth:`Scenario.reduced_disturbance_at`); no hydraulics file, no flow disturbance.
  ``preset`` names the controller preset the scenario is meant for (``hydraulic`` by default,
  ``paper`` for a reduced scenario).

Stepping helper
---------------
:func:`simulate_step` advances a :class:`~roofbolter_plant.hydraulics.HydraulicPlant` over
control step ``k`` (``[k h, (k + 1) h]``) with the scenario's inputs: the load torque and the
torque disturbance are evaluated at both ends of the step and applied as a linear ramp (so
they are continuous in time), the flow disturbance and beta multiplier at ``k h`` (held).
It returns the :class:`StepInputs` it used.  :func:`make_plant` builds the plant at the
scenario's initial state and :func:`simulate` runs a whole scenario against a policy in a
plain loop (lockstep: measurement k, command k, integrate step k).
"""

import bisect
import collections
import copy
import dataclasses
import math
import os

import numpy as np
from roofbolter_plant import _yamlio
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.hydraulics import HydraulicPlant
from roofbolter_plant.hydraulics import load_params
from roofbolter_plant.hydraulics import load_pressure_for
from roofbolter_plant.reduced import Constant
from roofbolter_plant.reduced import make_profile
from roofbolter_plant.reduced import ReducedParams
from roofbolter_plant.reduced import ReducedPlant


@dataclasses.dataclass(frozen=True)
class Stratum:
    """
    One rock stratum of Table 1.

    ``name``; ``thickness`` (m, > 0); ``pressure`` (Pa, the table's MPa * 1e6, >= 0);
    ``strength`` (dimensionless Protodyakonov f, >= 0); ``setpoint`` (rad/s, > 0);
    ``feed_rate`` (m/s, > 0) or None for the scenario's feed rate.
    """

    name: str
    thickness: float
    pressure: float
    strength: float
    setpoint: float
    feed_rate: float = None


@dataclasses.dataclass(frozen=True)
class Event:
    """
    A disturbance event: ``name`` (e.g. 'jam', 'void'), ``start`` (s), ``duration`` (s, > 0).

    While ``start <= t < start + duration`` it adds ``torque`` (N m) to the load torque target
    and ``flow`` (m^3/s) to the flow disturbance.
    """

    name: str
    start: float
    duration: float
    torque: float = 0.0
    flow: float = 0.0

    @property
    def end(self):
        """End time (s), exclusive."""
        return self.start + self.duration


@dataclasses.dataclass(frozen=True)
class LoadModel:
    """
    Load torque of a stratum: ``T = T_0 + c_f * strength + c_p * pressure``.

    ``base_torque`` T_0 (N m), ``strength_coefficient`` c_f (N m per unit of Protodyakonov f),
    ``pressure_coefficient`` c_p (N m/Pa), ``time_constant`` tau (s) of the smoothing lag.
    """

    base_torque: float
    strength_coefficient: float
    pressure_coefficient: float
    time_constant: float

    def torque(self, stratum):
        """Load torque target (N m) of ``stratum``."""
        return (self.base_torque + self.strength_coefficient * stratum.strength
                + self.pressure_coefficient * stratum.pressure)


@dataclasses.dataclass(frozen=True)
class InitialState:
    """
    Initial plant state and initial load torque.

    ``angle`` (rad), ``speed`` (rad/s), ``load_pressure`` (Pa, or None for the pressure that
    balances the initial load) and ``load_torque`` (N m, or None for the first segment's
    target, i.e. no initial transient); ``acceleration`` (rad/s^2, the reduced model's x3).
    """

    angle: float = 0.0
    speed: float = 0.0
    load_pressure: float = 0.0
    load_torque: float = None
    acceleration: float = 0.0


StepInputs = collections.namedtuple('StepInputs', [
    't_start',                  # s
    't_end',                    # s
    'load_torque',              # N m at t_start
    'load_torque_end',          # N m at t_end
    'load_torque_rate',         # N m/s over the step
    'flow_disturbance',         # m^3/s, held
    'torque_disturbance',       # N m at t_start
    'torque_disturbance_end',   # N m at t_end
    'torque_disturbance_rate',  # N m/s over the step
    'beta_scale',               # dimensionless, held
])

MIN_PERIOD = 1e-6
"""Shortest control period h a scenario may set (s)."""

MAX_PERIOD = 1.0
"""Longest control period h a scenario may set (s)."""

MAX_STEPS = 10**9
"""Most control steps of a scenario, duration / h (count)."""

_TOP_REQUIRED = ('period', 'duration', 'seed', 'noise_std', 'feed_rate', 'load_model', 'strata')
_TOP_OPTIONAL = ('name', 'description', 'hydraulics', 'hydraulics_overrides', 'initial',
                 'events', 'setpoint_schedule', 'disturbances', 'drift', 'model', 'preset',
                 'reduced')
MODELS = ('hydraulic', 'reduced')
"""Plant models a scenario can drive: Eq. 1-6 or Eq. 11."""
PRESETS = ('hydraulic', 'paper')
"""Controller presets a scenario can name (roofbolter_control.presets)."""
REPLACEABLE = ('noise_std', 'duration', 'seed', 'hydraulics')
"""Fields :meth:`Scenario.replace` can change."""


def scenarios_dir():
    """Directory of the package's scenario files."""
    return _yamlio.package_path('scenarios')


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
    controller preset it is meant for).
    """

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def from_yaml(cls, path):
        """Load a scenario file; errors raise :class:`ScenarioError`."""
        path = os.fspath(path)
        data = _yamlio.load_yaml(path, ScenarioError)
        return cls.from_dict(data, source=path)

    @classmethod
    def load(cls, name_or_path):
        """Load ``name_or_path``: a file path, or the name of a packaged scenario ('default')."""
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
    def from_dict(cls, data, source='', base_dir=None):
        """
        Build from a dict as read from YAML.

        ``source`` names the file in error messages; ``base_dir`` (default: the file's
        directory) is where a relative ``hydraulics`` path is looked up first.
        """
        if base_dir is None and source:
            base_dir = os.path.dirname(os.path.abspath(source))
        scenario = cls(_Parser(source, base_dir).parse(data))
        scenario._data = copy.deepcopy(data)
        scenario._base_dir = base_dir
        return scenario

    def __init__(self, parsed):
        for key, value in parsed.items():
            setattr(self, key, value)
        self._data = None
        self._base_dir = None
        self._prepare()

    def replace(self, **changes):
        """
        Return a new scenario with some of :data:`REPLACEABLE` changed, validated like a file.

        ``noise_std`` (rad/s, >= 0), ``duration`` (s, a whole number of periods; events that
        would start at or after the new end are dropped), ``seed`` (int >= 0), ``hydraulics``
        (a hydraulic parameter file, path or name, for the true plant; hydraulic scenarios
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
            if value is not None:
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
        points = set(starts)
        for event in self.events:
            points.add(event.start)
            points.add(event.end)
        points = sorted(b for b in points if b >= 0.0)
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
    def h(self):
        """Control period (s), same as ``period``."""
        return self.period

    def time_of_step(self, k):
        """Start time ``k h`` (s) of control step ``k``."""
        return k * self.period

    def stratum_index_at(self, t):
        """0-based index of the stratum drilled at time ``t`` (s)."""
        _check_time(t)
        return max(0, min(bisect.bisect_right(self._starts, t) - 1, len(self.strata) - 1))

    def stratum_at(self, t):
        """``(index, Stratum)`` drilled at ``t`` (s); the new stratum from its start time on."""
        index = self.stratum_index_at(t)
        return index, self.strata[index]

    def stratum_times(self):
        """``[(t_start, t_end)]`` (s) of every stratum."""
        ends = self._starts[1:] + (self.drilling_time,)
        return list(zip(self._starts, ends))

    def depth_at(self, t):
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

    def setpoint_at(self, t):
        """Speed setpoint x_d (rad/s) at ``t`` (s)."""
        if self.setpoint_schedule is None:
            return self.strata[self.stratum_index_at(t)].setpoint
        _check_time(t)
        index = max(0, bisect.bisect_right(self._sp_times, t) - 1)
        return self.setpoint_schedule[index][1]

    def setpoint_changes(self):
        """Return the x_d step schedule ``[(t s, setpoint rad/s)]`` from t = 0 (changes only)."""
        if self.setpoint_schedule is not None:
            pairs = list(self.setpoint_schedule)
        else:
            pairs = [(t, s.setpoint) for t, s in zip(self._starts, self.strata)]
        changes = []
        for t, value in pairs:
            if t >= self.duration and changes:
                break
            if not changes or value != changes[-1][1]:
                changes.append((float(t), float(value)))
        return changes

    def active_events(self, t):
        """Events active at ``t`` (s), in file order."""
        return [e for e in self.events if e.start <= t < e.end]

    def active_event(self, t):
        """Name of the event active at ``t`` (s), '' if none (the earliest-listed if several)."""
        for event in self.events:
            if event.start <= t < event.end:
                return event.name
        return ''

    def stratum_torque(self, index):
        """Load torque target (N m) of stratum ``index`` without events."""
        return self._stratum_torque[index]

    def target_load_torque_at(self, t):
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

    def load_torque_at(self, t):
        """Smoothed load torque T_t (N m) at ``t`` (s): first-order lag of the target."""
        return self._load_segment(t)[0]

    def load_torque_rate_at(self, t):
        """dT_t/dt (N m/s) at ``t`` (s) (right derivative at a breakpoint)."""
        value, target = self._load_segment(t)
        return (target - value) * self._inv_tau

    def disturbances_at(self, t):
        """``(flow disturbance q (m^3/s), torque disturbance Delta_r (N m))`` at ``t`` (s)."""
        _check_time(t)
        flow = self.flow_profile(t)
        for event in self.events:
            if event.flow and event.start <= t < event.end:
                flow += event.flow
        return flow, self.torque_profile(t)

    def reduced_disturbance_at(self, t):
        """
        Total disturbance gamma(t) of the reduced plant (rad/s^3), ``model`` 'reduced' only.

        ``disturbance_offset - disturbance_per_torque * (T_t(t) + Delta_r(t))`` with the
        smoothed load torque T_t and the torque disturbance Delta_r (N m).
        """
        p = self.params
        return p.disturbance_offset - p.disturbance_per_torque * (
            self.load_torque_at(t) + self.torque_profile(t))

    def reduced_gain_at(self, t):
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

    def beta_scale_at(self, t):
        """Bulk-modulus multiplier (dimensionless) at ``t`` (s)."""
        value = self.beta_profile(t)
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError('drift.beta: must stay > 0, got %r at t = %g s' % (value, t),
                                field='drift.beta', source=self.source)
        return value

    def initial_state(self):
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

    def noise_rng(self):
        """Return a fresh ``numpy.random.default_rng(seed)`` for the measurement noise."""
        return np.random.default_rng(self.seed)

    def measure(self, speed, rng):
        """Measured speed (rad/s): ``speed + N(0, noise_std)``; draws exactly one normal."""
        return speed + self.noise_std * rng.standard_normal()

    def describe(self):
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

    def __repr__(self):
        return 'Scenario(name=%r, source=%r)' % (self.name, self.source)


def available_scenarios():
    """Names of the packaged scenarios."""
    folder = scenarios_dir()
    if not os.path.isdir(folder):
        return []
    return sorted(f[:-5] for f in os.listdir(folder) if f.endswith('.yaml'))


def _check_time(t):
    if not math.isfinite(t):
        raise ValueError('time must be finite, got %r s' % (t,))


# ---------------------------------------------------------------------------------------------
# parsing


class _Parser:

    def __init__(self, source, base_dir):
        self.source = source or ''
        self.base_dir = base_dir

    def error(self, message, field):
        return ScenarioError(message, field=field, source=self.source)

    def number(self, value, field, unit='', **bounds):
        return _yamlio.check_number(value, field, ScenarioError, unit, self.source, **bounds)

    def mapping(self, value, field, required=(), optional=()):
        return _yamlio.check_mapping(value, field, ScenarioError, self.source, required,
                                     optional)

    def parse(self, data):
        self.mapping(data, '', _TOP_REQUIRED, _TOP_OPTIONAL)
        out = {'source': self.source}
        default_name = os.path.splitext(os.path.basename(self.source))[0] or 'scenario'
        out['name'] = _yamlio.check_string(data.get('name', default_name), 'name',
                                           ScenarioError, self.source)
        out['description'] = _yamlio.check_string(data.get('description', ''), 'description',
                                                  ScenarioError, self.source, allow_empty=True)
        period = self.number(data['period'], 'period', 's', low=MIN_PERIOD, high=MAX_PERIOD)
        duration = self.number(data['duration'], 'duration', 's', low=0.0, low_open=True)
        if duration > MAX_STEPS * period:
            raise self.error('duration: must be at most %d periods (%g s), got %r s'
                             % (MAX_STEPS, MAX_STEPS * period, duration), 'duration')
        steps = int(round(duration / period))
        if steps < 1 or abs(steps * period - duration) > 1e-9 * max(1.0, duration):
            raise self.error('duration: must be a whole number of periods (%g s), got %r s'
                             % (period, duration), 'duration')
        out.update(period=period, duration=duration, total_steps=steps)
        out['seed'] = _yamlio.check_int(data['seed'], 'seed', ScenarioError, self.source,
                                        low=0, high=2**63 - 1)
        out['noise_std'] = self.number(data['noise_std'], 'noise_std', 'rad/s', low=0.0)
        out['feed_rate'] = self.number(data['feed_rate'], 'feed_rate', 'm/s', low=0.0,
                                       low_open=True)
        model = data.get('model', 'hydraulic')
        if model not in MODELS:
            raise self.error('model: must be one of %s, got %r' % (', '.join(MODELS), model),
                             'model')
        out['model'] = model
        preset = data.get('preset', 'paper' if model == 'reduced' else 'hydraulic')
        if preset not in PRESETS:
            raise self.error('preset: must be one of %s, got %r'
                             % (', '.join(PRESETS), preset), 'preset')
        out['preset'] = preset
        if model == 'reduced':
            for key in ('hydraulics', 'hydraulics_overrides'):
                if key in data:
                    raise self.error("%s: not used by model 'reduced' (Eq. 11 has no "
                                     'hydraulics file)' % key, key)
            if 'reduced' not in data:
                raise self.error("reduced: required by model 'reduced'", 'reduced')
            out['hydraulics'] = ''
            out['params'] = ReducedParams.from_dict(data['reduced'], 'reduced', ScenarioError,
                                                    self.source)
        else:
            if 'reduced' in data:
                raise self.error("reduced: only for model 'reduced' (this scenario drives the "
                                 'hydraulic plant)', 'reduced')
            out['hydraulics'], out['params'] = self.hydraulics(data)
        out['load_model'] = self.load_model(data['load_model'])
        out['strata'] = self.strata(data['strata'], out['params'])
        out['events'] = self.events(data.get('events', []), duration)
        out['initial'] = self.initial(data.get('initial', {}), model)
        out['setpoint_schedule'] = self.schedule(data.get('setpoint_schedule'), out['params'])
        out['flow_profile'], out['torque_profile'] = self.disturbances(
            data.get('disturbances', {}))
        out['beta_profile'] = self.drift(data.get('drift', {}))
        if model == 'reduced':
            if (data.get('disturbances') or {}).get('flow') is not None:
                raise self.error('disturbances.flow: the reduced model (Eq. 11) has no flow '
                                 'input', 'disturbances.flow')
            for k, event in enumerate(out['events']):
                if event.flow:
                    raise self.error('events[%d].flow: the reduced model (Eq. 11) has no flow '
                                     'input' % k, 'events[%d].flow' % k)
        return out

    def hydraulics(self, data):
        ref = data.get('hydraulics')
        if ref is None:
            path = _yamlio.package_path('config', 'hydraulics.yaml')
        else:
            _yamlio.check_string(ref, 'hydraulics', ScenarioError, self.source)
            path = self.resolve_hydraulics(ref)
        overrides = data.get('hydraulics_overrides')
        if overrides is not None and not isinstance(overrides, dict):
            raise self.error('hydraulics_overrides: must be a mapping of hydraulic parameters, '
                             'got %s' % type(overrides).__name__, 'hydraulics_overrides')
        try:
            params = load_params(path, overrides)
        except ParameterError as err:
            field = err.field
            if field.startswith('overrides.'):
                field = field[len('overrides.'):]
            if overrides and (field in overrides or err.field.startswith('overrides.')):
                reason = err.reason[len(err.field):] if err.reason.startswith(err.field) \
                    else ': ' + err.reason
                raise self.error('hydraulics_overrides.%s%s' % (field, reason),
                                 'hydraulics_overrides.' + field) from err
            raise self.error('hydraulics: %s' % err, 'hydraulics') from err
        return path, params

    def resolve_hydraulics(self, ref):
        names = [ref] if ref.endswith(('.yaml', '.yml')) else [ref, ref + '.yaml']
        tried = []
        for name in names:
            if os.path.isabs(name):
                candidates = [name]
            else:
                candidates = []
                if self.base_dir:
                    candidates.append(os.path.join(self.base_dir, name))
                candidates.append(_yamlio.package_path('config', name))
            for candidate in candidates:
                tried.append(candidate)
                if os.path.isfile(candidate):
                    return os.path.abspath(candidate)
        raise self.error('hydraulics: file not found: %r (looked in %s)'
                         % (ref, ', '.join(tried)), 'hydraulics')

    def load_model(self, value):
        self.mapping(value, 'load_model', ('base_torque', 'strength_coefficient',
                                           'pressure_coefficient', 'time_constant'))
        return LoadModel(
            base_torque=self.number(value['base_torque'], 'load_model.base_torque', 'N m',
                                    low=0.0),
            strength_coefficient=self.number(value['strength_coefficient'],
                                             'load_model.strength_coefficient', 'N m',
                                             low=0.0),
            pressure_coefficient=self.number(value['pressure_coefficient'],
                                             'load_model.pressure_coefficient', 'N m/Pa',
                                             low=0.0),
            time_constant=self.number(value['time_constant'], 'load_model.time_constant', 's',
                                      low=MIN_PERIOD))

    def strata(self, value, params):
        if not isinstance(value, list) or not value:
            raise self.error('strata: must be a non-empty list of strata, got %r' % (value,),
                             'strata')
        result = []
        for k, item in enumerate(value):
            where = 'strata[%d]' % k
            self.mapping(item, where, ('name', 'thickness', 'pressure', 'strength', 'setpoint'),
                         ('feed_rate',))
            feed = item.get('feed_rate')
            if feed is not None:
                feed = self.number(feed, where + '.feed_rate', 'm/s', low=0.0, low_open=True)
            result.append(Stratum(
                name=_yamlio.check_string(item['name'], where + '.name', ScenarioError,
                                          self.source),
                thickness=self.number(item['thickness'], where + '.thickness', 'm', low=0.0,
                                      low_open=True),
                pressure=self.number(item['pressure'], where + '.pressure', 'Pa', low=0.0),
                strength=self.number(item['strength'], where + '.strength', '', low=0.0),
                setpoint=self.number(item['setpoint'], where + '.setpoint', 'rad/s', low=0.0,
                                     low_open=True, high=params.speed_max),
                feed_rate=feed))
        return tuple(result)

    def events(self, value, duration):
        if value is None:
            return ()
        if not isinstance(value, list):
            raise self.error('events: must be a list, got %s' % type(value).__name__, 'events')
        result = []
        for k, item in enumerate(value):
            where = 'events[%d]' % k
            self.mapping(item, where, ('name', 'start', 'duration'), ('torque', 'flow'))
            result.append(Event(
                name=_yamlio.check_string(item['name'], where + '.name', ScenarioError,
                                          self.source),
                start=self.number(item['start'], where + '.start', 's', low=0.0,
                                  high=duration, high_open=True),
                duration=self.number(item['duration'], where + '.duration', 's', low=0.0,
                                     low_open=True),
                torque=self.number(item.get('torque', 0.0), where + '.torque', 'N m'),
                flow=self.number(item.get('flow', 0.0), where + '.flow', 'm^3/s')))
        return tuple(result)

    def initial(self, value, model='hydraulic'):
        if value is None:
            value = {}
        if model == 'reduced':
            self.mapping(value, 'initial', (), ('angle', 'speed', 'acceleration'))
            return InitialState(
                angle=self.number(value.get('angle', 0.0), 'initial.angle', 'rad'),
                speed=self.number(value.get('speed', 0.0), 'initial.speed', 'rad/s'),
                acceleration=self.number(value.get('acceleration', 0.0),
                                         'initial.acceleration', 'rad/s^2'))
        self.mapping(value, 'initial', (), ('angle', 'speed', 'load_pressure', 'load_torque'))
        p_l = value.get('load_pressure', 0.0)
        if p_l == 'equilibrium':
            p_l = None
        elif isinstance(p_l, str):
            raise self.error("initial.load_pressure: must be a number (Pa) or 'equilibrium', "
                             'got %r' % p_l, 'initial.load_pressure')
        else:
            p_l = self.number(p_l, 'initial.load_pressure', 'Pa')
        load = value.get('load_torque')
        if load is not None:
            load = self.number(load, 'initial.load_torque', 'N m', low=0.0)
        return InitialState(
            angle=self.number(value.get('angle', 0.0), 'initial.angle', 'rad'),
            speed=self.number(value.get('speed', 0.0), 'initial.speed', 'rad/s'),
            load_pressure=p_l, load_torque=load)

    def schedule(self, value, params):
        if value is None:
            return None
        if not isinstance(value, list) or not value:
            raise self.error('setpoint_schedule: must be a non-empty list of {time, setpoint}',
                             'setpoint_schedule')
        result = []
        for k, item in enumerate(value):
            where = 'setpoint_schedule[%d]' % k
            self.mapping(item, where, ('time', 'setpoint'))
            t = self.number(item['time'], where + '.time', 's', low=0.0)
            if k == 0 and t != 0.0:
                raise self.error('%s.time: the first entry must be at 0 s, got %r' % (where, t),
                                 where + '.time')
            if result and t <= result[-1][0]:
                raise self.error('%s.time: must be > the previous time %g s, got %r'
                                 % (where, result[-1][0], t), where + '.time')
            result.append((t, self.number(item['setpoint'], where + '.setpoint', 'rad/s',
                                          low=0.0, high=params.speed_max)))
        return tuple(result)

    def profile(self, value, field, default):
        if value is None:
            return Constant(default)
        return make_profile(value, field, ScenarioError, self.source)

    def disturbances(self, value):
        if value is None:
            value = {}
        self.mapping(value, 'disturbances', (), ('flow', 'torque'))
        return (self.profile(value.get('flow'), 'disturbances.flow', 0.0),
                self.profile(value.get('torque'), 'disturbances.torque', 0.0))

    def drift(self, value):
        if value is None:
            value = {}
        self.mapping(value, 'drift', (), ('beta',))
        profile = self.profile(value.get('beta'), 'drift.beta', 1.0)
        at_zero = profile(0.0)
        if not at_zero > 0.0:
            raise self.error('drift.beta: must be > 0, got %r at t = 0 s' % at_zero,
                             'drift.beta')
        return profile


# ---------------------------------------------------------------------------------------------
# stepping helpers


def make_plant(scenario):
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
    return HydraulicPlant(scenario.params, scenario.initial_state())


def step_inputs(scenario, k):
    """Return the :class:`StepInputs` of control step ``k`` (interval ``[k h, (k + 1) h]``)."""
    h = scenario.period
    t0 = k * h
    t1 = (k + 1) * h
    load0 = scenario.load_torque_at(t0)
    load1 = scenario.load_torque_at(t1)
    flow, d_r0 = scenario.disturbances_at(t0)
    d_r1 = scenario.torque_profile(t1)
    return StepInputs(t0, t1, load0, load1, (load1 - load0) / h, flow, d_r0, d_r1,
                      (d_r1 - d_r0) / h, scenario.beta_scale_at(t0))


def simulate_step(plant, scenario, k, current):
    """
    Advance ``plant`` over control step ``k`` with ``current`` (A) and the scenario's loads.

    Returns the :class:`StepInputs` used.  Validation of ``current`` is the plant's (NaN/inf
    raise ValueError; out-of-range values saturate).
    """
    inputs = step_inputs(scenario, k)
    if scenario.model == 'reduced':
        # the load enters through f(t) and gamma(t), evaluated inside the step; the input
        # saturates to [i_min, i_max] like the hydraulic plant's current
        p = scenario.params
        if math.isfinite(current):
            current = min(max(current, p.i_min), p.i_max)
        plant.step(current, scenario.period, start=k * scenario.period)
        return inputs
    plant.step(current, scenario.period, load_torque=inputs.load_torque,
               flow_disturbance=inputs.flow_disturbance,
               torque_disturbance=inputs.torque_disturbance,
               load_torque_rate=inputs.load_torque_rate,
               torque_disturbance_rate=inputs.torque_disturbance_rate,
               beta_scale=inputs.beta_scale)
    return inputs


def simulate(scenario, policy, steps=None, plant=None, rng=None):
    """
    Run ``scenario`` in a plain loop (lockstep, no ROS) and return a dict of numpy arrays.

    At each step k: measurement ``y_k = measure(speed(t_k))``, command
    ``i_k = policy(k, t_k, y_k, setpoint_at(t_k))`` (A), then the plant integrates
    ``[t_k, t_k + h]``.  Arrays (length ``steps``, default ``total_steps``), all at t_k except
    the ``*_end`` ones at t_(k+1): ``time`` (s), ``measured`` (rad/s), ``speed`` (rad/s),
    ``setpoint`` (rad/s), ``current`` (A, applied), ``load_torque`` (N m),
    ``speed_end`` (rad/s), ``acceleration_end`` (rad/s^2), ``load_pressure_end`` (Pa),
    ``gain_f_end`` ((rad/s^3)/A), ``total_disturbance_end`` (rad/s^3), ``stratum`` (index).
    """
    n = scenario.total_steps if steps is None else int(steps)
    plant = make_plant(scenario) if plant is None else plant
    rng = scenario.noise_rng() if rng is None else rng
    names = ('time', 'measured', 'speed', 'setpoint', 'current', 'load_torque', 'speed_end',
             'acceleration_end', 'load_pressure_end', 'gain_f_end', 'total_disturbance_end',
             'stratum')
    out = {name: np.zeros(n) for name in names}
    for k in range(n):
        t = k * scenario.period
        speed = plant.speed
        measured = scenario.measure(speed, rng)
        setpoint = scenario.setpoint_at(t)
        current = policy(k, t, measured, setpoint)
        inputs = simulate_step(plant, scenario, k, current)
        row = (t, measured, speed, setpoint, plant.current, inputs.load_torque, plant.speed,
               plant.acceleration, plant.load_pressure, plant.gain_f,
               plant.total_disturbance, scenario.stratum_index_at(t))
        for name, value in zip(names, row):
            out[name][k] = value
    return out
