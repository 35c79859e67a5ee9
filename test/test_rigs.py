"""Two rigs in one ROS domain: each in its namespace, each bag only its own, same numbers."""

import pytest
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import launcher
from roofbolter_plant.scenario import Scenario
from roofbolter_study.runconfig import RunConfig

PER_STEP = ('measured_speed', 'valve_command', 'plant_truth', 'controller_state', 'clock')


def _steps(path, topic):
    out = []
    for _, _, _, msg in bagmod.read_bag(path, topics=[topic]):
        if hasattr(msg, 'step'):
            out.append(int(msg.step))
        else:              # the clock: t_k = k h
            out.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
    return out


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    single = launcher.run(RunConfig(scenario='step'), out=str(tmp_path_factory.mktemp('one')),
                          quiet=True, plots=False)
    both = launcher.run(RunConfig(scenario='step'), out=str(tmp_path_factory.mktemp('two')),
                        quiet=True, plots=False, rigs=2)
    return single, both


def test_two_rigs_run_at_once_and_each_bag_holds_only_its_own_rig(runs):
    single, both = runs
    assert single['completed'], single['problems']
    assert both['completed'], both['problems']
    scen = Scenario.load('step')
    n = scen.total_steps
    h_ns = int(round(scen.period * 1e9))
    assert [r['namespace'] for r in both['rigs']] == ['/rig1', '/rig2']
    assert len({r['bag'] for r in both['rigs']}) == 2
    for rig in both['rigs']:
        ns = rig['namespace']
        info = bagmod.bag_info(rig['bag'])
        assert info.topics and all(t.startswith(ns + '/') for t in info.topics), \
            sorted(info.topics)
        for name in PER_STEP:
            steps = _steps(rig['bag'], '%s/%s' % (ns, name))
            if name == 'measured_speed':     # a measurement the plant re-sent (no answer
                steps = [k for i, k in enumerate(steps)          # for 1 s, under load) is
                         if i == 0 or k != steps[i - 1]]         # the same step again
            want = [k * h_ns for k in range(n + 1)] if name == 'clock' else list(range(n + 1))
            assert steps == want, (ns, name, len(steps))


def test_each_rig_scores_bit_for_bit_as_a_single_rig_run(runs):
    single, both = runs
    assert single['scores'].n == Scenario.load('step').total_steps + 1
    for rig in both['rigs']:
        assert rig['scores'].indices == single['scores'].indices
        assert rig['scores'].current_indices == single['scores'].current_indices


def test_the_launcher_brought_each_rigs_managed_nodes_up_over_their_services(runs):
    import os
    _, both = runs
    for rig in both['rigs']:
        for name, text in (('plant', 'active: waiting for'),
                           ('controller', 'active: answering measurements')):
            log = open(os.path.join(rig['run_dir'], name + '.log')).read()
            # started with autostart:=false: only the launcher's 'activate' makes it active
            assert log.count(text) == 1, log
            assert '[%s.%s]' % (rig['namespace'][1:], name) in log
