"""The plant node over real ROS topics: lockstep stepping, bad commands, time-outs, signals."""

import math
import signal
import subprocess
import time

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
import pytest
import rclpy
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import PlantTruth
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant.hydraulics import load_params
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_ros import names
from roofbolter_ros import qos
from rosgraph_msgs.msg import Clock

# the rig's topics in the default namespace, as a tool outside the rig names them
MEASURED_SPEED = names.qualify(names.MEASURED_SPEED)
VALVE_COMMAND = names.qualify(names.VALVE_COMMAND)
SETPOINT = names.qualify(names.SETPOINT)
ACTIVE_SETPOINT = names.qualify(names.ACTIVE_SETPOINT)
PLANT_TRUTH = names.qualify(names.PLANT_TRUTH)
PLANT_STATUS = names.qualify(names.PLANT_STATUS)
CONTROLLER_STATE = names.qualify(names.CONTROLLER_STATE)

PLANT = 'roofbolter_plant.plant_node'


def _exit_code(proc, timeout=60.0):
    """Wait for a node that should exit by itself; stop it (and return None) if it does not."""
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        stop(proc)
        return None


class Driver:
    """Collects the plant's topics and answers measurements with chosen currents."""

    def __init__(self, probe):
        self.probe = probe
        data = qos.data_qos()
        self.meas = probe.collect(RotationMeasurement, MEASURED_SPEED, data)
        self.truth = probe.collect(PlantTruth, PLANT_TRUTH, data)
        self.status = probe.collect(PlantStatus, PLANT_STATUS,
                                    qos.latched_qos())
        self.setpoints = probe.collect(SpeedSetpoint, ACTIVE_SETPOINT,
                                       qos.latched_qos())
        self.pub = probe.create_publisher(ValveCommand, VALVE_COMMAND, data)

    def command(self, step, current, epoch=None):
        """Answer ``step``; the epoch is the plant's (from its measurements) unless given."""
        if epoch is None:
            assert self.probe.spin_until(lambda: self.meas), 'no measurement yet'
            epoch = self.meas[-1].epoch
        self.pub.publish(ValveCommand(epoch=epoch, step=step, current=current))

    def wait_measurement(self, step, timeout=20.0):
        ok = self.probe.spin_until(lambda: any(m.step == step for m in self.meas), timeout)
        assert ok, 'no measurement for step %d' % step
        return [m for m in self.meas if m.step == step][-1]

    def truth_of(self, step):
        assert self.probe.spin_until(lambda: any(t.step == step for t in self.truth))
        return [t for t in self.truth if t.step == step][-1]

    def clear(self):
        for box in (self.meas, self.truth, self.status, self.setpoints):
            box.clear()


def test_lockstep_plant_matches_the_in_process_session_and_handles_bad_commands(probe):
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'start_delay:=0.2')
    try:
        drv = Driver(probe)
        drv.wait_measurement(0)
        scenario = Scenario.load('step')
        ref = PlantSession(scenario)
        assert drv.meas[-1].speed == ref.measured
        p = load_params(scenario.hydraulics)
        currents = [0.5, 0.8, math.nan, 5.0, -math.inf, 0.3]
        for k, current in enumerate(currents):
            drv.command(k, current)
            m = drv.wait_measurement(k + 1)
            ref.apply(current)
            # bit-for-bit the same model as the in-process session
            assert m.speed == ref.measured
            truth = drv.truth_of(k + 1)
            assert truth.speed == ref.plant.speed
            assert truth.time == pytest.approx((k + 1) * scenario.period, abs=1e-12)
        # applied currents: NaN and -inf go to the safe position (0 A), 5 A saturates
        applied = [drv.truth_of(k + 1).current for k in range(len(currents))]
        assert applied == [0.5, 0.8, 0.0, p.i_max, 0.0, 0.3]
        # a command for another step is stale in lockstep: the plant does not move
        drv.command(3, 0.9)
        assert not probe.spin_until(lambda: any(m.step == 7 for m in drv.meas), timeout=0.5)
        # the status counts what happened (published every 500 steps and on changes):
        # drive to the end
        for k in range(len(currents), scenario.total_steps):
            drv.command(k, 0.8)
            if k % 100 == 0:
                drv.wait_measurement(k + 1)
        assert probe.spin_until(lambda: drv.status and drv.status[-1].state
                                == PlantStatus.STATE_FINISHED)
        last = drv.status[-1]
        assert last.step == scenario.total_steps
        assert last.rejected_commands == 2
        assert last.saturated_commands == 1
        assert last.mode == 'lockstep'
        sp = drv.setpoints[0]
        assert (sp.step, sp.source) == (0, 'scenario')
        assert sp.speed == scenario.setpoint_at(0.0)
    finally:
        code = stop(proc)
    assert code == 0, output(proc)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_plant_node_stops_on_signal_while_waiting(probe, sig):
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'min_subscribers:=50')
    assert wait_for_text(proc, 'plant ready'), output(proc)
    assert stop(proc, sig) == 0


