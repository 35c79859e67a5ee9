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
from roofbolter_plant.scenario import Scenario
from roofbolter_study.batch import run_in_process
from roofbolter_study.runconfig import RunConfig
from roofbolter_study.runconfig import typed_params
import yaml

STEP_TOPICS = ('/roofbolter/measured_speed', '/roofbolter/valve_command',
               '/roofbolter/plant_truth', '/roofbolter/controller_state', '/clock')


@pytest.fixture(scope='module')
def two_runs(tmp_path_factory):
    out = []
    for i in range(2):
        d = tmp_path_factory.mktemp('run%d' % i)
        out.append(launcher.run(RunConfig(scenario='step'), out=str(d), quiet=True,
                                plots=(i == 0)))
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
    assert counts['/roofbolter/active_setpoint'] >= 1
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
    # ControllerState.compute_time (the wall time an update took) and the plant session
    # epoch (the wall time the plant started)
    for topic in STEP_TOPICS:
        a_msgs = [m for t, m in ma if t == topic]
        b_msgs = [m for t, m in mb if t == topic]
        for m in a_msgs + b_msgs:
            if topic == '/roofbolter/controller_state':
                m.compute_time = 0.0
            if hasattr(m, 'epoch'):
                assert m.epoch > 0
                m.epoch = 0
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
    assert proc.returncode == 130, text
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


@pytest.mark.parametrize('args, line', [
    (['--input-delay', '-0.001'], 'input_delay: must be >= 0 s, got -0.001'),
    (['--valve-time-constant', '-0.5'], 'valve_time_constant: must be >= 0 s, got -0.5'),
    (['--valve-time-constant', 'nan'], 'valve_time_constant: must be finite, got nan'),
    (['--scenario', 'paper', '--input-delay', '0.002'],
     "input_delay: only for the hydraulic plant (model 'reduced' has no valve), got 0.002 s"),
])
def test_a_bad_input_delay_or_valve_time_constant_is_refused_before_anything_starts(
        tmp_path, args, line):
    proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', *args,
                           '--out', str(tmp_path / 'r')], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.startswith('run_scenario: error: ' + line), proc.stderr
    assert proc.stderr.count('\n') == 1 and 'Traceback' not in proc.stderr
    assert not (tmp_path / 'r').exists()


MARK = 'ROOFBOLTER_TEST_RUN'
"""Environment variable marking the processes of one launch (its nodes inherit it)."""


def _launch(out, *args, **kw):
    """Start ``python -m roofbolter_analysis.launcher --quiet --no-plots --out OUT ARGS``."""
    return subprocess.Popen([sys.executable, '-m', 'roofbolter_analysis.launcher', '--quiet',
                             '--no-plots', '--out', str(out), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, **{MARK: str(out)}), **kw)


def _no_orphans(out):
    """Tell whether no process of the launch into ``out`` is left (launcher and nodes)."""
    mark = ('%s=%s' % (MARK, out)).encode()
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open('/proc/%s/environ' % entry, 'rb') as f:
                if mark in f.read().split(b'\0'):
                    with open('/proc/%s/stat' % entry) as g:
                        if g.read().split(') ')[-1].startswith('Z'):
                            continue         # a zombie is no process left running
                    return False
        except OSError:
            continue
    return True


def _full_bag(path, n):
    counts = _counts(path)
    return all(counts.get(topic) == n + 1 for topic in STEP_TOPICS), counts


def test_completion_is_read_from_the_bag_and_the_exit_codes(two_runs):
    result = two_runs[0]
    n = Scenario.load('step').total_steps
    from roofbolter_msgs.msg import PlantStatus
    assert result['status'].state == PlantStatus.STATE_FINISHED
    assert result['status'].step == n and result['steps'] == n
    assert result['loss']['total'] == 0 and result['loss']['finished']
    assert result['loss']['final'] == n
    assert result['problems'] == []
    # the same facts, one of them changed: not complete, and why
    bad = dict(result, problems=[])
    launcher._judge(bad, Scenario.load('step'), {'plant': 0, 'controller': 0, 'recorder': 1})
    assert not bad['completed'] and bad['problems'] == ['recorder exited with status 1']


