"""The controller node over real ROS topics, alone (a probe plays the plant) and with the plant."""

import math
import os
import signal
import tempfile
import time

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
from rcl_interfaces.srv import DescribeParameters
from rcl_interfaces.srv import GetParameters
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from roofbolter_control import sessions
from roofbolter_control.factory import make_controller
from roofbolter_control.params import param_rule
from roofbolter_control.params_ros import param_descriptor
from roofbolter_control.params_ros import ros_range
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import PlantTruth
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant.hydraulics import load_params
from roofbolter_ros import names
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos

# the rig's topics in the default namespace, as a tool outside the rig names them
MEASURED_SPEED = names.qualify(names.MEASURED_SPEED)
VALVE_COMMAND = names.qualify(names.VALVE_COMMAND)
SETPOINT = names.qualify(names.ACTIVE_SETPOINT)     # what the plant publishes
PLANT_TRUTH = names.qualify(names.PLANT_TRUTH)
PLANT_STATUS = names.qualify(names.PLANT_STATUS)
CONTROLLER_STATE = names.qualify(names.CONTROLLER_STATE)

CONTROLLER = 'roofbolter_control.controller_node'
PLANT = 'roofbolter_plant.plant_node'
H = 0.002


class FakePlant:
    """Publishes measurements and setpoints as the plant would; collects commands and states."""

    def __init__(self, probe):
        self.probe = probe
        data = qos.data_qos()
        self.cmds = probe.collect(ValveCommand, VALVE_COMMAND, data)
        self.states = probe.collect(ControllerState, CONTROLLER_STATE, data)
        self.pub = probe.create_publisher(RotationMeasurement, MEASURED_SPEED,
                                          data)
        self.sp = probe.create_publisher(SpeedSetpoint, SETPOINT,
                                         qos.latched_qos())

    def connect(self):
        assert self.probe.spin_until(lambda: self.pub.get_subscription_count() >= 1
                                     and self.sp.get_subscription_count() >= 1)

    def measure(self, step, speed, t=None, epoch=0, sec=None, h=H):
        msg = RotationMeasurement(step=step, speed=speed, epoch=epoch)
        rosnode.stamp_from_seconds(msg.header.stamp, step * h if t is None else t)
        if sec is not None:
            msg.header.stamp.sec = sec
        self.pub.publish(msg)

    def answer(self, step, count=1, timeout=20.0):
        ok = self.probe.spin_until(
            lambda: sum(c.step == step for c in self.cmds) >= count, timeout)
        assert ok, 'no command for step %d' % step
        return [c for c in self.cmds if c.step == step][-1]


def test_controller_node_matches_the_core_and_survives_bad_measurements(probe):
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    try:
        fake = FakePlant(probe)
        assert wait_for_text(proc, 'ready'), output(proc)
        _connect(proc, fake)
        ref = make_controller('smc_ineso', plant=load_params(None))
        speeds = [0.0, 1.0, 2.5, math.nan, 4.0, math.inf, 5.0]
        got = []
        for k, y in enumerate(speeds):
            fake.measure(k, y)
            got.append(fake.answer(k).current)
        # dt is the time since the core's last update: 2 h after a rejected sample
        dts = [H, H, H, H, 2 * H, H, 2 * H]
        want = [ref.update(40.0, y, dt) for y, dt in zip(speeds, dts)]
        # same numbers as the core, and the rejected samples hold the last command
        assert got == want
        assert got[3] == got[2] and got[5] == got[4]
        # a repeated step is answered again with the same command; an older one is dropped
        fake.measure(6, 5.0)
        assert fake.answer(6, count=2).current == got[6]
        fake.measure(2, 1.0)
        fake.measure(7, 6.0)
        assert fake.answer(7).current == ref.update(40.0, 6.0, H)
        assert sum(c.step == 2 for c in fake.cmds) == 1
        assert probe.spin_until(lambda: any(s.step == 7 for s in fake.states))
        state = [s for s in fake.states if s.step == 7][-1]
        assert state.algorithm == 'smc_ineso'
        assert state.x_d == 40.0
        assert state.current == fake.cmds[-1].current
        # a setpoint above the plant's range is clamped and warned
        fake.sp.publish(SpeedSetpoint(step=0, speed=1e4, source='test'))
        assert wait_for_text(proc, 'clamped')
        fake.measure(8, 6.0)
        fake.answer(8)
        assert probe.spin_until(lambda: any(s.step == 8 for s in fake.states))
        state = [s for s in fake.states if s.step == 8][-1]
        assert state.x_d == load_params(None).speed_max
        assert wait_for_text(proc, 'clamped')
    finally:
        code = stop(proc, signal.SIGTERM)
    text = output(proc)
    assert code == 0, text
    assert text.count('is not finite') == 2       # two episodes (steps 3 and 5), once each
    assert "'rejected': 2" in text and "'stale': 1" in text and "'repeats': 1" in text


