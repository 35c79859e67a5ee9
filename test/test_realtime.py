"""The real-time policy and the run verdict, with real processes.

* the nodes run under SCHED_FIFO at ``realtime_priority`` on every thread (read back from
  the running process with ``os.sched_getscheduler`` of each task);
* where the OS refuses (RLIMIT_RTPRIO 0 and no CAP_SYS_NICE: the capability dropped from
  the bounding set before exec, so even root is refused), one warning per node and the run
  goes on to a complete, scored bag;
* a real-time run whose controller is stopped (SIGSTOP) for 0.15 s is DEGRADED: verdict
  printed first, ``verdict.yaml`` in the run directory, exit status 3;
* a lockstep run is never degraded, even with ``--max-missing 0``.

Nothing here asserts a wall-clock time; waits have generous deadlines (a loaded machine).
"""

import ctypes
import os
import resource
import signal
import subprocess
import sys
import time

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
import pytest
from roofbolter_ros import realtime
from roofbolter_ros.yamlio import load_yaml

PR_CAPBSET_DROP = 24
CAP_SYS_NICE = 23
CAP_IPC_LOCK = 14


def _unprivileged():
    """
    Run in the child before exec: the limits and capabilities of an unprivileged user.

    RLIMIT_RTPRIO and RLIMIT_MEMLOCK 0, CAP_SYS_NICE and CAP_IPC_LOCK gone from the bounding
    set, so even root has neither after exec.
    """
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (0, 0))
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (CAP_SYS_NICE, CAP_IPC_LOCK):
        libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0)


def _can_fifo():
    try:
        out = subprocess.run([sys.executable, '-c', 'import os; os.sched_setscheduler('
                              '0, os.SCHED_FIFO, os.sched_param(1))'], timeout=60)
    except subprocess.TimeoutExpired:
        return False
    return out.returncode == 0


needs_fifo = pytest.mark.skipif(not _can_fifo(), reason='this machine refuses SCHED_FIFO')


def _policies(pid):
    """Return {(policy, priority)} over every thread of process ``pid``."""
    found = set()
    for tid in os.listdir('/proc/%d/task' % pid):
        try:
            found.add(realtime.current(int(tid)))
        except ProcessLookupError:
            continue
    return found


@needs_fifo
@pytest.mark.parametrize('module,args,priority', [
    ('roofbolter_plant.plant_node', ['-p', 'mode:=realtime'], realtime.DEFAULT_PRIORITY),
    ('roofbolter_control.controller_node',
     ['-p', 'realtime_priority:=30', '-p', 'mode:=realtime'], 30),
    ('roofbolter_analysis.recorder_node', ['-p', 'realtime_priority:=20'], 20),
])
def test_a_node_runs_every_thread_under_sched_fifo_at_its_priority(
        tmp_path, module, args, priority):
    if module.endswith('recorder_node'):
        cmd = [sys.executable, '-m', module, '-o', str(tmp_path / 'bag'), '--ros-args'] + args
        log = open(tmp_path / 'rec.log', 'wb')
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True,
                                env=dict(os.environ, PYTHONUNBUFFERED='1'))
        log.close()
        proc.log_path = str(tmp_path / 'rec.log')
    else:
        proc = start_node(module, *args)
    try:
        assert wait_for_text(proc, 'real-time policy: SCHED_FIFO', timeout=120), output(proc)
        # the process and every one of its threads (DDS's receive threads included)
        assert realtime.current(proc.pid) == ('SCHED_FIFO', priority)
        assert _policies(proc.pid) == {('SCHED_FIFO', priority)}
        assert len(os.listdir('/proc/%d/task' % proc.pid)) > 3
    finally:
        assert stop(proc, timeout=60) == 0, output(proc)


def test_a_lockstep_plant_and_priority_0_leave_the_policy_alone():
    plant = start_node('roofbolter_plant.plant_node')                  # lockstep
    ctrl = start_node('roofbolter_control.controller_node', '-p', 'realtime_priority:=0',
                      '-p', 'mode:=realtime')
    lockstep_ctrl = start_node('roofbolter_control.controller_node', '-r', '__ns:=/other')
    try:
        assert wait_for_text(plant, 'real-time policy: off (lockstep mode', timeout=120), \
            output(plant)
        assert wait_for_text(lockstep_ctrl, 'real-time policy: off (lockstep mode',
                             timeout=120), output(lockstep_ctrl)
        assert wait_for_text(ctrl, 'ready', timeout=120), output(ctrl)
        assert _policies(plant.pid) == {('SCHED_OTHER', 0)}
        assert _policies(ctrl.pid) == {('SCHED_OTHER', 0)}
        assert _policies(lockstep_ctrl.pid) == {('SCHED_OTHER', 0)}
        assert 'real-time policy' not in output(ctrl)
    finally:
        assert stop(plant, timeout=60) == 0, output(plant)
        assert stop(ctrl, timeout=60) == 0, output(ctrl)
        assert stop(lockstep_ctrl, timeout=60) == 0, output(lockstep_ctrl)


def test_a_priority_outside_0_99_ends_the_node_with_one_line():
    proc = start_node('roofbolter_control.controller_node', '-p', 'realtime_priority:=100')
    try:
        proc.wait(120)
    finally:
        stop(proc)
    text = output(proc)
    assert proc.returncode == 2, text
    assert 'Traceback' not in text
    assert [line for line in text.splitlines() if 'error' in line and
            'realtime_priority' in line], text


def _run_scenario(tmp_path, *args, preexec=None, timeout=400):
    out = tmp_path / 'run'
    cmd = [sys.executable, '-m', 'roofbolter_analysis.launcher', '--out', str(out),
           '--quiet', '--no-plots'] + list(args)
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          preexec_fn=preexec)
    return proc, out


