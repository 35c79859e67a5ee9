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

"""scalar_loop.py: the sampled plant, the nominal design, the delay line, the row."""

import math

import numpy as np
import pytest
from roofbolter_control.factory import make_controller
from roofbolter_control.registry import CONTROLLERS
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_study import scalar_loop
from roofbolter_study.batch import indices as batch_indices
from roofbolter_study.batch import run_in_process
from roofbolter_study.indices import compute_indices
from roofbolter_study.indices import INDICES
from roofbolter_study.scalar_loop import nominal_scenario
from roofbolter_study.scalar_loop import PLANT_FACTORS
from roofbolter_study.scalar_loop import prepare
from roofbolter_study.scalar_loop import ROW_KEYS
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import run_one
from roofbolter_study.scalar_loop import RunError
from roofbolter_study.scalar_loop import true_scenario


@pytest.mark.parametrize('name', list(CONTROLLERS))
def test_nominal_run_scores_exactly_what_the_batch_loop_runs(name):
    # batch.run_in_process steps the core through the node's Stepper (stamps k h in ns);
    # run_one calls Controller.update with dt = h: the same MAAE, MEAE, clipped, bit for bit.
    scenario = Scenario.load('step')
    ref = run_in_process(name, scenario)
    # every measurement (steps 0..N: the batch also answers the last, unintegrated one) updated
    counters = ref['counters']
    assert counters['updates'] == counters['measurements'] == scenario.total_steps + 1
    row = run_one(Run(name, 'step', 0, scenario.seed))
    # both score steps 0..N (the answered last measurement too), as a bag is scored
    expected = batch_indices(ref)
    assert {k: row[k] for k in INDICES} == {k: expected[k] for k in INDICES}
    e = np.abs(np.append(ref['e'], ref['last']['e']))
    assert row['MAAE'] == float(e.max())
    assert row['MEAE'] == float(e.mean())
    assert row['clipped'] == expected['clipped']
    assert row['diverged'] is False
    assert list(row) == list(ROW_KEYS)
    assert all(row[name] == 1.0 for name in PLANT_FACTORS)
    assert row['noise_std'] == scenario.noise_std


def test_row_indices_are_the_scoring_function_of_e_and_u():
    run = Run('smc_ineso', 'step', 3, 11, noise_std=0.02)
    prep = prepare(run)
    session = PlantSession(prep.scenario, seed=run.seed)
    h = prep.scenario.period
    n = prep.scenario.total_steps
    e, u = np.empty(n + 1), np.empty(n + 1)
    ctrl = prep.controller
    for k in range(n + 1):                # steps 0..N; step N is answered, not integrated
        current = ctrl.update(session.setpoint, session.measured, h)
        comps = ctrl.components
        e[k] = comps['x_d1'] - session.plant.speed
        u[k] = comps['u']
        if k < n:
            session.apply(current)
    expected = compute_indices(np.arange(n + 1) * h, e, u)
    row = run_one(run)
    assert {k: row[k] for k in INDICES} == expected
    assert row['noise_std'] == 0.02


def test_controller_is_designed_on_the_nominal_plant_and_the_plant_is_the_sampled_one():
    factors = (('inertia', 2.0), ('bulk_modulus', 0.7), ('valve_gain', 1.2),
               ('supply_pressure', 0.8), ('pump_flow', 0.9), ('dead_zone', 1.25))
    prep = prepare(Run('asmc', 'default', 0, 1, factors=factors))
    nominal = nominal_scenario('default').params
    assert prep.design == nominal
    assert prep.controller.params == make_controller('asmc', plant=nominal).params
    true = prep.scenario.params
    assert true.J_t == nominal.J_t * 2.0
    assert true.beta == nominal.beta * 0.7
    assert true.k_v == nominal.k_v * 1.2
    assert true.P_s == nominal.P_s * 0.8
    assert true.x_vmax == nominal.x_vmax * 0.9
    assert (true.delta_l, true.delta_r) == (nominal.delta_l * 1.25, nominal.delta_r * 1.25)
    assert (true.D_m, true.V_r, true.i_max) == (nominal.D_m, nominal.V_r, nominal.i_max)


