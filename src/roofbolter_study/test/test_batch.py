"""The batch command: design and true plant, seed, formats, preset refusal, indices, h."""

import json
import math

import numpy as np
import pytest
from roofbolter_plant.scenario import Scenario

from roofbolter_study import batch
from roofbolter_study import indices as scoring


@pytest.fixture(scope='module')
def short():
    from roofbolter_plant.scenario import Scenario
    return Scenario.load('default').replace(duration=1.0)


def _write_plant(tmp_path, **changes):
    import yaml
    from roofbolter_plant.hydraulics import default_params_path
    with open(default_params_path(), encoding='utf-8') as f:
        data = yaml.safe_load(f)
    data.update(changes)
    path = tmp_path / 'plant.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    return str(path)


def test_indices_are_the_scorers_on_e_and_u(short):
    r = batch.run_in_process('smc_ineso', short)
    m = batch.indices(r)
    # steps 0..N: the N steps integrated and the answered last measurement, as a bag has them
    last = r['last']
    assert last['t'] == short.total_steps * short.period
    expected = scoring.compute_indices(np.append(r['t'], last['t']),
                                       np.append(r['e'], last['e']),
                                       np.append(r['u'], last['u']))
    for key in batch.INDEX_KEYS:
        assert m[key] == expected[key]
    assert m['clipped'] == float(np.mean(np.append(r['saturated'], last['saturated'])))
    # u is the input before dead-zone compensation, not the current
    assert not np.array_equal(r['u'], r['current'])


def test_seed_changes_the_noise_and_only_the_noise(short):
    a = batch.run_in_process('adrc', short)
    b = batch.run_in_process('adrc', short, seed=short.seed)
    c = batch.run_in_process('adrc', short, seed=short.seed + 1)
    assert np.array_equal(a['current'], b['current'])
    assert not np.array_equal(a['current'], c['current'])


def test_design_config_changes_the_controller_not_the_plant(short, tmp_path):
    from roofbolter_plant.hydraulics import load_params
    same = batch.run_in_process('smc_ineso', short, design=short.params)
    default = batch.run_in_process('smc_ineso', short)
    assert np.array_equal(same['current'], default['current'])
    # a nominal plant with a 30 % larger inertia: w_h and sigma change, the true plant not
    path = _write_plant(tmp_path, J_t=0.039)
    other = batch.run_in_process('smc_ineso', short, design=path)
    assert not np.array_equal(other['current'], default['current'])
    assert load_params(path).J_t == 0.039 and short.params.J_t == 0.03


def test_plant_config_changes_the_true_plant(short, tmp_path):
    path = _write_plant(tmp_path, J_t=0.039)
    scn = batch.with_plant_config(short, path)
    assert scn.params.J_t == 0.039
    assert (scn.total_steps, scn.noise_std, scn.seed) == (short.total_steps, short.noise_std,
                                                          short.seed)


def test_command_prints_all_eight_indices_as_json_keyed_by_controller(capsys):
    assert batch.main(['--scenario', 'step', '--controllers', 'adrc,pd_ileso',
                       '--format', 'json']) == 0
    out = capsys.readouterr()
    data = json.loads(out.out)
    assert list(data) == ['adrc', 'pd_ileso']
    assert list(data['adrc']) == list(batch.INDEX_KEYS) + ['clipped']
    assert all(isinstance(v, float) for v in data['adrc'].values())
    # the preset and its departures are printed at start, on stderr
    assert "batch: preset 'hydraulic'" in out.err
    assert 'k4_form:' in out.err and 'kd:' in out.err


