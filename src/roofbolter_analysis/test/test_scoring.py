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

"""The eight indices on hand-computed series, score_bag, tables and the score CLI."""

import json
import math
import subprocess
import sys

import conftest
import numpy as np
import pytest
from roofbolter_analysis import scoring
from roofbolter_analysis import topics as tp
from roofbolter_study import indices
import synth


def test_the_scorer_uses_the_one_indices_module():
    assert scoring.compute_indices is indices.compute_indices
    assert scoring.INDICES == indices.INDICES == indices.ERROR_INDICES + indices.INPUT_INDICES
    e, u = [1.0, -2.0, 0.5], [0.1, 0.2, -0.3]
    expected = indices.compute_indices([0.0, 0.002, 0.004], e, u)
    assert indices.step_indices(0.002, e, u) == expected


def test_the_indices_module_is_pure():
    # numpy only: importing it loads neither rclpy nor another roofbolter module
    code = ('import sys, roofbolter_study.indices; '
            "print(sorted(m for m in sys.modules if m.startswith(('rclpy', 'roofbolter'))))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "['roofbolter_study', 'roofbolter_study.indices']"


def test_indices_hand_computed():
    # |e| = 1, 2, 3, 4 at t = 0, 1, 2, 3 s; |u| = 0.5, 0.5, 1, 2.
    idx = scoring.compute_indices([0, 1, 2, 3], [1, -2, 3, -4], [0.5, -0.5, -1, 2])
    assert idx['MAAE'] == 4.0
    assert idx['MEAE'] == 2.5
    assert idx['SDAE'] == pytest.approx(math.sqrt(1.25), abs=1e-15)   # population std
    # (t - t0)|e| = 0, 2, 6, 12 -> trapezoids (0+2)/2 + (2+6)/2 + (6+12)/2 = 14
    assert idx['ITAE'] == pytest.approx(14.0, abs=1e-12)
    assert idx['MAACI'] == 2.0
    assert idx['MEACI'] == 1.0
    assert idx['SDACI'] == pytest.approx(math.sqrt(0.375), abs=1e-15)
    # (t - t0)|u| = 0, 0.5, 2, 6 -> 0.25 + 1.25 + 4 = 5.5
    assert idx['ITACI'] == pytest.approx(5.5, abs=1e-12)
    assert set(idx) == set(scoring.INDICES)


def test_itae_trapezoid_non_uniform_and_t0():
    # e = 2 on [1, 3]: integral of (t - 1) * 2 dt = 4 exactly (linear integrand).
    idx = scoring.compute_indices([1.0, 1.5, 3.0], [2, -2, 2], [0, 0, 0])
    assert idx['ITAE'] == pytest.approx(4.0, abs=1e-12)
    # t0 = 0: integral of 2 t dt over [1, 3] = 8.
    assert scoring.compute_indices([1.0, 1.5, 3.0], [2, 2, 2], [1, 1, 1],
                                   t0=0.0)['ITAE'] == pytest.approx(8.0, abs=1e-12)
    # Quadratic integrand: the trapezoid rule's error is visible and documented.
    t = np.linspace(0.0, 1.0, 3)
    assert scoring.compute_indices(t, t, t)['ITAE'] == pytest.approx(
        0.25 * (0 + 0.25) + 0.25 * (0.25 + 1.0), abs=1e-12)


def test_single_sample_and_errors():
    idx = scoring.compute_indices([5.0], [-3.0], [2.0])
    assert idx['MAAE'] == 3.0 and idx['SDAE'] == 0.0 and idx['ITAE'] == 0.0
    with pytest.raises(ValueError, match='no samples'):
        scoring.compute_indices([], [], [])
    with pytest.raises(ValueError, match='length'):
        scoring.compute_indices([0, 1], [1], [1, 2])
    with pytest.raises(ValueError, match='decrease'):
        scoring.compute_indices([0, 2, 1], [1, 1, 1], [1, 1, 1])
    assert math.isnan(scoring.compute_indices([0, 1], [1, math.nan], [1, 1])['MEAE'])


def _run_bag(path, algorithm='smc_ineso', scale=1.0, **kw):
    t = np.arange(0, 200) * 1e-3
    x_d1 = 10.0 + np.sin(t)
    x2 = x_d1 - scale * 0.1 * np.cos(7 * t)
    u = scale * (1.0 + 0.5 * np.sin(3 * t))
    synth.write_run_bag(path, t, x_d1, x2, u, current=u + 0.2, algorithm=algorithm,
                        x4_hat=np.sin(t), disturbance=np.sin(t) + 0.1, **kw)
    return t, x_d1 - x2, u


def test_score_bag_matches_compute_indices(tmp_path):
    t, e, u = _run_bag(tmp_path / 'a')
    run = scoring.score_bag(tmp_path / 'a')
    assert run.name == 'smc_ineso' and run.label == 'SMC-INESO'
    assert run.n == 200 and run.duration == pytest.approx(0.199)
    expected = scoring.compute_indices(t, e, u)
    for key in scoring.INDICES:
        assert run.indices[key] == pytest.approx(expected[key], rel=1e-12, abs=1e-15)
    cur = scoring.compute_indices(t, e, u + 0.2)
    assert run.current_indices['MEACI'] == pytest.approx(cur['MEACI'])
    assert np.allclose(run.series['e'], e)
    assert not run.notes


def test_score_bag_carries_the_observer_states_and_the_true_acceleration(tmp_path):
    t = np.arange(0, 50) * 1e-3
    synth.write_run_bag(tmp_path / 'a', t, 10 + t, 10 + t, 0 * t, x2_hat=10 + t + 0.01,
                        x3_hat=1.0 + 0 * t, acceleration=1.5 + t)
    s = scoring.score_bag(tmp_path / 'a').series
    assert np.array_equal(s['x2_hat'], 10 + t + 0.01)
    assert np.array_equal(s['x3_hat'], np.ones(50))
    assert np.array_equal(s['acceleration'], 1.5 + t)


def test_score_bag_joins_on_step(tmp_path):
    t, e, u = _run_bag(tmp_path / 'a', truth_steps=set(range(0, 200, 2)))
    with pytest.raises(scoring.GapError, match='99 steps missing'):
        scoring.score_bag(tmp_path / 'a')
    run = scoring.score_bag(tmp_path / 'a', allow_gaps=True)
    assert run.n == 100 and run.missing == 99
    assert run.display_label == 'SMC-INESO (INCOMPLETE: 99 steps missing)'
    assert np.array_equal(run.series['step'], np.arange(0, 200, 2))
    assert any('have no PlantTruth' in n for n in run.notes)
    expected = scoring.compute_indices(t[::2], e[::2], u[::2])
    assert run.indices['ITAE'] == pytest.approx(expected['ITAE'])


def test_score_bag_without_controller_state(tmp_path):
    _run_bag(tmp_path / 'a', with_state=False)
    with pytest.raises(scoring.bagmod.BagError, match='ControllerState'):
        scoring.score_bag(tmp_path / 'a')
    _run_bag(tmp_path / 'b', with_truth=False)
    with pytest.raises(scoring.bagmod.BagError, match='PlantTruth'):
        scoring.score_bag(tmp_path / 'b')


def test_tables_mark_the_best(tmp_path):
    _run_bag(tmp_path / 'good', 'smc_ineso', scale=1.0)
    _run_bag(tmp_path / 'bad', 'adrc', scale=2.0)
    runs = [scoring.score_bag(tmp_path / 'bad'), scoring.score_bag(tmp_path / 'good')]
    md = scoring.format_table(runs, 'markdown')
    lines = md.strip().split('\n')
    assert lines[0].startswith('| Control method | MAAE | MEAE | SDAE | ITAE | MAACI')
    assert lines[2].startswith('| ADRC |') and '**' not in lines[2]
    assert lines[3].startswith('| SMC-INESO |') and lines[3].count('**') == 16
    csv_text = scoring.format_table(runs, 'csv')
    rows = [r.split(',') for r in csv_text.strip().split('\n')]
    assert rows[0][-1] == 'best'
    assert rows[2][-1] == ';'.join(scoring.INDICES) and rows[1][-1] == ''
    data = json.loads(scoring.format_table(runs, 'json', current=True))
    assert data['best']['ITAE'] == ['SMC-INESO']
    assert data['runs'][1]['best'][:8] == list(scoring.INDICES)
    assert 'MAACI_i' in data['indices'] and 'current_indices' in data['runs'][0]
    with pytest.raises(ValueError):
        scoring.format_table(runs, 'html')
    single = scoring.format_table(runs[:1], 'markdown')
    assert '**' not in single


def test_score_cli(tmp_path, env):
    _run_bag(tmp_path / 'a')
    out = tmp_path / 'table.json'
    proc = subprocess.run(conftest.command('score') + [
        str(tmp_path / 'a'), '--format', 'json', '--output', str(out), '--plots',
        str(tmp_path / 'plots')], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(out.read_text())['runs'][0]['method'] == 'SMC-INESO'
    assert sorted(p.name for p in (tmp_path / 'plots').glob('*.png')) == [
        'fig05_reference.png', 'fig06_disturbance.png', 'fig07_outputs.png',
        'fig08_errors.png', 'fig09_inputs.png', 'fig10_acceleration_estimates.png',
        'fig10_disturbance_estimates.png', 'fig10_speed_estimates.png']


def _bad_bags(tmp_path):
    random_bag = tmp_path / 'random'
    _run_bag(random_bag)
    (random_bag / 'random_0.mcap').write_bytes(np.random.default_rng(1).bytes(4000))
    no_state = tmp_path / 'no_state'
    _run_bag(no_state, with_state=False)
    lying = tmp_path / 'lying'
    _run_bag(lying)
    meta = lying / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('message_count: 200', 'message_count: 201', 1))
    cut = tmp_path / 'cut'
    _run_bag(cut)
    data = (cut / 'cut_0.mcap').read_bytes()
    (cut / 'cut_0.mcap').write_bytes(data[:len(data) - 50])
    return {
        random_bag: 'not an MCAP file',
        no_state: tp.CONTROLLER_STATE_TYPE,
        lying: 'metadata.yaml says',
        cut: 'lacks its summary',
        tmp_path / 'missing': 'does not exist',
    }


def _account(path, missing, lost=None):
    """Give a synthetic bag the recorder's loss account (metadata.yaml custom_data)."""
    import yaml
    meta = path / 'metadata.yaml'
    data = yaml.safe_load(meta.read_text())
    data['rosbag2_bagfile_information']['custom_data'] = {
        'recorder_missing_steps': json.dumps(missing),
        'recorder_lost_messages': json.dumps(lost or {})}
    meta.write_text(yaml.safe_dump(data, sort_keys=False))


def test_a_bag_whose_account_shows_loss_is_refused_unless_gaps_are_allowed(tmp_path):
    # the scored topics are gap-free, but the recorder counted 48 truth steps missing (the
    # tail, say) and one lost command
    _run_bag(tmp_path / 'a')
    _account(tmp_path / 'a', {tp.PLANT_TRUTH: 48, tp.CONTROLLER_STATE: 0},
             {tp.VALVE_COMMAND: 1})
    with pytest.raises(scoring.GapError) as info:
        scoring.score_bag(tmp_path / 'a')
    text = str(info.value)
    assert 'INCOMPLETE: 49 steps missing' in text and f'{tp.PLANT_TRUTH}: 48' in text
    assert '--allow-gaps' in text and '\n' not in text
    run = scoring.score_bag(tmp_path / 'a', allow_gaps=True)
    assert run.missing == 49
    md = scoring.format_table([run], 'markdown')
    assert '| SMC-INESO (INCOMPLETE: 49 steps missing) |' in md
    data = json.loads(scoring.format_table([run], 'json'))
    assert data['runs'][0]['missing_steps'] == 49
    _run_bag(tmp_path / 'b')
    _account(tmp_path / 'b', {tp.PLANT_TRUTH: 0})
    assert scoring.score_bag(tmp_path / 'b').missing == 0


def test_score_cli_refuses_a_gapped_bag_in_one_line(tmp_path, env):
    _run_bag(tmp_path / 'a', truth_steps=set(range(0, 150)))
    _account(tmp_path / 'a', {tp.PLANT_TRUTH: 50})
    proc = subprocess.run(conftest.command('score') + [str(tmp_path / 'a')], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ''
    assert proc.stderr.startswith('score: error: ') and proc.stderr.count('\n') == 1
    assert 'INCOMPLETE: 50 steps missing' in proc.stderr
    proc = subprocess.run(conftest.command('score') + [str(tmp_path / 'a'), '--allow-gaps'],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'SMC-INESO (INCOMPLETE: 50 steps missing)' in proc.stdout


def test_score_cli_bad_bags_exit_2(tmp_path, env):
    for path, expected in _bad_bags(tmp_path).items():
        proc = subprocess.run(conftest.command('score') + [str(path)], env=env,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (path, proc.stderr)
        assert 'Traceback' not in proc.stderr
        assert proc.stderr.startswith('score: error: ')
        assert expected in proc.stderr, proc.stderr
        assert proc.stdout == ''


def test_bench_runs(env):
    proc = subprocess.run(conftest.command('bench_scoring') + ['--steps', '300', '--repeat',
                                                               '1'],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'messages/s' in proc.stdout
