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

"""The live view as a real process, read by a Foxglove WebSocket client (own ROS domain)."""

import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import time

from conftest import requires_ros
from conftest import wait_for
import pytest
from roofbolter_analysis import msgdefs
from roofbolter_ros import names

pytestmark = requires_ros

SUBPROTOCOL = 'foxglove.sdk.v1'
MEASURED = '/roofbolter/measured_speed'
COMMAND = '/roofbolter/valve_command'
SETPOINT = '/roofbolter/active_setpoint'
SERVED = {MEASURED: 'roofbolter_msgs/msg/RotationMeasurement',
          SETPOINT: 'roofbolter_msgs/msg/SpeedSetpoint',
          COMMAND: 'roofbolter_msgs/msg/ValveCommand',
          '/roofbolter/plant_truth': 'roofbolter_msgs/msg/PlantTruth',
          '/roofbolter/controller_state': 'roofbolter_msgs/msg/ControllerState',
          '/roofbolter/plant_status': 'roofbolter_msgs/msg/PlantStatus'}


def speed_of(k):
    return 0.5 * k + 0.25


def current_of(k):
    return -1.0 + 0.001 * k


def start_live_view(tmp_path, env, *params):
    out = open(tmp_path / 'live.out', 'w')
    err = open(tmp_path / 'live.err', 'w')
    argv = [sys.executable, '-m', 'roofbolter_analysis.live_view', '--ros-args']
    for param in params:
        argv += ['-p', param]
    proc = subprocess.Popen(argv, env=env, stdout=out, stderr=err, stdin=subprocess.DEVNULL)
    out.close()
    err.close()
    return proc


def served_url(tmp_path, proc):
    def url():
        assert proc.poll() is None, (tmp_path / 'live.err').read_text()
        match = re.search(r'serving 6 topics on (ws://\S+)', (tmp_path / 'live.out').read_text())
        return match and match.group(1)
    return wait_for(url, 60, what='the live view to serve')


def stop(proc, timeout=30):
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


def read_json(ws, op, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        frame = ws.recv(timeout=max(deadline - time.monotonic(), 0.01))
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg.get('op') == op:
                return msg
    pytest.fail(f'no {op} message from the server in {timeout} s')


def read_frames(ws, quiet=0.3):
    """Return the binary message-data frames until none came for `quiet` s."""
    from websockets.exceptions import ConnectionClosed
    frames = []
    while True:
        try:
            frame = ws.recv(timeout=quiet)
        except TimeoutError:
            return frames
        except ConnectionClosed:
            return frames
        if isinstance(frame, bytes):
            assert frame[0] == 0x01, frame[:1]
            sub_id, stamp = struct.unpack_from('<IQ', frame, 1)
            frames.append((sub_id, stamp, frame[13:]))


@pytest.fixture
def publisher(ros_context):
    import rclpy
    from roofbolter_msgs.msg import RotationMeasurement
    from roofbolter_msgs.msg import SpeedSetpoint
    from roofbolter_msgs.msg import ValveCommand
    from roofbolter_ros import qos
    node = rclpy.create_node('live_view_test_publisher', context=ros_context)
    pubs = {
        MEASURED: node.create_publisher(RotationMeasurement, MEASURED, qos.data_qos()),
        COMMAND: node.create_publisher(ValveCommand, COMMAND, qos.data_qos()),
        SETPOINT: node.create_publisher(SpeedSetpoint, SETPOINT, qos.latched_qos()),
    }
    try:
        yield node, pubs
    finally:
        node.destroy_node()


def test_a_foxglove_client_decodes_what_the_rig_published(tmp_path, env, publisher):
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import get_types_from_msg
    from rosbags.typesys import get_typestore
    from rosbags.typesys import Stores
    from roofbolter_msgs.msg import RotationMeasurement
    from roofbolter_msgs.msg import SpeedSetpoint
    from roofbolter_msgs.msg import ValveCommand
    from websockets.sync.client import connect

    node, pubs = publisher
    pubs[SETPOINT].publish(SpeedSetpoint(step=0, speed=12.5, source='test'))
    proc = start_live_view(tmp_path, env, 'port:=0')
    try:
        url = served_url(tmp_path, proc)
        assert url.startswith('ws://127.0.0.1:')
        wait_for(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 30,
                 what='the live view to subscribe')
        with connect(url, subprotocols=[SUBPROTOCOL], open_timeout=30) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            read_json(ws, 'serverInfo')
            channels = {c['topic']: c for c in read_json(ws, 'advertise')['channels']}
            assert sorted(channels) == sorted(SERVED)
            for topic, msgtype in SERVED.items():
                c = channels[topic]
                assert (c['encoding'], c['schemaName'], c['schemaEncoding']) == (
                    'cdr', msgtype, 'ros2msg')
                assert c['schema'] == msgdefs.message_definition(msgtype)
            store = get_typestore(Stores.EMPTY)
            for topic in (MEASURED, COMMAND, SETPOINT):
                store.register(get_types_from_msg(channels[topic]['schema'], SERVED[topic]))
            topic_of = {1: MEASURED, 2: COMMAND, 3: SETPOINT}
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': sub, 'channelId': channels[topic]['id']}
                for sub, topic in topic_of.items()]}))

            got = {MEASURED: [], COMMAND: [], SETPOINT: []}
            k = 0
            deadline = time.monotonic() + 60
            while min(len(got[MEASURED]), len(got[COMMAND])) < 150:
                assert time.monotonic() < deadline, {t: len(v) for t, v in got.items()}
                for _ in range(50):
                    pubs[MEASURED].publish(RotationMeasurement(step=k, speed=speed_of(k)))
                    pubs[COMMAND].publish(ValveCommand(step=k, current=current_of(k)))
                    k += 1
                for sub, stamp, payload in read_frames(ws):
                    topic = topic_of[sub]
                    msg = store.deserialize_cdr(payload, SERVED[topic])
                    got[topic].append((stamp, msg, payload))
    finally:
        code = stop(proc)
    out = (tmp_path / 'live.out').read_text()
    assert code == 0, (tmp_path / 'live.err').read_text()

    # the latched setpoint, published before the client came, was sent to it
    assert [m.speed for _, m, _ in got[SETPOINT]] == [12.5]
    assert deserialize_message(got[SETPOINT][0][2], SpeedSetpoint).source == 'test'
    for topic, value_of, field, cls in ((MEASURED, speed_of, 'speed', RotationMeasurement),
                                        (COMMAND, current_of, 'current', ValveCommand)):
        steps = [m.step for _, m, _ in got[topic]]
        assert len(steps) >= 100
        # nothing lost or reordered from the first message the client got to the last one sent
        assert steps == list(range(steps[0], k)), topic
        assert [getattr(m, field) for _, m, _ in got[topic]] == [value_of(s) for s in steps]
        assert all(getattr(deserialize_message(p, cls), field) == value_of(m.step)
                   for _, m, p in got[topic])
        stamps = [s for s, _, _ in got[topic]]
        assert stamps == sorted(stamps) and stamps[0] > 1.5e18   # wall clock receive time, ns
        # every message the node received was forwarded (counted at exit)
        assert re.search(rf'^  {topic}: {k}$', out, re.M), out


