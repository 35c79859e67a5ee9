"""The launcher: a whole scenario through the node graph, zero loss, determinism, Ctrl-C."""

import dataclasses
import os
import signal
import subprocess
import sys
import time

import pytest
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import launcher
from roofbolter_control.batch import run_in_process
from roofbolter_plant.scenario import Scenario
import yaml

STEP_TOPICS = ('/roofbolter/measured_speed', '/roofbolter/valve_command',
               '/roofbolter/plant_truth', '/roofbolter/controller_state', '/clock')


@pytest.fixture(scope='module')
def two_runs(tmp_path_factory):
    out = []
    for i in range(2):
        d = tmp_path_factory.mktemp('run%d' % i)
        out.append(launcher.run(scenario='step', out=str(d), quiet=True, plots=(i == 0)))
    return out


def _counts(path):
    return {name: t.message_count for name, t in bagmod.bag_info(path).topics.items()}


def _messages(path):
    """Return the decoded messages per topic (raw CDR has uninitialised padding)."""
    return [(topic, msg) for topic, _, _, msg in bagmod.read_bag(path, topics=STEP_TOPICS)]


def _values(msgs):
    return [dataclasses.astuple(m) for m in msgs]


def test_a_run_completes_and_records_every_step_without_loss(two_runs):
    result = two_runs[0]
    assert result['completed'], result
    n = Scenario.load('step').total_steps
    counts = _counts(result['bag'])
    # one message per step on each per-step topic: k = 0 .. n (the last measurement too)
    for topic in STEP_TOPICS:
        assert counts[topic] == n + 1, (topic, counts)
    assert counts['/roofbolter/setpoint'] >= 1
    assert result['scores'].n == n + 1
    assert 'SMC-INESO' in result['table']
    assert len(result['plots']) >= 5
    params = yaml.safe_load(open(os.path.join(result['run_dir'], 'parameters.yaml')))
    assert params['controllers']['smc_ineso']['k4'] == 0.8
    assert all(os.path.getsize(p) > 1000 for p in result['plots'])


def test_two_lockstep_runs_with_the_same_seed_record_identical_data(two_runs):
    a, b = two_runs
    assert a['completed'] and b['completed']
    assert a['scores'].indices == b['scores'].indices
    ma, mb = _messages(a['bag']), _messages(b['bag'])
    # header stamps are simulated time, so every field agrees exactly, except
    # ControllerState.compute_time (the wall time an update took)
    for topic in STEP_TOPICS:
        a_msgs = [m for t, m in ma if t == topic]
        b_msgs = [m for t, m in mb if t == topic]
        if topic == '/roofbolter/controller_state':
            for m in a_msgs + b_msgs:
                m.compute_time = 0.0
        assert len(a_msgs) == Scenario.load('step').total_steps + 1
        assert _values(a_msgs) == _values(b_msgs), topic


def test_the_node_graph_computes_what_the_in_process_loop_computes(two_runs):
    # the same plant session and controller core in a plain loop: bit for bit the same
    ref = run_in_process('smc_ineso', Scenario.load('step'))
    recorded = [m.current for topic, m in _messages(two_runs[0]['bag'])
                if topic == '/roofbolter/valve_command']
    assert recorded[:-1] == list(ref['current'])
    assert two_runs[0]['scores'].series['x2'][-1] == ref['final_speed']


def test_ctrl_c_stops_every_node_and_leaves_a_readable_bag(tmp_path):
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'roofbolter_analysis.launcher', '--quiet',
                             '--no-plots', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    plant_log = out / 'plant.log'
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if plant_log.exists() and b'running' in plant_log.read_bytes():
            break
        time.sleep(0.05)
    time.sleep(1.0)                       # let it record a while
    proc.send_signal(signal.SIGINT)
    text = proc.communicate(timeout=60)[0].decode()
    assert proc.returncode == 1, text
    assert 'incomplete' in text
    # no orphans: no process is left that runs one of our nodes for this run directory
    ps = subprocess.run(['ps', '-eo', 'args'], capture_output=True, text=True).stdout
    assert str(out) not in ps
    counts = _counts(str(out / 'bag'))
    assert counts['/roofbolter/measured_speed'] > 100
    # every command the bag holds answers a measurement it holds
    assert abs(counts['/roofbolter/valve_command'] - counts['/roofbolter/measured_speed']) <= 1


def test_an_invalid_gain_is_refused_before_anything_starts(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', '--set',
                           'k4=2', '--out', str(tmp_path / 'r')], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr == 'run_scenario: error: k4 must be in (0, 1), got 2.0\n'
    assert not (tmp_path / 'r' / 'bag').exists()


def test_a_bad_scenario_is_refused_before_anything_starts(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nperiod: -1\n')
    proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', '--scenario',
                           str(bad), '--out', str(tmp_path / 'r')], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert 'run_scenario: error:' in proc.stderr
    assert 'Traceback' not in proc.stderr


def test_a_bag_that_lacks_steps_is_reported_as_lost(tmp_path):
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'src',
                                    'roofbolter_analysis', 'test'))
    import numpy as np
    import synth
    t = np.arange(10) * 0.002
    synth.write_run_bag(tmp_path / 'bag', t, 1 + t, 1 + t, 0 * t,
                        truth_steps=set(range(10)) - {3, 4})
    result = {'bag': str(tmp_path / 'bag'), 'run_dir': str(tmp_path)}
    launcher._score(result, False, 'markdown', expected=10)
    assert result['lost_steps'] == 2 and result['scores'].n == 8
    launcher._score(result, False, 'markdown', expected=8)
    assert result['lost_steps'] == 0
