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

"""The fast engine is run_one: the same rows and, step for step, the same valve commands.

The contract (issue 9) is every row value within 1e-9 relative of ``run_one``'s; the compiled
loop does the same floating-point operations in the same order, so these tests ask for more:
equality, of the rows (all but wall_time) and of the per-step applied current and true speed
recorded from ``run_one``'s own PlantSession.
"""

import os

import numpy as np
import pytest
from roofbolter_control.registry import CONTROLLERS
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.scenario import available_scenarios
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_ros import yamlio as _yamlio
from roofbolter_study import compiled_inputs
from roofbolter_study import compiled_loop
from roofbolter_study import scalar_loop
from roofbolter_study.scalar_loop import PLANT_FACTORS
from roofbolter_study.scalar_loop import ROW_KEYS
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import run_one
from roofbolter_study.scalar_loop import true_scenario
import yaml

MAX_SECONDS = 20.0
"""Packaged scenarios longer than this (s) are cut to CUT_SECONDS for the comparison."""
CUT_SECONDS = 4.0

SCENARIOS = available_scenarios()
NAMES = list(CONTROLLERS)


@pytest.fixture(scope='module')
def scenario_source(tmp_path_factory):
    """Map a packaged scenario name to what a Run names: itself, or a cut copy (YAML path)."""
    folder = tmp_path_factory.mktemp('scenarios')
    out = {}
    for name in SCENARIOS:
        scenario = Scenario.load(name)
        if scenario.duration <= MAX_SECONDS:
            out[name] = name
            continue
        data = _yamlio.load_yaml(scenario.source, ScenarioError)
        data['duration'] = CUT_SECONDS
        data['events'] = [e for e in data.get('events') or [] if e['start'] < CUT_SECONDS]
        path = os.path.join(str(folder), name + '.yaml')
        with open(path, 'w', encoding='utf-8') as f:
            yaml.safe_dump(data, f)
        out[name] = path
    return out


class _Recorder(PlantSession):
    """PlantSession that logs (true speed at t_k, validated current) of every applied step."""

    made = []

    def __init__(self, *args, **kwargs):
        self.log = []
        self.load_pressure = []
        super().__init__(*args, **kwargs)
        _Recorder.made.append(self)

    def apply(self, current):
        value, _ = self.validate(current)
        self.log.append((self.plant.speed, value))
        status = super().apply(current)
        self.load_pressure.append(self.plant.load_pressure)
        return status


def reference(run, monkeypatch):
    """Return run_one's row and its per-step (speed, current) arrays."""
    _Recorder.made = []
    monkeypatch.setattr(scalar_loop, 'PlantSession', _Recorder)
    row = run_one(run)
    monkeypatch.setattr(scalar_loop, 'PlantSession', PlantSession)
    (session,) = _Recorder.made
    log = np.array(session.log, dtype=float).reshape(-1, 2)
    return row, log[:, 0], log[:, 1]


def same_row(fast, ref):
    assert list(fast) == list(ROW_KEYS)
    for key in ROW_KEYS:
        if key != 'wall_time':
            assert fast[key] == ref[key], key
            assert type(fast[key]) is type(ref[key]), key


def check(run, monkeypatch):
    """Assert the engine reproduces run_one on ``run``; return the reference row."""
    ref, speed, current = reference(run, monkeypatch)
    before = sum(compiled_loop.FALLBACKS.values())
    (fast,) = compiled_loop.run_many([run])
    assert sum(compiled_loop.FALLBACKS.values()) == before, 'the compiled loop was not used'
    same_row(fast, ref)
    tr = compiled_loop.trace(run)
    # a whole run scores steps 0..N and integrates 0..N-1 (PlantSession.run); a diverged one
    # stops at the step it diverged in
    assert tr['steps'] == len(current) + (0 if ref['diverged'] else 1)
    np.testing.assert_array_equal(tr['current'], current)
    np.testing.assert_array_equal(tr['speed'][:len(current)], speed)
    assert tr['diverged'] == ref['diverged']
    return ref


