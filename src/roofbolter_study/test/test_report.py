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

"""study_report on synthetic runs.csv data with known answers."""

import json
import math

import numpy as np
from roofbolter_study import report
from roofbolter_study.indices import INDICES
from roofbolter_study.scalar_loop import PLANT_FACTORS
from roofbolter_study.scalar_loop import ROW_KEYS
from roofbolter_study.study import write_rows

N = 20


def _row(controller, index, value, diverged=False):
    row = {'controller': controller, 'scenario': 'step', 'index': index, 'seed': 1000 + index}
    for name in PLANT_FACTORS:
        row[name] = 1.0 + 0.01 * index if name == 'inertia' else 1.0
    row['delay_steps'] = index % 2
    row['noise_std'] = 0.0
    row['input_delay'] = 0.0
    row['valve_time_constant'] = 0.0
    for k, name in enumerate(INDICES):
        row[name] = math.inf if diverged else value * (k + 1)
    row['clipped'] = 0.0
    row['diverged'] = diverged
    row['wall_time'] = 0.05
    assert list(row) == list(ROW_KEYS)
    return row


def _study(pd_ileso=True):
    """smc_ineso 1..N; adrc worse by 1 on every run; pd_ileso +-(i+1) (no net difference)."""
    rows = []
    for i in range(N):
        base = 1.0 + 0.125 * i                 # binary fractions: exact differences
        rows.append(_row('smc_ineso', i, base))
        rows.append(_row('adrc', i, base + 0.5 + 0.01 * i))
        if pd_ileso:
            sign = 1.0 if i % 2 == 0 else -1.0
            rows.append(_row('pd_ileso', i, base + sign * 0.0625 * (i // 2 + 1)))
    return rows


def test_holm_adjusts_step_down_and_keeps_nan():
    assert report.holm([0.01, 0.04, 0.03]) == [0.03, 0.06, 0.06]
    out = report.holm([math.nan, 0.02, 0.5])
    assert math.isnan(out[0]) and out[1:] == [0.04, 0.5]
    assert report.holm([0.6, 0.9]) == [1.0, 1.0]


def test_a_controller_better_on_every_run_wins_always_and_is_significant():
    stats = report.analyse(_study(), seed=0, resamples=500)['step']
    cs = stats['controllers']
    assert cs == ['smc_ineso', 'adrc', 'pd_ileso']
    assert stats['samples'] == N and stats['dropped'] == 0
    for index in INDICES:
        w = stats['win'][index]
        assert w[0, 1] == 1.0 and w[1, 0] == 0.0
    exact = 2.0 * 0.5 ** N                     # every one of N differences has the same sign
    m = 2 * len(INDICES)                       # the family: 2 controllers x 8 indices
    for t in stats['tests']:
        if t['controller'] == 'adrc':
            assert t['p'] == exact
            assert t['p_holm'] == m * exact
            assert t['result'] == 'better' and t['win'] == 1.0 and t['hl'] < 0.0
        else:                                  # symmetric differences: W at its mean
            assert t['p'] == 1.0 and t['p_holm'] == 1.0 and t['hl'] == 0.0
            assert t['result'] == 'no significant difference'
    lines = report.verdict(stats)
    assert lines[0].startswith('On these 20 paired samples the paper')
    assert 'holds on none of the eight' in lines[0]
    assert 'not distinguishable from pd_ileso (win rate 0.50, p 1)' in lines[2]


def test_a_significant_difference_among_many_ties_takes_the_sign_of_the_nonzero_ones():
    # 60 pairs: 48 tie exactly (the median Walsh average of all differences is 0), 12 where
    # smc_ineso is lower
    rows = []
    for i in range(60):
        base = 1.0 + 0.125 * i
        rows.append(_row('smc_ineso', i, base))
        rows.append(_row('adrc', i, base + (0.25 if i < 12 else 0.0)))
    stats = report.analyse(rows, seed=0, resamples=200)['step']
    t = next(t for t in stats['tests'] if t['index'] == 'MEAE')
    assert t['hl'] == 0.0 and t['hl_nonzero'] < 0.0
    assert t['p'] < 1e-3                       # the 12 nonzero differences, all one sign
    assert t['p_holm'] < 0.05
    assert t['result'] == 'better'


def test_the_claim_holds_when_smc_ineso_beats_every_other_controller():
    stats = report.analyse(_study(pd_ileso=False), seed=0, resamples=500)['step']
    lines = report.verdict(stats)
    assert 'holds on all eight indices' in lines[0]
    assert all(': the claim holds' in s for s in lines[1:])


def test_a_diverged_run_loses_and_is_counted_but_not_averaged():
    rows = _study(pd_ileso=False)
    rows[1] = _row('adrc', 0, 0.0, diverged=True)     # adrc's first run diverges
    rows[3] = dict(rows[3], clipped=0.5)               # and its second clips half the time
    stats = report.analyse(rows, seed=0, resamples=500)['step']
    assert stats['diverged'] == {'smc_ineso': 0, 'adrc': 1}
    assert stats['clipped'] == {'smc_ineso': 0.0, 'adrc': 0.5 / N}
    mean, low, high, n = stats['ci']['adrc']['MEAE']
    finite = [r['MEAE'] for r in rows if r['controller'] == 'adrc' and not r['diverged']]
    assert n == N - 1 and mean == float(np.mean(finite))
    assert stats['win']['MEAE'][0, 1] == 1.0
    t = next(t for t in stats['tests'] if t['index'] == 'MEAE')
    assert t['p'] == 2.0 * 0.5 ** N


def test_hodges_lehmann_is_the_median_of_the_walsh_averages():
    # d = -1, 0, 5: Walsh averages -1, -0.5, 2, 0, 2.5, 5 -> median 1.0
    assert report.hodges_lehmann(np.array([0.0, 2.0, 9.0]), np.array([1.0, 2.0, 4.0])) == 1.0
    # a diverged run counts as worse than any finished one
    assert report.hodges_lehmann(np.array([math.inf]), np.array([3.0])) == 4.0


def test_bootstrap_ci_is_seeded_and_exact_for_constant_data():
    assert report.bootstrap_ci([2.5] * 7, 0) == (2.5, 2.5, 2.5, 7)
    x = np.linspace(1.0, 3.0, 30) ** 2
    a = report.bootstrap_ci(x, 11, 1000)
    assert a == report.bootstrap_ci(x, 11, 1000)
    assert a[0] == float(np.mean(x)) and a[1] < a[0] < a[2] and a[3] == 30
    assert report.bootstrap_ci([1.0, math.inf], 0)[3] == 1


def test_samples_missing_for_a_controller_are_left_out_of_the_pairing():
    rows = _study(pd_ileso=False)[:-1]              # adrc's last run missing
    stats = report.analyse(rows, seed=0, resamples=500)['step']
    assert stats['samples'] == N - 1 and stats['dropped'] == 1


def _png(path):
    with open(path, 'rb') as f:
        return f.read(8) == b'\x89PNG\r\n\x1a\n'


def test_study_report_writes_markdown_figures_tuned_and_margins(tmp_path, capsys):
    study = tmp_path / 'study'
    tuned = tmp_path / 'tuned'
    study.mkdir()
    tuned.mkdir()
    write_rows(_study(), str(study))
    better = [dict(r, MEAE=r['MEAE'] / 2) for r in _study()]
    write_rows(better, str(tuned))
    margins = {'scenario': 'step', 'seed': 1, 'criteria': {'max_meae': 1.0, 'max_clipped': 0.2},
               'controllers': {
                   'smc_ineso': {'nominal_meae': 0.2,
                                 'delay_steps': {'margin': 0, 'status': 'ok'},
                                 'valve_gain_low': {'margin': 0.6, 'status': 'ok'},
                                 'valve_gain_high': {'margin': 1.9, 'status': 'ok'},
                                 'inertia_low': {'margin': 0.7, 'status': 'ok'},
                                 'inertia_high': {'margin': 10.0, 'status': 'censored'},
                                 'noise_doubling': {'margin': None, 'status': 'fails nominal',
                                                    'range': [0.001, 10.0]}}}}
    (study / 'margins.json').write_text(json.dumps(margins))
    assert report.main([str(study), '--tuned', str(tuned), '--resamples', '200']) == 0
    out = capsys.readouterr().out
    assert 'step: On these 20 paired samples' in out
    text = (study / 'report' / 'report.md').read_text()
    for heading in ('## Scenario step', '### Mean and 95 % bootstrap CI', '### Win rates',
                    '### smc_ineso against each controller', '(default rule)',
                    '### Default rule and tuned side by side', '(tuned)',
                    '## Robustness margins'):
        assert heading in text, heading
    assert '| smc_ineso | 0.2 | 0 | 0.6 - 1.9 | 0.7 - >= 10 | < 0.001 |' in text
    for name in ('boxplots-step.png', 'winrate-step.png', 'boxplots-step-tuned.png',
                 'margins.png'):
        assert _png(study / 'report' / name), name


def test_study_report_reads_runs_json_when_there_is_no_csv(tmp_path):
    write_rows(_study(pd_ileso=False), str(tmp_path))
    (tmp_path / 'runs.csv').unlink()
    rows = report.load_rows(str(tmp_path))
    assert rows == _study(pd_ileso=False)


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert report.main([str(tmp_path / 'nothing')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('study_report: error: ') and 'no runs.csv or runs.json' in err
    assert err.count('\n') == 1
    (tmp_path / 'runs.csv').write_text('a,b\n1,2\n')
    assert report.main([str(tmp_path)]) == 2
    assert 'not a study runs.csv header' in capsys.readouterr().err
    rows = _study(pd_ileso=False)
    rows[3] = dict(rows[3], MEAE=math.nan)
    write_rows(rows, str(tmp_path))
    assert report.main([str(tmp_path)]) == 2
    assert 'MEAE is nan but the run did not diverge' in capsys.readouterr().err
    (tmp_path / 'runs.csv').unlink()
    (tmp_path / 'runs.json').write_text('[{"controller": "adrc"}]')
    assert report.main([str(tmp_path)]) == 2
    assert 'keys differ from a study row' in capsys.readouterr().err


def test_an_integer_beyond_the_float_range_in_runs_json_is_one_line_and_exit_2(tmp_path,
                                                                               capsys):
    write_rows(_study(pd_ileso=False), str(tmp_path))
    (tmp_path / 'runs.csv').unlink()
    rows = json.loads((tmp_path / 'runs.json').read_text())
    rows[2]['wall_time'] = 10 ** 400        # valid JSON, no float holds it
    (tmp_path / 'runs.json').write_text(json.dumps(rows))
    assert report.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('study_report: error: ') and err.count('\n') == 1
    assert 'run 3: wall_time: bad value' in err


def test_without_smc_ineso_the_claim_is_not_assessed():
    rows = [r for r in _study() if r['controller'] != 'smc_ineso']
    stats = report.analyse(rows, seed=0, resamples=500)['step']
    assert stats['tests'] == []
    assert report.verdict(stats) == ['The claim is not assessed: smc_ineso is not in this '
                                     'study.']


def test_a_controller_whose_every_run_diverged_is_reported(tmp_path):
    rows = [_row('adrc', r['index'], 0.0, diverged=True) if r['controller'] == 'adrc' else r
            for r in _study(pd_ileso=False)]
    write_rows(rows, str(tmp_path))
    assert report.main([str(tmp_path), '--resamples', '200']) == 0
    text = (tmp_path / 'report' / 'report.md').read_text()
    assert '| adrc | 20 | 20 | 0.0 % | - | - | - | - | - | - | - | - |' in text
    assert 'holds on all eight indices' in text        # a diverged run loses every pair