def test_markdown_and_csv_carry_the_same_numbers(capsys):
    assert batch.main(['--scenario', 'step', '--controllers', 'adrc', '--format', 'csv']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == 'controller,' + ','.join(batch.INDEX_KEYS) + ',clipped'
    values = [float(x) for x in lines[1].split(',')[1:]]
    assert batch.main(['--scenario', 'step', '--controllers', 'adrc']) == 0
    row = capsys.readouterr().out.splitlines()[2]
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[0] == 'adrc'
    assert [float(c) for c in cells[1:9]] == [float('%.4f' % v) for v in values[:8]]


def test_paper_preset_on_the_hydraulic_plant_is_refused_unless_forced(capsys):
    assert batch.main(['--scenario', 'step', '--preset', 'paper', '--controllers', 'adrc']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("batch: error: preset 'paper'")
    assert '--force' in err[0]
    # forced, it runs, and loses the reference (u clipped, MEAE 25-42 rad/s): the
    # loss-of-control monitor (roofbolter_control.health) says so, exit 1
    assert batch.main(['--scenario', 'step', '--preset', 'paper', '--force',
                       '--controllers', 'adrc', '--format', 'json']) == 1
    out = capsys.readouterr()
    assert json.loads(out.out)['adrc']['MEAE'] is None
    assert 'forced onto the hydraulic plant' in out.err
    assert 'adrc diverged' in out.err and 'u saturated for 0.5 s' in out.err


def test_scenario_paper_takes_preset_paper_by_itself(capsys):
    assert batch.main(['--scenario', 'paper', '--controllers', 'pd_ileso',
                       '--format', 'json']) == 0
    out = capsys.readouterr()
    assert "preset 'paper'" in out.err
    assert json.loads(out.out)['pd_ileso']['MEAE'] < 0.05


@pytest.mark.parametrize('argv, text', [
    (['--controllers', 'pid'], "unknown controller 'pid'"),
    (['--scenario', 'nowhere'], 'no such file or packaged scenario'),
    (['--seed', '-1'], '--seed must be >= 0'),
    (['--design-config', '/nonexistent/plant.yaml'], 'plant.yaml'),
    (['--scenario', 'paper', '--plant-config', '/x.yaml'], 'hydraulic-model scenario'),
    (['--scenario', 'paper', '--preset', 'hydraulic'], "preset 'hydraulic' cannot drive"),
    (['--input-delay', '-0.001'], 'input_delay: must be >= 0 s, got -0.001'),
    (['--input-delay', 'nan'], 'input_delay: must be finite'),
    (['--input-delay', '11'], 'input_delay: must be <= 10 s'),
    (['--input-delay', '1e300'], 'input_delay: must be within +-1e+12 s'),
    (['--valve-time-constant', '-0.004'], 'valve_time_constant: must be >= 0 s, got -0.004'),
    (['--valve-time-constant', 'inf'], 'valve_time_constant: must be finite'),
    (['--scenario', 'paper', '--input-delay', '0.002'], 'input_delay: only for the hydraulic'),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, text):
    assert batch.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('batch: error: ') and text in err[0], err


def test_format_rows_rejects_an_unknown_format_and_writes_nan_as_null():
    rows = {'adrc': dict(dict.fromkeys(batch.INDEX_KEYS, 1.0), clipped=math.nan)}
    assert json.loads(batch.format_rows(rows, 'json'))['adrc']['clipped'] is None
    with pytest.raises(ValueError):
        batch.format_rows(rows, 'xml')
    assert batch.format_rows(rows, 'csv').splitlines()[1] == 'adrc,' + ','.join(
        ['1.0'] * 8 + ['nan'])


def test_a_diverged_run_is_reported_and_exits_1(capsys, monkeypatch):
    from roofbolter_control.observers import ObserverDivergenceError
    real = batch.run_in_process

    def run(name, *args, **kw):
        if name == 'adrc':
            raise ObserverDivergenceError('LinearESO state is not finite')
        return real(name, *args, **kw)

    monkeypatch.setattr(batch, 'run_in_process', run)
    assert batch.main(['--scenario', 'step', '--controllers', 'adrc,pd_ileso',
                       '--format', 'json']) == 1
    out = capsys.readouterr()
    data = json.loads(out.out)
    assert set(data['adrc'].values()) == {None}
    assert data['pd_ileso']['MEAE'] is not None
    assert 'batch: error: adrc diverged (ObserverDivergenceError' in out.err


@pytest.fixture
def one_ms_step(tmp_path):
    scenario = pytest.importorskip('roofbolter_plant.scenario')
    src = scenario.Scenario.load('step').source
    with open(src) as f:
        text = f.read().replace('period: 0.002', 'period: 0.001')
    text = text.replace('duration: 2.0', 'duration: 0.2')
    path = tmp_path / 'step_1ms.yaml'
    path.write_text(text)
    return scenario.Scenario.load(str(path))


def test_the_controller_takes_the_scenario_period_as_its_h(one_ms_step, monkeypatch):
    from roofbolter_study import batch
    from roofbolter_control import factory

    built = []
    real = factory.make_controller

    def spy(*args, **kwargs):
        c = real(*args, **kwargs)
        built.append(c)
        return c
    monkeypatch.setattr(factory, 'make_controller', spy)
    r = batch.run_in_process('smc_ineso', one_ms_step)
    assert built[0].params['h'] == 0.001
    # steps 0..N: the N integrated and the answered last measurement, as the graph runs them
    assert r['counters']['updates'] == one_ms_step.total_steps + 1 == 201
    assert r['counters']['measurements'] == 201


def test_a_controller_designed_for_another_period_is_refused(one_ms_step):
    from roofbolter_study.batch import run_in_process

    with pytest.raises(ValueError) as info:
        run_in_process('smc_ineso', one_ms_step, params={'h': 0.002})
    assert '0.002' in str(info.value) and '0.001' in str(info.value)


def test_the_closed_loop_runner_refuses_a_dt_the_controller_is_not_designed_for():
    from roofbolter_control.factory import make_controller
    from roofbolter_study.reduced_loop import run_closed_loop
    from roofbolter_plant.reduced import ReducedPlant

    c = make_controller('adrc', preset='paper')
    with pytest.raises(ValueError) as info:
        run_closed_loop(c, ReducedPlant(), lambda t: 1.0, 10, 0.001)
    assert 'h = 0.002 s' in str(info.value)


def test_input_delay_and_valve_time_constant_change_the_true_plant_as_the_scenario_would(
        capsys):
    args = ['--scenario', 'step', '--controllers', 'smc_ineso', '--format', 'json']
    assert batch.main(args + ['--input-delay', '0.0031', '--valve-time-constant',
                              '0.004']) == 0
    got = json.loads(capsys.readouterr().out)['smc_ineso']
    scenario = Scenario.load('step').replace(input_delay=0.0031, valve_time_constant=0.004)
    expected = batch.indices(batch.run_in_process('smc_ineso', scenario))
    assert got == pytest.approx(expected, rel=0.0, abs=0.0)
    assert batch.main(args) == 0
    off = json.loads(capsys.readouterr().out)['smc_ineso']
    assert got['MEAE'] > off['MEAE']                    # the lagged, delayed valve
