"""ROS 2 node ``plant``: the simulated rotation system of a hydraulic roofbolter (glue only).

Publishes (see :mod:`roofbolter_plant.ros_common` for names and QoS)
  ``/roofbolter/measured_speed`` RotationMeasurement, one per control step k
  ``/roofbolter/plant_truth``    PlantTruth, the ground truth at the same step
  ``/roofbolter/setpoint``       SpeedSetpoint, the scenario's schedule (changes only)
  ``/roofbolter/plant_status``   PlantStatus, on every state change and every 500 steps
  ``/clock``                     rosgraph_msgs/Clock = k h (lockstep mode only)
Subscribes
  ``/roofbolter/valve_command``  ValveCommand (A), answering step k
  ``/roofbolter/setpoint``       a SpeedSetpoint whose source is not 'scenario' overrides the
                                 schedule from then on

Modes (read-only parameter ``mode``)
  ``lockstep``: step k + 1 is integrated only when the command answering step k arrives; time
  is simulated (stamps and /clock = k h). Runs are deterministic and as fast as the transport.
  ``realtime``: a wall timer steps every h with the last command (zero-order hold); commands
  that arrive after their step are counted late, steps without a fresh command missing; no
  command for ``command_timeout_periods`` periods puts the valve in its safe position (0 A,
  no flow) and logs once.

Start and end: the plant waits in WAITING until ``min_subscribers`` subscribe to the
measurement and a publisher of commands exists, then ``start_delay`` s more, then RUNNING. After
the last step it publishes FINISHED and idles until stopped (SIGINT/SIGTERM), or exits by
itself after ``exit_delay`` s when that is >= 0.
"""

import sys
import time

from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import PlantTruth
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant import ros_common
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_plant.session import SAFE_CURRENT
from rosgraph_msgs.msg import Clock

MODES = ('lockstep', 'realtime')
STATUS_EVERY = 500
"""Steps between two periodic PlantStatus messages (count)."""

_TRUTH_FIELDS = ('time', 'angle', 'speed', 'acceleration', 'jerk', 'load_pressure',
                 'spool_position', 'current', 'load_torque', 'gain_f', 'total_disturbance',
                 'setpoint', 'depth')


def _describe(text, read_only=False, low=None, high=None, integer=False):
    d = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high,
                                                         step=0.0)]
    return d


