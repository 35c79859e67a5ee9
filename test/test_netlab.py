"""The two-host test bed (issue 19): namespaces, loss, clean-up, and runs over a lossy link.

Root is needed (CI runs as root); a missing capability fails the test with the bed's one-line
reason (NetlabError names it), it never passes silently.
"""

import dataclasses
import select
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from rclpy.qos import ReliabilityPolicy
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import bench_net
from roofbolter_analysis import netlab
from roofbolter_analysis.launch_check import step_topics
from roofbolter_ros import qos

STEP_TOPICS = step_topics()


def _tc(bed, role):
    return subprocess.run(['ip', 'netns', 'exec', bed.ns[role], 'tc', 'qdisc', 'show', 'dev',
                           bed.link[role]], capture_output=True, text=True, check=True).stdout


def _nft(bed):
    return subprocess.run(['ip', 'netns', 'exec', bed.ns['controller'], 'nft', 'list',
                           'ruleset'], capture_output=True, text=True, check=True).stdout


def _everything(prefix):
    """Every namespace, link (in the root namespace) and process name that has ``prefix``."""
    left = [n for n in netlab.namespaces() if n.startswith(prefix)]
    left += [n for n in netlab.links() if n.startswith(prefix)]
    return left


def test_the_bed_builds_what_it_names_and_removes_it_even_after_an_error():
    with pytest.raises(RuntimeError, match='inside the bed'):
        with netlab.Bed(loss=5.0, rate=10e6) as bed:
            assert sorted(_everything(bed.prefix)) == sorted(bed.ns.values())
            assert 'udp numgen random mod 1000000 < 50000' in _nft(bed)
            for role in netlab.ROLES:
                assert 'tbf' in _tc(bed, role) and 'rate 10Mbit' in _tc(bed, role)
                addr = subprocess.run(['ip', '-n', bed.ns[role], '-o', 'addr', 'show',
                                       bed.link[role]], capture_output=True, text=True,
                                      check=True).stdout
                assert '%s/30' % bed.address[role] in addr
            assert bed.describe().count(bed.prefix) >= 4
            raise RuntimeError('inside the bed')
    assert _everything(bed.prefix) == []
    assert bed.leftovers() == []


def test_a_bed_whose_owner_is_killed_is_removed_by_its_guardian():
    code = ('import sys, time\n'
            'from roofbolter_analysis import netlab\n'
            'bed = netlab.Bed(loss=1.0)\n'
            'bed.open()\n'
            'print(bed.prefix, flush=True)\n'
            'time.sleep(120)\n')
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    try:
        prefix = proc.stdout.readline().strip()
        assert prefix.startswith(netlab.PREFIX), prefix
        assert len(_everything(prefix)) == 2
        proc.send_signal(signal.SIGKILL)            # no clean-up code of the owner runs
        proc.wait(30)
        deadline = time.monotonic() + 30
        while _everything(prefix) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _everything(prefix) == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()


def test_ctrl_c_of_netlab_up_removes_the_bed():
    proc = subprocess.Popen([sys.executable, '-m', 'roofbolter_analysis.netlab', 'up',
                             '--loss', '2', '--rate', '5M'], stdout=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        assert first.startswith('netlab: namespaces '), first
        prefix = first.split()[2][:-1]
        assert len(_everything(prefix)) == 2
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=30)[0]
        assert proc.returncode == 0, rest
        assert 'removed %s' % prefix in rest
        assert _everything(prefix) == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_loss_rule_drops_udp_at_the_controller_host_and_counts_each_drop():
    sent = 3000
    with netlab.Bed(loss=5.0) as bed:
        with bed.inside('controller'):
            rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            rx.bind((netlab.CONTROLLER_ADDRESS, 0))
        port = rx.getsockname()[1]
        with bed.inside('plant'):
            tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        received = 0
        try:
            for i in range(sent):
                tx.sendto(b'%d' % i, (netlab.CONTROLLER_ADDRESS, port))
                while select.select([rx], [], [], 0)[0]:
                    rx.recv(64)
                    received += 1
            while select.select([rx], [], [], 0.5)[0]:
                rx.recv(64)
                received += 1
            dropped = bed.dropped()
        finally:
            rx.close()
            tx.close()
    # every datagram is received or counted by the rule; 5 % of 3000 is 150 +- 12 (1 sd)
    assert received + dropped == sent
    assert 75 <= dropped <= 225, dropped