@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
def test_a_plant_waiting_for_no_subscriber_starts_without_a_controller(probe, mode):
    # a long scenario: the probe, which the plant does not wait for, matches while it runs
    proc = start_node(PLANT, '-p', 'scenario:=realistic', '-p', 'mode:=%s' % mode,
                      '-p', 'min_subscribers:=0')
    status = probe.collect(PlantStatus, PLANT_STATUS, qos.latched_qos())
    truth = probe.collect(PlantTruth, PLANT_TRUTH, qos.data_qos())
    try:
        assert wait_for_text(proc, 'running', 60.0), output(proc)
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_RUNNING
                                            for s in status), 60.0), output(proc)
        if mode == 'realtime':      # steps on the wall clock with the valve safe
            assert probe.spin_until(lambda: truth and truth[-1].step >= 100, 60.0)
            assert all(t.current == 0.0 for t in truth)
        else:                       # waits for a command, re-sending measurement 0
            assert wait_for_text(proc, 'publishing the measurement again', 60.0)
    finally:
        assert stop(proc) == 0, output(proc)
    assert 'waiting for 0 subscriber(s)' in output(proc)


def test_realtime_plant_closes_the_valve_without_commands(probe):
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'mode:=realtime',
                      '-p', 'start_delay:=0.0', '-p', 'command_timeout_periods:=5')
    try:
        drv = Driver(probe)
        drv.wait_measurement(0)
        # a few commands, then silence: after 5 periods the valve goes to 0 A
        drv.command(0, 0.9)
        assert probe.spin_until(lambda: any(t.current == 0.9 for t in drv.truth))
        assert probe.spin_until(lambda: drv.truth and drv.truth[-1].step > 200)
        tail = drv.truth[-20:]
        assert all(t.current == 0.0 for t in tail)
        assert probe.spin_until(lambda: drv.status and drv.status[-1].timeouts >= 1)
        assert drv.status[-1].missing_commands > 100
        timeouts = drv.status[-1].timeouts
    finally:
        code = stop(proc, signal.SIGTERM)
    text = output(proc)
    assert code == 0, text
    # logged once per silence, not once per step
    assert 1 <= text.count('valve closed') <= timeouts <= 2


def test_bad_scenario_is_refused_at_start_with_the_field_named(tmp_path, probe):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(open(Scenario.load('step').source).read().replace('period:', 'periodx:'))
    proc = start_node(PLANT, '-p', 'scenario:=%s' % bad)
    assert _exit_code(proc) == 2, output(proc)
    text = output(proc)
    assert 'plant_node: error:' in text
    assert 'period' in text
    assert 'Traceback' not in text


@pytest.mark.parametrize('durability', ['transient_local', 'volatile'])
def test_a_user_setpoint_overrides_the_schedule(probe, durability):
    from rclpy.qos import QoSProfile
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'start_delay:=0.2')
    try:
        drv = Driver(probe)
        # volatile, depth 10: a default `ros2 topic pub` publisher
        profile = (qos.latched_qos() if durability == 'transient_local'
                   else QoSProfile(depth=10))
        user = probe.create_publisher(SpeedSetpoint, SETPOINT, profile)
        drv.wait_measurement(0)
        assert probe.spin_until(lambda: user.get_subscription_count() >= 1)
        user.publish(SpeedSetpoint(step=0, speed=500.0, source='operator'))
        assert wait_for_text(proc, 'setpoint override'), output(proc)
        drv.command(0, 0.5)
        drv.wait_measurement(1)
        # clamped to the plant's range and reported in the truth from then on
        assert drv.truth_of(1).setpoint == load_params(None).speed_max
        assert 'clamped' in output(proc)
        # re-published as the setpoint in force, with the step it applies from
        assert probe.spin_until(lambda: any(sp.source == 'operator' for sp in drv.setpoints))
        accepted = [sp for sp in drv.setpoints if sp.source == 'operator']
        assert [(sp.step, sp.speed) for sp in accepted] == [(1, load_params(None).speed_max)]
        # the schedule's change at 0.1 s (step 50) is not published any more
        for k in range(1, 80):
            drv.command(k, 0.5)
            drv.wait_measurement(k + 1)
        assert all(sp.source != 'scenario' or sp.step == 0 for sp in drv.setpoints)
        assert drv.truth_of(80).setpoint == load_params(None).speed_max
    finally:
        assert stop(proc) == 0, output(proc)