class PlantNode(Node):
    """The plant node; see the module docstring for topics, modes and parameters."""

    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        p = self.declare_parameter(
            'scenario', 'default',
            _describe('Scenario: a packaged name (default, realistic, step, paper) or a YAML '
                      'path.', read_only=True)).value
        self.mode = self.declare_parameter(
            'mode', 'lockstep',
            _describe("Simulation mode: 'lockstep' (simulated time, steps on each command) "
                      "or 'realtime' (wall timer every h).", read_only=True)).value
        seed = self.declare_parameter(
            'seed', -1,
            _describe('Seed of the measurement noise; -1 keeps the scenario seed (count).',
                      read_only=True, low=-1, high=2**31 - 1, integer=True)).value
        noise_std = self.declare_parameter(
            'noise_std', -1.0,
            _describe("Std of the measurement noise (rad/s, the scenario's units); -1 keeps "
                      "the scenario's.", read_only=True, low=-1.0, high=1.0e6)).value
        duration = self.declare_parameter(
            'duration', -1.0,
            _describe('Length of the run (s), a whole number of periods; -1 keeps the '
                      "scenario's.", read_only=True, low=-1.0, high=1.0e6)).value
        self.min_subscribers = self.declare_parameter(
            'min_subscribers', 1,
            _describe('Subscribers of the measurement to wait for before stepping (count); '
                      'the launcher sets 2 (controller and recorder).',
                      low=0, high=100, integer=True)).value
        self.start_delay = self.declare_parameter(
            'start_delay', 0.5,
            _describe('Wall time to wait after the subscribers matched, before step 0 (s).',
                      low=0.0, high=60.0)).value
        self.timeout_periods = self.declare_parameter(
            'command_timeout_periods', 5,
            _describe('Real-time mode: periods without a command before the valve closes '
                      '(count).', low=1, high=100000, integer=True)).value
        self.resend_after = self.declare_parameter(
            'resend_after', 1.0,
            _describe('Lockstep mode: wall time without an answer before measurement k is '
                      'published again (s).', low=0.05, high=60.0)).value
        self.exit_delay = self.declare_parameter(
            'exit_delay', -1.0,
            _describe('Wall time after FINISHED before the node exits by itself (s); '
                      '-1 = stay until stopped.', low=-1.0, high=3600.0)).value
        self.add_on_set_parameters_callback(self._on_set_parameters)

        if self.mode not in MODES:
            raise ParameterError('mode: must be one of %s, got %r' % (MODES, self.mode),
                                 field='mode')
        self.scenario = Scenario.load(p)
        if noise_std != -1.0 or duration != -1.0:   # -1: keep the scenario's value
            self.scenario = self.scenario.replace(
                noise_std=None if noise_std == -1.0 else noise_std,
                duration=None if duration == -1.0 else duration)
        self.session = PlantSession(self.scenario, seed=None if seed < 0 else seed)
        self.h = self.scenario.period
        self.lockstep = self.mode == 'lockstep'

        rc = ros_common
        data, latched = rc.data_qos(), rc.latched_qos()
        self.pub_meas = rc.create_publisher(self, RotationMeasurement, rc.MEASUREMENT_TOPIC,
                                            data)
        self.pub_truth = rc.create_publisher(self, PlantTruth, rc.TRUTH_TOPIC, data)
        self.pub_setpoint = rc.create_publisher(self, SpeedSetpoint, rc.SETPOINT_TOPIC, latched)
        self.pub_status = rc.create_publisher(self, PlantStatus, rc.STATUS_TOPIC, latched)
        self.pub_clock = (rc.create_publisher(self, Clock, '/clock', data) if self.lockstep
                          else None)
        rc.create_subscription(self, ValveCommand, rc.COMMAND_TOPIC, self._on_command, data)
        rc.create_subscription(self, SpeedSetpoint, rc.SETPOINT_TOPIC, self._on_setpoint, latched)

        self.done = False
        self.state = PlantStatus.STATE_WAITING
        self.late = self.missing = self.stale = self.timeouts = 0
        self._matched_at = None
        self._sent_at = 0.0
        self._finished_at = None
        self._schedule = self.session.setpoint_changes()
        self._next_sp = 0
        self._lookahead = max(1, int(round(0.05 / self.h)))
        self._last_cmd = None          # (step, current A, wall time s)
        self._valve_closed = False
        self._meas = RotationMeasurement()
        self._truth = PlantTruth()
        self._clock_msg = Clock()
        self._publish_status()
        self.create_timer(0.05, self._supervise)
        self._step_timer = None
        self.get_logger().info(
            'plant ready: scenario %r (%d steps of %g s, %s), waiting for %d subscriber(s)'
            % (self.scenario.name, self.session.total_steps, self.h, self.mode,
               self.min_subscribers))

    # -- parameters ----------------------------------------------------------------------------

    def _on_set_parameters(self, params):
        for param in params:
            if param.name == 'command_timeout_periods':
                self.timeout_periods = param.value
            elif param.name == 'start_delay':
                self.start_delay = param.value
            elif param.name == 'resend_after':
                self.resend_after = param.value
            elif param.name == 'min_subscribers':
                self.min_subscribers = param.value
            elif param.name == 'exit_delay':
                self.exit_delay = param.value
        return SetParametersResult(successful=True)

    # -- life cycle ----------------------------------------------------------------------------

    def _supervise(self):
        now = time.monotonic()
        if self.state == PlantStatus.STATE_WAITING:
            ready = (self.pub_meas.get_subscription_count() >= self.min_subscribers
                     and self.count_publishers(ros_common.COMMAND_TOPIC) >= 1)
            if not ready:
                self._matched_at = None
                return
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at >= self.start_delay:
                self._start()
        elif self.state == PlantStatus.STATE_RUNNING:
            if self.lockstep and now - self._sent_at > self.resend_after:
                self.get_logger().warn('no command for step %d after %.1f s: publishing the '
                                       'measurement again' % (self.session.k,
                                                              self.resend_after),
                                       throttle_duration_sec=10.0)
                self._publish_step(resend=True)
        elif self._finished_at is not None and 0.0 <= self.exit_delay <= now - self._finished_at:
            self.done = True

    def _start(self):
        self.state = PlantStatus.STATE_RUNNING
        self.get_logger().info('running')
        self._publish_status()
        if self.lockstep:
            self._publish_step()
        else:
            self._last_cmd = None
            self._run_started = time.monotonic()
            self._publish_step()
            self._step_timer = self.create_timer(self.h, self._on_tick)

    def _finish(self):
        self.state = PlantStatus.STATE_FINISHED
        self._finished_at = time.monotonic()
        if self._step_timer is not None:
            self._step_timer.cancel()
        self._publish_status()
        s = self.session
        self.get_logger().info(
            'scenario finished: %d steps, t = %.3f s, speed %.3f rad/s; commands rejected %d, '
            'saturated %d, late %d, missing %d, stale %d, timeouts %d'
            % (s.k, s.time, s.plant.speed, s.rejected, s.saturated, self.late, self.missing,
               self.stale, self.timeouts))

    # -- stepping ------------------------------------------------------------------------------

    def _on_command(self, msg):
        if self.state != PlantStatus.STATE_RUNNING:
            return
        k = self.session.k
        if self.lockstep:
            if msg.step != k:
                self.stale += 1
                return
            self._advance(msg.current)
        else:
            if msg.step < k:
                self.late += 1
            self._last_cmd = (msg.step, msg.current, time.monotonic())

    def _on_tick(self):
        if self.state != PlantStatus.STATE_RUNNING:
            return
        now = time.monotonic()
        k = self.session.k
        cmd = self._last_cmd
        if cmd is None or cmd[0] != k:
            self.missing += 1
        last_heard = self._run_started if cmd is None else cmd[2]
        if now - last_heard > self.timeout_periods * self.h:
            if not self._valve_closed:
                self.timeouts += 1
                self._valve_closed = True
                self.get_logger().warn('no valve command for %d periods: valve closed (%g A)'
                                       % (self.timeout_periods, SAFE_CURRENT))
            current = SAFE_CURRENT
        elif cmd is None:
            current = SAFE_CURRENT         # no command yet: the valve stays closed
        else:
            if self._valve_closed:
                self._valve_closed = False
                self.get_logger().info('valve commands resumed at step %d' % k)
            current = cmd[1]
        self._advance(current)

    def _advance(self, current):
        s = self.session
        before = s.rejected
        s.apply(current)
        if s.rejected != before:
            self.get_logger().warn('valve command %r rejected (not finite): valve to its safe '
                                   'position for step %d' % (current, s.k - 1),
                                   throttle_duration_sec=5.0)
        self._publish_step()
        if s.k % STATUS_EVERY == 0:
            self._publish_status()
        if s.finished:
            self._finish()

    def _stamp(self):
        if self.lockstep:
            return ros_common.stamp_from_seconds(Time(), self.session.time)
        return self.get_clock().now().to_msg()

    def _publish_step(self, resend=False):
        # The measurement goes out first, so that the controller computes while the plant
        # publishes /clock and the truth (the setpoint schedule is sent ahead of its step).
        s = self.session
        stamp = self._stamp()
        if not resend:
            self._publish_schedule(stamp)
        meas = self._meas
        meas.header.stamp = stamp
        meas.step = s.k
        meas.speed = s.measured
        self.pub_meas.publish(meas)
        self._sent_at = time.monotonic()
        if resend:
            return
        if self.lockstep:
            self._clock_msg.clock = stamp
            self.pub_clock.publish(self._clock_msg)
        truth = self._truth
        truth.header.stamp = stamp
        values = s.truth()
        truth.step = values['step']
        for name in _TRUTH_FIELDS:
            setattr(truth, name, float(values[name]))
        truth.stratum_index = values['stratum_index']
        truth.stratum = values['stratum']
        truth.event = values['event']
        self.pub_truth.publish(truth)

    def _publish_schedule(self, stamp):
        if self.session.override is not None:
            return
        k = self.session.k
        horizon = k + (self._lookahead if self.lockstep else 0)
        while self._next_sp < len(self._schedule) and self._schedule[self._next_sp][0] <= horizon:
            step, speed = self._schedule[self._next_sp]
            msg = SpeedSetpoint(step=step, speed=float(speed), source='scenario')
            msg.header.stamp = stamp
            self.pub_setpoint.publish(msg)
            self._next_sp += 1

    def _on_setpoint(self, msg):
        if msg.source == 'scenario':
            return
        try:
            value = self.session.set_override(msg.speed)
        except ValueError as exc:
            self.get_logger().warn('setpoint override ignored: %s' % exc)
            return
        if value != msg.speed:
            self.get_logger().warn('setpoint override %.3f rad/s clamped to %.3f rad/s'
                                   % (msg.speed, value))
        self.get_logger().info('setpoint override from %r: %.3f rad/s; the scenario schedule '
                               'is no longer published' % (msg.source or '?', value))

    def _publish_status(self):
        s = self.session
        msg = PlantStatus(state=self.state, mode=self.mode, step=s.k, total_steps=s.total_steps,
                          period=float(self.h), late_commands=self.late,
                          missing_commands=self.missing, rejected_commands=s.rejected,
                          saturated_commands=s.saturated, timeouts=self.timeouts)
        msg.header.stamp = self._stamp()
        self.pub_status.publish(msg)


def main(args=None):
    stop = ros_common.install_stop_handlers()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = PlantNode()
        ros_common.spin(node, stop)
    except (ScenarioError, ParameterError) as exc:
        print('plant_node: error: %s' % exc, file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