def test_bad_bed_arguments_are_one_line_errors():
    for kwargs, text in (({'loss': float('nan')}, 'loss'), ({'loss': 101}, 'loss'),
                         ({'rate': 'fast'}, 'rate'), ({'rate': '1'}, 'rate'),
                         ({'direction': 'sideways'}, 'direction'), ({'delay': -1}, 'delay')):
        with pytest.raises(netlab.NetlabError, match=text):
            netlab.Bed(**kwargs)
    assert netlab.parse_rate('10M') == 10e6 and netlab.parse_rate('2.5e6') == 2.5e6
    for argv in (['--loss', '5'], ['--two-hosts', '--loss', '150'],
                 ['--two-hosts', '--rate', 'abc']):
        done = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher'] + argv,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2, (argv, done.stderr)
        assert 'Traceback' not in done.stderr and 'error:' in done.stderr


def test_the_control_path_readers_are_best_effort_latest_value_in_real_time_only():
    lock = qos.stream_reader_qos('lockstep')
    assert (lock.reliability, lock.depth) == (ReliabilityPolicy.RELIABLE, 1000)
    rt = qos.stream_reader_qos('realtime')
    assert (rt.reliability, rt.depth) == (ReliabilityPolicy.BEST_EFFORT, 1)
    assert qos.stream_reader_qos('realtime', depth=1000).depth == 1000
    assert qos.stream_reader_qos('realtime', 'reliable_tuned').reliability == \
        ReliabilityPolicy.RELIABLE
    assert qos.stream_reader_qos('realtime', 'reliable').depth == 1000
    with pytest.raises(ValueError, match='ROOFBOLTER_REALTIME_QOS'):
        qos.realtime_option({qos.REALTIME_QOS_ENV: 'fastest'})
    with pytest.raises(ValueError):
        qos.stream_reader_qos('sometimes')


def _messages(path):
    out = {}
    for topic, _, _, msg in bagmod.read_bag(path, topics=STEP_TOPICS):
        if hasattr(msg, 'epoch'):
            assert msg.epoch > 0
            msg.epoch = 0                   # the wall time the plant started
        if topic.endswith('controller_state'):
            msg.compute_time = 0.0          # the wall time an update took
        out.setdefault(topic, []).append(dataclasses.astuple(msg))
    return out


def test_lockstep_over_two_hosts_at_5_percent_loss_equals_the_one_host_run(tmp_path):
    # each run in a process of its own, as a user starts run_scenario (netlab.placement)
    # 3 s of the default scenario: the setpoint of step 0 and a change at step 1446
    one = bench_net.run_cli(str(tmp_path / 'one'), duration=3.0)
    two = bench_net.run_cli(str(tmp_path / 'two'), duration=3.0, two_hosts=True, loss=5.0)
    assert one['code'] == 0, one['output'][-2000:]
    assert two['code'] == 0, two['output'][-2000:]
    assert two['dropped'] > 0                       # the link really lost datagrams
    a, b = _messages(one['bag']), _messages(two['bag'])
    n = one['total_steps'] + 1
    for topic in STEP_TOPICS:
        assert len(a[topic]) == n, topic
        assert a[topic] == b[topic], topic
    assert bench_net._scores(one['bag']).indices == bench_net._scores(two['bag']).indices