def test_an_invalid_mode_is_refused_with_the_parameter_named(probe):
    proc = start_node(PLANT, '-p', 'mode:=fast')
    assert _exit_code(proc) == 2, output(proc)
    text = output(proc)
    assert "plant_node: error: mode: must be one of ('lockstep', 'realtime'), got 'fast'" in text


@pytest.mark.parametrize('args, name', [
    (['-p', 'seed:=-5'], 'seed'),
    (['-p', 'seed:=abc'], 'seed'),
    (['-p', 'seed:=1.5'], 'seed'),
    (['-p', 'min_subscribers:=1000'], 'min_subscribers'),
    (['-p', 'start_delay:=-1.0'], 'start_delay'),
    (['-p', 'start_delay:=abc'], 'start_delay'),   # (an integer is taken as a float)
    (['-p', 'command_timeout_periods:=0'], 'command_timeout_periods'),
    (['-p', 'resend_after:=.inf'], 'resend_after'),
    (['-p', 'exit_delay:=.nan'], 'exit_delay'),
    (['-p', 'mode:=5'], 'mode'),
    (['-p', 'mode:=fast'], 'mode'),
    (['-p', 'scenario:=/nonexistent/x.yaml'], 'scenario'),
    (['-p', 'input_delay:=-0.5'], 'input_delay'),            # in the range, below 0: core
    (['-p', 'input_delay:=-2.0'], 'input_delay'),            # below the declared range
    (['-p', 'input_delay:=.nan'], 'input_delay'),
    (['-p', 'input_delay:=abc'], 'input_delay'),
    (['-p', 'valve_time_constant:=-0.25'], 'valve_time_constant'),
    (['-p', 'valve_time_constant:=1e9'], 'valve_time_constant'),
    (['-p', 'scenario:=paper', '-p', 'input_delay:=0.002'], 'input_delay'),
    (['params-file', '/**/plant:\n  ros__parameters:\n    seed: -7\n'], 'seed'),
    (['params-file', '/**/plant:\n  ros__parameters:\n    seed: [1\n'], 'params file'),
])
def test_a_refused_start_parameter_exits_2_with_one_line_naming_it(tmp_path, probe, args,
                                                                   name):
    if args[0] == 'params-file':
        path = tmp_path / 'params.yaml'
        path.write_text(args[1])
        args = ['--params-file', str(path)]
    proc = start_node(PLANT, *args)
    assert _exit_code(proc) == 2, output(proc)
    text = output(proc)
    errors = [line for line in text.splitlines() if line.startswith('plant_node: error:')]
    assert len(errors) == 1, text
    assert errors[0].startswith('plant_node: error: %s' % name) or name in errors[0], text
    assert 'Traceback' not in text


def _scenario_text(**changes):
    """Return the packaged step scenario as YAML text, top-level values replaced by text."""
    lines = open(Scenario.load('step').source).read().splitlines()
    out = []
    for line in lines:
        key = line.split(':', 1)[0]
        out.append('%s: %s' % (key, changes.pop(key)) if key in changes else line)
    return '\n'.join(out + ['%s: %s' % kv for kv in changes.items()]) + '\n'


