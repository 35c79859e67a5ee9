"""Health a ROS user can see: /diagnostics of the real nodes, loss of control end to end."""

import math
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from roofbolter_analysis import bag as bagmod
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_ros import names
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos

CONTROLLER = 'roofbolter_control.controller_node'
PLANT = 'roofbolter_plant.plant_node'
H = 0.002

PLANT_KEYS = ('rate (Hz)', 'missing commands (count)', 'late commands (count)',
              'stale commands (count)', 'rejected commands (count)', 'watchdog trips (count)',
              'speed (rad/s)')
CONTROLLER_KEYS = ('rate (Hz)', 'rejected (count)', 'stale (count)', 'jumps (count)',
                   'late setpoints (count)', 'diverged (count)', 'lost control (count)',
                   'saturation share (fraction)', 'tracking error (rad/s)', 'observer health',
                   'observer gain (dimensionless)', 'x3_hat (rad/s^2)')


def _collect_diagnostics(probe):
    # a deeper queue than the publisher's depth 1 (reliable volatile: compatible)
    return probe.collect(DiagnosticArray, names.DIAGNOSTICS, QoSProfile(depth=100))


def _statuses(box, name):
    return [s for arr in box for s in arr.status if s.name == name]


def test_plant_and_controller_publish_diagnostics_with_names_levels_and_unit_keys(probe):
    box = _collect_diagnostics(probe)
    plant = start_node(PLANT, '-p', 'scenario:=step', '-p', 'start_delay:=0.2')
    ctrl = start_node(CONTROLLER)
    try:
        # 1 Hz: at least three reports of each within a generous deadline (a busy machine)
        assert probe.spin_until(lambda: len(_statuses(box, '/roofbolter/plant')) >= 3
                                and len(_statuses(box, '/roofbolter/controller')) >= 3,
                                timeout=90.0), (output(plant), output(ctrl))
        for name, keys in (('/roofbolter/plant', PLANT_KEYS),
                           ('/roofbolter/controller', CONTROLLER_KEYS)):
            for s in _statuses(box, name):
                assert s.hardware_id == 'roofbolter/rotation'
                assert s.level in (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                                   DiagnosticStatus.ERROR)
                got = {kv.key: kv.value for kv in s.values}
                assert set(keys) <= set(got), (name, sorted(got))
                for v in got.values():
                    assert 'nan' not in v.lower()
            last = _statuses(box, name)[-1]
            assert last.level == DiagnosticStatus.OK, (name, last.message)
        # the lockstep graph steps: the plant's rate is that of its steps, counts are zero
        assert probe.spin_until(lambda: any(
            float({kv.key: kv.value for kv in s.values}['rate (Hz)']) > 0.0
            for s in _statuses(box, '/roofbolter/plant')), timeout=60.0)
        c = {kv.key: kv.value for kv in _statuses(box, '/roofbolter/controller')[-1].values}
        assert c['diverged (count)'] == c['lost control (count)'] == '0'
        assert c['observer health'] == 'ok'
    finally:
        assert stop(ctrl) == 0, output(ctrl)
        assert stop(plant) == 0, output(plant)


def test_a_watchdog_trip_of_the_plant_is_an_error_diagnostic(probe):
    box = _collect_diagnostics(probe)
    meas = probe.collect(RotationMeasurement, names.qualify(names.MEASURED_SPEED),
                         qos.data_qos())
    pub = probe.create_publisher(ValveCommand, names.qualify(names.VALVE_COMMAND),
                                 qos.data_qos())
    plant = start_node(PLANT, '-p', 'scenario:=step', '-p', 'mode:=realtime',
                       '-p', 'start_delay:=0.0', '-p', 'command_timeout_periods:=5')
    try:
        assert probe.spin_until(lambda: meas, 60.0), output(plant)
        # one command, then silence: the watchdog closes the valve after 5 periods
        pub.publish(ValveCommand(epoch=meas[-1].epoch, step=meas[-1].step, current=0.9))

        def tripped():
            return [s for s in _statuses(box, '/roofbolter/plant')
                    if s.level == DiagnosticStatus.ERROR
                    and int({kv.key: kv.value for kv in s.values}['watchdog trips (count)'])]
        assert probe.spin_until(tripped, 60.0), output(plant)
        err = tripped()[0]
        got = {kv.key: kv.value for kv in err.values}
        assert int(got['missing commands (count)']) >= 1
        assert 'watchdog trips' in err.message and err.hardware_id == 'roofbolter/rotation'
    finally:
        assert stop(plant) == 0, output(plant)


