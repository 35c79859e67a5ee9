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

"""The verdict campaign: spec refusals, the statistics on known samples, a tiny campaign."""

import csv
import json
import math
import os

import numpy as np
import pytest
from roofbolter_study import campaign as verdict
from roofbolter_study.scalar_loop import run_one
import yaml

BASE = {'seed': 3, 'runs': 3, 'controllers': ['smc_ineso', 'adrc'], 'scenarios': ['step'],
        'noise_std': 0.0, 'conditions': {'untuned': {}, 'paper-normalisation': {}}}


def _with(**changes):
    data = json.loads(json.dumps(BASE))
    data.update(changes)
    return data


@pytest.mark.parametrize('data, message', [
    (_with(conditions={'windy': {}}), 'conditions.windy: unknown condition'),
    (_with(conditions={'tuned': {'train': 2}}), 'conditions.tuned.evaluations: a tuning '
                                                'condition needs its budget'),
    (_with(conditions={'tuned': {'evaluations': 4, 'train': 2, 'box': 1.0}}),
     'conditions.tuned.box: must be > 1'),
    (_with(conditions={'tuned': {'evaluations': -4, 'train': 2}}),
     'conditions.tuned.evaluations: must be an integer >= 2'),
    (_with(conditions={'delay': {'delay_max': -0.001}}),
     'conditions.delay.delay_max: must be a number >= 0'),
    (_with(conditions={'delay': {'delay_max': 1.0}}), 'conditions.delay.delay_max: at most'),
    (_with(conditions={'delay': {'lag_low': 0.001}}), 'conditions.delay.lag_low: unknown'),
    (_with(conditions={'valve-lag': {'lag_low': 0.004, 'lag_high': 0.002}}),
     'conditions.valve-lag.lag_high: must be >= lag_low'),
    (_with(conditions={'valve-lag': {'lag_high': float('nan')}}),
     'conditions.valve-lag.lag_high: must be a number >= 0'),
    (_with(conditions={'robust-tuned': {'evaluations': 4}}),
     'conditions.robust-tuned.train: a tuning condition needs its budget'),
    (_with(conditions={'delay': {}}, scenarios=[{'name': 'paper', 'preset': 'paper',
                                                 'plant': {}}]),
     'conditions: no cell to run (paper/delay: the reduced model'),
    (_with(conditions={}), 'conditions: must be a non-empty mapping'),
    (_with(failure_meae=-1.0), 'failure_meae: must be a number >= 0'),
    (_with(controllers=['adrc', 'asmc']), 'controllers: needs smc_ineso'),
    (_with(delay_steps=-1), 'delay_steps'),
    (_with(scenarios=[{'name': 'paper', 'preset': 'paper'}]),
     'reduced model (Eq. 11), which has no hydraulic parameters'),
    (_with(scenarios=[{'nam': 'step'}]), 'scenarios[0]: a name or {name, preset, plant}'),
])
def test_a_bad_campaign_is_refused_before_any_run(data, message):
    if 'reduced model' in message:
        data['plant'] = {'inertia': 1.2}
    with pytest.raises(verdict.VerdictError, match=message.replace('(', r'\(')
                       .replace(')', r'\)').replace('[', r'\[').replace(']', r'\]')):
        verdict.parse_campaign(data)


