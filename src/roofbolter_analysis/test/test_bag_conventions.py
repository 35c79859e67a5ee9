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

"""rosbag2's conventions on recorded bags: `pymcap-cli doctor`, times, namespaces."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import conftest
from conftest import requires_ros
import pytest
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import topics as tp
import test_ros_nodes as nodes

pytestmark = requires_ros


def doctor(mcap_file):
    """Run `pymcap-cli doctor --format jsonl`; return (exit code, findings by severity)."""
    exe = shutil.which('pymcap-cli') or os.path.join(os.path.dirname(sys.executable),
                                                     'pymcap-cli')
    proc = subprocess.run([exe, 'doctor', str(mcap_file), '--format', 'jsonl'],
                          capture_output=True, text=True, timeout=300)
    findings = {}
    for line in proc.stdout.splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        severity = record.get('severity')
        if severity:
            findings.setdefault(severity, []).append(record.get('code'))
    return proc.returncode, findings, proc.stdout + proc.stderr


def test_doctor_finds_nothing_in_a_real_time_run(tmp_path):
    """Recorder + plant + controller (real time, wall clock): no error, no warning."""
    from roofbolter_analysis import launcher
    started = time.time_ns()
    config = launcher.RunConfig(controller='smc_ineso', scenario='step', mode='realtime')
    result = launcher.run(config, out=str(tmp_path / 'run'), quiet=True, plots=False)
    # (a starved controller may miss steps in real time: the bag's form is checked here)
    info = bagmod.bag_info(result['bag'])
    assert info.topics[tp.PLANT_TRUTH].message_count > 100
    code, findings, text = doctor(info.files[0])
    assert code == 0, text
    assert not findings.get('error') and not findings.get('warning'), text
    # times: receive (log) after send (publish) on one host, never decreasing, sequence 0
    raw = nodes.check_time_conventions(result['bag'], started, time.time_ns())
    topics = {m.topic for m in raw}
    assert tp.PLANT_STATUS in topics        # latched status: its real receive time too
    assert set(info.topics) >= {tp.MEASURED_SPEED, tp.VALVE_COMMAND, tp.ACTIVE_SETPOINT,
                                tp.PLANT_TRUTH, tp.CONTROLLER_STATE, tp.PLANT_STATUS, tp.CLOCK,
                                tp.PARAMETER_EVENTS}
    # real time runs on the wall clock: no /clock message, but the topic is listed
    assert info.topics[tp.CLOCK].message_count == 0


def test_doctor_finds_nothing_in_a_lockstep_run_logged_on_sim_time(tmp_path):
    """The launcher's lockstep run: the recorder on /clock, log times simulated, doctor clean."""
    from roofbolter_analysis import launcher
    result = launcher.run(launcher.RunConfig(controller='smc_ineso', scenario='step'),
                          out=str(tmp_path / 'run'), quiet=True, plots=False)
    assert result['completed']
    info = bagmod.bag_info(result['bag'])
    code, findings, text = doctor(info.files[0])
    assert code == 0, text
    assert not findings.get('error') and not findings.get('warning'), text
    raw = list(bagmod.read_raw(result['bag']))
    logs = [m.log_time for m in raw]
    assert logs == sorted(logs)
    # receive times on the simulated clock: within the scenario's 2 s (1000 steps of 2 ms)
    assert 0 <= logs[0] and logs[-1] <= 2_000_000_000
    truth = [m for m in raw if m.topic == tp.PLANT_TRUTH]
    assert len(truth) == 1001


def test_sim_time_recorder_logs_simulated_time(tmp_path, env):
    """use_sim_time (lockstep): log times are the /clock times the recorder heard."""
    bag = tmp_path / 'run'
    rec = nodes.start_recorder(bag, env, '--ros-args', '-p', 'use_sim_time:=true')
    try:
        report = nodes.publish(env, 3000, rate=2000.0)
        code = rec.wait(timeout=60)
    finally:
        nodes.stop(rec, signal.SIGKILL)
    _, err = nodes.recorder_output(bag)
    assert code == 0, err
    info = bagmod.bag_info(bag)
    for name, sent in report['counts'].items():
        assert info.topics[name].message_count == sent
    raw = nodes.check_time_conventions(bag)
    logs = [m.log_time for m in raw]
    assert logs[-1] <= 2_999_000_000            # simulated: at most the last /clock
    assert logs[-1] >= 2_000_000_000            # and it followed the clock
    # the default (events) executor has no source timestamp: publish = log time
    assert all(m.publish_time == m.log_time for m in raw)
    code, findings, text = doctor(info.files[0])
    assert not findings.get('error') and not findings.get('warning'), text