@pytest.mark.parametrize('scenario', SCENARIOS)
@pytest.mark.parametrize('name', NAMES)
def test_every_controller_on_every_packaged_scenario_equals_run_one(name, scenario,
                                                                    scenario_source,
                                                                    monkeypatch):
    # each scenario with the preset it is meant for ('paper' on the reduced model Eq. 11)
    preset = Scenario.load(scenario).preset
    ref = check(Run(name, scenario_source[scenario], 0, 7, preset=preset), monkeypatch)
    assert not ref['diverged']


@pytest.mark.parametrize('name', NAMES)
def test_sampled_plant_delay_and_noise_equal_run_one(name, monkeypatch):
    factors = tuple(zip(PLANT_FACTORS, (0.8, 1.2, 1.3, 0.9, 1.1, 1.25, 0.85)))
    ref = check(Run(name, 'step', 3, 11, factors=factors, delay_steps=2, noise_std=0.2),
                monkeypatch)
    assert ref['noise_std'] == 0.2
    assert ref['rock_torque'] == 1.3


@pytest.mark.parametrize('name', NAMES)
def test_the_plants_input_delay_and_valve_lag_equal_run_one(name, monkeypatch):
    # issue 15: D = 3.1 ms = 1 h + 1.1 ms (the switch inside the RK4 interval), a 4 ms spool
    # lag, and the study's own whole-step delay line in front of them
    ref = check(Run(name, 'step', 1, 5, delay_steps=1, noise_std=0.05, input_delay=0.0031,
                    valve_time_constant=0.004), monkeypatch)
    assert (ref['input_delay'], ref['valve_time_constant']) == (0.0031, 0.004)
    assert not ref['diverged']


@pytest.mark.parametrize('zeta', [0.4, 1.0, 2.5])
def test_a_second_order_valve_with_an_input_delay_equals_run_one(zeta, tmp_path, monkeypatch):
    # the valve of a plant file: 2 pi 60 Hz, under-, critically and over-damped
    data = _yamlio.load_yaml(Scenario.load('step').source, ScenarioError)
    data['hydraulics_overrides'] = {'valve_natural_frequency': 377.0, 'valve_damping': zeta}
    path = tmp_path / 'valve2.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    ref = check(Run('smc_ineso', str(path), 0, 1, input_delay=0.0009), monkeypatch)
    assert not ref['diverged']
    assert ref['MEAE'] != run_one(Run('smc_ineso', 'step', 0, 1, input_delay=0.0009))['MEAE']


@pytest.mark.parametrize('delay, tau', [(0.004, 0.0), (0.0007, 0.0), (0.0, 0.01)])
def test_each_of_input_delay_and_valve_lag_alone_equals_run_one(delay, tau, monkeypatch):
    ref = check(Run('smc_ineso', 'step', 0, 3, input_delay=delay, valve_time_constant=tau),
                monkeypatch)
    off = run_one(Run('smc_ineso', 'step', 0, 3))
    assert ref['MEAE'] != off['MEAE']         # the plant changed


@pytest.mark.parametrize('name', NAMES)
def test_the_reduced_model_with_load_delay_and_noise_equals_run_one(name, monkeypatch):
    # scenario paper (Eq. 11, preset paper): a heavier rock load moves f(t) and gamma(t)
    ref = check(Run(name, 'paper', 2, 13, factors=(('rock_torque', 1.3),), delay_steps=1,
                    noise_std=0.002, preset='paper'), monkeypatch)
    assert ref['rock_torque'] == 1.3 and ref['noise_std'] == 0.002


def test_the_reduced_model_with_rk4_substeps_equals_run_one(tmp_path, monkeypatch):
    data = _yamlio.load_yaml(Scenario.load('paper').source, ScenarioError)
    data['reduced']['substeps'] = 3
    data['duration'] = 4.0
    data['events'] = [e for e in data.get('events') or [] if e['start'] < 4.0]
    path = tmp_path / 'paper3.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    check(Run('smc_ineso', str(path), 0, 3, preset='paper'), monkeypatch)


