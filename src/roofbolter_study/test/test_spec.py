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

"""spec.py: validation naming the field, distributions, seeds, paired runs."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from roofbolter_control.registry import CONTROLLERS
from roofbolter_study.spec import load_spec
from roofbolter_study.spec import make_runs
from roofbolter_study.spec import noise_seed
from roofbolter_study.spec import parse_spec
from roofbolter_study.spec import QUANTITIES
from roofbolter_study.spec import sample
from roofbolter_study.spec import SpecError

STUDIES = Path(__file__).resolve().parents[3] / 'studies'

BASE = {
    'seed': 5, 'runs': 6, 'controllers': ['smc_ineso', 'adrc'], 'scenarios': ['step'],
    'plant': {'inertia': {'dist': 'log-uniform', 'low': 0.5, 'high': 2.0},
              'bulk_modulus': {'dist': 'uniform', 'low': 0.8, 'high': 1.2},
              'rock_torque': {'dist': 'normal', 'mean': 1.0, 'std': 0.2, 'low': 0.9,
                              'high': 1.1},
              'dead_zone': {'dist': 'choice', 'values': [1.0, 1.25]},
              'valve_gain': 1.1},
    'delay_steps': {'dist': 'uniform', 'low': 0, 'high': 2},
    'noise_std': {'dist': 'choice', 'values': [0.0, 0.1], 'weights': [0.25, 0.75]},
}


def spec_with(**changes):
    data = copy.deepcopy(BASE)
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return parse_spec(data)


def test_shipped_specs_parse_with_the_sizes_the_issue_asks_for():
    smoke = load_spec(STUDIES / 'smoke.yaml')
    assert len(smoke.controllers) == 2 and smoke.runs == 4 and smoke.scenarios == ('step',)
    default = load_spec(STUDIES / 'default.yaml')
    assert default.controllers == tuple(CONTROLLERS)
    assert default.scenarios == ('default',) and default.runs >= 200
    assert len(make_runs(default)) == 9 * default.runs


def test_runs_are_paired_across_controllers_and_ordered():
    runs = make_runs(spec_with())
    assert [(r.controller, r.index) for r in runs] == \
        [(c, i) for c in ('smc_ineso', 'adrc') for i in range(6)]
    for a, b in zip(runs[:6], runs[6:]):
        assert (a.seed, a.factors, a.delay_steps, a.noise_std) == \
            (b.seed, b.factors, b.delay_steps, b.noise_std)


def test_seeds_come_from_seedsequence_of_study_seed_and_index():
    runs = make_runs(spec_with())
    for run in runs[:6]:
        state = np.random.SeedSequence(5, spawn_key=(run.index, 0)).generate_state(1, np.uint64)
        assert run.seed == int(state[0]) >> 1 == noise_seed(5, run.index)
    assert len({r.seed for r in runs[:6]}) == 6


def test_a_run_does_not_depend_on_the_number_of_runs():
    few = make_runs(spec_with(runs=3))
    many = make_runs(spec_with(runs=6))
    assert few[:3] == many[:3]


def test_changing_one_distribution_changes_only_that_quantity():
    spec_a = spec_with()
    plant = copy.deepcopy(BASE['plant'])
    plant['inertia'] = {'dist': 'uniform', 'low': 1.5, 'high': 1.6}
    spec_b = spec_with(plant=plant)
    for i in range(6):
        a, b = sample(spec_a, i), sample(spec_b, i)
        assert a['inertia'] != b['inertia']
        assert {k: v for k, v in a.items() if k != 'inertia'} == \
            {k: v for k, v in b.items() if k != 'inertia'}


def test_samples_respect_their_distributions():
    spec = spec_with(runs=300)
    values = {q: [] for q in QUANTITIES}
    for i in range(spec.runs):
        for q, v in sample(spec, i).items():
            values[q].append(v)
    assert 0.5 <= min(values['inertia']) and max(values['inertia']) <= 2.0
    # log-uniform: the median is the geometric mean of the bounds (1.0)
    assert abs(float(np.median(values['inertia'])) - 1.0) < 0.15
    assert 0.8 <= min(values['bulk_modulus']) and max(values['bulk_modulus']) <= 1.2
    assert 0.9 <= min(values['rock_torque']) and max(values['rock_torque']) <= 1.1
    assert set(values['dead_zone']) == {1.0, 1.25}
    assert set(values['valve_gain']) == {1.1}
    assert set(values['delay_steps']) == {0, 1, 2}
    assert all(isinstance(v, int) for v in values['delay_steps'])
    share = values['noise_std'].count(0.1) / spec.runs
    assert 0.65 < share < 0.85


def test_a_normal_plant_multiplier_is_kept_positive_without_bounds():
    plant = {'inertia': {'dist': 'normal', 'mean': 0.1, 'std': 1.0}}
    spec = spec_with(plant=plant, runs=200)
    assert all(sample(spec, i)['inertia'] > 0.0 for i in range(spec.runs))


def test_scenario_paths_are_resolved_from_the_spec_folder(tmp_path):
    scenario = STUDIES.parent / 'src' / 'roofbolter_plant' / 'scenarios' / 'step.yaml'
    (tmp_path / 'my.yaml').write_text(scenario.read_text())
    spec_file = tmp_path / 'study.yaml'
    spec_file.write_text('seed: 1\nruns: 1\ncontrollers: [adrc]\nscenarios: [my.yaml]\n')
    spec = load_spec(spec_file)
    assert spec.scenarios == (str(tmp_path / 'my.yaml'),)
    assert spec.name == 'study'


@pytest.mark.parametrize('changes, field', [
    ({'seed': -1}, 'seed'),
    ({'seed': 1.5}, 'seed'),
    ({'runs': 0}, 'runs'),
    ({'runs': None}, 'runs'),
    ({'controllers': ['smc_ineso', 'pid']}, 'controllers[1]'),
    ({'controllers': ['adrc', 'adrc']}, 'controllers[1]'),
    ({'controllers': []}, 'controllers'),
    ({'scenarios': ['nowhere']}, 'scenarios[0]'),
    ({'scenarios': ['missing.yaml']}, 'scenarios[0]'),
    ({'preset': 'tuned'}, 'preset'),
    ({'colour': 'red'}, 'colour'),
    ({'plant': {'mass': 2.0}}, 'plant.mass'),
    ({'plant': {'inertia': 0.0}}, 'plant.inertia'),
    ({'plant': {'inertia': 'big'}}, 'plant.inertia'),
    ({'plant': {'inertia': {'dist': 'beta'}}}, 'plant.inertia.dist'),
    ({'plant': {'inertia': {'dist': 'uniform', 'low': 1.0}}}, 'plant.inertia.high'),
    ({'plant': {'inertia': {'dist': 'uniform', 'low': 2.0, 'high': 1.0}}},
     'plant.inertia.high'),
    ({'plant': {'inertia': {'dist': 'uniform', 'low': -1.0, 'high': 1.0}}},
     'plant.inertia.low'),
    ({'plant': {'inertia': {'dist': 'uniform', 'low': 0.5, 'high': math.inf}}},
     'plant.inertia.high'),
    ({'plant': {'inertia': {'dist': 'uniform', 'low': 0.5, 'high': 2, 'mean': 1}}},
     'plant.inertia.mean'),
    ({'plant': {'inertia': {'dist': 'normal', 'mean': 1.0, 'std': 0.0}}},
     'plant.inertia.std'),
    ({'plant': {'inertia': {'dist': 'choice', 'values': []}}}, 'plant.inertia.values'),
    ({'plant': {'inertia': {'dist': 'choice', 'values': [1.0, 2.0], 'weights': [0.5]}}},
     'plant.inertia.weights'),
    ({'plant': {'inertia': {'dist': 'choice', 'values': [1.0, 2.0],
                            'weights': [0.5, 0.6]}}}, 'plant.inertia.weights'),
    ({'plant': {'dead_zone': {'dist': 'choice', 'values': [1.0, -1.0]}}},
     'plant.dead_zone.values[1]'),
    ({'delay_steps': 1.5}, 'delay_steps'),
    ({'delay_steps': -1}, 'delay_steps'),
    ({'delay_steps': {'dist': 'normal', 'mean': 1, 'std': 1}}, 'delay_steps.dist'),
    ({'noise_std': -0.1}, 'noise_std'),
    ({'input_delay': -0.001}, 'input_delay'),
    ({'input_delay': {'dist': 'uniform', 'low': -0.001, 'high': 0.002}}, 'input_delay.low'),
    ({'input_delay': math.nan}, 'input_delay'),
    ({'valve_time_constant': {'dist': 'choice', 'values': [0.0, -0.004]}},
     'valve_time_constant.values[1]'),
    ({'valve_time_constant': 'slow'}, 'valve_time_constant'),
    ({'gains': {'asmc': {'k1': 1.0}}}, 'gains.asmc'),
    ({'gains': {'adrc': {'nope': 1.0}}}, 'gains.adrc.nope'),
    ({'gains': {'adrc': {'k31': math.nan}}}, 'gains.adrc.k31'),
])
def test_bad_specs_name_the_field(changes, field):
    with pytest.raises(SpecError) as info:
        spec_with(**changes)
    message = str(info.value)
    assert message.startswith(field + ':'), message
    assert '\n' not in message


def test_an_impossible_sampled_plant_is_a_spec_error_naming_the_run():
    spec = spec_with(plant={'supply_pressure': {'dist': 'uniform', 'low': 0.1, 'high': 0.2}})
    with pytest.raises(SpecError, match=r'^plant: run 0 on step: factors \(supply_pressure='):
        make_runs(spec)


@pytest.mark.parametrize('text, start', [
    ('seed: [1\n', 'spec: '),
    ('a: 1\na: 2\n', 'spec: '),
    ('- 1\n- 2\n', 'spec: must be a mapping'),
])
def test_malformed_spec_files_give_one_line(tmp_path, text, start):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert str(info.value).startswith(start)
    assert '\n' not in str(info.value)


def test_missing_spec_file_is_a_spec_error(tmp_path):
    with pytest.raises(SpecError, match='^spec: no such file'):
        load_spec(tmp_path / 'none.yaml')


def test_input_delay_and_valve_time_constant_are_sampled_in_seconds_on_their_own_streams():
    spec = spec_with(input_delay={'dist': 'uniform', 'low': 0.0, 'high': 0.005},
                     valve_time_constant={'dist': 'choice', 'values': [0.0, 0.004]},
                     runs=40)
    plain = spec_with(runs=40)
    delays, taus = [], []
    for i in range(spec.runs):
        a, b = sample(spec, i), sample(plain, i)
        assert {k: v for k, v in a.items()
                if k not in ('input_delay', 'valve_time_constant')} == b   # streams apart
        delays.append(a['input_delay'])
        taus.append(a['valve_time_constant'])
    assert 0.0 <= min(delays) and max(delays) <= 0.005 and len(set(delays)) == 40
    assert set(taus) == {0.0, 0.004}
    runs = make_runs(spec)
    assert [r.input_delay for r in runs[:40]] == delays == [r.input_delay for r in runs[40:]]
    assert [r.valve_time_constant for r in runs[:40]] == taus
    assert all(r.input_delay is None for r in make_runs(plain))   # omitted: the scenario's


def test_an_input_delay_beyond_the_plants_range_is_a_spec_error_naming_the_run():
    with pytest.raises(SpecError, match=r'^plant: run 0 on step: factors \(.*input_delay=20.0'
                                        r'.*input_delay: must be <= 10 s'):
        make_runs(spec_with(input_delay=20.0))