def _decoy(ros_context):
    """Return a node and its PlantTruth publisher on /roofbolter/plant_truth: another rig."""
    import rclpy
    from roofbolter_msgs.msg import PlantTruth
    from roofbolter_ros import qos as rosqos
    node = rclpy.create_node('decoy', context=ros_context)
    pub = node.create_publisher(PlantTruth, tp.PLANT_TRUTH, rosqos.qos_for(tp.STREAM))
    return node, pub


def test_recorder_in_a_namespace_records_its_rig_only(tmp_path, env, ros_context):
    bag = tmp_path / 'rig2'
    rec = nodes.start_recorder(bag, env, '--ros-args', '-r', '__ns:=/rig2')
    node, pub = _decoy(ros_context)
    try:
        from roofbolter_msgs.msg import PlantTruth
        sent = [0]

        def other_rig():
            pub.publish(PlantTruth(step=sent[0], stratum='coal'))
            sent[0] += 1

        pub_proc = subprocess.Popen(
            [sys.executable, str(conftest.TEST_DIR / 'burst_publisher.py'), '--steps', '1000',
             '--rate', '2000', '--namespace', '/rig2'], env=env, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        while pub_proc.poll() is None:
            other_rig()
            time.sleep(0.002)
        out, errors = pub_proc.communicate(timeout=60)
        assert pub_proc.returncode == 0, errors
        report = json.loads(out.strip().split('\n')[-1])
        code = rec.wait(timeout=60)
        assert sent[0] > 0 and pub.get_subscription_count() == 0   # never matched rig 2
    finally:
        nodes.stop(rec, signal.SIGKILL)
        node.destroy_node()
    _, err = nodes.recorder_output(bag)
    assert code == 0, err
    info = bagmod.bag_info(bag)
    assert sorted(report['counts']) == sorted(
        ['/rig2/measured_speed', '/rig2/valve_command', '/rig2/plant_truth',
         '/rig2/controller_state', '/rig2/active_setpoint', '/rig2/plant_status', '/clock'])
    for name, count in report['counts'].items():
        assert info.topics[name].message_count == count
    assert not [t for t in info.topics if t.startswith('/roofbolter/')]
    assert set(info.topics) - set(report['counts']) <= {'/parameter_events'}
    # the loss account works on the resolved names
    assert json.loads(info.custom_data['recorder_missing_steps']) == dict.fromkeys(
        ['/rig2/measured_speed', '/rig2/valve_command', '/rig2/plant_truth',
         '/rig2/controller_state', '/clock'], 0)
    assert info.custom_data['recorder_finished'] == 'true'


def test_zero_message_topic_is_listed_everywhere(tmp_path, ros_context):
    from roofbolter_msgs.msg import PlantTruth
    from roofbolter_analysis.recorder_node import RecorderNode
    node = RecorderNode(bag_path=str(tmp_path / 'b'), context=ros_context,
                        topics=['plant_truth', 'setpoint', '/clock'])
    try:
        node.recorded[tp.PLANT_TRUTH].subscription.callback(
            nodes._stamped(PlantTruth, 0, step=0))
    finally:
        node.destroy_node()
    info = bagmod.bag_info(tmp_path / 'b')
    assert {n: t.message_count for n, t in info.topics.items()} == {
        tp.PLANT_TRUTH: 1, tp.SETPOINT: 0, tp.CLOCK: 0}
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'b') as r:
        assert sorted(c.topic for c in r.connections) == sorted(
            [tp.PLANT_TRUTH, tp.SETPOINT, tp.CLOCK])
    code, findings, text = doctor(info.files[0])
    assert code == 0 and not findings.get('error') and not findings.get('warning'), text


def _chunk_compressions(mcap_file):
    from mcap.reader import make_reader
    with open(mcap_file, 'rb') as f:
        return [ci.compression for ci in make_reader(f).get_summary().chunk_indexes]


@pytest.mark.parametrize('compression', [None, 'none', 'lz4', 'zstd'])
def test_the_recorder_writes_the_compression_it_is_told_doctor_clean(tmp_path, env,
                                                                     compression):
    """Default zstd chunks; `--compression none|lz4|zstd`; every bag doctor-clean."""
    bag = tmp_path / 'run'
    extra = ['--compression', compression] if compression else []
    rec = nodes.start_recorder(bag, env, *extra)
    try:
        report = nodes.publish(env, 600, rate=500.0)
        code = rec.wait(timeout=120)
    finally:
        nodes.stop(rec, signal.SIGKILL)
    assert code == 0, nodes.recorder_output(bag)
    info = bagmod.bag_info(bag)
    for name, sent in report['counts'].items():
        assert info.topics[name].message_count == sent
    kinds = set(_chunk_compressions(info.files[0]))
    assert kinds == {{None: 'zstd', 'none': ''}.get(compression, compression)}, kinds
    code, findings, text = doctor(info.files[0])
    assert code == 0, text
    assert not findings.get('error') and not findings.get('warning'), text