@pytest.mark.parametrize('loss', [1.0, 5.0])
def test_real_time_over_a_lossy_link_loses_one_step_per_lost_sample_not_a_cascade(tmp_path,
                                                                                  loss):
    # 3 s of the default scenario (1500 steps of 2 ms) with the controller on the other host,
    # run side by side (same moment, same machine load) with the readers before issue 19
    # (reliable keep_last 1000). A cascade (a lost or late sample holding back the later
    # ones) shows as commands that arrive N = 5 steps too late: stale. Measured
    # (docs/two-hosts.md, 10000 steps at load 10-18): latest-value readers 0-17 stale,
    # 11-44 % of the steps without a command; the old readers 683-6835 stale, 30-79 %. A
    # 1500-step test at load 15 had 78 stale (5.2 %) with the latest-value readers.
    runs = {}

    def run(option):
        runs[option] = bench_net.run_cli(str(tmp_path / option), realtime=True, duration=3.0,
                                         two_hosts=True, loss=loss,
                                         env=bench_net.option_env(option))
    threads = [threading.Thread(target=run, args=(o,)) for o in ('best_effort', 'reliable')]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    res, old = runs['best_effort'], runs['reliable']
    total = res['total_steps']
    for r in (res, old):
        assert r['status'] is not None and r['status'].step == total, r['output'][-2000:]
        assert r['dropped'] > 0
    # 3: DEGRADED (more than --max-missing of the steps without a command); the gaps of the
    # controller's topics are its unanswered steps, not losses (not 1); the old readers'
    # backlog may also overflow the recorder's queues (1)
    assert res['code'] in (0, 3), res['output'][-2000:]
    assert old['code'] in (0, 1, 3), old['output'][-2000:]
    st = res['status']
    assert st.stale_commands <= 0.15 * total, st
    assert st.missing_commands <= 0.75 * total, st
    # under the real-time policy (SCHED_FIFO, run_scenario --realtime's default since issue 16)
    # the old readers cascade much less than without it (measured: 25 stale against the
    # latest-value readers' 0, at 1 % loss, quiet machine): the new readers are never worse
    assert st.stale_commands <= old['status'].stale_commands, (old['status'], st)
    # the recorder records what arrives and counts what did not: per topic, messages +
    # missing steps = every step 0..N
    for topic in STEP_TOPICS:
        if topic == '/clock':
            continue
        held = res['counts'].get(topic, 0)
        assert held + res['loss']['missing'].get(topic, 0) == total + 1, (topic, res['loss'])


def test_the_controller_refuses_an_unknown_mode_with_one_line():
    done = subprocess.run([sys.executable, '-m', 'roofbolter_control.controller_node',
                           '--ros-args', '-p', 'mode:=fast'], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2, done.stderr
    lines = (done.stdout + done.stderr).strip().splitlines()
    assert lines[-1].startswith('controller_node: error: mode: must be one of'), lines
    assert 'Traceback' not in done.stderr


def test_ctrl_c_of_a_two_host_run_stops_the_nodes_and_removes_the_bed(tmp_path):
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'roofbolter_analysis.launcher', '--no-plots',
                             '--out', str(out), '--two-hosts', '--loss', '1'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        plant_log = out / 'plant.log'
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if plant_log.exists() and b'running' in plant_log.read_bytes():
                break
            time.sleep(0.05)
        prefixes = [n[:-1] for n in netlab.namespaces()
                    if n.startswith('%s%xx' % (netlab.PREFIX, proc.pid))]
        assert len(prefixes) == 2 and prefixes[0] == prefixes[1], prefixes
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        text = proc.communicate(timeout=120)[0].decode(errors='replace')
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, text[-2000:]          # 128 + SIGINT, one line
    assert 'incomplete' in text
    assert _everything(prefixes[0]) == []
    ps = subprocess.run(['ps', '-eo', 'args'], capture_output=True, text=True).stdout
    assert str(out) not in ps
    counts = {t: i.message_count for t, i in bagmod.bag_info(str(out / 'bag')).topics.items()}
    assert counts['/roofbolter/measured_speed'] > 10