def test_the_hydraulic_preset_on_the_reduced_model_is_a_run_error():
    with pytest.raises(scalar_loop.RunError, match="^preset: .*'paper'"):
        compiled_loop.run_many([Run('smc_ineso', 'paper', 0, 1)])


# Gains and presets that take the other branches: explicit-Euler observers with sub-steps,
# literal forms, dead-zone smoothing, no anti-windup, the INESO bound, the paper preset.
VARIANTS = [
    ('smc_ineso', (('observer_method', 'euler'), ('observer_substeps', 2)), 'hydraulic'),
    ('smc_ineso_leso', (('observer_method', 'euler'),), 'paper'),
    ('smc_ineso_neso', (('observer_method', 'euler'), ('observer_substeps', 3)), 'paper'),
    ('adrc', (('observer_method', 'euler'), ('observer_substeps', 3)), 'paper'),
    ('pd_ileso', (('observer_method', 'euler'), ('observer_substeps', 2)), 'hydraulic'),
    ('smc_ineso', (('adaptation_form', 'literal'),), 'hydraulic'),
    ('smc_ineso', (('adaptation_form', 'lyapunov'), ('anti_windup', False)), 'hydraulic'),
    ('asmc', (('adaptation_form', 'lyapunov'),), 'hydraulic'),
    ('smc_ineso', (('literal_reaching', True),), 'hydraulic'),
    ('smc_ineso', (('k3', 4.0),), 'hydraulic'),
    ('smc_ineso', (('lambda_max', 50.0),), 'hydraulic'),
    ('smc_ineso_prl', (('deadzone_smoothing', 0.05),), 'hydraulic'),
    ('pd_ileso', (('kd', 112.0),), 'hydraulic'),
    ('smc_ineso', (), 'paper'),
    ('asmc', (), 'paper'),
    ('adrc', (), 'paper'),
    ('smc_ineso', (('k4_form', 'paper'),), 'hydraulic'),       # the observer fed f_hat u
    ('smc_ineso_lss', (('k4_form', 'paper'), ('k4', 0.5)), 'hydraulic'),
    ('smc_ineso', (('ineso_error_scale', 0.3), ('ineso_bandwidth_max', 900.0)), 'hydraulic'),
]


@pytest.mark.parametrize('name,gains,preset', VARIANTS)
def test_gain_variants_equal_run_one(name, gains, preset, monkeypatch):
    check(Run(name, 'step', 1, 5, gains=gains, preset=preset), monkeypatch)


def test_the_relief_valve_bounds_are_the_plants(tmp_path, monkeypatch):
    # Spin a heavy drill up to 70 rad/s on half the supply pressure, then stop it: p_L is
    # held at +P_s while accelerating and at -P_s while braking (both relief branches).
    data = _yamlio.load_yaml(Scenario.load('step').source, ScenarioError)
    data['setpoint_schedule'] = [{'time': 0.0, 'setpoint': 0.0},
                                 {'time': 0.1, 'setpoint': 70.0},
                                 {'time': 1.0, 'setpoint': 0.0}]
    path = tmp_path / 'stop.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    run = Run('smc_ineso', str(path), 0, 1,
              factors=(('inertia', 3.0), ('supply_pressure', 0.5)))
    check(run, monkeypatch)
    (session,) = _Recorder.made                     # run_one's session in check()
    p_l = np.array(session.load_pressure)
    p_s = session.params.P_s
    assert (p_l == p_s).sum() > 10 and (p_l == -p_s).sum() > 10


@pytest.mark.parametrize('name', ['smc_ineso', 'asmc', 'pd_ileso'])
def test_plant_terms_off_by_default_equal_run_one(name, tmp_path, monkeypatch):
    # Eq. 2 literally (load_speed_epsilon = 0: no tanh), shaft stiffness G_t, a constant
    # modelling-error torque Delta_r and an initial equilibrium pressure.
    data = _yamlio.load_yaml(Scenario.load('step').source, ScenarioError)
    data['hydraulics_overrides'] = {'load_speed_epsilon': 0.0, 'G_t': 2.0, 'Delta_r': 3.0}
    data['initial'] = {'angle': 0.5, 'speed': 10.0, 'load_pressure': 'equilibrium'}
    path = tmp_path / 'terms.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    assert not check(Run(name, str(path), 0, 1, delay_steps=1), monkeypatch)['diverged']


