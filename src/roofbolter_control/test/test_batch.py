"""In-process runs (roofbolter_control.batch): the controller is designed for the scenario."""

import pytest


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
    from roofbolter_control import batch
    from roofbolter_control import controllers

    built = []
    real = controllers.make_controller

    def spy(*args, **kwargs):
        c = real(*args, **kwargs)
        built.append(c)
        return c
    monkeypatch.setattr(controllers, 'make_controller', spy)
    r = batch.run_in_process('smc_ineso', one_ms_step)
    assert built[0].params['h'] == 0.001
    assert r['counters']['updates'] == one_ms_step.total_steps == 200
    assert r['counters']['measurements'] == 200


def test_a_controller_designed_for_another_period_is_refused(one_ms_step):
    from roofbolter_control.batch import run_in_process

    with pytest.raises(ValueError) as info:
        run_in_process('smc_ineso', one_ms_step, params={'h': 0.002})
    assert '0.002' in str(info.value) and '0.001' in str(info.value)


def test_the_closed_loop_runner_refuses_a_dt_the_controller_is_not_designed_for():
    from roofbolter_control.controllers import make_controller
    from roofbolter_control.simulate import run_closed_loop
    from roofbolter_plant.reduced import ReducedPlant

    c = make_controller('adrc', preset='paper')
    with pytest.raises(ValueError) as info:
        run_closed_loop(c, ReducedPlant(), lambda t: 1.0, 10, 0.001)
    assert 'h = 0.002 s' in str(info.value)