def _set(probe, **values):
    client = probe.create_client(SetParameters, '/roofbolter/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=20.0)
    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                            for k, v in values.items()])
    future = client.call_async(req)
    assert probe.spin_until(future.done)
    return future.result().results


def test_gains_are_validated_and_applied_while_running(probe):
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    try:
        assert wait_for_text(proc, 'ready'), output(proc)
        bad = _set(probe, k4=1.2)[0]          # outside the declared range
        assert not bad.successful
        assert 'k4' in bad.reason and 'Max: 0.9999999999999999' in bad.reason
        bad = _set(probe, k4=1.0)[0]          # inside the range, but the open end
        assert not bad.successful
        assert bad.reason == 'k4 must be in (0, 1), got 1.0'
        assert not _set(probe, w01=0.5)[0].successful
        assert not _set(probe, algorithm='adrc')[0].successful     # read-only
        good = _set(probe, k4=0.7, tau1=0.6)
        assert all(r.successful for r in good)
        assert wait_for_text(proc, 'gains changed')
    finally:
        assert stop(proc, signal.SIGINT) == 0


def test_unknown_algorithm_is_refused_with_the_valid_names(probe):
    proc = start_node(CONTROLLER, '-p', 'algorithm:=pid')
    assert proc.wait(30) == 2
    text = output(proc)
    assert 'controller_node: error:' in text and 'smc_ineso' in text
    assert 'Traceback' not in text


def test_controller_drives_the_plant_to_its_setpoint(probe):
    plant = start_node(PLANT, '-p', 'scenario:=step', '-p', 'start_delay:=0.2',
                       '-p', 'min_subscribers:=2')
    ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    try:
        data = qos.data_qos()
        truth = probe.collect(PlantTruth, PLANT_TRUTH, data)
        probe.collect(RotationMeasurement, MEASURED_SPEED, data)
        status = probe.collect(PlantStatus, PLANT_STATUS, qos.latched_qos())
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_FINISHED
                                            for s in status), timeout=120.0)
        assert probe.spin_until(lambda: any(t.step == 1000 for t in truth))
        last = [t for t in truth if t.step == 1000][-1]
        # step scenario: 0 -> 55 rad/s at 0.1 s; after 2 s the drill turns at its setpoint
        assert last.setpoint == 55.0
        assert abs(last.speed - 55.0) < 1.0
        assert max(t.speed for t in truth) < 55.0 * 1.1
    finally:
        assert stop(plant) == 0, output(plant)
        assert stop(ctrl) == 0, output(ctrl)


def _get(probe, *names):
    client = probe.create_client(GetParameters, '/roofbolter/controller/get_parameters')
    assert client.wait_for_service(timeout_sec=20.0)
    future = client.call_async(GetParameters.Request(names=list(names)))
    assert probe.spin_until(future.done)
    return [v.double_value for v in future.result().values]


