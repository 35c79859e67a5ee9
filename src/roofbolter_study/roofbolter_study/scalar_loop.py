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
One closed-loop run of a study: a sampled plant, a controller designed on the nominal one.

A :class:`Run` describes the run completely (controller, scenario, plant multipliers, input
delay in steps, the plant's own input delay and valve time constant in seconds, noise, seed,
gains); :func:`prepare` builds what it needs and :func:`run_one` is the
scalar reference loop (the code every faster engine is pinned to).

Details: docs/modules.md, ``roofbolter_study.scalar_loop``.
"""

import collections
import dataclasses
import functools
import hashlib
import json
import math
import os
import time
from typing import cast
from typing import Iterable
from typing import Optional
from typing import Tuple

import numpy as np
from roofbolter_control.base import Controller
from roofbolter_control.factory import make_controller
from roofbolter_control.presets import check_preset_for_model
from roofbolter_control.presets import PresetError
from roofbolter_control.registry import CONTROLLERS
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_plant.session import SAFE_CURRENT
from roofbolter_ros import yamlio as _yamlio
from roofbolter_study.indices import compute_indices
from roofbolter_study.indices import INDICES

PLANT_FACTORS = ('inertia', 'bulk_modulus', 'rock_torque', 'supply_pressure', 'pump_flow',
                 'dead_zone', 'valve_gain')
"""Multipliers on the nominal plant (dimensionless, 1.0 = nominal); see the module doc."""

_PARAMS_OF_FACTOR = {
    'inertia': ('J_t',),
    'bulk_modulus': ('beta',),
    'supply_pressure': ('P_s',),
    'pump_flow': ('x_vmax',),
    'dead_zone': ('delta_l', 'delta_r'),
    'valve_gain': ('k_v',),
}

ROW_KEYS = (('controller', 'scenario', 'index', 'seed') + PLANT_FACTORS
            + ('delay_steps', 'noise_std', 'input_delay', 'valve_time_constant') + INDICES
            + ('clipped', 'diverged', 'wall_time'))
"""Keys of a result row, in order (see :func:`make_row`)."""

DIVERGENCE_FACTOR = 10.0
"""A run diverges when |e| exceeds this many times the plant's speed_max (dimensionless)."""


class RunError(ValueError):
    """A run description is invalid; the message starts with the field."""