def test_rock_torque_scales_the_whole_load_torque_events_included():
    nominal = nominal_scenario('default')
    assert nominal.events, 'the default scenario has jam/void events'
    scaled = true_scenario('default', (('rock_torque', 1.5),))
    for t in np.linspace(0.0, nominal.duration, 401):
        assert scaled.load_torque_at(t) == pytest.approx(1.5 * nominal.load_torque_at(t),
                                                         rel=1e-12, abs=1e-12)
    assert scaled.params == nominal.params


def test_noise_override_replaces_only_the_noise():
    scaled = true_scenario('default', (), 0.2)
    assert scaled.noise_std == 0.2
    assert scaled.params == nominal_scenario('default').params
    assert true_scenario('default') is nominal_scenario('default')


def test_delay_line_hands_the_plant_the_command_of_k_minus_d(monkeypatch):
    commands, applied = [], []

    class Session(PlantSession):

        def apply(self, current):
            applied.append(current)
            return super().apply(current)

    real = scalar_loop.make_controller

    def recording(*args, **kw):
        ctrl = real(*args, **kw)
        update = ctrl.update

        def wrapped(*a):
            value = update(*a)
            commands.append(value)
            return value
        ctrl.update = wrapped
        return ctrl

    monkeypatch.setattr(scalar_loop, 'PlantSession', Session)
    monkeypatch.setattr(scalar_loop, 'make_controller', recording)
    run_one(Run('adrc', 'step', 0, 1, delay_steps=3))
    # steps 0..N answered, 0..N-1 applied (step N is not integrated)
    n = nominal_scenario('step').total_steps
    assert len(applied) == n and len(commands) == n + 1
    assert applied[:3] == [0.0, 0.0, 0.0]
    assert applied[3:] == commands[:n - 3]


def test_an_extra_delay_changes_the_result():
    a = run_one(Run('smc_ineso', 'step', 0, 1))
    b = run_one(Run('smc_ineso', 'step', 0, 1, delay_steps=2))
    assert b['delay_steps'] == 2
    assert a['MEAE'] != b['MEAE']


def test_divergence_stops_the_run_with_infinite_indices(monkeypatch):
    # step scenario: |e| reaches ~55 rad/s after the setpoint step; a bound of 0.733 rad/s
    # (0.01 speed_max) declares it diverged right there
    monkeypatch.setattr(scalar_loop, 'DIVERGENCE_FACTOR', 0.01)
    row = run_one(Run('smc_ineso', 'step', 0, 1))
    assert row['diverged'] is True
    assert all(row[k] == math.inf for k in INDICES)
    assert 0.0 <= row['clipped'] <= 1.0


def test_same_run_same_row_bit_for_bit():
    run = Run('smc_ineso_leso', 'step', 1, 77, factors=(('inertia', 0.8),), noise_std=0.03)
    a, b = run_one(run), run_one(run)
    a.pop('wall_time')
    b.pop('wall_time')
    assert a == b


def test_key_covers_every_field_and_the_code_version(monkeypatch):
    base = Run('smc_ineso', 'step', 0, 1)
    variants = [Run('adrc', 'step', 0, 1), Run('smc_ineso', 'default', 0, 1),
                Run('smc_ineso', 'step', 1, 1), Run('smc_ineso', 'step', 0, 2),
                Run('smc_ineso', 'step', 0, 1, factors=(('inertia', 1.1),)),
                Run('smc_ineso', 'step', 0, 1, delay_steps=1),
                Run('smc_ineso', 'step', 0, 1, noise_std=0.0),
                Run('smc_ineso', 'step', 0, 1, gains=(('k1', 2.0),)),
                Run('smc_ineso', 'step', 0, 1, preset='paper')]
    keys = {base.key()} | {v.key() for v in variants}
    assert len(keys) == 1 + len(variants)
    assert Run('smc_ineso', 'step', 0, 1).key() == base.key()
    monkeypatch.setattr(scalar_loop, 'code_version', lambda: 'other')
    assert Run('smc_ineso', 'step', 0, 1).key() not in keys