@pytest.mark.parametrize('name', ['smc_ineso', 'adrc'])
def test_a_diverging_run_stops_where_run_one_stops(name, monkeypatch):
    # The printed Eq. 13 (literal_td) drives x_d1 away: |e| passes 10 speed_max.
    ref = check(Run(name, 'step', 0, 1, gains=(('literal_td', True),)), monkeypatch)
    assert ref['diverged'] is True
    assert ref['MEAE'] == float('inf')
    assert 0.0 < ref['clipped'] < 1.0


def outcome(fn, run):
    """Return ('row', row without wall_time) or ('raises', exception type, message)."""
    try:
        row = fn(run)
    except Exception as err:  # noqa: B902 (what the reference raises is part of its outcome)
        return ('raises', type(err), str(err))
    return ('row', {k: v for k, v in row.items() if k != 'wall_time'})


@pytest.mark.parametrize('name,gains', [
    ('smc_ineso', (('literal_ineso', True),)),        # the unbounded INESO gain overflows
    ('adrc', (('observer_method', 'euler'),)),        # explicit Euler at h l1 = 27: unstable
])
def test_where_the_core_cannot_complete_a_step_run_one_is_the_engine(name, gains):
    # The core's step fails (ObserverDivergenceError or an overflow inside it): the core resets
    # itself and counts it in ``divergences``; run_one stops there with a diverged row, and the
    # engine hands such a run to run_one itself.
    run = Run(name, 'step', 0, 1, gains=gains)
    prepared = scalar_loop.prepare(run)
    ctrl = prepared.controller
    session = PlantSession(prepared.scenario, seed=run.seed)
    for _ in range(prepared.scenario.total_steps):
        session.apply(ctrl.update(session.setpoint, session.measured, session.period))
        if ctrl.divergences:
            break
    assert ctrl.divergences == 1
    assert ctrl.divergence.startswith(('ObserverDivergenceError', 'OverflowError'))
    before = compiled_loop.FALLBACKS['_Fallback']
    fast = outcome(lambda r: compiled_loop.run_many([r])[0], run)
    assert compiled_loop.FALLBACKS['_Fallback'] == before + 1
    ref = outcome(run_one, run)
    assert fast == ref
    assert ref[0] == 'row' and ref[1]['diverged'] is True and ref[1]['MEAE'] == float('inf')
    with pytest.raises(ValueError, match='not compiled for this run'):
        compiled_loop.trace(run)


def test_an_implausible_measurement_is_held_as_run_one_holds_it(monkeypatch):
    # The core's plausibility bound lowered to 0.35 x setpoint_max (25.7 rad/s): the step
    # scenario's speed (to 55 rad/s) passes it, the core rejects those measurements and holds
    # its last current, the run goes on; the engine does the same, step for step, without a
    # fallback.
    from roofbolter_control import base

    monkeypatch.setattr(base, 'MEASUREMENT_BOUND', 0.35)
    run = Run('pd_ileso', 'step', 0, 1)
    assert scalar_loop.prepare(run).controller.measurement_max < 0.5 * 73.3
    ref, _, _ = reference(run, monkeypatch)
    prepared = scalar_loop.prepare(run)
    ctrl = prepared.controller
    session = PlantSession(prepared.scenario, seed=run.seed)
    for _ in range(prepared.scenario.total_steps):
        session.apply(ctrl.update(session.setpoint, session.measured, session.period))
    assert ctrl.rejected_inputs > 0 and ctrl.divergences == 0
    check(run, monkeypatch)
    assert ref['diverged'] is False


