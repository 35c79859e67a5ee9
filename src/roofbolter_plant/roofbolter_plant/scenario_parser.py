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
The scenario YAML parser: a mapping as read from a file -> the validated fields of a Scenario.

:func:`parse` checks every key (its unit, range and type, see ``scenarios/default.yaml``)
and raises :class:`~roofbolter_plant.errors.ScenarioError` naming the first bad field, e.g.
``strata[2].thickness: must be > 0 m, got -1.0``.  :meth:`roofbolter_plant.scenario.
Scenario.from_dict` calls it; the model (what the fields mean in time) is ``scenario.py``.
"""

import os
from typing import List
from typing import Optional
from typing import Tuple

from roofbolter_plant.errors import ParameterError
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.hydraulics import load_params
from roofbolter_plant.hydraulics import MAX_DELAY_PERIODS
from roofbolter_plant.hydraulics import MAX_INPUT_DELAY
from roofbolter_plant.params import package_file
from roofbolter_plant.reduced import Constant
from roofbolter_plant.reduced import make_profile
from roofbolter_plant.reduced import ReducedParams
from roofbolter_plant.scenario_parts import _TOP_OPTIONAL
from roofbolter_plant.scenario_parts import _TOP_REQUIRED
from roofbolter_plant.scenario_parts import Event
from roofbolter_plant.scenario_parts import InitialState
from roofbolter_plant.scenario_parts import LoadModel
from roofbolter_plant.scenario_parts import MAX_PERIOD
from roofbolter_plant.scenario_parts import MAX_STEPS
from roofbolter_plant.scenario_parts import MIN_PERIOD
from roofbolter_plant.scenario_parts import MODELS
from roofbolter_plant.scenario_parts import PRESETS
from roofbolter_plant.scenario_parts import Stratum
from roofbolter_ros import yamlio as _yamlio


def parse(data: dict, source: str = '', base_dir: Optional[str] = None) -> dict:
    """
    Validate a scenario mapping; return its fields (the attributes of a Scenario).

    Parameters
    ----------
    data : dict
        The mapping as read from YAML.
    source : str, optional
        The file, named in error messages.
    base_dir : str, optional
        Where a relative ``hydraulics`` path is looked up first.

    Returns
    -------
    dict
        Field name -> validated value.

    Raises
    ------
    ScenarioError
        The first bad field, in one line.
    """
    return _Parser(source, base_dir).parse(data)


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
        input_delay = self.number(data.get('input_delay', 0.0), 'input_delay', 's', low=0.0,
                                  high=MAX_INPUT_DELAY)
        if input_delay > MAX_DELAY_PERIODS * period:
            raise self.error('input_delay: at most %d periods (%g s), got %r s'
                             % (MAX_DELAY_PERIODS, MAX_DELAY_PERIODS * period, input_delay),
                             'input_delay')
        if model == 'reduced' and input_delay > 0.0:
            raise self.error("input_delay: only for the hydraulic plant (model 'reduced' has "
                             'no valve), got %r s' % input_delay, 'input_delay')
        out['input_delay'] = input_delay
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
            path = package_file('config', 'hydraulics.yaml')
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
                candidates.append(package_file('config', name))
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
        result: List[Tuple[float, float]] = []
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