@pytest.mark.parametrize('kind, field', [
    ('binary', 'UTF-8'),
    ('nested', 'nested'),
    ('huge', 'too large'),
    ('duration', 'duration'),
    ('period', 'period'),
    ('infinite', 'duration'),
    ('long_int', 'integer longer'),
    ('overflow_override', 'hydraulics_overrides.beta'),
])
def test_a_bad_scenario_file_exits_2_naming_the_file_and_field(tmp_path, probe, kind, field):
    path = tmp_path / ('%s.yaml' % kind)
    if kind == 'binary':
        path.write_bytes(bytes(range(128, 256)) * 64)
    elif kind == 'nested':
        path.write_text('strata: ' + '[' * 100000 + ']' * 100000 + '\n')
    elif kind == 'huge':
        with open(path, 'w') as f:     # 50 MB of valid YAML: a scenario and a long comment
            f.write(_scenario_text())
            chunk = '# ' + 'x' * 97 + '\n'
            for _ in range(50 * 10**6 // len(chunk)):
                f.write(chunk)
    else:
        changes = {'duration': {'duration': '1e300'}, 'period': {'period': '1e-300'},
                   'infinite': {'duration': '1e400'}, 'long_int': {'seed': '7' * 5000},
                   'overflow_override': {'hydraulics_overrides': '{beta: 1.0e300}'}}[kind]
        path.write_text(_scenario_text(**changes))
    proc = start_node(PLANT, '-p', 'scenario:=%s' % path)
    assert _exit_code(proc) == 2, output(proc)[-2000:]
    text = output(proc)
    assert 'Traceback' not in text
    errors = [line for line in text.splitlines() if line.startswith('plant_node: error:')]
    assert len(errors) == 1, text
    assert field in errors[0] and str(path) in errors[0], errors[0]


def test_lockstep_plant_ignores_commands_of_another_epoch(probe):
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'start_delay:=0.2')
    try:
        drv = Driver(probe)
        m = drv.wait_measurement(0)
        assert m.epoch > 0
        drv.command(0, 0.5, epoch=m.epoch - 1)
        drv.command(0, 0.5, epoch=0)
        assert not probe.spin_until(lambda: any(x.step == 1 for x in drv.meas), timeout=0.5)
        drv.command(0, 0.5)
        assert drv.wait_measurement(1).epoch == m.epoch
        assert drv.truth_of(1).current == 0.5
        assert probe.spin_until(lambda: drv.status and drv.status[-1].epoch == m.epoch)
    finally:
        code = stop(proc)
    assert code == 0, output(proc)
    assert output(proc).count('stale valve command') == 1


def test_realtime_plant_applies_no_stale_command_and_counts_messages(probe):
    # a window of 100000 periods: the one good command is applied however late it arrives
    # (the realistic scenario, 484 s, runs on while the test reads the periodic status)
    proc = start_node(PLANT, '-p', 'scenario:=realistic', '-p', 'mode:=realtime',
                      '-p', 'start_delay:=0.0', '-p', 'command_timeout_periods:=100000')
    try:
        drv = Driver(probe)
        m = drv.wait_measurement(0)
        drv.command(m.step, 0.7)
        assert probe.spin_until(lambda: any(t.current == 0.7 for t in drv.truth))
        bad = 0
        k = drv.meas[-1].step
        for i in range(20):                            # one burst: one episode, one warning
            drv.command(k + i, 0.9, epoch=m.epoch + 1)    # another plant session
            drv.command(2**64 - 1 - i, 0.9)               # a step the plant has not reached
            drv.command(k + 100000 + i, math.nan)         # a future step: stale, not NaN
            bad += 3
        assert probe.spin_until(lambda: drv.status[-1].stale_commands >= bad, timeout=60)
        last = drv.status[-1]
        assert last.stale_commands == bad
        assert last.rejected_commands == 0
        assert not any(t.current == 0.9 for t in drv.truth)
        # the good command is held to the end (zero-order hold) and fed the watchdog
        assert drv.truth[-1].current == 0.7 and last.timeouts == 0
    finally:
        code = stop(proc, signal.SIGTERM)
    text = output(proc)
    assert code == 0, text
    assert text.count('stale valve command') == 1


CONTROLLER = 'roofbolter_control.controller_node'


def _graph_plant(mode, *args):
    # the realistic scenario (484 s) does not end during the test
    return start_node(PLANT, '-p', 'scenario:=realistic', '-p', 'mode:=%s' % mode,
                      '-p', 'start_delay:=0.2', *args)


