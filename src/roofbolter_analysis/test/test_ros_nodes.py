# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The recorder and replay nodes as real processes (own ROS_DOMAIN_ID, see conftest)."""

import json
import signal
import subprocess
import sys
import time

import conftest
from conftest import requires_ros
from conftest import wait_for
import pytest
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import bag_repair
from roofbolter_analysis import msgdefs
from roofbolter_analysis import topics as tp
from roofbolter_analysis import writer as writermod

pytestmark = requires_ros

STREAMS = (tp.MEASURED_SPEED, tp.VALVE_COMMAND, tp.PLANT_TRUTH, tp.CONTROLLER_STATE, tp.CLOCK)


def start_recorder(bag, env, *extra):
    out = open(f'{bag}.out', 'w')
    err = open(f'{bag}.err', 'w')
    proc = subprocess.Popen(conftest.command('recorder') + ['-o', str(bag), *extra], env=env,
                            stdout=out, stderr=err, stdin=subprocess.DEVNULL)
    out.close()
    err.close()
    return proc


def recorder_output(bag):
    with open(f'{bag}.out') as f:
        out = f.read()
    with open(f'{bag}.err') as f:
        err = f.read()
    return out, err


def publish(env, steps, rate=2000.0, finish=True, timeout=180, namespace=None):
    argv = [sys.executable, str(conftest.TEST_DIR / 'burst_publisher.py'), '--steps',
            str(steps), '--rate', str(rate)]
    if not finish:
        argv.append('--no-finish')
    if namespace:
        argv += ['--namespace', namespace]
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().split('\n')[-1])
    assert report['acked'], 'the publisher did not get every message acknowledged'
    return report


def stop(proc, sig=signal.SIGTERM, timeout=30):
    if proc.poll() is None:
        proc.send_signal(sig)
    return proc.wait(timeout=timeout)


def scanned_counts(mcap_file):
    """Messages per topic already on disk in a (possibly unfinished) .mcap."""
    if not mcap_file.exists() or mcap_file.stat().st_size < 64:
        return {}
    try:
        found = bag_repair.scan(mcap_file)
    except bagmod.BagError:        # not even the Header on disk yet
        return {}
    return {found.channels[cid].topic: n for cid, n in found.counts.items()}


def check_time_conventions(bag, wall_from=None, wall_to=None):
    """Check rosbag2's conventions on a bag and return its raw messages.

    Log times non-decreasing over the file, sequence 0; on a wall-clock recording on one host
    (`wall_from`/`wall_to` given, ns), wall_from <= publish time <= log time <= wall_to.
    """
    raw = list(bagmod.read_raw(bag))
    logs = [m.log_time for m in raw]
    assert logs == sorted(logs)
    assert {m.sequence for m in raw} == {0}
    if wall_from is not None:
        assert all(wall_from <= m.publish_time <= m.log_time <= wall_to for m in raw)
    return raw