def _connect(proc, fake):
    """Match the fake plant with the node and put x_d = 40 rad/s in force."""
    fake.connect()
    fake.sp.publish(SpeedSetpoint(step=0, speed=40.0, source='test'))
    assert wait_for_text(proc, 'x_d = 40.000 rad/s'), output(proc)


def _drive(proc, fake, speeds):
    _connect(proc, fake)
    got = []
    for k, y in enumerate(speeds):
        fake.measure(k, y)
        got.append(fake.answer(k).current)
    return got


def test_gains_given_at_start_are_validated_and_are_what_runs(probe):
    with tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False) as f:
        f.write('/roofbolter/controller:\n  ros__parameters:\n    tau1: 0.6\n')
    proc = start_node(CONTROLLER, '--params-file', f.name, '-p', 'k4:=0.5')
    try:
        fake = FakePlant(probe)
        assert wait_for_text(proc, 'ready'), output(proc)
        assert 'set at start: k4 = 0.5, tau1 = 0.6' in output(proc)
        speeds = [0.0, 1.0, 2.5, 4.0, 5.0]
        got = _drive(proc, fake, speeds)
        plant = load_params(None)
        mine = make_controller('smc_ineso', {'k4': 0.5, 'tau1': 0.6}, plant=plant)
        default = make_controller('smc_ineso', plant=plant)
        assert got == [mine.update(40.0, y, H) for y in speeds]
        assert got != [default.update(40.0, y, H) for y in speeds]
        assert _get(probe, 'k4', 'tau1') == [0.5, 0.6]
        # the declared ranges are the core's intervals (unbounded ends: the largest double)
        client = probe.create_client(DescribeParameters,
                                     '/roofbolter/controller/describe_parameters')
        assert client.wait_for_service(timeout_sec=20.0)
        names = ['k4', 'tau1', 'alpha1', 'k1', 'observer_substeps', 'h']
        future = client.call_async(DescribeParameters.Request(names=names))
        assert probe.spin_until(future.done)
        start = mine.params          # k1's range ends at the design limit of the start values
        for name, d in zip(names, future.result().descriptors):
            want = param_descriptor(name, 1 if d.integer_range else 1.0, start)   # ROS type
            r = (d.integer_range or d.floating_point_range)[0]
            w = (want.integer_range or want.floating_point_range)[0]
            assert ((r.from_value, r.to_value) == (w.from_value, w.to_value)
                    == ros_range(name, start))
            if name == 'k1':
                assert r.to_value < 100.0 and 'Design limit' in d.description
            assert d.read_only == (name == 'h')
            assert d.description == want.description and param_rule(name)[4] in d.description
    finally:
        assert stop(proc) == 0, output(proc)
        os.unlink(f.name)


def test_invalid_start_values_end_the_node_with_one_line_naming_the_parameter(probe):
    cases = [('k4:=1.0', 'k4 must be in (0, 1), got 1.0'), ('k1:=0.5', 'k1'),
             ('k4:=1.5', 'k4'), ('tau1:=-3.0', 'tau1'), ('tau1:=abc', 'tau1: must be of type'),
             ('h:=0.0', 'h'), ('lambda_max:=0.5', 'lambda_max must be > 1'),
             ('observer_substeps:=5000', 'observer_substeps')]
    procs = [(start_node(CONTROLLER, '-p', arg), text) for arg, text in cases]
    try:
        for proc, text in procs:
            assert proc.wait(60) == 2, output(proc)
            lines = output(proc).strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith('controller_node: error: '), lines
            assert text in lines[0]
    finally:
        for proc, _ in procs:
            stop(proc, signal.SIGKILL, timeout=5.0)