def test_a_loss_of_control_is_an_error_diagnostic_and_in_controller_state(probe):
    box = _collect_diagnostics(probe)
    states = probe.collect(ControllerState, names.qualify(names.CONTROLLER_STATE),
                           qos.data_qos())
    pub = probe.create_publisher(RotationMeasurement, names.qualify(names.MEASURED_SPEED),
                                 qos.data_qos())
    sp = probe.create_publisher(SpeedSetpoint, names.qualify(names.ACTIVE_SETPOINT),
                                qos.latched_qos())
    ctrl = start_node(CONTROLLER)
    try:
        assert wait_for_text(ctrl, 'active', 60.0), output(ctrl)
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1
                                and sp.get_subscription_count() >= 1, 60.0)
        sp.publish(SpeedSetpoint(step=0, speed=60.0, source='test'))
        # plausible values each, impossible as a sequence: the acceleration estimate leaves
        # its bound (10 setpoint_max sigma)
        speeds = [0.0, 1.0, 2.0, 700.0, -700.0, 700.0, 3.0, 4.0]
        for k, y in enumerate(speeds):
            msg = RotationMeasurement(step=k, speed=y, epoch=1)
            rosnode.stamp_from_seconds(msg.header.stamp, k * H)
            pub.publish(msg)
            assert probe.spin_until(lambda: any(s.step == k for s in states), 60.0), k
        last = [s for s in states if s.step == len(speeds) - 1][-1]
        assert last.lost_control >= 1 and last.diverged == last.lost_control
        assert any(s.health == DiagnosticStatus.ERROR[0] for s in states)
        for s in states:                      # no NaN in a field of a term SMC-INESO has
            for field in ('x_d', 'x_d1', 'y', 'e', 'x2_hat', 'x3_hat', 'x4_hat',
                          'observer_gain', 'e4_hat', 'f_hat', 'u0', 'u', 'current'):
                assert math.isfinite(getattr(s, field)), (s.step, field)
        # on change: an ERROR report arrives without waiting for the 1 Hz one
        assert probe.spin_until(lambda: any(
            s.level == DiagnosticStatus.ERROR
            and {kv.key: kv.value for kv in s.values}['lost control (count)'] != '0'
            for s in _statuses(box, '/roofbolter/controller')), 60.0)
        err = [s for s in _statuses(box, '/roofbolter/controller')
               if s.level == DiagnosticStatus.ERROR][0]
        assert 'x3_hat' in err.message and 'bound' in err.message
        assert 'loss of control at step' in output(ctrl)
    finally:
        assert stop(ctrl) == 0, output(ctrl)


def _set(probe, **values):
    client = probe.create_client(SetParameters, '/roofbolter/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=60.0)
    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                            for k, v in values.items()])
    future = client.call_async(req)
    assert probe.spin_until(future.done, 60.0)
    return future.result().results


def test_ros2_param_set_k1_5_is_refused_with_the_design_limit(probe):
    ctrl = start_node(CONTROLLER)
    try:
        assert wait_for_text(ctrl, 'active', 60.0), output(ctrl)
        bad = _set(probe, k1=5.0)[0]                 # the declared range ends at the limit
        assert not bad.successful and 'Max: 2.48' in bad.reason, bad.reason
        ok = _set(probe, k1=2.0)[0]
        assert ok.successful, ok.reason
        # w01 = 3 would put k1 = 2 beyond the limit of the new design: the core refuses it
        bad = _set(probe, w01=3.0)[0]
        assert not bad.successful and 'design limit' in bad.reason, bad.reason
    finally:
        assert stop(ctrl) == 0, output(ctrl)


def _run_scenario(tmp_path, *args):
    return subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', '--quiet',
                           '--no-plots', '--duration', '4', '--out', str(tmp_path / 'r')]
                          + list(args), capture_output=True, text=True, timeout=600)


def test_k1_5_is_refused_with_the_bound(tmp_path):
    proc = _run_scenario(tmp_path, '--set', 'k1=5.0')
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('run_scenario: error: k1 = 5.0 is beyond')
    assert 'k1 <= 2.485' in lines[0] and 'h = 0.002 s' in lines[0]


def _states(bag):
    topic = names.qualify(names.CONTROLLER_STATE)
    return [m for _, _, _, m in bagmod.read_bag(bag, topics=[topic])]


def test_alpha2_1e12_runs_without_a_nan_in_any_controller_state_field(tmp_path):
    proc = _run_scenario(tmp_path, '--set', 'alpha2=1e12')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    states = _states(tmp_path / 'r' / 'bag')
    assert len(states) == 2001
    floats = [f for f, v in vars(states[0]).items() if isinstance(v, float)]
    assert 'observer_gain' in floats
    bad = [(s.step, f) for s in states for f in floats if not math.isfinite(getattr(s, f))]
    assert bad == []
    assert all(s.diverged == 0 and s.lost_control == 0 for s in states)


def test_a_run_that_loses_tracking_exits_non_zero_and_says_why(tmp_path):
    proc = _run_scenario(tmp_path, '--set', 'tau1=1000.0')
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'LOST CONTROL' in proc.stdout + proc.stderr
    last = _states(tmp_path / 'r' / 'bag')[-1]
    assert last.lost_control >= 1 and last.diverged >= last.lost_control