def test_factors_are_stored_sorted_and_missing_ones_are_nominal():
    run = Run('adrc', 'step', 0, 1, factors=[('valve_gain', 1.1), ('inertia', 2)])
    assert run.factors == (('inertia', 2.0), ('valve_gain', 1.1))
    assert run.factor('bulk_modulus') == 1.0
    assert Run('adrc', 'step', 0, 1, factors=(('inertia', 2.0), ('valve_gain', 1.1))) == run


@pytest.mark.parametrize('kwargs, field', [
    ({'controller': 'pid'}, 'controller'),
    ({'index': -1}, 'index'),
    ({'seed': 1.5}, 'seed'),
    ({'delay_steps': True}, 'delay_steps'),
    ({'factors': (('mass', 2.0),)}, 'factors.mass'),
    ({'factors': (('inertia', 0.0),)}, 'factors.inertia'),
    ({'factors': (('inertia', math.nan),)}, 'factors.inertia'),
    ({'factors': (('inertia', 1.0), ('inertia', 2.0))}, 'factors.inertia'),
    ({'noise_std': -0.1}, 'noise_std'),
    ({'input_delay': -0.002}, 'input_delay'),
    ({'input_delay': math.inf}, 'input_delay'),
    ({'valve_time_constant': -1.0}, 'valve_time_constant'),
    ({'valve_time_constant': '0.01'}, 'valve_time_constant'),
    ({'gains': (('k1', math.inf),)}, 'gains.k1'),
    ({'preset': 'fast'}, 'preset'),
])
def test_bad_run_descriptions_name_the_field(kwargs, field):
    args = {'controller': 'adrc', 'scenario': 'step', 'index': 0, 'seed': 1}
    args.update(kwargs)
    with pytest.raises(RunError) as info:
        Run(**args)
    assert str(info.value).startswith(field + ':')


def test_an_impossible_sampled_plant_is_a_run_error():
    with pytest.raises(RunError, match=r'^factors \(supply_pressure=0.2\): the sampled plant'):
        prepare(Run('adrc', 'step', 0, 1, factors=(('supply_pressure', 0.2),)))


def test_unknown_gain_is_a_run_error():
    with pytest.raises(RunError, match='^gains: '):
        prepare(Run('adrc', 'step', 0, 1, gains=(('no_such_gain', 1.0),)))


def test_an_observer_that_blows_up_is_a_diverged_run_not_a_crash(monkeypatch):
    from roofbolter_control.observers import ObserverDivergenceError

    real = scalar_loop.make_controller

    def failing(*args, **kw):
        ctrl = real(*args, **kw)
        update = ctrl.update
        calls = []

        def wrapped(*a):
            calls.append(1)
            if len(calls) == 50:
                raise ObserverDivergenceError('observer gain is not finite')
            return update(*a)
        ctrl.update = wrapped
        return ctrl

    monkeypatch.setattr(scalar_loop, 'make_controller', failing)
    row = run_one(Run('smc_ineso', 'step', 0, 1))
    assert row['diverged'] is True
    assert all(row[k] == math.inf for k in INDICES)


def test_the_plants_input_delay_and_valve_time_constant_reach_the_true_plant_only():
    prep = prepare(Run('adrc', 'step', 0, 1, input_delay=0.0031, valve_time_constant=0.004))
    assert prep.scenario.input_delay == 0.0031
    assert prep.scenario.params.valve_time_constant == 0.004
    assert prep.design.valve_time_constant == 0.0           # designed on the nominal plant
    row = run_one(Run('adrc', 'step', 0, 1, input_delay=0.0031, valve_time_constant=0.004))
    assert (row['input_delay'], row['valve_time_constant']) == (0.0031, 0.004)
    off = run_one(Run('adrc', 'step', 0, 1))
    assert (off['input_delay'], off['valve_time_constant']) == (0.0, 0.0)
    assert row['MEAE'] > off['MEAE']                    # a slower valve tracks worse


def test_the_reduced_model_refuses_an_input_delay():
    with pytest.raises(RunError, match=r'input_delay: only for the hydraulic plant'):
        prepare(Run('adrc', 'paper', 0, 1, preset='paper', input_delay=0.002))
