"""batch prints the indices score computes from the node graph's bag of the same run."""

import pytest
from roofbolter_analysis import launcher
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.scenario import Scenario
from roofbolter_ros import yamlio as _yamlio
from roofbolter_study import batch
from roofbolter_study.runconfig import RunConfig
import yaml


def test_batch_indices_equal_the_scores_of_the_graph_run(tmp_path):
    graph = launcher.run(RunConfig(scenario='step', controller='pd_ileso'),
                         out=str(tmp_path / 'run'), quiet=True, plots=False)
    assert graph['completed']
    ref = batch.indices(batch.run_in_process('pd_ileso', Scenario.load('step')))
    scored = graph['scores'].indices
    assert graph['scores'].n == Scenario.load('step').total_steps + 1
    for key in batch.INDEX_KEYS:
        assert scored[key] == ref[key], key


@pytest.mark.parametrize('delay, valve', [
    (0.0031, {'valve_time_constant': 0.004}),
    (0.0009, {'valve_natural_frequency': 377.0, 'valve_damping': 0.7})],
    ids=['first-order', 'second-order'])
def test_the_graph_with_input_delay_and_valve_lag_equals_the_in_process_loop(tmp_path, delay,
                                                                             valve):
    # issue 15: D = 3.1 ms (1 h + 1.1 ms, the switch inside the RK4 interval) with a 4 ms
    # spool lag given to run_scenario, or D = 0.9 ms with a second-order valve of a scenario
    # file; the plant node applies them, the bag holds every step, and the commands, true
    # speeds and indices equal the in-process loop's
    from roofbolter_analysis import bag as bagmod
    scenario = Scenario.load('step').replace(input_delay=delay)
    if 'valve_time_constant' in valve:
        name, kwargs = 'step', {'input_delay': delay, **valve}
        scenario = scenario.replace(**valve)
    else:
        data = _yamlio.load_yaml(scenario.source, ScenarioError)
        data.update(input_delay=delay, hydraulics_overrides=valve)
        path = tmp_path / 'valve2.yaml'
        path.write_text(yaml.safe_dump(data), encoding='utf-8')
        name, kwargs = str(path), {}
        scenario = Scenario.load(name)
        assert scenario.params.valve_natural_frequency == 377.0
    graph = launcher.run(RunConfig(scenario=name, controller='smc_ineso', **kwargs),
                         out=str(tmp_path / 'run'), quiet=True, plots=False)
    assert graph['completed'], graph['problems']
    ref = batch.run_in_process('smc_ineso', scenario)
    msgs = {}
    for topic, _, _, msg in bagmod.read_bag(graph['bag'], topics=(
            '/roofbolter/valve_command', '/roofbolter/plant_truth')):
        msgs.setdefault(topic, []).append(msg)
    commands = [m.current for m in msgs['/roofbolter/valve_command']]
    truth = msgs['/roofbolter/plant_truth']
    n = scenario.total_steps
    assert len(commands) == len(truth) == n + 1
    assert commands[:-1] == list(ref['current'])
    assert [m.speed for m in truth[:-1]] == list(ref['speed'])
    assert truth[-1].speed == ref['final_speed']
    if delay > scenario.period:
        # the valve applies the delayed command: 0 A over all of step 0 (D > h), command 0
        # at the end of step 1 (truth k reports the current at the end of step k - 1)
        assert truth[1].current == 0.0 and truth[2].current == commands[0]
    off = batch.run_in_process('smc_ineso', Scenario.load('step'))
    assert ref['final_speed'] != off['final_speed']
    scored = graph['scores'].indices
    expected = batch.indices(ref)
    for key in batch.INDEX_KEYS:
        assert scored[key] == expected[key], key