def test_a_batch_keeps_its_order():
    runs = [Run(name, 'step', i, 100 + i) for i, name in enumerate(NAMES)]
    rows = compiled_loop.run_many(runs)
    assert [r['controller'] for r in rows] == NAMES
    assert [r['index'] for r in rows] == list(range(len(NAMES)))
    for run, row in zip(runs, rows):
        same_row(row, compiled_loop.run_many([run])[0])


@pytest.mark.parametrize('scenario', SCENARIOS)
def test_load_torque_grid_is_the_scenarios_load_torque(scenario):
    sc = true_scenario(scenario, (('rock_torque', 1.37),))
    h, n = sc.period, sc.total_steps
    grid = compiled_inputs.load_torque_grid(n, h, np.asarray(sc._load_points, dtype=float),
                                            np.asarray(sc._load_values, dtype=float),
                                            np.asarray(sc._load_targets, dtype=float),
                                            float(sc._inv_tau))
    expected = np.array([sc.load_torque_at(k * h) for k in range(n + 1)])
    np.testing.assert_array_equal(grid, expected)


@pytest.mark.parametrize('substeps', [1, 3])
def test_reduced_inputs_are_the_scenarios_f_and_gamma_at_the_plants_stage_times(substeps):
    sc = true_scenario('paper', (('rock_torque', 1.37),))
    object.__setattr__(sc.params, 'substeps', substeps)     # frozen dataclass, this copy
    plant = PlantSession(sc).plant
    times = []
    real_f = plant._f
    plant._f = lambda t: times.append(t) or real_f(t)       # record what the plant asks for
    plant.step(0.0, sc.period, start=5 * sc.period)
    plant._f = real_f
    f, g, hs = compiled_inputs.reduced_inputs_of(sc, plant)
    assert f.shape == (sc.total_steps, substeps, 3)
    stages = compiled_inputs.reduced_stage_times(sc.total_steps, float(sc.period), substeps, hs)
    assert len(times) == 3 * substeps and stages[5].reshape(-1).tolist() == times
    flat = stages.reshape(-1)
    np.testing.assert_array_equal(f.reshape(-1), [sc.reduced_gain_at(t) for t in flat])
    np.testing.assert_array_equal(g.reshape(-1), [sc.reduced_disturbance_at(t) for t in flat])


def test_the_compiled_cache_lives_in_a_directory_of_this_code_version(tmp_path, monkeypatch):
    monkeypatch.setenv('ROOFBOLTER_NUMBA_CACHE', str(tmp_path))
    assert compiled_loop.cache_dir() == os.path.join(str(tmp_path), scalar_loop.code_version())
    monkeypatch.delenv('ROOFBOLTER_NUMBA_CACHE')
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path / 'xdg'))
    assert compiled_loop.cache_dir() == os.path.join(str(tmp_path), 'xdg', 'roofbolter_study',
                                                     'numba', scalar_loop.code_version())


def test_a_controller_with_a_step_of_its_own_is_handed_to_run_one():
    # the compiled loop runs laws.control_step: a subclass that overrides the step (or its
    # observer's) is not what it would compile, so the engine refuses it (run_one runs it)
    from roofbolter_control.adrc import ActiveDisturbanceRejection
    from roofbolter_control.factory import make_controller
    from roofbolter_control.observers import LinearESO

    class OwnStep(ActiveDisturbanceRejection):

        def _step(self, x_d, y, dt):
            return ActiveDisturbanceRejection._step(self, x_d, y, dt)

    class OwnObserver(LinearESO):

        def update(self, y, bu, h):
            LinearESO.update(self, y, bu, h)

    plain = make_controller('adrc')
    law, o = compiled_loop._constants(plain)
    assert law.kind == plain._law.kind and o.kind == plain.observer.kind
    with pytest.raises(compiled_inputs.Unsupported):
        compiled_loop._constants(OwnStep(plain.params))
    other = make_controller('adrc')
    other.observer.__class__ = OwnObserver
    with pytest.raises(compiled_inputs.Unsupported):
        compiled_loop._constants(other)