def test_run_time_values_that_cannot_be_built_are_rejected_and_the_node_keeps_running(probe):
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    try:
        fake = FakePlant(probe)
        assert wait_for_text(proc, 'ready'), output(proc)
        bad = _set(probe, k1=1e6)[0]          # inside no range: the core's rule says why
        assert not bad.successful and 'k1' in bad.reason
        bad = _set(probe, sigma=1e300)[0]     # valid alone, but sigma^3 overflows
        assert not bad.successful and bad.reason.startswith('sigma rejected: OverflowError')
        assert not _set(probe, h=0.001)[0].successful                  # read-only
        got = _drive(proc, fake, [0.0, 1.0])
        ref = make_controller('smc_ineso', plant=load_params(None))
        assert got == [ref.update(40.0, y, H) for y in (0.0, 1.0)]
    finally:
        assert stop(proc) == 0, output(proc)


def test_restarts_corrupted_and_huge_measurements_do_not_stop_the_loop(probe):
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    try:
        fake = FakePlant(probe)
        assert wait_for_text(proc, 'ready'), output(proc)
        _connect(proc, fake)
        ref = make_controller('smc_ineso', plant=load_params(None))
        for k in range(3):
            fake.measure(k, float(k), epoch=11)
            assert fake.answer(k).current == ref.update(40.0, float(k), H)
        fake.measure(2 ** 64 - 1, 3.0, t=3 * H, epoch=11)     # corrupted step
        fake.measure(3, 3.0, epoch=11, sec=2 ** 31 - 1)        # corrupted stamp
        fake.measure(3, 3.0, epoch=11)
        assert fake.answer(3).current == ref.update(40.0, 3.0, H)
        fake.measure(4, 1e308, epoch=11)                      # held
        assert fake.answer(4).current == ref.current
        fake.measure(5, 1e6, epoch=11)                        # implausible: held
        assert fake.answer(5).current == ref.current
        # a new plant session: the controller starts afresh at once (once the old session
        # has been quiet for SESSION_QUIET: before, the new epoch is a second plant)
        time.sleep(sessions.SESSION_QUIET + 0.1)
        fake.measure(0, 7.0, epoch=12)
        cmd = fake.answer(0, count=2)
        assert cmd.epoch == 12
        assert cmd.current == make_controller('smc_ineso', plant=load_params(None)).update(
            40.0, 7.0, H)
        assert not any(c.step == 2 ** 64 - 1 for c in fake.cmds)
    finally:
        code = stop(proc)
    text = output(proc)
    assert code == 0, text
    assert "'jumps': 2" in text and "'rejected': 2" in text and "'restarts': 1" in text
    assert 'epoch 11 -> 12' in text


def test_a_plant_with_another_period_is_refused_until_the_period_matches(probe):
    proc = start_node(CONTROLLER, '-p', 'h:=0.001')
    try:
        fake = FakePlant(probe)
        status = probe.create_publisher(PlantStatus, PLANT_STATUS,
                                        qos.latched_qos())
        assert wait_for_text(proc, 'ready, h = 0.001 s'), output(proc)
        fake.connect()
        assert probe.spin_until(lambda: status.get_subscription_count() >= 1)
        status.publish(PlantStatus(epoch=5, period=0.002))
        assert wait_for_text(proc, 'period 0.002 s but this controller is designed for '
                                   'h = 0.001 s'), output(proc)
        fake.measure(0, 1.0, epoch=5, h=0.001)                 # refused: no answer
        status.publish(PlantStatus(epoch=5, period=0.001))
        assert wait_for_text(proc, 'matches h again'), output(proc)
        fake.measure(1, 1.0, epoch=5, h=0.001)
        fake.answer(1)
        assert not any(c.step == 0 for c in fake.cmds)         # sent before step 1's, if any
    finally:
        code = stop(proc)
    text = output(proc)
    assert code == 0, text
    assert "'refused': 1" in text