def test_set_values_are_typed_like_yaml_files_and_h_is_the_scenarios(tmp_path):
    # a 1 ms scenario: the controller must run at h = 1 ms, not the preset's 2 ms
    text = open(Scenario.load('step').source).read()
    scen = tmp_path / 'fast.yaml'
    scen.write_text(text.replace('period: 0.002', 'period: 0.001')
                    .replace('duration: 2.0', 'duration: 0.5'))
    assert Scenario.load(str(scen)).total_steps == 500
    result = launcher.run(RunConfig(scenario=str(scen), gains={'k': '1e-3'}),
                          out=str(tmp_path / 'r'), quiet=True, plots=False)
    assert result['completed'], result['problems']
    params = yaml.safe_load(open(os.path.join(result['run_dir'], 'parameters.yaml')))
    gains = params['controllers']['smc_ineso']
    assert gains['k'] == 0.001 and isinstance(gains['k'], float)
    assert gains['h'] == 0.001
    log = open(os.path.join(result['run_dir'], 'controller.log')).read()
    assert 'h = 0.001 s' in log and 'k = 0.001' in log
    assert typed_params({'k': '1e-3', 'n': '3', 'f': 'true'}) == {
        'k': 0.001, 'n': 3, 'f': True}


def test_three_concurrent_launches_all_complete_with_full_bags(tmp_path):
    n = Scenario.load('step').total_steps
    outs = [tmp_path / ('run%d' % i) for i in range(3)]
    procs = [_launch(out, '--scenario', 'step') for out in outs]
    texts = [p.communicate(timeout=300) for p in procs]
    for proc, (out, err), path in zip(procs, texts, outs):
        assert proc.returncode == 0, err
        assert 'run: smc_ineso on step, lockstep mode' in out and '1000 of 1000 steps' in out
        full, counts = _full_bag(str(path / 'bag'), n)
        assert full, counts
    assert len({t[0].split('domain ')[1].split(',')[0] for t in texts}) == 3


@pytest.mark.parametrize('delay', [0.05, 0.1, 0.15, 0.2, 0.5, 1.0])
def test_ctrl_c_at_any_moment_stops_the_run(tmp_path, delay):
    out = tmp_path / 'run'
    proc = _launch(out, '--scenario', 'step')
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    # never rc 0: killed by the signal before Python ran a line (-2); Python's own
    # KeyboardInterrupt while the interpreter still starts (site, before any line of ours;
    # on a loaded machine that can take more than 0.2 s); else our one clean line
    # 1: the interpreter's own start-up failed ("Fatal Python error: init_import_site",
    # "Could not import runpy module"); 0: Python swallowed the KeyboardInterrupt in an
    # importlib callback before any line of ours ("Exception ignored" in _bootstrap's cb)
    # and the run went on to its end: both before the first line of the package
    assert proc.returncode in (0, 1, 130, -signal.SIGINT), (stdout, stderr)
    if proc.returncode == 1:
        assert ('init_import_site' in stderr or 'Could not import runpy' in stderr) \
            and 'roofbolter' not in stderr, stderr
    if proc.returncode == 0:
        assert '_bootstrap' in stderr and 'KeyboardInterrupt' in stderr, stderr
        assert _no_orphans(out)
        return
    assert 'bag: ' not in stdout
    if 'Traceback' in stderr:
        assert 'KeyboardInterrupt' in stderr and 'roofbolter' not in stderr, stderr
    elif proc.returncode == 130:
        assert stderr.startswith('run_scenario: ') and 'interrupted' in stderr, stderr
        assert stderr.count('\n') == 1, stderr
    assert _no_orphans(out)
    if (out / 'bag').is_dir():
        bagmod.bag_info(str(out / 'bag'))       # readable: summary and metadata.yaml


def _catches_sigint(pid):
    """Tell whether process ``pid`` has a handler for SIGINT (SigCgt in /proc/pid/status)."""
    try:
        with open('/proc/%d/status' % pid) as f:
            for line in f:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
    except OSError:
        pass
    return False