def test_the_command_says_one_line_and_exits_2(tmp_path, capsys):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(yaml.safe_dump(_with(conditions={'robust-tuned': {}})))
    assert verdict.main([str(spec), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('verdict: error: conditions.robust-tuned.evaluations: a tuning')
    assert err.count('\n') == 1
    assert not (tmp_path / 'out' / 'runs.csv').exists()


def _rows(values, controller, condition='untuned'):
    return [{'scenario': 's', 'condition': condition, 'controller': controller, 'run': i,
             'seed': i, **{k: v for k in verdict.INDICES}, 'failed': not v <= 5.0}
            for i, v in enumerate(values)]


def test_a_rival_that_is_always_worse_is_beaten_and_an_equal_one_ties():
    rng = np.random.default_rng(1)
    mine = rng.uniform(1.0, 2.0, 30)
    rows = (_rows(mine, 'smc_ineso') + _rows(mine + 0.5, 'adrc') + _rows(mine, 'asmc')
            + _rows(mine - 0.5, 'pd_ileso'))
    result = verdict.judge(rows, failure_meae=5.0)
    by = {(e['rival'], e['index']): e for e in result['matrix']}
    worse = by[('adrc', 'MEAE')]
    assert worse['outcome'] == 'better' and worse['win_rate'] == 1.0
    assert worse['median_diff'] == pytest.approx(-0.5) and worse['ci_high'] < 0.0
    tie = by[('asmc', 'MEAE')]
    assert tie['outcome'] == 'tie' and tie['ties'] == 30 and tie['win_rate'] == 0.0
    assert by[('pd_ileso', 'ITAE')]['outcome'] == 'worse'
    assert len(result['matrix']) == 3 * len(verdict.INDICES)
    assert all(e['p_holm'] >= e['p_raw'] for e in result['matrix'])


def test_failures_count_divergence_and_large_errors():
    values = [0.1, 0.2, 7.0, math.inf]
    result = verdict.judge(_rows(values, 'smc_ineso') + _rows(values, 'adrc'), 5.0)
    f = {r['controller']: r for r in result['failures']}['smc_ineso']
    assert f['failure_rate'] == 0.5 and f['worst_meae'] == math.inf and f['runs'] == 4
    assert f['p95_meae'] == math.inf


def test_a_tiny_campaign_writes_its_matrix_and_pairs_the_cells(tmp_path):
    cells, settings = verdict.parse_campaign(BASE)
    assert [c.condition for c in cells] == ['untuned', 'paper-normalisation']
    seen = []

    def evaluate(runs):
        seen.extend(runs)
        return [run_one(r) for r in runs]

    verdict.run_campaign(cells, settings, str(tmp_path), evaluate)
    with open(tmp_path / 'runs.csv', encoding='utf-8') as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(verdict.CSV_KEYS)
    assert len(rows) == 2 * 2 * 3
    # the same plants and seeds in every cell and for every controller; E = 1 only where an
    # INESO is, in the paper-normalisation cell
    samples = {(r.controller, bool(r.gains)): sorted((r.index, r.seed, r.factors) for r in seen
                                                     if r.controller == c)
               for c in ('smc_ineso', 'adrc') for r in seen if r.controller == c}
    assert len({tuple(v) for v in samples.values()}) == 1
    assert {r.controller for r in seen if r.gains} == {'smc_ineso'}
    assert {dict(r.gains)['ineso_error_scale'] for r in seen if r.gains} == {1.0}
    doc = json.loads((tmp_path / 'verdict.json').read_text())
    assert {e['condition'] for e in doc['matrix']} == {'untuned', 'paper-normalisation'}
    assert all(e['n_pairs'] == 3 for e in doc['matrix'])
    assert (tmp_path / 'verdict.md').read_text().startswith('# Verdict: SMC-INESO')


def test_a_campaign_resumes_from_its_cache(tmp_path, capsys):
    spec = tmp_path / 'tiny.yaml'
    data = _with(runs=2, conditions={'untuned': {}})
    data['scenarios'] = ['step', {'name': 'paper', 'preset': 'paper', 'plant': {}}]
    spec.write_text(yaml.safe_dump(data))
    argv = [str(spec), '--out', str(tmp_path / 'out'), '--workers', '1', '--engine', 'scalar']
    assert verdict.main(argv) == 0
    assert 'verdict: 8 closed-loop runs (8 run now, 0 from the cache)' in capsys.readouterr().out
    first = (tmp_path / 'out' / 'runs.csv').read_text()
    assert verdict.main(argv) == 0
    assert '(0 run now, 8 from the cache)' in capsys.readouterr().out
    assert (tmp_path / 'out' / 'runs.csv').read_text() == first


def test_a_campaign_spec_samples_the_plants_input_delay_and_valve_lag_for_every_cell():
    cells, settings = verdict.parse_campaign(_with(
        input_delay={'dist': 'uniform', 'low': 0.0, 'high': 0.001}, valve_time_constant=0.004))
    runs = verdict.cell_runs(cells[0], settings)
    assert {r.valve_time_constant for r in runs} == {0.004}
    delays = [r.input_delay for r in runs]
    # one sampled delay per held-out run index, the same for every controller (paired)
    assert all(0.0 <= d <= 0.001 for d in delays)
    assert len(set(delays)) == len({r.index for r in runs}) > 1
    with pytest.raises(verdict.VerdictError, match=r'input_delay'):
        verdict.parse_campaign(_with(input_delay=-0.001))


def test_actuator_conditions_give_every_controller_the_same_delay_and_lag_per_run():
    data = _with(runs=4, conditions={
        'delay': {'delay_max': 0.002}, 'valve-lag': {},
        'robust-tuned': {'evaluations': 2, 'train': 2}, 'untuned': {}})
    data['scenarios'] = ['step', {'name': 'paper', 'preset': 'paper', 'plant': {}}]
    cells, settings = verdict.parse_campaign(data)
    # the reduced model has no valve: only its untuned cell is made, and that is said
    assert [(os.path.basename(c.scenario), c.condition) for c in cells] == [
        ('step', 'delay'), ('step', 'valve-lag'), ('step', 'robust-tuned'),
        ('step', 'untuned'), ('paper', 'untuned')]
    assert [s.split(':')[0] for s in settings['skipped']] == [
        'paper/delay', 'paper/valve-lag', 'paper/robust-tuned']
    by = {c.condition: c for c in cells if c.scenario == 'step'}
    delay = verdict.cell_runs(by['delay'], settings)
    lag = verdict.cell_runs(by['valve-lag'], settings)
    robust = verdict.cell_runs(by['robust-tuned'], settings, {'smc_ineso': {}, 'adrc': {}})
    untuned = verdict.cell_runs(by['untuned'], settings)
    assert {r.index for r in delay} == {2, 3, 4, 5}          # held out after 2 training runs
    per_index = {}
    for r in delay + lag + robust:
        per_index.setdefault(r.index, set()).add((r.input_delay, r.valve_time_constant))
    for r in delay:
        assert 0.0 <= r.input_delay <= 0.002 and r.valve_time_constant is None
    for r in lag:
        assert 0.002 <= r.valve_time_constant <= 0.008 and r.input_delay is None
    for r in robust:
        # the delay of the delay cell and the lag of the valve-lag cell, on the same run
        d = {x.input_delay for x in delay if x.index == r.index}
        t = {x.valve_time_constant for x in lag if x.index == r.index}
        assert d == {r.input_delay} and t == {r.valve_time_constant}
    assert len({r.input_delay for r in delay}) == 4           # one draw per run index
    assert all(r.input_delay is None and r.valve_time_constant is None for r in untuned)
    train = verdict.training_runs(by['robust-tuned'], 'adrc')
    assert [r.index for r in train] == [0, 1] and all(
        r.input_delay is not None and r.valve_time_constant is not None for r in train)


def test_a_delay_cell_runs_and_its_rows_carry_the_delayed_plants_indices(tmp_path):
    data = _with(runs=2, conditions={'untuned': {}, 'delay': {'delay_max': 0.0015}})
    cells, settings = verdict.parse_campaign(data)
    seen = []

    def evaluate(runs):
        seen.extend(runs)
        return [run_one(r) for r in runs]

    verdict.run_campaign(cells, settings, str(tmp_path), evaluate)
    with open(tmp_path / 'runs.csv', encoding='utf-8') as f:
        rows = {(r['condition'], r['controller'], r['run']): float(r['MEAE'])
                for r in csv.DictReader(f)}
    delayed = [r for r in seen if r.input_delay]
    assert len(delayed) == 4 and all(0.0 < r.input_delay <= 0.0015 for r in delayed)
    # the same runs with a delay score differently from the undelayed ones (the plant used it)
    for controller in ('smc_ineso', 'adrc'):
        for run in ('0', '1'):
            assert rows[('delay', controller, run)] != rows[('untuned', controller, run)]


def test_the_headline_counts_outcomes_per_cell_and_names_where_smc_ineso_wins():
    def entry(scenario, condition, index, outcome):
        return {'scenario': scenario, 'condition': condition, 'rival': 'adrc', 'index': index,
                'outcome': outcome}
    matrix = ([entry('step', 'untuned', i, 'better') for i in verdict.INDICES[:4]]
              + [entry('step', 'untuned', i, 'worse') for i in verdict.INDICES[4:]]
              + [entry('step', 'delay', i, 'worse') for i in verdict.INDICES[:3]]
              + [entry('step', 'delay', 'ITAE', 'tie')]
              + [entry('step', 'delay', i, 'tie') for i in verdict.INDICES[4:]])
    failures = [{'scenario': 'step', 'condition': c, 'controller': k,
                 'failure_rate': r}
                for c, k, r in (('untuned', 'smc_ineso', 0.0), ('untuned', 'adrc', 0.05),
                                ('delay', 'smc_ineso', 0.25), ('delay', 'adrc', 0.1))]
    text = verdict.headline({'matrix': matrix, 'failures': failures},
                            {'failure_meae': 5.0, 'skipped': ['paper/delay: no valve']})
    assert text.startswith('On the error indices SMC-INESO is better than worse against its '
                           'eight rivals in 1 of 2 cells (step/untuned); not in step/delay. '
                           'Its failure rate (diverged or MEAE > 5 rad/s) is 0.0-25.0 % '
                           '(highest: step/delay).')
    assert '| step | untuned | 4 / 0 / 0 | 0 / 0 / 4 | 0.0 % | SMC-INESO 0.0 % |' in text
    assert '| step | delay | 0 / 1 / 3 | 0 / 4 / 0 | 25.0 % | ADRC 10.0 % |' in text
    assert text.endswith('Not run: paper/delay: no valve.\n')