@dataclasses.dataclass(frozen=True)
class Run:
    """
    Full description of one closed-loop run (hashable, picklable, JSON-able).

    Parameters
    ----------
    controller : str
        A name of ``roofbolter_control.registry.CONTROLLERS``.
    scenario : str
        A packaged scenario name ('default', 'step', ...) or a scenario YAML path.
    index : int
        Run index within the study (>= 0).
    seed : int
        Measurement-noise seed of this run (>= 0), from the study's SeedSequence.
    factors : tuple of (str, float)
        ``(name, multiplier)`` of :data:`PLANT_FACTORS` (dimensionless, > 0); missing ones
        are 1.0.  Stored sorted by name, duplicates rejected.
    delay_steps : int
        Extra input delay of the valve command (control steps of h, >= 0).
    noise_std : float or None
        Measurement noise std (rad/s, >= 0); None keeps the scenario's.
    gains : tuple of (str, value)
        Controller parameter overrides (a tuned preset), stored sorted by name.
    preset : str
        Controller preset, 'hydraulic' or 'paper'.  A reduced-model scenario (``paper``)
        needs 'paper' (:func:`prepare` raises RunError otherwise); 'paper' on a hydraulic
        scenario is allowed (an explicit choice, like the batch's ``--force``).
    input_delay : float or None
        The plant's input delay (s, >= 0; the scenario key ``input_delay``); None keeps the
        scenario's.
    valve_time_constant : float or None
        The plant's valve time constant (s, >= 0; ``HydraulicParams.valve_time_constant``);
        None keeps the scenario's plant file's.
    """

    controller: str
    scenario: str
    index: int
    seed: int
    factors: tuple = ()
    delay_steps: int = 0
    noise_std: Optional[float] = None
    gains: tuple = ()
    preset: str = 'hydraulic'
    input_delay: Optional[float] = None
    valve_time_constant: Optional[float] = None

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise RunError('controller: unknown %r; valid: %s'
                           % (self.controller, ', '.join(CONTROLLERS)))
        if not isinstance(self.scenario, str) or not self.scenario:
            raise RunError('scenario: must be a non-empty string, got %r' % (self.scenario,))
        for name in ('index', 'seed', 'delay_steps'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or value < 0:
                raise RunError('%s: must be an integer >= 0, got %r' % (name, value))
            object.__setattr__(self, name, int(value))
        factors = {}
        for item in self.factors:
            try:
                name, value = item
            except (TypeError, ValueError):
                raise RunError('factors: items must be (name, multiplier), got %r' % (item,))
            if name not in PLANT_FACTORS:
                raise RunError('factors.%s: unknown plant factor; valid: %s'
                               % (name, ', '.join(PLANT_FACTORS)))
            if name in factors:
                raise RunError('factors.%s: given twice' % name)
            factors[name] = _positive(value, 'factors.' + name)
        object.__setattr__(self, 'factors', tuple(sorted(factors.items())))
        if self.noise_std is not None:
            value = _number(self.noise_std, 'noise_std')
            if value < 0.0:
                raise RunError('noise_std: must be >= 0 rad/s, got %r' % value)
            object.__setattr__(self, 'noise_std', value)
        for name in ('input_delay', 'valve_time_constant'):
            if getattr(self, name) is not None:
                value = _number(getattr(self, name), name)
                if value < 0.0:
                    raise RunError('%s: must be >= 0 s, got %r' % (name, value))
                object.__setattr__(self, name, value)
        gains = {}
        for item in self.gains:
            try:
                name, value = item
            except (TypeError, ValueError):
                raise RunError('gains: items must be (name, value), got %r' % (item,))
            if not isinstance(name, str) or name in gains:
                raise RunError('gains.%s: not a name or given twice' % (name,))
            if not isinstance(value, (bool, str)):
                value = _number(value, 'gains.' + name)
            gains[name] = value
        object.__setattr__(self, 'gains', tuple(sorted(gains.items())))
        if self.preset not in ('hydraulic', 'paper'):
            raise RunError("preset: must be 'hydraulic' or 'paper', got %r" % (self.preset,))

    def factor(self, name: str) -> float:
        """Multiplier of plant factor ``name`` (dimensionless; 1.0 when not given)."""
        if name not in PLANT_FACTORS:
            raise KeyError(name)
        return dict(self.factors).get(name, 1.0)

    def describe(self) -> dict:
        """Return the run as a JSON-able dict (factors and gains as [name, value] lists)."""
        d = dataclasses.asdict(self)
        d['factors'] = [list(f) for f in self.factors]
        d['gains'] = [list(g) for g in self.gains]
        return d

    def key(self) -> str:
        """
        Cache key: sha256 (hex) of the full description and of what decides its result.

        That is the run's fields, the scenario and hydraulics files' contents and
        :func:`code_version` (the plant, controller, scoring and scalar and compiled loop sources).
        """
        nominal = _nominal(self.scenario)
        text = json.dumps({'run': self.describe(), 'code': code_version(),
                           'scenario_file': _file_hash(nominal.source),
                           # the reduced model (paper) has no hydraulics file
                           'hydraulics_file': (_file_hash(nominal.hydraulics)
                                               if nominal.hydraulics else '')},
                          sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode('utf-8')).hexdigest()


def _number(value, field):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise RunError('%s: must be a number, got %r' % (field, value))
    value = float(value)
    if not math.isfinite(value):
        raise RunError('%s: must be finite, got %r' % (field, value))
    return value


def _positive(value, field):
    value = _number(value, field)
    if not value > 0.0:
        raise RunError('%s: must be > 0, got %r' % (field, value))
    return value


# ---------------------------------------------------------------------------------------------
# what the result depends on

def _file_hash(path):
    with open(path, 'rb') as f:
        return hashlib.sha256(f.read()).hexdigest()


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """
    Hash (hex, 16 digits) of the sources a run's result depends on.

    Every ``.py`` file of roofbolter_plant and roofbolter_control, the presets file,
    roofbolter_study/indices.py (the indices) and this package's ``scalar_loop.py``,
    ``compiled_loop.py`` and ``compiled_inputs.py``: a change to any of them invalidates
    cached runs.
    """
    import roofbolter_study.indices
    import roofbolter_control
    import roofbolter_plant
    from roofbolter_control.presets import presets_path

    files = []
    for package in (roofbolter_plant, roofbolter_control):
        folder = os.path.dirname(os.path.abspath(cast(str, package.__file__)))
        for name in sorted(os.listdir(folder)):
            if name.endswith('.py'):
                files.append((package.__name__ + '/' + name, os.path.join(folder, name)))
    files.append(('roofbolter_control/presets.yaml', presets_path()))
    files.append(('roofbolter_study/indices.py',
                  os.path.abspath(roofbolter_study.indices.__file__)))
    here = os.path.dirname(os.path.abspath(__file__))
    for name in ('scalar_loop.py', 'compiled_loop.py', 'compiled_inputs.py'):
        path = os.path.join(here, name)
        if os.path.exists(path):
            files.append(('roofbolter_study/' + name, path))
    digest = hashlib.sha256()
    for label, path in files:
        digest.update(label.encode('utf-8') + b'\0' + _file_hash(path).encode('ascii') + b'\0')
    return digest.hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# the true (sampled) scenario

@functools.lru_cache(maxsize=32)
def _nominal(name):
    try:
        return Scenario.load(name)
    except ScenarioError as err:
        raise RunError('scenario: %s' % err) from None


@functools.lru_cache(maxsize=32)
def _raw(source):
    return _yamlio.load_yaml(source, ScenarioError)


def nominal_scenario(name: str) -> Scenario:
    """Return scenario ``name`` as written (cached): the scenario of the design plant."""
    return _nominal(name)


def true_scenario(name: str, factors: Iterable[Tuple[str, float]] = (),
                  noise_std: Optional[float] = None, input_delay: Optional[float] = None,
                  valve_time_constant: Optional[float] = None) -> Scenario:
    """
    Scenario ``name`` with the plant factors applied and optionally another noise std.

    Parameters
    ----------
    name : str
        Packaged scenario name or YAML path.
    factors : iterable of (str, float)
        ``(plant factor, multiplier)``; see the module doc for what each multiplies.
    noise_std : float or None
        Measurement noise std (rad/s); None keeps the scenario's.
    input_delay, valve_time_constant : float or None
        The plant's input delay and valve time constant (s); None keeps the scenario's.

    Returns
    -------
    Scenario
        Built through ``Scenario.from_dict``, so every value is validated again.

    Raises
    ------
    RunError
        The modified scenario is invalid (e.g. P_s scaled below p_nominal), naming the field.
    """
    nominal = _nominal(name)
    table = dict(factors)
    if not table and noise_std is None and input_delay is None \
            and valve_time_constant is None:
        return nominal
    hydraulic = sorted(f for f in table if f in _PARAMS_OF_FACTOR and table[f] != 1.0)
    if hydraulic and getattr(nominal, 'model', 'hydraulic') == 'reduced':
        raise RunError('factors (%s): scenario %r is the reduced model (Eq. 11), which has '
                       'no hydraulic parameters to sample (rock_torque applies)'
                       % (', '.join(hydraulic), name))
    data = json.loads(json.dumps(_raw(nominal.source)))   # deep copy of plain YAML data
    params = nominal.params
    overrides = dict(data.get('hydraulics_overrides') or {})
    for factor, fields in _PARAMS_OF_FACTOR.items():
        if factor in table:
            for field in fields:
                overrides[field] = getattr(params, field) * table[factor]
    if valve_time_constant is not None:
        overrides['valve_time_constant'] = float(valve_time_constant)
    if overrides:
        data['hydraulics_overrides'] = overrides
    if input_delay is not None:
        data['input_delay'] = float(input_delay)
    rock = table.get('rock_torque', 1.0)
    if rock != 1.0:
        model = data['load_model']
        for key in ('base_torque', 'strength_coefficient', 'pressure_coefficient'):
            model[key] = model[key] * rock
        for event in data.get('events') or []:
            if 'torque' in event:
                event['torque'] = event['torque'] * rock
        initial = data.get('initial') or {}
        if initial.get('load_torque') is not None:
            initial['load_torque'] = initial['load_torque'] * rock
    if noise_std is not None:
        data['noise_std'] = float(noise_std)
    try:
        return Scenario.from_dict(data, source=nominal.source)
    except ScenarioError as err:
        applied = ', '.join('%s=%r' % kv for kv in sorted(table.items()) + [
            ('input_delay', input_delay), ('valve_time_constant', valve_time_constant)]
            if kv[1] is not None)
        raise RunError('factors (%s): the sampled plant is invalid: %s'
                       % (applied or 'none', err.reason)) from None


# ---------------------------------------------------------------------------------------------
# prepare and run

@dataclasses.dataclass
class Prepared:
    """
    What a run needs, shared by :func:`run_one` and the fast engine.

    ``run``; ``scenario`` the true (sampled) Scenario the plant simulates; ``design`` the
    nominal HydraulicParams the controller was designed on; ``controller`` the controller
    (fresh state); ``delay`` the FIFO of valve commands (A), ``delay_steps`` entries of
    ``SAFE_CURRENT``; ``limit`` the divergence bound on |e| (rad/s).
    """

    run: Run
    scenario: Scenario
    design: object
    controller: Controller
    delay: collections.deque
    limit: float


def prepare(run: Run) -> Prepared:
    """Build the true scenario, the controller designed on the nominal plant and the delay."""
    if not isinstance(run, Run):
        raise TypeError('prepare: expected a Run, got %s' % type(run).__name__)
    nominal = _nominal(run.scenario)
    try:     # a Run's preset is an explicit choice (like --force): only an impossible one fails
        check_preset_for_model(run.preset, getattr(nominal, 'model', 'hydraulic'), force=True)
    except PresetError as err:
        raise RunError('preset: %s (scenario %r)' % (err, run.scenario)) from None
    scenario = true_scenario(run.scenario, run.factors, run.noise_std, run.input_delay,
                             run.valve_time_constant)
    try:
        controller = make_controller(run.controller, params=dict(run.gains) or None,
                                     preset=run.preset, plant=nominal.params)
    except ValueError as err:
        raise RunError('gains: %s' % err) from None
    delay = collections.deque([SAFE_CURRENT] * run.delay_steps)
    return Prepared(run=run, scenario=scenario, design=nominal.params, controller=controller,
                    delay=delay, limit=DIVERGENCE_FACTOR * scenario.params.speed_max)


def make_row(run: Run, scenario: Scenario, indices: Optional[dict], clipped: float,
             diverged: bool, wall_time: float) -> dict:
    """
    One result row, keys :data:`ROW_KEYS` in order.

    ``noise_std`` is the std the run used (rad/s), ``input_delay`` and
    ``valve_time_constant`` the plant's (s); ``clipped`` the fraction of steps with u
    clipped (dimensionless); ``diverged`` makes every index ``inf``; ``wall_time`` in s.

    Parameters
    ----------
    run : Run
        The run.
    scenario : Scenario
        Its true scenario.
    indices : dict or None
        The eight indices (None when diverged).
    clipped : float
        The fraction of steps with u clipped.
    diverged : bool
        The run diverged.
    wall_time : float
        The run's time (s).
    """
    row = {'controller': run.controller, 'scenario': run.scenario, 'index': run.index,
           'seed': run.seed}
    for name in PLANT_FACTORS:
        row[name] = run.factor(name)
    row['delay_steps'] = run.delay_steps
    row['noise_std'] = float(scenario.noise_std)
    row['input_delay'] = float(scenario.input_delay)
    row['valve_time_constant'] = float(getattr(scenario.params, 'valve_time_constant', 0.0))
    for name in INDICES:
        row[name] = math.inf if diverged else float(cast(dict, indices)[name])
    row['clipped'] = float(clipped)
    row['diverged'] = bool(diverged)
    row['wall_time'] = float(wall_time)
    return row


def run_one(run: Run) -> dict:
    """
    Run ``run`` with the scalar reference loop; return its row (:func:`make_row`).

    The loop is :meth:`PlantSession.run` (seed ``run.seed``, the project's one in-process
    loop) with the ``make_controller`` core stepped with dt = h, the valve command delayed
    by ``run.delay_steps`` steps; steps 0..N are scored (step N answered, not integrated, as
    in a lockstep bag) with :func:`roofbolter_study.indices.compute_indices`.

    Parameters
    ----------
    run : Run
        The run to do.

    Returns
    -------
    dict
        Its row, keys :data:`ROW_KEYS`.
    """
    start = time.perf_counter()
    prep = prepare(run)
    scenario = prep.scenario
    ctrl = prep.controller
    delay = prep.delay
    limit = prep.limit
    session = PlantSession(scenario, seed=run.seed)
    h = scenario.period
    n = scenario.total_steps
    e = np.empty(n + 1)
    u = np.empty(n + 1)
    count = {'clipped': 0, 'steps': 0}

    def answer(s):
        try:
            current = ctrl.update(s.setpoint, s.measured, h)
        except ArithmeticError:     # a core that raises (the core itself resets and counts)
            return None
        if ctrl.divergences:        # the core could not complete the step: it reset itself
            return None
        return current

    def observe(s, current):
        k = s.k
        error = ctrl.x_d1 - s.plant.speed
        if not abs(error) <= limit:        # also catches NaN
            return True
        e[k] = error
        u[k] = ctrl.u
        count['clipped'] += bool(ctrl.saturated)
        count['steps'] = k + 1
        return False

    def delayed(s):
        current = answer(s)
        if current is not None and delay:
            delay.append(current)
            current = delay.popleft()
        return current

    try:
        diverged = not session.run(delayed, observe)
    except (ArithmeticError, ValueError):   # overflow or a non-finite plant state
        diverged = True
    indices = None
    if not diverged:
        indices = compute_indices(np.arange(n + 1) * h, e, u)
    steps = count['steps']
    fraction = count['clipped'] / steps if steps else 0.0
    return make_row(run, scenario, indices, fraction, diverged, time.perf_counter() - start)