@pytest.mark.parametrize('delay', [0.0, 0.05, 0.2])
def test_ctrl_c_stops_a_run_started_with_sigint_ignored(tmp_path, delay):
    # a shell script's background job starts with SIGINT ignored; Python then installs no
    # handler and a signal before our first line is lost: from the launcher module's first
    # lines on (its handler appears), a `kill -INT` stops the run
    out = tmp_path / 'run'
    proc = _launch(out, '--scenario', 'step',
                   preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    deadline = time.monotonic() + 60
    while not _catches_sigint(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.002)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (stdout, stderr)
    assert 'interrupted' in stderr and 'Traceback' not in stderr
    assert _no_orphans(out)


def _mount_tmpfs(path, size):
    path.mkdir()
    proc = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=%s' % size, 'tmpfs', str(path)],
                          capture_output=True, text=True)
    return proc.returncode == 0


def test_a_full_disk_is_one_line_and_the_bag_stays_readable(tmp_path):
    full = tmp_path / 'full'
    if not _mount_tmpfs(full, '2m'):
        pytest.skip('cannot mount a tmpfs here (needs root)')
    try:
        out = full / 'run'
        proc = _launch(out)                   # the default scenario's bag is about 5 MB
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 1
        assert stderr.count('\n') == 1, stderr
        bag_file = out / 'bag' / 'bag_0.mcap'
        assert stderr.startswith('run_scenario: error: recorder: cannot write %s: No space '
                                 'left on device' % bag_file), stderr
        assert 'Traceback' not in stderr
        # what was written before has its summary and metadata.yaml: readable as it is
        info = bagmod.bag_info(str(out / 'bag'))
        assert info.topics['/roofbolter/plant_truth'].message_count > 100
        assert 'No space left on device' in info.custom_data['recorder_write_error']
        assert not (out / 'bag' / bagmod.RESERVE_FILE).exists()
        assert _no_orphans(out)
    finally:
        subprocess.run(['umount', '-l', str(full)], capture_output=True)


def test_a_killed_launcher_leaves_no_orphans_and_a_closed_bag(tmp_path):
    out = tmp_path / 'run'
    proc = _launch(out)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        log = out / 'plant.log'
        if log.exists() and b'running' in log.read_bytes():
            break
        time.sleep(0.05)
    proc.kill()                        # SIGKILL: no chance to stop the nodes itself
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 60   # the nodes get SIGTERM from the kernel (PDEATHSIG)
    while time.monotonic() < deadline and not _no_orphans(out):
        time.sleep(0.1)
    assert _no_orphans(out)
    assert _counts(str(out / 'bag'))['/roofbolter/measured_speed'] > 0


def test_a_run_with_loss_prints_an_incomplete_table_and_exits_1(
        two_runs, tmp_path, monkeypatch, capsys):
    import json
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(two_runs[0]['bag'], bag)
    meta = bag / 'metadata.yaml'
    data = yaml.safe_load(meta.read_text())
    custom = data['rosbag2_bagfile_information']['custom_data']
    missing = json.loads(custom['recorder_missing_steps'])
    missing['/roofbolter/plant_truth'] = 48           # what the recorder would have counted
    custom['recorder_missing_steps'] = json.dumps(missing)
    meta.write_text(yaml.safe_dump(data, sort_keys=False))
    result = dict(two_runs[0], bag=str(bag), run_dir=str(tmp_path), problems=[], table='',
                  scores=None, completed=False)
    scen = Scenario.load('step')
    launcher._judge(result, scen, {'plant': 0, 'controller': 0, 'recorder': 0})
    launcher._score(result, False, 'markdown')
    assert not result['completed']
    assert result['problems'][0].startswith('INCOMPLETE: 48 steps missing')
    assert '| SMC-INESO (INCOMPLETE: 48 steps missing) |' in result['table']
    monkeypatch.setattr(launcher, 'run', lambda config, **kw: result)
    assert launcher.main(['--quiet']) == 1
    out, err = capsys.readouterr()
    assert 'SMC-INESO (INCOMPLETE: 48 steps missing)' in out and 'bag: ' not in out
    assert err.count('\n') == 1 and 'INCOMPLETE: 48 steps missing' in err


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