def test_records_everything_of_a_fast_run(tmp_path, env):
    """10000 steps of each kind at 500 steps/s (3000 msg/s): the bag has all of them."""
    bag = tmp_path / 'run'
    started = time.time_ns()
    rec = start_recorder(bag, env)
    try:
        # real time's rate at h = 2 ms, no flow control (lockstep runs have it): on a loaded
        # machine 1000 steps/s overflowed the 1000-deep queues (9660 of 10000 recorded)
        report = publish(env, 10000, rate=500.0)
        code = rec.wait(timeout=120)  # stop_on_finished: it ends on its own after draining
    finally:
        stop(rec, signal.SIGKILL)
    out, err = recorder_output(bag)
    assert code == 0, err
    info = bagmod.bag_info(bag)
    counts = {name: t.message_count for name, t in info.topics.items()}
    for name, sent in report['counts'].items():
        assert counts.get(name) == sent, (name, counts, report)
    assert counts[tp.PLANT_TRUTH] == 10000 and counts[tp.PLANT_STATUS] == 2
    assert f'{tp.PLANT_TRUTH}: 10000' in out and 'closed' in out
    # log time = wall receive time, publish time = the publisher's send time; the header
    # stamps (what the scores read) stay simulated time k * 1 ms
    check_time_conventions(bag, started, time.time_ns())
    stamps = [msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
              for _, _, _, msg in bagmod.read_bag(bag, [tp.PLANT_TRUTH])]
    assert stamps == [k * 1_000_000 for k in range(10000)]
    steps = [msg.step for _, _, _, msg in bagmod.read_bag(bag, [tp.CONTROLLER_STATE])]
    assert steps == list(range(10000))
    assert json.loads(info.custom_data['recorder_missing_steps']) == dict.fromkeys(
        (tp.MEASURED_SPEED, tp.VALVE_COMMAND, tp.PLANT_TRUTH, tp.CONTROLLER_STATE, tp.CLOCK), 0)
    assert info.custom_data['recorder_final_step'] == '9999'
    assert info.custom_data['recorder_finished'] == 'true'
    assert started <= info.start_ns <= info.end_ns <= time.time_ns()
    # offered QoS and type hashes as the graph reported them
    pt = info.topics[tp.PLANT_TRUTH]
    assert pt.offered_qos_profiles[0]['reliability'] == 'reliable'
    assert pt.type_description_hash == msgdefs.installed_type_hash(tp.PLANT_TRUTH_TYPE)
    latched = info.topics[tp.ACTIVE_SETPOINT].offered_qos_profiles[0]
    assert latched['durability'] == 'transient_local'
    # the other readers agree
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader
    with open(info.files[0], 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == info.message_count
    with Reader(bag) as r:
        assert r.message_count == info.message_count


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_closes_the_bag(tmp_path, env, sig):
    bag = tmp_path / 'run'
    rec = start_recorder(bag, env, '--no-stop-on-finished')
    try:
        report = publish(env, 500, rate=2000.0, finish=True)
        assert rec.poll() is None  # FINISHED does not stop it with --no-stop-on-finished
        code = stop(rec, sig)
    finally:
        stop(rec, signal.SIGKILL)
    out, err = recorder_output(bag)
    assert code == 0, err
    assert 'Traceback' not in err
    assert 'closed' in out
    info = bagmod.bag_info(bag)  # complete: summary and metadata.yaml
    for name, sent in report['counts'].items():
        assert info.topics[name].message_count == sent
    assert (bag / 'metadata.yaml').exists()


def test_sigkill_then_recover(tmp_path, env):
    bag = tmp_path / 'run'
    mcap_file = bag / 'run_0.mcap'
    rec = start_recorder(bag, env)
    try:
        publish(env, 2000, rate=2000.0, finish=False)
        # everything acknowledged; wait (bounded) until the recorder has put it on disk
        wait_for(lambda: all(scanned_counts(mcap_file).get(t) == 2000 for t in STREAMS),
                 timeout=30, what='2000 messages per topic on disk')
        rec.send_signal(signal.SIGKILL)
        assert rec.wait(timeout=30) == -signal.SIGKILL
    finally:
        stop(rec, signal.SIGKILL)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(bagmod.BagError, match='recover'):
        bagmod.bag_info(bag)
    proc = subprocess.run(conftest.command('recover') + [str(bag)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    info = bagmod.bag_info(bag)
    assert f'recovered {info.message_count} messages' in proc.stdout
    assert info.message_count >= 10002  # + /parameter_events of the publisher, if heard
    for name in STREAMS:
        assert info.topics[name].message_count == 2000
    assert info.topics[tp.ACTIVE_SETPOINT].message_count == 1
    assert (bag / 'run_0.mcap.damaged').exists()
    steps = [msg.step for _, _, _, msg in bagmod.read_bag(bag, [tp.PLANT_TRUTH])]
    assert steps == list(range(2000))
    # the loss account, recounted from what the bag holds: nothing missing
    assert json.loads(info.custom_data['recorder_missing_steps']) == dict.fromkeys(STREAMS, 0)
    assert info.custom_data['recorder_final_step'] == '1999'
    proc = subprocess.run(conftest.command('recover') + [str(bag)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and 'nothing to rebuild' in proc.stdout


def test_sigkill_mid_run_keeps_a_clean_prefix(tmp_path, env):
    bag = tmp_path / 'run'
    mcap_file = bag / 'run_0.mcap'
    rec = start_recorder(bag, env)
    pub = subprocess.Popen([sys.executable, str(conftest.TEST_DIR / 'burst_publisher.py'),
                            '--steps', '20000', '--rate', '2000', '--no-finish'], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: scanned_counts(mcap_file).get(tp.PLANT_TRUTH, 0) >= 1000,
                 timeout=60, what='a first part of the run on disk')
        rec.send_signal(signal.SIGKILL)
        rec.wait(timeout=30)
    finally:
        stop(rec, signal.SIGKILL)
        stop(pub, signal.SIGKILL)
    report = bag_repair.recover_bag(bag)
    assert report.repaired_files == ['run_0.mcap']
    for name in STREAMS:
        msgs = list(bagmod.read_raw(bag, [name]))
        assert 1000 <= len(msgs) < 20000
        assert [m.log_time for m in msgs] == sorted(m.log_time for m in msgs)
        assert [msgdefs.read_stamp_ns(m.data) for m in msgs] == [
            k * 1_000_000 for k in range(len(msgs))]


def _stamped(cls, ns, **fields):
    from rclpy.serialization import serialize_message
    msg = cls()
    for key, value in fields.items():
        setattr(msg, key, value)
    stamp = msg.header.stamp if hasattr(msg, 'header') else msg.stamp
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
    return serialize_message(msg)


def _single():
    """Return the executor parameter whose callbacks get rclpy's MessageInfo."""
    from rclpy.parameter import Parameter
    return Parameter('executor', value='single')


def _info(received, source=None):
    """Return the rclpy MessageInfo of a message received at `received` (ns)."""
    return {'source_timestamp': max(received - 1, 0) if source is None else source,
            'received_timestamp': received, 'publication_sequence_number': 1,
            'reception_sequence_number': None}


def test_recorder_log_times_wall_clock(tmp_path, ros_context):
    """Real time: log = received_timestamp (never decreasing), publish = source_timestamp."""
    from rcl_interfaces.msg import ParameterEvent
    from roofbolter_analysis.recorder_node import RecorderNode
    from roofbolter_msgs.msg import PlantStatus
    from roofbolter_msgs.msg import PlantTruth
    node = RecorderNode(bag_path=str(tmp_path / 'b'),
                        topics=[tp.PLANT_TRUTH, tp.PARAMETER_EVENTS, tp.PLANT_STATUS,
                                tp.SETPOINT],
                        context=ros_context, parameter_overrides=[_single()])
    try:
        cb = {name: e.subscription.callback for name, e in node.recorded.items()}
        cb[tp.PARAMETER_EVENTS](_stamped(ParameterEvent, 5, node='/x'), _info(1000, 900))
        cb[tp.PLANT_TRUTH](_stamped(PlantTruth, 0, step=0), _info(2000, 1500))
        cb[tp.PLANT_TRUTH](_stamped(PlantTruth, 1_000_000, step=1), _info(1900, 1800))
        cb[tp.PLANT_STATUS](_stamped(PlantStatus, 1_000_000, state=PlantStatus.STATE_FINISHED),
                            _info(3000, 2999))
        assert node.finished_at is not None
        node.drain_quiet = 0.0
        assert node.finished()
    finally:
        node.destroy_node()
    raw = list(bagmod.read_raw(tmp_path / 'b'))
    assert [(m.topic, m.log_time, m.publish_time, m.sequence) for m in raw] == [
        (tp.PARAMETER_EVENTS, 1000, 900, 0), (tp.PLANT_TRUTH, 2000, 1500, 0),
        (tp.PLANT_TRUTH, 2000, 1800, 0), (tp.PLANT_STATUS, 3000, 2999, 0)]
    info = bagmod.bag_info(tmp_path / 'b')
    assert info.topics[tp.SETPOINT].message_count == 0     # listed with 0 messages
    meta = (tmp_path / 'b' / 'metadata.yaml').read_text()
    assert tp.SETPOINT in meta
    from mcap.reader import make_reader
    with open(info.files[0], 'rb') as f:
        channels = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert channels == {tp.PARAMETER_EVENTS, tp.PLANT_TRUTH, tp.PLANT_STATUS, tp.SETPOINT}


def test_a_backlog_still_arriving_after_finished_is_drained(tmp_path, ros_context):
    """drain_timeout counts from the last per-step message, not from FINISHED alone."""
    from roofbolter_analysis.recorder_node import RecorderNode
    from roofbolter_msgs.msg import PlantStatus
    from roofbolter_msgs.msg import PlantTruth
    node = RecorderNode(bag_path=str(tmp_path / 'b'), topics=[tp.PLANT_TRUTH, tp.PLANT_STATUS],
                        context=ros_context, parameter_overrides=[_single()])
    try:
        cb = {name: e.subscription.callback for name, e in node.recorded.items()}
        cb[tp.PLANT_STATUS](_stamped(PlantStatus, 2_000_000, state=PlantStatus.STATE_FINISHED,
                                     step=2), _info(1000, 1000))
        node.drain_quiet = node.drain_timeout = 5.0
        node.finished_at -= 60.0               # FINISHED came a minute ago ...
        cb[tp.PLANT_TRUTH](_stamped(PlantTruth, 0, step=0), _info(2000, 2000))
        assert not node.finished()             # ... but step 0 has just arrived: keep draining
        node.last_step_rx -= 6.0               # no per-step message for 6 s > drain_timeout
        node.last_stream_rx -= 1.0
        assert node.finished()
    finally:
        node.destroy_node()


def test_recorder_log_times_sim_time(tmp_path, ros_context):
    """use_sim_time: log = the recorder's ROS clock (simulated), publish = source stamp."""
    from rclpy.parameter import Parameter
    from rclpy.time import Time
    from roofbolter_analysis.recorder_node import RecorderNode
    from roofbolter_msgs.msg import PlantTruth
    node = RecorderNode(bag_path=str(tmp_path / 'b'), topics=[tp.PLANT_TRUTH],
                        context=ros_context,
                        parameter_overrides=[Parameter('use_sim_time', value=True),
                                             _single()])
    try:
        cb = node.recorded[tp.PLANT_TRUTH].subscription.callback
        clock = node.get_clock()
        cb(_stamped(PlantTruth, 0, step=0), _info(10**18))     # before any /clock: 0
        clock.set_ros_time_override(Time(nanoseconds=2_000_000))
        cb(_stamped(PlantTruth, 1, step=1), _info(10**18 + 5))
        clock.set_ros_time_override(Time(nanoseconds=1_000_000))   # a clock going back
        cb(_stamped(PlantTruth, 2, step=2), _info(10**18 + 9))
    finally:
        node.destroy_node()
    raw = list(bagmod.read_raw(tmp_path / 'b'))
    assert [(m.log_time, m.publish_time) for m in raw] == [
        (0, 10**18 - 1), (2_000_000, 10**18 + 4), (2_000_000, 10**18 + 8)]


def test_recorder_counts_missing_steps(tmp_path, ros_context, capfd):
    from roofbolter_analysis.recorder_node import RecorderNode
    from roofbolter_msgs.msg import ControllerState
    from roofbolter_msgs.msg import PlantTruth
    node = RecorderNode(bag_path=str(tmp_path / 'b'), context=ros_context,
                        parameter_overrides=[_single()],
                        topics=[tp.PLANT_TRUTH, tp.CONTROLLER_STATE])
    try:
        cb = {name: e.subscription.callback for name, e in node.recorded.items()}
        for k in (0, 1, 4, 5):
            cb[tp.PLANT_TRUTH](_stamped(PlantTruth, k, step=k, stratum='coal'), _info(k))
        cb[tp.CONTROLLER_STATE](_stamped(ControllerState, 2, step=2, algorithm='adrc'),
                                _info(2))
    finally:
        node.destroy_node()
    info = bagmod.bag_info(tmp_path / 'b')
    # no FINISHED: truth (the plant's) should hold 0..5, the controller state 0..4
    assert json.loads(info.custom_data['recorder_missing_steps']) == {
        tp.PLANT_TRUTH: 2, tp.CONTROLLER_STATE: 4}
    assert info.custom_data['recorder_final_step'] == '5'
    assert '2 steps missing on /roofbolter/plant_truth' in capfd.readouterr().err


def test_recorder_counts_the_tail_and_ignores_impossible_steps(tmp_path, ros_context):
    from roofbolter_analysis.recorder_node import RecorderNode
    from roofbolter_msgs.msg import PlantStatus
    from roofbolter_msgs.msg import PlantTruth
    from roofbolter_msgs.msg import RotationMeasurement
    node = RecorderNode(bag_path=str(tmp_path / 'b'), context=ros_context,
                        parameter_overrides=[_single()],
                        topics=[tp.PLANT_TRUTH, tp.MEASURED_SPEED, tp.PLANT_STATUS])
    try:
        cb = {name: e.subscription.callback for name, e in node.recorded.items()}
        for k in range(4):
            cb[tp.PLANT_TRUTH](_stamped(PlantTruth, k, step=k, stratum='coal'), _info(k))
            cb[tp.MEASURED_SPEED](_stamped(RotationMeasurement, k, step=k, epoch=7), _info(k))
        cb[tp.MEASURED_SPEED](_stamped(RotationMeasurement, 4, step=2**64 - 1, epoch=7),
                              _info(4))
        cb[tp.MEASURED_SPEED](_stamped(RotationMeasurement, 4, step=3, epoch=7), _info(4))
        for k in range(4, 10):
            cb[tp.MEASURED_SPEED](_stamped(RotationMeasurement, k, step=k, epoch=7), _info(k))
        assert not node.tally.complete()
        cb[tp.PLANT_STATUS](_stamped(PlantStatus, 9, state=PlantStatus.STATE_FINISHED,
                                     step=9, total_steps=9, period=1e-3), _info(9))
        assert not node.tally.complete()   # truth 4..9 never came: the tail
    finally:
        node.destroy_node()
    custom = bagmod.bag_info(tmp_path / 'b').custom_data
    assert json.loads(custom['recorder_missing_steps']) == {tp.PLANT_TRUTH: 6,
                                                            tp.MEASURED_SPEED: 0}
    assert json.loads(custom['recorder_unexpected_steps']) == {tp.MEASURED_SPEED: 1}
    assert json.loads(custom['recorder_repeated_steps']) == {tp.MEASURED_SPEED: 1}
    assert custom['recorder_final_step'] == '9'


def test_recorder_refuses_existing_bag(tmp_path, env):
    bag = tmp_path / 'run'
    bag.mkdir()
    (bag / 'x').write_text('taken')
    rec = start_recorder(bag, env)
    assert rec.wait(timeout=60) == 2
    _, err = recorder_output(bag)
    assert 'not empty' in err and 'Traceback' not in err


# -- replay --------------------------------------------------------------------------------
def _replay_bag(path, n=120):
    import synth
    s = synth.store(tp.PLANT_TRUTH_TYPE, tp.CONTROLLER_STATE_TYPE)
    sp = synth.store(tp.SPEED_SETPOINT_TYPE)
    setpoint = synth.serialize(sp, tp.SPEED_SETPOINT_TYPE, speed=12.0, source='scenario')
    latched = [{'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
                'durability': 'transient_local'}]
    stream = [{'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
               'durability': 'volatile'}]
    with writermod.BagWriter(path) as w:
        hs = w.add_topic(tp.SETPOINT, tp.SPEED_SETPOINT_TYPE, latched)
        ht = w.add_topic(tp.PLANT_TRUTH, tp.PLANT_TRUTH_TYPE, stream)
        hc = w.add_topic(tp.CONTROLLER_STATE, tp.CONTROLLER_STATE_TYPE, stream)
        w.write(hs, 0, setpoint)
        for k in range(n):
            ns = k * 1_000_000
            w.write(ht, ns, synth.plant_truth(s, k, ns, speed=k * 0.5))
            w.write(hc, ns, synth.controller_state(s, k, ns, x_d1=k * 0.25))
    return path


def _subscribe(ros_context, topics):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from roofbolter_ros import node as rosnode
    from roofbolter_ros import qos as rosqos
    node = rclpy.create_node('replay_check', context=ros_context)
    received = {name: [] for name, _ in topics}
    for name, typ in topics:
        kind = tp.KNOWN_CLASSES.get(name, tp.STREAM)
        node.create_subscription(rosnode.message_class(typ), name,
                                 lambda data, name=name: received[name].append(data),
                                 rosqos.qos_for(kind, 1000), raw=True)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    return node, executor, received


def same_payload(received, recorded):
    """Byte-identical payload; DDS may only append zero padding to a multiple of 4 bytes."""
    return (len(received) == len(recorded) + (-len(recorded)) % 4
            and received[:len(recorded)] == recorded
            and not any(received[len(recorded):]))


def same_messages(received, recorded):
    return len(received) == len(recorded) and all(
        same_payload(a, b) for a, b in zip(received, recorded))


def _spin_until(executor, proc, done, timeout):
    def step():
        executor.spin_once(timeout_sec=0.02)
        return done() and proc.poll() is not None
    wait_for(step, timeout=timeout, interval=0.0, what='the replayed messages')


def test_replay_publishes_the_same_messages_in_order(tmp_path, env, ros_context):
    bag = _replay_bag(tmp_path / 'small')
    topics = [(tp.SETPOINT, tp.SPEED_SETPOINT_TYPE), (tp.PLANT_TRUTH, tp.PLANT_TRUTH_TYPE),
              (tp.CONTROLLER_STATE, tp.CONTROLLER_STATE_TYPE), (tp.CLOCK, tp.CLOCK_TYPE)]
    node, executor, received = _subscribe(ros_context, topics)
    expected = {name: [m.data for m in bagmod.read_raw(bag, [name])]
                for name, _ in topics[:3]}
    proc = subprocess.Popen(conftest.command('replay') + [
        str(bag), '--rate', '4', '--clock', '--wait-for-subscribers', '1'], env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _spin_until(executor, proc, lambda: all(
            len(received[n]) >= len(expected[n]) for n in expected) and len(
            received[tp.CLOCK]) >= 241, timeout=60)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert proc.returncode == 0, err
    assert 'published 241 messages' in out
    for name in expected:
        assert same_messages(received[name], expected[name]), name
    clocks = [msgdefs.read_stamp_ns(c) for c in received[tp.CLOCK]]
    assert clocks == sorted(clocks) and clocks[-1] == 119_000_000 and len(clocks) == 241


def test_replay_topic_selection_and_sigterm(tmp_path, env, ros_context):
    bag = _replay_bag(tmp_path / 'small', n=400)
    node, executor, received = _subscribe(ros_context, [(tp.PLANT_TRUTH, tp.PLANT_TRUTH_TYPE)])
    proc = subprocess.Popen(conftest.command('replay') + [
        str(bag), '--rate', '0.1', '--topics', tp.PLANT_TRUTH, '--wait-for-subscribers', '1'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: executor.spin_once(timeout_sec=0.02) or received[tp.PLANT_TRUTH],
                 timeout=60, what='the first replayed message')
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert proc.returncode == 0, err
    assert '(stopped)' in out
    expected = [m.data for m in bagmod.read_raw(bag, [tp.PLANT_TRUTH])]
    got = received[tp.PLANT_TRUTH]
    assert 0 < len(got) < len(expected)
    assert same_messages(got, expected[:len(got)])


def test_replay_bad_bag_exit_2(tmp_path, env):
    proc = subprocess.run(conftest.command('replay') + [str(tmp_path / 'none')], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.startswith('replay: error:') and 'Traceback' not in proc.stderr


def test_the_state_constants_are_the_messages():
    from roofbolter_msgs.msg import PlantStatus
    assert (tp.STATE_WAITING, tp.STATE_RUNNING, tp.STATE_FINISHED) == (
        PlantStatus.STATE_WAITING, PlantStatus.STATE_RUNNING, PlantStatus.STATE_FINISHED)


def test_a_foreign_type_on_a_rig_topic_is_counted_and_warned_once(tmp_path, env):
    bag = tmp_path / 'run'
    rec = start_recorder(bag, env, '--no-stop-on-finished')
    try:
        for _ in range(2):             # two fresh publishers: still one warning
            proc = subprocess.run([sys.executable, str(conftest.TEST_DIR /
                                                       'foreign_publisher.py'),
                                   tp.ACTIVE_SETPOINT, '--times', '5'], env=env,
                                  capture_output=True, text=True, timeout=120)
            assert proc.returncode == 0, proc.stderr
        assert stop(rec, signal.SIGINT) == 0
    finally:
        stop(rec, signal.SIGKILL)
    out, err = recorder_output(bag)
    assert err.count('has a publisher of type std_msgs/msg/String') == 1, err
    assert 'recorder: warning: 10 messages of the foreign type std_msgs/msg/String on ' \
        f'{tp.ACTIVE_SETPOINT} not recorded' in err, err
    info = bagmod.bag_info(bag)
    assert json.loads(info.custom_data['recorder_foreign_messages']) == {
        tp.ACTIVE_SETPOINT: {'std_msgs/msg/String': 10}}
    assert info.topics[tp.ACTIVE_SETPOINT].message_count == 0