def _drain(probe, *boxes, quiet=0.5):
    """Spin until no message has arrived in ``boxes`` for ``quiet`` s (a wait, no assert)."""
    count, since = None, time.monotonic()
    while time.monotonic() - since < quiet:
        if sum(len(b) for b in boxes) != count:
            count, since = sum(len(b) for b in boxes), time.monotonic()
        rclpy.spin_once(probe, timeout_sec=0.05)


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_restarted_plant_is_answered_by_the_running_controller(probe, mode):
    ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    plant = _graph_plant(mode)
    try:
        data = qos.data_qos()
        meas = probe.collect(RotationMeasurement, MEASURED_SPEED, data)
        truth = probe.collect(PlantTruth, PLANT_TRUTH, data)
        probe.collect(Clock, '/clock', data)
        first_run = 3000
        # both subscriptions past first_run: on a loaded machine the truth one may match
        # seconds after the measurement one (which alone lets the plant start)
        assert probe.spin_until(lambda: meas and meas[-1].step >= first_run and truth
                                and truth[-1].step >= first_run, timeout=120), \
            output(plant) + output(ctrl)
        old_epoch = meas[-1].epoch
        assert any(t.current != 0.0 for t in truth)     # the controller drove the valve
        assert stop(plant) == 0, output(plant)
        _drain(probe, meas, truth)
        meas.clear()
        truth.clear()
        # the new plant starts once its writers matched the probe (controller and probe on the
        # measurement; the probe on truth and /clock), so the probe sees it from step 0
        plant = _graph_plant(mode, '-p', 'min_subscribers:=2', '-p', 'min_recorders:=1')
        # the new session (new epoch, steps from 0 again) is answered: in lockstep it steps
        # on, in real time the controller's currents reach the valve long before the new
        # plant's step passes the old one (the old controller ignored steps <= 3000)
        assert probe.spin_until(lambda: any(m.epoch != old_epoch and m.step >= 300
                                            for m in meas), timeout=120), \
            output(plant) + output(ctrl)
        assert probe.spin_until(lambda: any(t.current != 0.0 for t in truth), timeout=60)
        first_driven = min(t.step for t in truth if t.current != 0.0)
        assert first_driven < first_run // 2, first_driven
    finally:
        code = stop(plant)
        ctrl_code = stop(ctrl)
    assert code == 0, output(plant)
    assert ctrl_code == 0, output(ctrl)


def test_realtime_plant_does_not_apply_the_commands_a_stopped_controller_queued(probe):
    ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    plant = _graph_plant('realtime')
    try:
        data = qos.data_qos()
        truth = probe.collect(PlantTruth, PLANT_TRUTH, data)
        cmds = probe.collect(ValveCommand, VALVE_COMMAND, data)
        status = probe.collect(PlantStatus, PLANT_STATUS, qos.latched_qos())
        assert probe.spin_until(lambda: any(t.current != 0.0 for t in truth), timeout=120)
        ctrl.send_signal(signal.SIGSTOP)
        stopped_at = truth[-1].step
        # 500 plant steps without the controller (1 s at h = 2 ms)
        assert probe.spin_until(lambda: truth[-1].step >= stopped_at + 500, timeout=120)
        ctrl.send_signal(signal.SIGCONT)
        resumed_at = truth[-1].step
        assert probe.spin_until(lambda: truth[-1].step >= resumed_at + 1000, timeout=120)
        # every command the valve got answers one of the last 5 steps before it was applied
        # (truth k + 1 carries the current integrated over step k)
        # (only currents that one command carried: a limit value such as i_max is ambiguous)
        by_current = {}
        for c in cmds:
            by_current.setdefault(c.current, []).append(c.step)
        checked = 0
        for t in truth:
            k = t.step - 1
            steps = by_current.get(t.current, [])
            if t.current != 0.0 and len(steps) == 1:
                checked += 1
                assert k - 5 < steps[0] <= k, (t.step, t.current, steps, resumed_at)
        assert checked >= 1         # not vacuous (under load few commands are in time)
        assert probe.spin_until(lambda: status and status[-1].step > resumed_at + 500,
                                timeout=60)
        assert status[-1].stale_commands > 0 and status[-1].timeouts >= 1
    finally:
        ctrl.send_signal(signal.SIGCONT)
        code = stop(plant)
        ctrl_code = stop(ctrl)
    assert code == 0, output(plant)
    assert ctrl_code == 0, output(ctrl)
