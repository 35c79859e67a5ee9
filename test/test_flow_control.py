"""Lockstep flow control: the plant never runs ahead of a reliable subscriber; zero loss."""

import contextlib
import os
import signal
import subprocess
import sys
import time

from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import launcher
from roofbolter_plant.scenario import Scenario
from roofbolter_ros import flow
from roofbolter_ros import names
from roofbolter_study.runconfig import RunConfig

STEP_TOPICS = launcher.STEP_TOPICS
MEASURED = names.qualify(names.MEASURED_SPEED)


@contextlib.contextmanager
def busy_loops(n=2):
    """Two processes that hog both cores while the block runs (killed after)."""
    procs = [subprocess.Popen([sys.executable, '-c', 'while 1: pass']) for _ in range(n)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def _counts(path):
    return {name: t.message_count for name, t in bagmod.bag_info(path).topics.items()}


def _every_step_once(bag, n):
    """
    Check that a bag holds steps 0..n once on every per-step topic.

    Beyond them only the measurements the plant re-sent after 1 s without an answer (the same
    step again, lockstep's repair: 10002 and 10003 of 10001 once in CI under load) and the
    controller's repeated answers to them.
    """
    counts = _counts(bag)
    stepped = [t for t in STEP_TOPICS if t != names.CLOCK]     # /clock has no step
    steps = {topic: [] for topic in stepped}
    for topic, _, _, msg in bagmod.read_bag(bag, stepped):
        steps[topic].append(msg.step)
    meas = steps[MEASURED]
    resent = len(meas) - len(set(meas))
    assert counts[names.CLOCK] == n + 1, counts
    for topic in stepped:
        assert sorted(set(steps[topic])) == list(range(n + 1)), (topic, counts)
        assert n + 1 <= counts[topic] <= n + 1 + resent, (topic, counts, resent)


def _recorder_pid(out):
    """Return the pid of the run's recorder (the one process given ``-o OUT/bag``)."""
    target = os.path.join(str(out), 'bag')
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open('/proc/%s/cmdline' % entry, 'rb') as f:
                args = f.read().decode(errors='replace').split('\0')
        except OSError:
            continue
        if any('recorder_node' in a for a in args) and target in args:
            return int(entry)
    return None


def test_the_plant_waits_for_a_stopped_recorder_and_nothing_is_lost(tmp_path):
    # the recorder frozen for 2.5 s (SIGSTOP: no processing, no acknowledgement) in the middle
    # of a 10000-step run: without flow control the plant ran on 2000+ steps and its
    # keep_last(1000) writers overwrote what the recorder had not acknowledged
    out = tmp_path / 'run'
    n = Scenario.load('default').total_steps
    proc = subprocess.Popen([sys.executable, '-m', 'roofbolter_analysis.launcher', '--quiet',
                             '--no-plots', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        plant_log = out / 'plant.log'
        while time.monotonic() < deadline and proc.poll() is None:
            if plant_log.exists() and b'running' in plant_log.read_bytes():
                break
            time.sleep(0.05)
        time.sleep(0.5)
        pid = _recorder_pid(out)
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)
        time.sleep(2.5)
        os.kill(pid, signal.SIGCONT)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:             # stop the launcher the way a user does: it stops
            proc.send_signal(signal.SIGINT)  # its nodes (SIGKILL would orphan them)
            proc.wait(60)
    assert proc.returncode == 0, stderr
    _every_step_once(str(out / 'bag'), n)
    log = plant_log.read_text()
    assert 'flow control: %d waits' % (n // flow.FLOW_EVERY) in log
    # the controller gates its own writers (command, state) the same way
    controller_log = (out / 'controller.log').read_text()
    assert 'flow control: %d waits' % (n // flow.FLOW_EVERY) in controller_log


def test_default_scenario_under_two_busy_loops_loses_nothing_three_times(tmp_path):
    n = Scenario.load('default').total_steps
    with busy_loops():
        for i in range(3):
            result = launcher.run(RunConfig(scenario='default'), out=str(tmp_path / ('r%d' % i)),
                                  quiet=True, plots=False)
            assert result['completed'], (i, result['problems'])
            _every_step_once(result['bag'], n)
            assert result['loss']['total'] == 0 and result['loss']['final'] == n


def test_the_gate_waits_every_flow_every_steps_only():
    gate = flow.AckGate([], every=250)
    assert [k for k in range(1, 1001) if gate.due(k)] == [250, 500, 750, 1000]
    assert not gate.due(0)
    assert gate.acked(0.0) and gate.waits == 1          # no publisher: nothing to wait for
    assert flow.FLOW_EVERY * 4 <= 1000                  # well inside the keep_last depth


def test_use_profile_keeps_a_profile_the_user_set(tmp_path):
    env = {}
    flow.use_profile(env)
    path = env[flow.PROFILE_ENV]
    assert open(path).read() == flow.PROFILE and '<heartbeatPeriod>' in flow.PROFILE
    mine = {flow.PROFILE_ENV: '/my/profile.xml'}
    assert flow.use_profile(mine) == {flow.PROFILE_ENV: '/my/profile.xml'}
    other = {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    assert flow.PROFILE_ENV not in flow.use_profile(other)
