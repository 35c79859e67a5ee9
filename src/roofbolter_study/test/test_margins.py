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

"""Robustness margins by bisection: known answers on injected run functions, the real loop."""

import dataclasses
import json
import math

from roofbolter_study import margins
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import run_one

DELAY = 7              # steps: acceptable up to here
GAIN = (0.37, 2.9)     # valve-gain multipliers: acceptable inside
INERTIA = (0.52, 4.2)  # inertia multipliers: acceptable inside
NOISE0 = 0.1           # rad/s: noise-free MEAE; MEAE = NOISE0 + noise_std doubles at 0.1


def _known(run):
    """Return the row of a synthetic closed loop whose margins are the constants above."""
    kv = run.factor('valve_gain')
    jt = run.factor('inertia')
    noise = 0.05 if run.noise_std is None else run.noise_std
    bad = (run.delay_steps > DELAY or not GAIN[0] <= kv <= GAIN[1]
           or not INERTIA[0] <= jt <= INERTIA[1])
    return {'diverged': False, 'MEAE': 30.0 if bad else NOISE0 + noise, 'clipped': 0.0}


def _evaluate(log):
    def evaluate(runs):
        log.append(list(runs))
        return [_known(r) for r in runs]
    return evaluate


def test_bisection_finds_known_margins():
    log = []
    res = margins.compute_margins([Run('adrc', 'step', 0, 1)], _evaluate(log), tol=0.01)
    r = res['adrc']
    d = r['delay_steps']
    assert d['status'] == 'ok' and d['margin'] == DELAY and d['bracket'] == [DELAY, DELAY + 1]
    assert d['probes'] == [0, 50, 25, 12, 6, 9, 7, 8]
    for name, edge in (('valve_gain_low', GAIN[0]), ('valve_gain_high', GAIN[1]),
                       ('inertia_low', INERTIA[0]), ('inertia_high', INERTIA[1])):
        good, bad = r[name]['bracket']
        assert r[name]['status'] == 'ok' and r[name]['margin'] == good
        assert min(good, bad) <= edge <= max(good, bad), name      # the edge is inside
        assert abs(math.log(bad / good)) <= math.log1p(0.01)        # to the tolerance
    good, bad = r['noise_doubling']['bracket']
    assert good < 0.1 <= bad and bad / good <= 1.01
    assert r['noise_free_meae'] == NOISE0 and r['nominal_meae'] == NOISE0 + 0.05
    # every round runs each distinct run once
    assert all(len(batch) == len(set(batch)) for batch in log)
    assert res['_counts']['runs'] == sum(len(b) for b in log)


def test_a_range_without_failure_is_censored_and_a_failing_nominal_is_said():
    def always(runs):
        return [{'diverged': False, 'MEAE': 0.1, 'clipped': 0.0} for _ in runs]

    def never(runs):
        return [{'diverged': True, 'MEAE': math.inf, 'clipped': 1.0} for _ in runs]

    r = margins.compute_margins([Run('asmc', 'step', 0, 1)], always, max_delay=20,
                                range=5.0)['asmc']
    assert r['delay_steps'] == {'margin': 20, 'bracket': None, 'status': 'censored',
                                'range': [0, 20], 'probes': [0, 20]}
    assert r['valve_gain_low']['margin'] == 0.2 and r['valve_gain_high']['margin'] == 5.0
    assert r['noise_doubling']['status'] == 'censored'
    r = margins.compute_margins([Run('asmc', 'step', 0, 1)], never)['asmc']
    assert all(r[m]['status'] == 'fails nominal' and r[m]['margin'] is None
               for m in margins.MARGINS)
    table = margins.format_table({'asmc': r})
    assert '| asmc | inf | fails nominal | fails nominal - fails nominal |' in table
    # the --out JSON holds the diverged nominal's inf MEAE as null: the same table from it
    doc = json.loads(json.dumps(margins._json_safe({'asmc': r}), allow_nan=False))
    assert doc['asmc']['nominal_meae'] is None
    assert margins.format_table(doc) == table


def test_the_criteria_are_bounded_error_and_no_sustained_clipping():
    ok = {'diverged': False, 'MEAE': 1.0, 'clipped': 0.2}
    assert margins.acceptable(ok, 1.0, 0.2)
    assert not margins.acceptable(dict(ok, MEAE=1.0000001), 1.0, 0.2)
    assert not margins.acceptable(dict(ok, clipped=0.57), 1.0, 0.2)
    assert not margins.acceptable(dict(ok, diverged=True), 1.0, 0.2)
    assert not margins.acceptable(dict(ok, MEAE=math.nan), 1.0, 0.2)


