"""Setpoints from the ROS tools: one authority (the plant), no QoS warnings (issue 16 item 4).

Each setpoint comes from a fresh process that does what ``ros2 topic pub --once`` does
(``ros2cli_like.py``: a new participant, the default QoS, wait for ONE matching subscription,
publish, exit 0.1 s later); the effect is read in the controller's ControllerState.x_d.
"""

import os
import subprocess
import sys

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_ros import names
from roofbolter_ros import qos

SETPOINT = names.qualify(names.SETPOINT)
ACTIVE_SETPOINT = names.qualify(names.ACTIVE_SETPOINT)
CONTROLLER_STATE = names.qualify(names.CONTROLLER_STATE)
TOOL = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'ros2cli_like.py')


def _tool(*args, timeout=120.0):
    proc = subprocess.run([sys.executable, TOOL] + [str(a) for a in args],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)
    return proc.returncode, proc.stdout


def test_ten_once_setpoints_from_fresh_processes_all_reach_the_controller(probe):
    plant = start_node('roofbolter_plant.plant_node', '-p', 'mode:=realtime',
                       '-p', 'scenario:=realistic')
    ctl = start_node('roofbolter_control.controller_node')
    states = probe.collect(ControllerState, CONTROLLER_STATE, qos.data_qos())
    echoed = probe.collect(SpeedSetpoint, ACTIVE_SETPOINT, qos.latched_qos())
    tools = []
    try:
        assert wait_for_text(plant, 'running', 90.0), output(plant)
        assert probe.spin_until(lambda: len(states) > 10, 60.0)
        # one authority: the plant is the only reader of the requests; the controller
        # follows what the plant publishes on active_setpoint

        def readers(topic):
            return sorted((r.node_name, r.node_namespace)
                          for r in probe.get_subscriptions_info_by_topic(topic))
        assert probe.spin_until(lambda: readers(SETPOINT) == [('plant', '/roofbolter')]
                                and ('controller', '/roofbolter') in readers(ACTIVE_SETPOINT),
                                60.0), (readers(SETPOINT), readers(ACTIVE_SETPOINT))
        wanted = [20.0 + 3.5 * i for i in range(10)]
        for i, speed in enumerate(wanted):
            # --keep-alive 1 (ros2cli's option): with its default 0.1 s the publisher once
            # exited before the plant had the sample, on a busy CI machine (9 of 10 arrived)
            rc, text = _tool('pub-once', SETPOINT, speed, 'cli%d' % i, '--keep-alive', 1.0)
            tools.append(text)
            assert rc == 0, text
            n = len(states)
            assert probe.spin_until(
                lambda: any(s.x_d == speed for s in states[n:]), 30.0), (
                    speed, [s.x_d for s in states[-3:]], output(plant)[-2000:])
        # the plant accepted each one once and re-published it with its step
        assert output(plant).count('setpoint override from') == 10, output(plant)
        probe.spin_until(lambda: len([e for e in echoed if e.source != 'scenario']) == 10, 20.0)
        overrides = [e for e in echoed if e.source != 'scenario']
        assert [e.speed for e in overrides] == wanted
        assert [e.source for e in overrides] == ['cli%d' % i for i in range(10)]
        assert all(b.step > a.step for a, b in zip(overrides, overrides[1:]))
        # what `ros2 topic echo` of the setpoint in force shows: the last one accepted
        rc, text = _tool('echo', ACTIVE_SETPOINT, 1)
        tools.append(text)
        assert rc == 0 and 'speed: %r' % wanted[-1] in text and 'cli9' in text, text
        # an echo of the requests while a publisher waits for two subscriptions (-w 2)
        echo = subprocess.Popen([sys.executable, TOOL, 'echo', SETPOINT, '1'],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        rc, text = _tool('pub-once', SETPOINT, 55.0, 'cli-w2', '--wait', 2)
        tools.append(text)
        echo_out = echo.communicate(timeout=120)[0]
        tools.append(echo_out)
        assert rc == 0 and echo.returncode == 0 and 'speed: 55.0' in echo_out, echo_out
        assert probe.spin_until(lambda: states[-1].x_d == 55.0, 30.0)
    finally:
        codes = [stop(ctl), stop(plant)]
    assert codes == [0, 0], (output(ctl), output(plant))
    logs = [output(plant), output(ctl)] + tools
    assert not [line for log in logs for line in log.splitlines()
                if 'incompatible' in line.lower()], logs