def _log(out, name):
    with open(out / (name + '.log'), 'rb') as f:
        return f.read().decode(errors='replace')


def test_where_the_os_refuses_each_node_warns_once_and_the_run_goes_on(tmp_path):
    proc, out = _run_scenario(tmp_path, '--realtime', '--scenario', 'step', '--lock-memory',
                              preexec=_unprivileged)
    # without SCHED_FIFO a real-time run on a loaded machine may be DEGRADED (3) or even
    # lose messages (1, the bag says so); it runs to its end either way, no node fails
    assert proc.returncode in (0, 1, 3), proc.stdout + proc.stderr
    assert 'exited with status' not in proc.stderr and 'not started' not in proc.stderr
    assert proc.stdout.splitlines()[0].startswith('verdict: ')
    for name in ('plant', 'controller', 'recorder'):
        text = _log(out, name)
        refused = [line for line in text.splitlines() if 'real-time policy refused' in line]
        assert len(refused) == 1, text
        assert 'ulimit -r' in refused[0] and 'CAP_SYS_NICE' in refused[0]
        assert 'RLIMIT_RTPRIO is 0' in refused[0]
        unlocked = [line for line in text.splitlines() if 'lock_memory refused' in line]
        assert len(unlocked) == 1, text
        assert 'ulimit -l' in unlocked[0] and 'CAP_IPC_LOCK' in unlocked[0]
        assert 'Traceback' not in text
    assert 'scenario finished: 1000 steps' in _log(out, 'plant')


def _find(pattern, timeout=120.0):
    """Return the pid of the process whose command line holds every string of ``pattern``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for pid in os.listdir('/proc'):
            if not pid.isdigit():
                continue
            try:
                with open('/proc/%s/cmdline' % pid, 'rb') as f:
                    cmd = f.read().decode(errors='replace')
            except OSError:
                continue
            if all(p in cmd for p in pattern):
                return int(pid)
        time.sleep(0.05)
    return None


def test_a_real_time_run_whose_controller_stops_for_0_15_s_is_degraded_exit_3(tmp_path):
    ns = '/degrade%d' % os.getpid()
    out = tmp_path / 'run'
    cmd = [sys.executable, '-m', 'roofbolter_analysis.launcher', '--out', str(out), '--quiet',
           '--no-plots', '--realtime', '--duration', '6', '--namespace', ns]
    launcher = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stopped = False
    try:
        pid = _find(['roofbolter_control.controller_node', '__ns:=' + ns])
        assert pid is not None
        deadline = time.monotonic() + 200
        while time.monotonic() < deadline and launcher.poll() is None:
            try:
                if 'running' in _log(out, 'plant'):
                    break
            except OSError:
                pass
            time.sleep(0.05)
        time.sleep(0.5)
        os.kill(pid, signal.SIGSTOP)
        stopped = True
        time.sleep(0.15)        # 75 steps: far from the queues' 1000, nothing is lost
        os.kill(pid, signal.SIGCONT)
        stopped = False
        stdout, stderr = launcher.communicate(timeout=400)
    finally:
        if stopped:
            os.kill(pid, signal.SIGCONT)
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGINT)
            launcher.wait(60)
    assert launcher.returncode == 3, stdout + stderr
    assert stdout.splitlines()[0].startswith('verdict: DEGRADED (missing commands'), stdout
    assert 'DEGRADED' in stderr
    v = load_yaml(out / 'verdict.yaml', ValueError)
    assert v['verdict'] == 'DEGRADED' and v['mode'] == 'realtime'
    assert v['steps'] == 3000
    # 0.15 s without the controller at h = 2 ms: 75 steps in one gap (2.5 % of 3000; 0.4 s let
    # the drill slow so far that the loss-of-control monitor rightly failed the run, exit 1)
    assert v['missing_share'] > 0.01 and v['missing_commands'] >= v['longest_missing_run']
    assert v['longest_missing_run'] >= 50
    assert v['longest_gap'] == pytest.approx(v['longest_missing_run'] * 0.002)
    assert v['timeouts'] >= 1
    assert 'verdict: DEGRADED' in _log(out, 'plant')


def test_a_lockstep_run_is_never_degraded_even_with_max_missing_0(tmp_path):
    proc, out = _run_scenario(tmp_path, '--scenario', 'step', '--max-missing', '0')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.splitlines()[0].startswith('verdict: OK: missing 0.000 %')
    v = load_yaml(out / 'verdict.yaml', ValueError)
    assert v['verdict'] == 'OK' and v['mode'] == 'lockstep' and v['steps'] == 1000
    assert v['missing_commands'] == 0 and v['reasons'] == []


@pytest.mark.parametrize('args', [['--realtime-priority', '5'],
                                  ['--realtime', '--realtime-priority', '100'],
                                  ['--realtime', '--max-missing', 'nan'],
                                  ['--realtime', '--max-missing', '1.5'],
                                  ['--lock-memory']])
def test_bad_policy_arguments_exit_2_with_one_line(tmp_path, args):
    proc, out = _run_scenario(tmp_path, *args, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith('run_scenario: error: ')
    assert not out.exists()


def test_help_documents_the_exit_statuses():
    proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', '--help'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    text = ' '.join(proc.stdout.split())
    for words in ('0 the scenario ran to its end', '1 failed, lossy or timed out',
                  '2 bad arguments', '3 DEGRADED', '130: Ctrl-C', '--realtime-priority N',
                  '--max-missing F'):
        assert words in text, text
