"""The noise sweep and what it must show: INESO adaptive, the paper preset robust at 0.1 %."""

import json
import math

import numpy as np
import pytest

from roofbolter_study import batch
from roofbolter_study import noise_sweep

scenario_mod = pytest.importorskip('roofbolter_plant.scenario')


@pytest.fixture(scope='module')
def default_scenario():
    """Return the packaged scenario ``default``."""
    from roofbolter_plant.scenario import Scenario
    return Scenario.load('default')


def test_ineso_gain_varies_over_the_default_scenario_within_its_bound(default_scenario):
    from roofbolter_control.factory import make_controller
    r = batch.run_in_process('smc_ineso', default_scenario)
    g = r['observer_gain']
    bound = make_controller('smc_ineso', plant=default_scenario.params).observer.lambda_max
    assert bound == pytest.approx(math.exp(3.0))
    p5, p95 = np.percentile(g, [5, 95])
    assert p95 >= 2.0 * p5                       # measured: 2.81 and 20.09
    assert g.max() <= bound
    assert g.min() >= math.e * (1 - 1e-12)       # exp(k1) at |e2| = E
    assert len(np.unique(np.round(g, 6))) > 1000


def test_mean_setpoint_is_the_time_average(default_scenario):
    short = default_scenario.replace(duration=0.2)
    h = short.period
    expected = sum(short.setpoint_at(k * h) for k in range(short.total_steps)) / \
        short.total_steps
    assert noise_sweep.mean_setpoint(short) == pytest.approx(expected)


def test_paper_preset_does_not_collapse_at_a_tenth_of_a_percent_noise():
    scn = scenario_mod.Scenario.load('paper')
    level = 0.001 * noise_sweep.mean_setpoint(scn)
    noisy = scn.replace(noise_std=level)
    m = batch.indices(batch.run_in_process('smc_ineso', noisy, preset='paper'))
    assert m['clipped'] <= 0.001 and m['MEAE'] < 0.1   # measured: 1 step of 10000, 0.0757
    # the automatic bound 500 / w01 = 83: the collapse the departure lambda_max = 10 avoids
    # (measured: clipped 0.935, MEAE 5.60 = 74 x; 12.8 before the loss-of-control monitor,
    # which now resets the collapsed core and so shortens each episode)
    bad = batch.indices(batch.run_in_process('smc_ineso', noisy, preset='paper',
                                             params={'lambda_max': None}))
    assert bad['clipped'] > 0.5 and bad['MEAE'] > 50 * m['MEAE']


def test_rows_scale_the_noise_by_the_mean_setpoint_and_table_lists_every_cell():
    scn = scenario_mod.Scenario.load('step').replace(duration=0.4)
    rows = noise_sweep.noise_rows(scn, levels=(0.0, 0.01), controllers=['adrc', 'pd_ileso'])
    assert [(r['level'], r['controller']) for r in rows] == [
        (0.0, 'adrc'), (0.0, 'pd_ileso'), (0.01, 'adrc'), (0.01, 'pd_ileso')]
    mean = noise_sweep.mean_setpoint(scn)
    assert rows[2]['noise_std'] == pytest.approx(0.01 * mean)
    assert rows[0]['noise_std'] == 0.0
    # the zero-noise row is the batch run of the noiseless scenario, exactly
    ref = batch.indices(batch.run_in_process('adrc', scn.replace(noise_std=0.0)))
    assert rows[0]['MEAE'] == ref['MEAE'] and rows[0]['error'] == ''
    assert rows[2]['MEAE'] != rows[0]['MEAE']
    text = noise_sweep.format_noise_rows(rows)
    assert '| adrc | %.4f / 0 %% |' % rows[0]['MEAE'] in text
    assert text.count('\n| pd_ileso |') == 1
    data = json.loads(noise_sweep.format_noise_rows(rows, 'json'))
    assert data[3]['controller'] == 'pd_ileso' and data[3]['level'] == 0.01
    csv = noise_sweep.format_noise_rows(rows, 'csv').splitlines()
    assert len(csv) == 5 and csv[0].startswith('scenario,preset,level,noise_std,controller')


@pytest.mark.parametrize('argv, text', [
    (['--levels', 'a,b'], '--levels must be comma-separated numbers'),
    (['--levels', '-0.1', '--scenario', 'step'], 'noise level must be a finite fraction'),
    (['--controllers', 'pid', '--scenario', 'step'], "unknown controller 'pid'"),
    (['--scenario', 'nowhere'], 'no such file or packaged scenario'),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, text):
    assert noise_sweep.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('noise_sweep: error: ') and text in err[0], err
