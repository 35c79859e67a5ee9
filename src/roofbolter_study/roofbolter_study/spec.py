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
Study specs (YAML) and the sampling of runs from them.

A spec names the controllers, scenarios, number of runs and the distributions of the
plant factors, input delay and noise; :func:`make_runs` draws run i from its own seeded
stream, so a sample of the first N runs is the start of the full study.

Details: docs/modules.md, ``roofbolter_study.spec``.
"""

import dataclasses
import math
import os
from typing import Any
from typing import Dict
from typing import Optional
from typing import Union

import numpy as np
from roofbolter_control.registry import CONTROLLERS
from roofbolter_ros import yamlio as _yamlio
from roofbolter_study.scalar_loop import PLANT_FACTORS
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import RunError

QUANTITIES = PLANT_FACTORS + ('delay_steps', 'noise_std', 'input_delay', 'valve_time_constant')
"""Sampled quantities, in the order that numbers their random streams."""

DISTRIBUTIONS = ('uniform', 'log-uniform', 'normal', 'choice')

_TOP_REQUIRED = ('seed', 'runs', 'controllers', 'scenarios')
_TOP_OPTIONAL = ('name', 'description', 'preset', 'plant', 'delay_steps', 'noise_std',
                 'gains', 'input_delay', 'valve_time_constant')
_MAX_RUNS = 1000000
_TRIES = 1000


class SpecError(ValueError):
    """
    A study spec is invalid; the message starts with the field.

    Parameters
    ----------
    message : str
        What is wrong, the field first.
    field : str, optional
        The field at fault ('' if the spec as a whole is).
    source : str, optional
        The file the spec came from ('' if none).
    """

    def __init__(self, message: str, field: str = '', source: str = '') -> None:
        super().__init__(message)
        self.field = field
        self.source = source


@dataclasses.dataclass(frozen=True)
class Distribution:
    """
    A distribution of one sampled quantity.

    ``kind`` one of :data:`DISTRIBUTIONS` or 'fixed'; ``params`` a tuple of (name, value);
    ``integer`` draws integers (delay_steps); ``low_open`` makes the default lower bound
    exclusive (plant multipliers must be > 0).
    """

    kind: str
    params: tuple
    integer: bool = False

    def get(self, name: str, default: Any = None) -> Any:
        """
        Parameter ``name`` of the distribution.

        Parameters
        ----------
        name : str
            The parameter, e.g. ``'low'``.
        default : object, optional
            What a distribution without it returns.
        """
        return dict(self.params).get(name, default)

    def sample(self, rng: np.random.Generator) -> Union[float, int]:
        """Draw one value with ``rng`` (a float, or an int when ``integer``)."""
        p = dict(self.params)
        if self.kind == 'fixed':
            value = p['value']
        elif self.kind == 'choice':
            values = p['values']
            index = int(rng.choice(len(values), p=p.get('weights')))
            value = values[index]
        elif self.kind == 'uniform' and self.integer:
            value = int(rng.integers(p['low'], p['high'], endpoint=True))
        elif self.kind == 'uniform':
            value = float(rng.uniform(p['low'], p['high']))
        elif self.kind == 'log-uniform':
            value = float(math.exp(rng.uniform(math.log(p['low']), math.log(p['high']))))
        else:
            value = self._normal(rng, p)
        return int(value) if self.integer else float(value)

    @staticmethod
    def _normal(rng, p):
        low = p.get('low', -math.inf)
        high = p.get('high', math.inf)
        for _ in range(_TRIES):
            value = float(rng.normal(p['mean'], p['std']))
            if low < value < high or (value == low and not p.get('low_open')) \
                    or value == high:
                return value
        raise SpecError('normal distribution: no draw inside [%r, %r] in %d tries'
                        % (low, high, _TRIES))

    def describe(self) -> Any:
        """Plain dict for JSON/YAML: {'dist': kind, ...params}."""
        if self.kind == 'fixed':
            return self.get('value')
        out: Dict[str, Any] = {'dist': self.kind}
        for name, value in self.params:
            if name != 'low_open':
                out[name] = list(value) if isinstance(value, tuple) else value
        return out


@dataclasses.dataclass(frozen=True)
class Spec:
    """
    A validated study spec.

    ``name``, ``description``, ``source`` (file or ''), ``seed`` (int), ``runs`` (runs per
    controller and scenario), ``controllers`` and ``scenarios`` (tuples of str; scenario
    paths absolute), ``preset``, ``distributions`` (quantity -> :class:`Distribution`, for
    every name of :data:`QUANTITIES` given; the others are nominal), ``gains`` (controller ->
    tuple of (name, value)).
    """

    name: str
    description: str
    source: str
    seed: int
    runs: int
    controllers: tuple
    scenarios: tuple
    preset: str
    distributions: tuple
    gains: tuple

    def distribution(self, quantity: str) -> Optional[Distribution]:
        """Return the :class:`Distribution` of ``quantity`` or None (nominal / scenario's)."""
        return dict(self.distributions).get(quantity)

    @property
    def total_runs(self) -> int:
        """Number of runs of the study (controllers x scenarios x runs)."""
        return len(self.controllers) * len(self.scenarios) * self.runs

    def describe(self) -> dict:
        """Return the spec as plain data (YAML/JSON-able), as it was understood."""
        return {
            'name': self.name, 'description': self.description, 'seed': self.seed,
            'runs': self.runs, 'controllers': list(self.controllers),
            'scenarios': list(self.scenarios), 'preset': self.preset,
            'distributions': {k: d.describe() for k, d in self.distributions},
            'gains': {c: dict(g) for c, g in self.gains},
        }


# ---------------------------------------------------------------------------------------------
# loading

def load_spec(path: Union[str, 'os.PathLike[str]']) -> Spec:
    """Load and validate a spec file; every problem raises :class:`SpecError`."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SpecError('spec: no such file %r' % path)
    try:
        data = _yamlio.load_yaml(path, SpecError)
    except SpecError as err:
        raise SpecError('spec: %s: %s' % (path, err)) from None
    except UnicodeDecodeError as err:
        raise SpecError('spec: %s: not UTF-8 text: %s' % (path, err)) from None
    return parse_spec(data, source=path)


def parse_spec(data: Any, source: str = '', base_dir: Optional[str] = None) -> Spec:
    """
    Validate spec ``data`` (a dict as read from YAML); ``base_dir`` resolves scenario paths.

    Parameters
    ----------
    data : object
        The spec as read from YAML (a mapping).
    source : str, optional
        The file it came from (in the messages).
    base_dir : str, optional
        The directory relative scenario paths are resolved in.
    """
    if base_dir is None:
        base_dir = os.path.dirname(os.path.abspath(source)) if source else os.getcwd()
    if not isinstance(data, dict):
        raise SpecError('spec: must be a mapping, got %s' % type(data).__name__)
    unknown = sorted(set(data) - set(_TOP_REQUIRED) - set(_TOP_OPTIONAL), key=str)
    if unknown:
        raise SpecError('%s: unknown key; valid: %s'
                        % (unknown[0], ', '.join(_TOP_REQUIRED + _TOP_OPTIONAL)))
    for key in _TOP_REQUIRED:
        if key not in data:
            raise SpecError('%s: missing (required: %s)' % (key, ', '.join(_TOP_REQUIRED)))
    name = data.get('name')
    if name is None:
        name = os.path.splitext(os.path.basename(source))[0] or 'study'
    name = _string(name, 'name')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise SpecError('description: must be a string, got %s' % type(description).__name__)
    seed = _integer(data['seed'], 'seed', low=0)
    runs = _integer(data['runs'], 'runs', low=1, high=_MAX_RUNS)
    controllers = _controllers(data['controllers'])
    scenarios = _scenarios(data['scenarios'], base_dir)
    preset = data.get('preset', 'hydraulic')
    if preset not in ('hydraulic', 'paper'):
        raise SpecError("preset: must be 'hydraulic' or 'paper', got %r" % (preset,))
    dists = {}
    plant = data.get('plant')
    if plant is not None:
        if not isinstance(plant, dict):
            raise SpecError('plant: must be a mapping of plant factors, got %s'
                            % type(plant).__name__)
        for key in plant:
            if key not in PLANT_FACTORS:
                raise SpecError('plant.%s: unknown plant factor; valid: %s'
                                % (key, ', '.join(PLANT_FACTORS)))
        for key in PLANT_FACTORS:
            if key in plant:
                dists[key] = parse_distribution(plant[key], 'plant.' + key, low=0.0,
                                                low_open=True)
    if data.get('delay_steps') is not None:
        dists['delay_steps'] = parse_distribution(data['delay_steps'], 'delay_steps', low=0,
                                                  integer=True)
    if data.get('noise_std') is not None:
        dists['noise_std'] = parse_distribution(data['noise_std'], 'noise_std', low=0.0)
    for key in ('input_delay', 'valve_time_constant'):         # s
        if data.get(key) is not None:
            dists[key] = parse_distribution(data[key], key, low=0.0)
    gains = _gains(data.get('gains'), controllers)
    spec = Spec(name=name, description=description, source=os.fspath(source), seed=seed,
                runs=runs, controllers=controllers, scenarios=scenarios, preset=preset,
                distributions=tuple((k, dists[k]) for k in QUANTITIES if k in dists),
                gains=gains)
    if spec.total_runs > _MAX_RUNS:
        raise SpecError('runs: %d runs in all (controllers x scenarios x runs), at most %d'
                        % (spec.total_runs, _MAX_RUNS))
    return spec


def parse_distribution(value: Any, field: str, low: Optional[float] = None,
                       low_open: bool = False, integer: bool = False) -> Distribution:
    """
    Validate one distribution: a number (fixed) or a mapping ``{dist: ..., ...}``.

    ``low`` is the smallest admissible value (exclusive with ``low_open``); every value the
    distribution can produce must respect it.  ``integer`` for integer quantities.

    Parameters
    ----------
    value : object
        A number or a mapping with ``dist``.
    field : str
        Its field (in the messages).
    low : float, optional
        The smallest admissible value.
    low_open : bool, optional
        ``low`` itself is not admissible.
    integer : bool, optional
        An integer quantity.
    """
    if not isinstance(value, dict):
        number = _bound_check(_value(value, field, integer), field, low, low_open)
        return Distribution('fixed', (('value', number),), integer)
    kind = value.get('dist')
    if kind not in DISTRIBUTIONS:
        raise SpecError('%s.dist: must be one of %s, got %r'
                        % (field, ', '.join(DISTRIBUTIONS), kind))
    allowed = {'uniform': ('low', 'high'), 'log-uniform': ('low', 'high'),
               'normal': ('mean', 'std', 'low', 'high'), 'choice': ('values', 'weights')}[kind]
    required = {'uniform': ('low', 'high'), 'log-uniform': ('low', 'high'),
                'normal': ('mean', 'std'), 'choice': ('values',)}[kind]
    for key in value:
        if key != 'dist' and key not in allowed:
            raise SpecError('%s.%s: unknown key for %s; valid: dist, %s'
                            % (field, key, kind, ', '.join(allowed)))
    for key in required:
        if key not in value:
            raise SpecError('%s.%s: missing (%s needs %s)'
                            % (field, key, kind, ', '.join(required)))
    if integer and kind not in ('uniform', 'choice'):
        raise SpecError('%s.dist: an integer quantity takes a number, uniform or choice, '
                        'got %r' % (field, kind))
    if kind == 'choice':
        return _choice(value, field, low, low_open, integer)
    if kind == 'normal':
        mean = _value(value['mean'], field + '.mean')
        std = _value(value['std'], field + '.std')
        if not std > 0.0:
            raise SpecError('%s.std: must be > 0, got %r' % (field, std))
        lo = _value(value['low'], field + '.low') if 'low' in value else None
        hi = _value(value['high'], field + '.high') if 'high' in value else None
        if lo is not None:
            _bound_check(lo, field + '.low', low, low_open)
        elif low is not None:
            lo = float(low)
        params = [('mean', mean), ('std', std)]
        if lo is not None:
            params.append(('low', lo))
            params.append(('low_open', bool(low_open and 'low' not in value)))
        if hi is not None:
            if lo is not None and not hi > lo:
                raise SpecError('%s.high: must be > low = %r, got %r' % (field, lo, hi))
            params.append(('high', hi))
        return Distribution('normal', tuple(params))
    lo = _bound_check(_value(value['low'], field + '.low', integer), field + '.low', low,
                      low_open)
    hi = _value(value['high'], field + '.high', integer)
    if kind == 'log-uniform' and not lo > 0.0:
        raise SpecError('%s.low: must be > 0 for log-uniform, got %r' % (field, lo))
    if not (hi > lo or (integer and hi == lo)):
        raise SpecError('%s.high: must be > low = %r, got %r' % (field, lo, hi))
    return Distribution(kind, (('low', lo), ('high', hi)), integer)


def _choice(value, field, low, low_open, integer):
    values = value['values']
    if not isinstance(values, list) or not values:
        raise SpecError('%s.values: must be a non-empty list, got %r' % (field, values))
    checked = tuple(_bound_check(_value(v, '%s.values[%d]' % (field, k), integer),
                                 '%s.values[%d]' % (field, k), low, low_open)
                    for k, v in enumerate(values))
    params = [('values', checked)]
    weights = value.get('weights')
    if weights is not None:
        if not isinstance(weights, list) or len(weights) != len(values):
            raise SpecError('%s.weights: must be a list as long as values (%d), got %r'
                            % (field, len(values), weights))
        w = tuple(_value(x, '%s.weights[%d]' % (field, k)) for k, x in enumerate(weights))
        if any(x < 0.0 for x in w) or abs(sum(w) - 1.0) > 1e-9:
            raise SpecError('%s.weights: must be >= 0 and sum to 1, got %r' % (field, weights))
        params.append(('weights', w))
    return Distribution('choice', tuple(params), integer)


def _value(value, field, integer=False):
    if integer:
        return _integer(value, field)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError('%s: must be a number, got %r' % (field, value))
    value = float(value)
    if not math.isfinite(value) or abs(value) > 1e12:
        raise SpecError('%s: must be finite and below 1e12 in magnitude, got %r'
                        % (field, value))
    return value


def _bound_check(value, field, low, low_open):
    if low is None:
        return value
    if low_open and not value > low:
        raise SpecError('%s: must be > %r, got %r' % (field, low, value))
    if not low_open and not value >= low:
        raise SpecError('%s: must be >= %r, got %r' % (field, low, value))
    return value


def _integer(value, field, low=None, high=None):
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpecError('%s: must be an integer, got %r' % (field, value))
    if low is not None and value < low:
        raise SpecError('%s: must be >= %d, got %d' % (field, low, value))
    if high is not None and value > high:
        raise SpecError('%s: must be <= %d, got %d' % (field, high, value))
    return value


def _string(value, field):
    if not isinstance(value, str) or not value.strip():
        raise SpecError('%s: must be a non-empty string, got %r' % (field, value))
    return value


def _controllers(value):
    if value == 'all':
        return tuple(CONTROLLERS)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise SpecError("controllers: must be 'all' or a non-empty list of names, got %r"
                        % (value,))
    out = []
    for k, name in enumerate(value):
        if name not in CONTROLLERS:
            raise SpecError('controllers[%d]: unknown controller %r; valid: %s'
                            % (k, name, ', '.join(CONTROLLERS)))
        if name in out:
            raise SpecError('controllers[%d]: %r listed twice' % (k, name))
        out.append(name)
    return tuple(out)


def _scenarios(value, base_dir):
    from roofbolter_study.scalar_loop import nominal_scenario

    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise SpecError('scenarios: must be a non-empty list of names or paths, got %r'
                        % (value,))
    out = []
    for k, name in enumerate(value):
        field = 'scenarios[%d]' % k
        name = _string(name, field)
        if name.endswith(('.yaml', '.yml')) or os.sep in name:
            candidate = name if os.path.isabs(name) else os.path.join(base_dir, name)
            if not os.path.isfile(candidate):
                raise SpecError('%s: no such scenario file %r' % (field, candidate))
            name = os.path.abspath(candidate)
        try:
            nominal_scenario(name)
        except RunError as err:
            raise SpecError('%s: %s' % (field, err)) from None
        if name in out:
            raise SpecError('%s: %r listed twice' % (field, name))
        out.append(name)
    return tuple(out)


def _gains(value, controllers):
    if value is None:
        return ()
    if not isinstance(value, dict):
        raise SpecError('gains: must be a mapping controller -> {parameter: value}, got %s'
                        % type(value).__name__)
    from roofbolter_control.registry import controller_class

    out = []
    for name in sorted(value):
        if name not in controllers:
            raise SpecError('gains.%s: not a controller of this study (%s)'
                            % (name, ', '.join(controllers)))
        params = value[name]
        if not isinstance(params, dict):
            raise SpecError('gains.%s: must be a mapping parameter -> value, got %r'
                            % (name, params))
        valid = controller_class(name).param_names()
        items = []
        for key in sorted(params):
            if key not in valid:
                raise SpecError('gains.%s.%s: unknown parameter; valid: %s'
                                % (name, key, ', '.join(valid)))
            v = params[key]
            if not isinstance(v, (bool, str)):
                v = _value(v, 'gains.%s.%s' % (name, key))
            items.append((key, v))
        out.append((name, tuple(items)))
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# sampling

def noise_seed(study_seed: int, index: int) -> int:
    """
    Noise seed (int in [0, 2^63)) of run ``index``: SeedSequence(seed, (index, 0)).

    Parameters
    ----------
    study_seed : int
        The study's seed.
    index : int
        The run's index.
    """
    state = np.random.SeedSequence(study_seed, spawn_key=(index, 0)).generate_state(
        1, np.uint64)
    return int(state[0] >> np.uint64(1))


def sample(spec: Spec, index: int) -> dict:
    """
    Return the sampled quantities of run ``index`` as {quantity: value}.

    Each quantity ``j`` draws from ``default_rng(SeedSequence(seed, (index, 1, j)))``.

    Parameters
    ----------
    spec : Spec
        The study spec (its seed and quantities).
    index : int
        The run's index.
    """
    out = {}
    for j, quantity in enumerate(QUANTITIES):
        dist = spec.distribution(quantity)
        if dist is None:
            continue
        rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(index, 1, j)))
        try:
            out[quantity] = dist.sample(rng)
        except SpecError as err:
            field = ('plant.' + quantity) if quantity in PLANT_FACTORS else quantity
            raise SpecError('%s: %s (run %d)' % (field, err, index)) from None
    return out


def make_runs(spec: Spec) -> list:
    """
    All runs of ``spec`` in output order: controller, then scenario, then index.

    Raises :class:`SpecError` when a sampled plant is invalid (e.g. supply pressure scaled
    below the nominal load pressure), naming the quantity and the run.
    """
    from roofbolter_study.scalar_loop import true_scenario

    samples = [sample(spec, i) for i in range(spec.runs)]
    seeds = [noise_seed(spec.seed, i) for i in range(spec.runs)]
    gains = dict(spec.gains)
    checked = set()
    runs = []
    for controller in spec.controllers:
        for scenario in spec.scenarios:
            for i in range(spec.runs):
                s = samples[i]
                factors = tuple((k, s[k]) for k in PLANT_FACTORS if k in s)
                run = Run(controller=controller, scenario=scenario, index=i, seed=seeds[i],
                          factors=factors, delay_steps=s.get('delay_steps', 0),
                          noise_std=s.get('noise_std'), gains=gains.get(controller, ()),
                          preset=spec.preset, input_delay=s.get('input_delay'),
                          valve_time_constant=s.get('valve_time_constant'))
                probe = (scenario, factors, run.noise_std, run.input_delay,
                         run.valve_time_constant)
                if probe not in checked:
                    try:
                        true_scenario(*probe)
                    except RunError as err:
                        raise SpecError('plant: run %d on %s: %s' % (i, scenario, err)) \
                            from None
                    checked.add(probe)
                runs.append(run)
    return runs