def test_margins_of_the_real_loop_bracket_the_change_of_acceptability():
    base = Run('adrc', 'step', 0, 1)
    r = margins.compute_margins([base], lambda runs: [run_one(x) for x in runs],
                                max_delay=8, tol=0.05)['adrc']

    def ok(run):
        return margins.acceptable(run_one(run), 1.0, 0.2)

    good, bad = r['delay_steps']['bracket']
    assert ok(dataclasses.replace(base, delay_steps=good))
    assert not ok(dataclasses.replace(base, delay_steps=bad))
    good, bad = r['valve_gain_high']['bracket']
    assert ok(dataclasses.replace(base, factors=(('valve_gain', good),)))
    assert not ok(dataclasses.replace(base, factors=(('valve_gain', bad),)))
    assert r['valve_gain_low']['margin'] < 1.0 < r['valve_gain_high']['margin']


def test_margins_command_writes_json_and_refuses_bad_options(tmp_path, capsys):
    out = tmp_path / 'm.json'
    assert margins.main(['--controllers', 'pd_ileso', '--scenario', 'step', '--max-delay', '2',
                         '--range', '2', '--tol', '0.2', '--max-meae', '5', '--engine',
                         'scalar', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith('| controller | nominal MEAE (rad/s) | delay margin')
    doc = json.loads(out.read_text())
    assert doc['criteria']['max_meae'] == 5.0
    huge = tmp_path / 'huge.yaml'
    huge.write_text('adrc: {k31: 1%s}\n' % ('0' * 400))     # a YAML int no float holds
    entry = doc['controllers']['pd_ileso']
    assert set(entry) >= set(margins.MARGINS) | {
        'gain_margin_db', 'phase_margin_deg', 'crossover_hz', 'delay_margin_s', 'loop_points'}
    # PD-ILESO keeps oscillating on the step self-test: its loop is refused, not measured
    assert 'outside the injected frequencies' in entry['loop_points'][0]['error']
    assert entry['delay_margin_s'] is None and entry['crossover_hz'] is None
    for argv, msg in ((['--controllers', 'nope'], "unknown 'nope'"),
                      (['--range', '1'], 'range: must be > 1'),
                      (['--max-clipped', '2'], 'max_clipped: must be in [0, 1]'),
                      (['--noise-range', '1'], '--noise-range: expected LOW,HIGH'),
                      (['--gains', str(tmp_path / 'none.yaml')], '--gains'),
                      (['--gains', str(huge)], 'k31 must be a finite number'),
                      (['--amplitude', '-1', '--controllers', 'asmc', '--max-delay', '1',
                        '--range', '1.5', '--tol', '0.5', '--engine', 'scalar'],
                       '--amplitude: must be a finite number > 0 A')):
        assert margins.main(argv + ['--scenario', 'step']) == 2
        err = capsys.readouterr().err
        assert err.startswith('margins: error: ') and msg in err and err.count('\n') == 1, err


def test_a_delay_margin_is_checked_at_0_7_and_1_5_times_it_in_closed_loop():
    # a known answer: margins of 0.3 ms and 0.6 ms are checked with the continuous input
    # delay at 0.21 / 0.45 ms and 0.42 / 0.9 ms; the rows are what evaluate returns
    seen = []

    def evaluate(runs):
        seen.extend(runs)
        return [{'MEAE': 0.5 if r.input_delay < 0.0005 else 3.0, 'diverged': False}
                for r in runs]

    results = {'adrc': {'delay_margin_s': 0.0003}, 'pd_ileso': {'delay_margin_s': 0.0006},
               'asmc': {'delay_margin_s': None}}
    bases = [Run(c, 'step', 0, 1) for c in ('adrc', 'pd_ileso', 'asmc')]
    margins.check_delay_margins(results, bases, evaluate)
    assert [(r.controller, r.input_delay) for r in seen] == [
        ('adrc', 0.7 * 0.0003), ('adrc', 1.5 * 0.0003),
        ('pd_ileso', 0.7 * 0.0006), ('pd_ileso', 1.5 * 0.0006)]
    assert results['adrc']['delay_check_meae'] == [0.5, 0.5]
    assert results['adrc']['delay_margin_confirmed'] is False      # still on track at 1.5 x
    assert results['pd_ileso']['delay_check_meae'] == [0.5, 3.0]
    assert results['pd_ileso']['delay_margin_confirmed'] is True
    assert results['asmc']['delay_margin_confirmed'] is None
    assert '0.5 / 3 (holds)' in margins.format_table(results)


def test_the_real_loops_delay_margin_is_checked_with_the_plants_input_delay():
    base = Run('adrc', 'step', 0, 1)
    results = {'adrc': {'delay_margin_s': 0.0008}}
    margins.check_delay_margins(results, [base], lambda runs: [run_one(r) for r in runs])
    first, second = results['adrc']['delay_check_meae']
    # the same runs by hand: the check used the plant's delay (not whole steps)
    assert first == run_one(dataclasses.replace(base, input_delay=0.7 * 0.0008))['MEAE']
    assert second == run_one(dataclasses.replace(base, input_delay=1.5 * 0.0008))['MEAE']
    assert first != second
