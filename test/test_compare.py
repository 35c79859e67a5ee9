"""The comparison report, on two controllers and the short step scenario."""

import os

import pytest
from roofbolter_analysis import compare
from roofbolter_analysis.scoring import Run
import yaml


def _run(name, label, **indices):
    base = dict.fromkeys(('MAAE', 'MEAE', 'SDAE', 'ITAE', 'MAACI', 'MEACI', 'SDACI',
                          'ITACI'), 1.0)
    base.update(indices)
    return Run(name=name, label=label, path='x/bag', indices=base, current_indices={},
               n=1, duration=0.0)


def test_the_ranking_names_where_smc_ineso_is_beaten():
    runs = [_run('adrc', 'ADRC', MEAE=0.5), _run('smc_ineso', 'SMC-INESO', MEAE=0.7, MAAE=0.2)]
    text = compare.summarize([('Section 4.2', runs)])
    assert '| MAAE | SMC-INESO | 1 of 2 | 0.2 | 0.2 |' in text
    assert '| MEAE | ADRC | 2 of 2 | 0.7 | 0.5 |' in text
    assert 'SMC-INESO is not the best on MEAE here.' in text
    assert 'does not hold everywhere' in text
    runs[1].indices['MEAE'] = 0.4
    text = compare.summarize([('Section 4.2', runs)])
    assert 'best on all eight indices here' in text
    assert "The paper's ranking (SMC-INESO best on every index) holds" in text


def test_a_report_has_tables_figures_parameters_and_ranking(tmp_path):
    out = str(tmp_path / 'report')
    runs = compare.build_report(out, scenario='step', controllers=('smc_ineso', 'adrc'),
                                quiet=True)
    assert sorted(runs) == ['adrc', 'smc_ineso']
    tables = open(os.path.join(out, 'tables.md')).read()
    assert 'Tables 4-5' in tables and '| ADRC |' in tables and '| SMC-INESO |' in tables
    summary = open(os.path.join(out, 'summary.md')).read()
    assert 'SMC-INESO rank' in summary and 'What the indices are made of' in summary
    params = yaml.safe_load(open(os.path.join(out, 'parameters.yaml')))
    assert params['scenario']['name'] == 'step'
    assert params['controllers']['smc_ineso']['k4'] == 0.8
    assert params['controllers']['adrc']['k31'] == 6.0
    figures = os.listdir(os.path.join(out, 'figures'))
    assert 'sec42_fig08_errors.png' in figures
    assert os.path.isdir(os.path.join(out, 'runs', 'adrc', 'bag'))
    # the noise sweep of the same controllers on the same scenario, equal to the command's
    from roofbolter_study import noise_sweep
    from roofbolter_plant.scenario import Scenario
    text = open(os.path.join(out, 'noise.md')).read()
    rows = noise_sweep.noise_rows(Scenario.load('step'), controllers=['smc_ineso', 'adrc'],
                                  preset='hydraulic')
    expected = noise_sweep.format_noise_rows(rows)
    assert text.endswith(expected)
    assert '| smc_ineso | 0.0841 / 0 % |' in text and '| adrc |' in text


def _series_run(name, label, n=11, **overrides):
    import numpy as np
    t = np.arange(n) * 0.1
    s = {'t': t, 'x2': np.sin(t), 'x2_hat': np.sin(t) + 0.1,
         'acceleration': np.cos(t), 'x3_hat': np.cos(t) + 0.2 * (-1.0) ** np.arange(n),
         'disturbance': -2.0 + 0 * t, 'x4_hat': -1.0 + 0 * t,
         'u': 1.0 + t, 'f_hat': np.full(n, np.nan), 'jerk': 3.0 + 0 * t,
         # b0 u of the step before (u(-1) = 0): what a linear observer is fed, b0 = 2
         'observer_input': 2.0 * np.concatenate(([0.0], 1.0 + t[:-1]))}
    s.update(overrides)
    run = _run(name, label)
    run.series = s
    return run


def test_estimation_errors_are_the_rms_against_the_truth():
    import numpy as np
    run = _series_run('adrc', 'ADRC')
    d = compare.estimation_errors(run, startup=0.45)
    assert d['x2'] == pytest.approx(0.1, rel=1e-12)
    assert d['x3'] == pytest.approx(0.2, rel=1e-12)
    assert d['gamma'] == 1.0 and d['gamma_after'] == 1.0
    # x4 = jerk - observer_input: 3 at k = 0, 3 - 2 (1 + 0.1 (k - 1)) after
    u_prev = np.concatenate(([0.0], 1.0 + np.arange(10) * 0.1))
    err = -1.0 - (3.0 - 2.0 * u_prev)
    assert d['x4'] == pytest.approx(float(np.sqrt(np.mean(err ** 2))), rel=1e-12)
    assert d['x4_after'] == pytest.approx(float(np.sqrt(np.mean(err[5:] ** 2))), rel=1e-12)
    asmc = _series_run('asmc', 'ASMC', x4_hat=np.full(11, np.nan),
                       observer_input=np.full(11, np.nan))
    d = compare.estimation_errors(asmc)
    assert np.isnan(d['gamma']) and np.isnan(d['x4']) and d['x2'] == pytest.approx(0.1)
    # a bag of the older ControllerState (no observer_input): x4 unknown, gamma still there
    old = _series_run('adrc', 'ADRC', observer_input=np.full(11, np.nan))
    d = compare.estimation_errors(old)
    assert np.isnan(d['x4']) and d['gamma'] == 1.0
    table = compare.estimation_table([run, asmc])
    x4 = '%.4g | %.4g' % (float(np.sqrt(np.mean(err ** 2))),
                          float(np.sqrt(np.mean(err[int(compare.STARTUP / 0.1):] ** 2))))
    assert '| ASMC | 0.1 | 0.1 | 0.2 | 0.2 | - | - | - | - |' in table
    assert '| ADRC | 0.1 | 0.1 | 0.2 | 0.2 | %s | 1 | 1 |' % x4 in table


def test_a_run_that_lost_steps_is_run_again_and_a_second_loss_fails(tmp_path, monkeypatch):
    from roofbolter_analysis import launcher
    calls = []

    def fake_run(config, *, out, **kw):
        controller = config.controller
        calls.append(out)
        lost = 3 if len(calls) == 1 or controller == 'adrc' else 0
        return {'completed': True, 'lost_steps': lost, 'run_dir': out, 'elapsed': 0.0,
                'scores': _series_run(controller, controller.upper())}

    monkeypatch.setattr(launcher, 'run', fake_run)
    monkeypatch.setattr(compare, '_write_outputs', lambda *a, **k: None)
    runs = compare.build_report(str(tmp_path / 'r'), scenario='step',
                                controllers=('smc_ineso',), quiet=True)
    assert [os.path.basename(c) for c in calls] == ['smc_ineso', 'smc_ineso-retry1']
    assert list(runs) == ['smc_ineso']
    with pytest.raises(launcher.LaunchError, match=r'^adrc: the bag lacks 3 steps in 2 runs'):
        compare.build_report(str(tmp_path / 'r2'), scenario='step', controllers=('adrc',),
                             quiet=True)


@pytest.mark.parametrize('names', ['', ' , '])
def test_an_empty_controller_list_is_refused_before_anything_runs(names, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        compare.main(['--controllers', names, '--out', str(tmp_path / 'r')])
    assert stop.value.code == 2
    assert 'compare: error: --controllers: no controller named' in capsys.readouterr().err
    assert not (tmp_path / 'r').exists()