def test_the_port_parameter_is_checked_and_a_busy_port_is_a_one_line_error(tmp_path, env):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = start_live_view(tmp_path, env, f'port:={port}')
        assert proc.wait(timeout=60) == 2
    err = (tmp_path / 'live.err').read_text()
    lines = [ln for ln in err.splitlines() if ln.startswith('live_view: error:')]
    assert lines and lines[0].startswith(f'live_view: error: cannot serve on 127.0.0.1:{port}:')
    assert 'Traceback' not in err
    proc = start_live_view(tmp_path, env, 'port:=70000')
    assert proc.wait(timeout=60) == 2
    err = (tmp_path / 'live.err').read_text()
    assert 'live_view: error:' in err and 'port' in err and 'Traceback' not in err


def test_run_scenario_live_serves_the_run_from_step_0(tmp_path):
    from roofbolter_analysis import launcher
    from roofbolter_plant.scenario import Scenario
    result = launcher.run(launcher.RunConfig(scenario='step'), out=str(tmp_path / 'run'),
                          quiet=True, plots=False, live=0)
    # (not result['completed']: the launcher's status monitor is outside this test)
    log = open(os.path.join(result['run_dir'], 'live_view.log')).read()
    assert re.search(r'serving 6 topics on ws://127\.0\.0\.1:\d+', log), log
    from roofbolter_analysis import bag as bagmod
    n = Scenario.load('step').total_steps
    # the plant and the controller waited for the live view's readers: every step reached
    # it, as it reached the recorder (a measurement the plant re-sent after 1 s without an
    # answer, and its repeated answer, too: 1002 measurements once in CI)
    counts = {t: i.message_count for t, i in bagmod.bag_info(result['bag']).topics.items()}
    for topic in (MEASURED, COMMAND, '/roofbolter/plant_truth', '/roofbolter/controller_state'):
        assert counts[topic] >= n + 1, counts
        assert re.search(rf'^  {topic}: {counts[topic]}$', log, re.M), (log, counts)


def test_type_names_and_loopback_hosts():
    from roofbolter_analysis import live_view
    from roofbolter_msgs.msg import PlantStatus
    assert live_view.type_name(PlantStatus) == 'roofbolter_msgs/msg/PlantStatus'
    assert [names.qualify(t) for t, _, _ in live_view.TOPICS] == list(SERVED)
    assert all(live_view.is_loopback(h) for h in ('127.0.0.1', '::1', 'localhost', '127.1.2.3'))
    assert not any(live_view.is_loopback(h) for h in ('0.0.0.0', '192.168.1.2', 'example.org'))