def test_a_restarted_plant_is_answered_at_once_and_runs_to_its_end(probe):
    ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    status = probe.collect(PlantStatus, PLANT_STATUS, qos.latched_qos())
    plants = [start_node(PLANT, '-p', 'scenario:=step', '-p', 'min_subscribers:=1')]
    try:
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_FINISHED
                                            for s in status), timeout=120.0), output(ctrl)
        first = status[-1].epoch
        stop(plants[0], signal.SIGKILL)            # a new plant under the running controller
        plants.append(start_node(PLANT, '-p', 'scenario:=step', '-p', 'min_subscribers:=1'))
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_FINISHED
                                            and s.epoch != first for s in status),
                                timeout=120.0), output(plants[1]) + output(ctrl)
        done = [s for s in status if s.state == PlantStatus.STATE_FINISHED][-1]
        assert done.step == done.total_steps == 1000
    finally:
        codes = [stop(p) for p in plants] + [stop(ctrl)]
    text = output(ctrl)
    assert codes[1:] == [0, 0], text
    assert 'controller reset: the plant session changed' in text
    assert "'restarts': 1" in text


def test_a_late_controller_gets_the_setpoint_in_force_from_the_latched_publisher(probe):
    fake = FakePlant(probe)
    fake.sp.publish(SpeedSetpoint(step=0, speed=33.0, source='plant'))   # before it starts
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    try:
        assert wait_for_text(proc, "x_d = 33.000 rad/s from 'plant'"), output(proc)
        fake.connect()
        ref = make_controller('smc_ineso', plant=load_params(None))
        fake.measure(0, 3.0)
        assert fake.answer(0).current == ref.update(33.0, 3.0, H)
    finally:
        assert stop(proc, signal.SIGINT) == 0
    assert output(proc).count('x_d = 33.000') == 1, output(proc)


def test_an_incompatible_qos_warning_names_the_topic_and_the_policy(probe):
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    try:
        assert wait_for_text(proc, 'ready'), output(proc)
        # a best-effort publisher of measurements: the node's reliable subscription warns
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        pub = probe.create_publisher(RotationMeasurement, '/roofbolter/measured_speed',
                                     best_effort)
        assert wait_for_text(
            proc, 'incompatible QoS on subscription /roofbolter/measured_speed: a publisher '
                  'offers an incompatible RELIABILITY policy'), output(proc)
        probe.destroy_publisher(pub)
        # a transient_local reader of the (volatile) commands: the node's publisher warns
        probe.create_subscription(ValveCommand, '/roofbolter/valve_command', lambda m: None,
                                  qos.latched_qos())
        assert wait_for_text(
            proc, 'incompatible QoS on publisher /roofbolter/valve_command: a subscription '
                  'requests an incompatible DURABILITY policy'), output(proc)
    finally:
        assert stop(proc, signal.SIGINT) == 0


_FAILING_CONFIGURE = """
import rclpy
from rclpy.context import Context
from roofbolter_control import controller_node
from roofbolter_control.errors import ControllerParameterError
real = controller_node.make_controller
calls = []


def failing(*args, **kwargs):
    calls.append(args)
    if len(calls) > 0:                  # the core is built once, in on_configure: it fails
        raise TypeError('unexpected')
    return real(*args, **kwargs)


controller_node.make_controller = failing
ctx = Context()
rclpy.init(args=[], context=ctx)
try:
    controller_node.ControllerNode(context=ctx)
except ControllerParameterError as exc:
    print('refused:', exc, len(calls))
else:
    print('started')
"""


def test_an_unexpected_error_in_configure_at_start_ends_the_node_with_one_line():
    # rclpy swallows an exception of on_configure (ERROR); autostart used to raise None then.
    # In a process of its own: the half-built node's services would otherwise stay in this
    # test process's graph, and a later test's parameter request went to that ghost (CI).
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, '-c', _FAILING_CONFIGURE], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(('refused:', 'started'))]
    assert lines == ['refused: configure failed: unexpected error in on_configure 1'], (
        proc.stdout, proc.stderr)
