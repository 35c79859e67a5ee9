"""ROS 2 node ``plant``: the simulated rotation system of a hydraulic roofbolter (glue only).

Glue around :class:`roofbolter_plant.session.PlantSession` and
:class:`roofbolter_plant.admission.CommandGate`: it publishes the measurement of each step
and integrates the valve command that answers it (lockstep or real time).

Details: docs/modules.md, ``roofbolter_plant.plant_node``.
"""

import sys
import time
from typing import Any, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.exceptions import InvalidParameterValueException
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNode
from rclpy.lifecycle import TransitionCallbackReturn
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import PlantTruth
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant.admission import CommandGate
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.hydraulics import MAX_INPUT_DELAY
from roofbolter_plant.params import MAX_VALVE_TIME_CONSTANT
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_plant.session import SAFE_CURRENT
from roofbolter_ros import diagnostics as rosdiag
from roofbolter_ros import flow
from roofbolter_ros import lifecycle as roslifecycle
from roofbolter_ros import names
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos as rosqos
from roofbolter_ros import realtime
from roofbolter_ros import verdict
from rosgraph_msgs.msg import Clock

MODES = ('lockstep', 'realtime')
STATUS_EVERY = 500
SETPOINT_WAIT = 2.0
"""Lockstep: how long a measurement waits for the setpoint readers' acknowledgements (s)."""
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


_TYPE_NAMES = {bool: 'a boolean', int: 'an integer', float: 'a floating-point number',
               str: 'a string'}


def _refusal(name, default, descriptor, exc, given=None):
    """One line: why rclpy refused the start value of parameter ``name``."""
    value = getattr(given, 'value', None)
    shown = '' if given is None else ', got %r' % (value,)
    if isinstance(exc, InvalidParameterTypeException):
        hint = ' (write 1.0, not 1)' if isinstance(default, float) else ''
        return '%s: must be %s%s%s (%s)' % (name, _TYPE_NAMES[type(default)], hint, shown,
                                            descriptor.description)
    if isinstance(exc, InvalidParameterValueException):
        ranges = list(descriptor.integer_range) or list(descriptor.floating_point_range)
        if ranges:
            return '%s: must be in [%s, %s]%s (%s)' % (
                name, ranges[0].from_value, ranges[0].to_value, shown, descriptor.description)
    return '%s: %s' % (name, exc)


class PlantNode(LifecycleNode):
    """
    The plant node; see the module docstring for topics, modes and parameters.

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.lifecycle.LifecycleNode`` (e.g. ``context``, ``namespace``).

    Notes
    -----
    ``__init__`` declares and checks the parameters (a start value rclpy refuses raises
    ParameterError naming it); the session (the plant core) is built once, in
    :meth:`on_configure`, from them. The ``on_*`` lifecycle callbacks take the state the
    transition starts from (``rclpy.lifecycle.LifecycleState``) and return
    ``TransitionCallbackReturn``.
    """

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault('namespace', names.NAMESPACE)
        super().__init__(names.PLANT_NODE, **kwargs)
        self._scenario_name = self._declare(
            'scenario', 'default',
            _describe('Scenario: a packaged name (default, realistic, step, paper) or a YAML '
                      'path.', read_only=True))
        self.mode = self._declare(
            'mode', 'lockstep',
            _describe("Simulation mode: 'lockstep' (simulated time, steps on each command) "
                      "or 'realtime' (wall timer every h).", read_only=True))
        self._seed = self._declare(
            'seed', -1,
            _describe('Seed of the measurement noise; -1 keeps the scenario seed (count).',
                      read_only=True, low=-1, high=2**31 - 1, integer=True))
        self._noise_std = self._declare(
            'noise_std', -1.0,
            _describe("Std of the measurement noise (rad/s, the scenario's units); -1 keeps "
                      "the scenario's.", read_only=True, low=-1.0, high=1.0e6))
        self._duration = self._declare(
            'duration', -1.0,
            _describe('Length of the run (s), a whole number of periods; -1 keeps the '
                      "scenario's.", read_only=True, low=-1.0, high=1.0e6))
        self._input_delay = self._declare(
            'input_delay', -1.0,
            _describe('Input delay of the valve (s, >= 0): it applies at t the command given '
                      'at t - input_delay, any value (not only whole periods); -1 keeps the '
                      "scenario's (0 = none).", read_only=True, low=-1.0,
                      high=MAX_INPUT_DELAY))
        self._valve_time_constant = self._declare(
            'valve_time_constant', -1.0,
            _describe('Time constant of the spool first-order lag (s, >= 0; 0 = the static '
                      "valve of Eq. 5-6); -1 keeps the plant file's.", read_only=True,
                      low=-1.0, high=MAX_VALVE_TIME_CONSTANT))
        self.min_subscribers = self._declare(
            'min_subscribers', 1,
            _describe('Subscribers of the measurement to wait for before stepping (count); '
                      'the launcher sets 2 (controller and recorder); with >= 1 the plant '
                      'also waits for a publisher of valve commands; 0 = start at once '
                      '(after start_delay), without a controller.',
                      low=0, high=100, integer=True))
        self.min_recorders = self._declare(
            'min_recorders', 0,
            _describe('Subscribers that the truth writer (and, in lockstep, the /clock '
                      'writer) must have matched before stepping (count); the launcher sets '
                      '1 (its recorder), so the bag holds every step from 0.',
                      low=0, high=100, integer=True))
        self.start_delay = self._declare(
            'start_delay', 0.5,
            _describe('Wall time to wait after the subscribers matched, before step 0 (s).',
                      low=0.0, high=60.0))
        self.timeout_periods = self._declare(
            'command_timeout_periods', 5,
            _describe('Real-time mode: a command is applied only if it answers one of the '
                      'last N steps, and the valve closes when the last finite one answers a '
                      'step N or more steps back (count).', low=1, high=100000, integer=True))
        self.resend_after = self._declare(
            'resend_after', 1.0,
            _describe('Lockstep mode: wall time without an answer before measurement k is '
                      'published again (s).', low=0.05, high=60.0))
        self.exit_delay = self._declare(
            'exit_delay', -1.0,
            _describe('Wall time after FINISHED before the node exits by itself (s); '
                      '-1 = stay until stopped.', low=-1.0, high=3600.0))
        autostart = self._declare(
            'autostart', True,
            _describe('Configure and activate at start (true: one command, `ros2 run`); '
                      'false: wait in unconfigured for the lifecycle services '
                      '(<node>/change_state), as the launcher does.', read_only=True))
        # the real-time policy (roofbolter_ros.realtime), applied by run_node once built
        self.realtime_request = realtime.Request(
            self._declare('realtime_priority', realtime.DEFAULT_PRIORITY,
                          realtime.descriptor('realtime_priority')),
            self._declare('lock_memory', False, realtime.descriptor('lock_memory')),
            off_reason='lockstep mode: simulated time, no deadline' if self.mode == 'lockstep'
            else '')
        self.max_missing = self._declare(
            'max_missing', verdict.DEFAULT_MAX_MISSING,
            _describe('Real-time mode: share of steps without a fresh command (fraction) above '
                      'which the finish line calls the run DEGRADED (roofbolter_ros.verdict).',
                      low=0.0, high=1.0))
        errors, warnings = rosnode.unknown_parameters(self)
        if errors:
            raise ParameterError('; '.join(errors))
        for text in warnings:
            self.get_logger().warn(text)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # an invalid change_state request: success false, the node goes on (rclcpp's way)
        roslifecycle.refuse_invalid_transitions(self)
        self.done = False
        self.configure_error: Optional[Exception] = None
        self.gate: Any = None           # the command gate: made with the session
        self.state = PlantStatus.STATE_WAITING
        self._active = False
        self._activations = 0
        self._endpoints: List[Tuple[str, Any]] = []
        self._step_timer: Any = None
        self._supervisor: Any = None
        self._diag_mark = (time.monotonic(), 0, (0,) * 6)   # (s, step, counts) at the report
        self._diag_seen = (0,) * 6                          # counts at the last level check
        self._diag_trouble = [-1e9, -1e9]   # monotonic s of the last lost command, trip
        self.diagnostics = rosdiag.Diagnostics(self, rosdiag.hardware_id(self),
                                               self._diagnostic_report)
        if autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                # None when on_configure raised something else (rclpy swallows it, ERROR)
                raise self.configure_error or ParameterError(
                    'configure failed: unexpected error in on_configure')
            self.trigger_activate()

    # -- life cycle (managed node) -------------------------------------------------------------

    def on_configure(self, state: Any) -> TransitionCallbackReturn:
        """Read and validate the parameters, build the session and the endpoints."""
        try:
            self._configure()
        except (ScenarioError, ParameterError) as exc:
            self.configure_error = exc
            self.get_logger().error('configure failed: %s' % exc)
            self._destroy_endpoints()
            return TransitionCallbackReturn.FAILURE
        self.configure_error = None
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: Any) -> TransitionCallbackReturn:
        """Start: wait for the subscribers, then step (a re-activation: valve from safe)."""
        if self._activations:
            # what the valve held before the deactivation is void: safe until a fresh command
            counters = self.gate.counters
            self.gate = self._make_gate()
            self.gate.counters = counters
        self._activations += 1
        self._active = True
        self._matched_at: Optional[float] = None
        self.get_logger().info('active: waiting for %d subscriber(s)' % self.min_subscribers)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: Any) -> TransitionCallbackReturn:
        """Stop stepping; the valve is safe (0 A) until a fresh command after activation."""
        self._active = False
        if self._step_timer is not None:
            self._step_timer.cancel()
            self._step_timer = None
        self._held_since: Optional[float] = None
        if self.state == PlantStatus.STATE_RUNNING:
            self.state = PlantStatus.STATE_WAITING
        self._publish_status()
        self.get_logger().info('inactive at step %d: stepping stopped, valve safe (%g A)'
                               % (self.session.k, SAFE_CURRENT))
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: Any) -> TransitionCallbackReturn:
        """Flush and destroy the endpoints and the session (back to unconfigured)."""
        rosnode.flush_publishers(self)
        self._destroy_endpoints()
        self.state = PlantStatus.STATE_WAITING
        self._activations = 0
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: Any) -> TransitionCallbackReturn:
        """Flush the publishers; the process then exits."""
        self._active = False
        rosnode.flush_publishers(self)
        self.done = True
        return TransitionCallbackReturn.SUCCESS

    def _make_gate(self):
        # an episode of warnings ends after 1 s of steps without the trouble (count)
        return CommandGate(self.session, self.epoch, self.lockstep, self.timeout_periods,
                           quiet_steps=max(1, int(round(1.0 / self.h))))

    def _destroy_endpoints(self):
        for kind, entity in self._endpoints:
            getattr(self, 'destroy_' + kind)(entity)
        self._endpoints = []
        self._step_timer = None
        self._supervisor = None

    def _configure(self):
        """Build session, gate and endpoints from the parameters (ParameterError if invalid)."""
        # Plant session id (ns since the Unix epoch), in every measurement and status.
        self.epoch = time.time_ns()
        self.mode = self.get_parameter('mode').value
        seed = self._seed
        noise_std, duration = self._noise_std, self._duration
        if self.mode not in MODES:
            raise ParameterError('mode: must be one of %s, got %r' % (MODES, self.mode),
                                 field='mode')
        self.scenario = Scenario.load(self._scenario_name)
        replaced = {name: None if value == -1.0 else value     # -1: keep the scenario's
                    for name, value in (('noise_std', noise_std), ('duration', duration),
                                        ('input_delay', self._input_delay),
                                        ('valve_time_constant', self._valve_time_constant))}
        if any(value is not None for value in replaced.values()):
            self.scenario = self.scenario.replace(**replaced)
        self.session = PlantSession(self.scenario, seed=None if seed < 0 else seed)
        self.h = self.scenario.period
        self.lockstep = self.mode == 'lockstep'
        self.gate = self._make_gate()

        q = rosqos
        data, latched = q.data_qos(), q.latched_qos()
        self.pub_meas = q.create_publisher(self, RotationMeasurement, names.MEASURED_SPEED, data)
        self.pub_truth = q.create_publisher(self, PlantTruth, names.PLANT_TRUTH, data)
        self.pub_setpoint = q.create_publisher(self, SpeedSetpoint, names.ACTIVE_SETPOINT,
                                               latched)
        self.pub_status = q.create_publisher(self, PlantStatus, names.PLANT_STATUS, latched)
        self.pub_clock: Any = (q.create_publisher(self, Clock, names.CLOCK, data)
                               if self.lockstep else None)
        # lockstep flow control (flow.AckGate): never more than FLOW_EVERY steps ahead of a
        # reliable subscriber of what the plant publishes
        self._flow: Any = (flow.AckGate([self.pub_meas, self.pub_clock, self.pub_truth,
                                         self.pub_setpoint, self.pub_status])
                           if self.lockstep else None)
        self._held_since = None
        self._stall_logged = False
        self._gap = self._longest_gap = 0       # steps without a fresh command (count)
        try:        # the control path's reader: real time best effort, every command seen
            cmd_qos = q.stream_reader_qos(self.mode, depth=names.STREAM_DEPTH)
        except ValueError as exc:       # a bad ROOFBOLTER_REALTIME_QOS
            raise ParameterError(str(exc), field='mode') from None
        self.sub_cmd = q.create_subscription(self, ValveCommand, names.VALVE_COMMAND,
                                             self._on_command, cmd_qos)
        self.sub_setpoint = q.create_request_subscription(self, SpeedSetpoint, names.SETPOINT,
                                                          self._on_setpoint)
        # another plant in this namespace: its status (another epoch) reaches us
        self.sub_status = q.create_subscription(self, PlantStatus, names.PLANT_STATUS,
                                                self._on_other_status, latched)
        self._others = set()

        self.state = PlantStatus.STATE_WAITING
        self._matched_at = None
        self._sent_at = 0.0
        self._finished_at = None
        self._schedule = self.session.setpoint_changes()
        self._next_sp = 0
        self._lookahead = max(1, int(round(0.05 / self.h)))
        self._published = -1          # the last step whose measurement went out (-1: none)
        self._meas = RotationMeasurement(epoch=self.epoch)
        self._truth = PlantTruth()
        self._clock_msg = Clock()
        self._supervisor = self.create_timer(0.05, self._supervise)
        self._step_timer = None
        self._endpoints = ([('publisher', p) for p in (
            self.pub_meas, self.pub_truth, self.pub_setpoint, self.pub_status, self.pub_clock)
            if p is not None] + [('subscription', self.sub_cmd)]
            + [('subscription', self.sub_setpoint), ('subscription', self.sub_status)]
            + [('timer', self._supervisor)])
        self._publish_status()
        tau = getattr(self.scenario.params, 'valve_time_constant', 0.0)
        omega = getattr(self.scenario.params, 'valve_natural_frequency', 0.0)
        actuator = ''
        if self.scenario.input_delay > 0.0 or tau > 0.0 or omega > 0.0:
            actuator = '; input delay %r s, valve time constant %r s' % (
                self.scenario.input_delay, tau)
            if omega > 0.0:
                actuator += ', second-order valve %r rad/s, damping %r' % (
                    omega, self.scenario.params.valve_damping)
        self.get_logger().info(
            'plant ready: scenario %r (%d steps of %g s, %s%s), waiting for %d subscriber(s)'
            % (self.scenario.name, self.session.total_steps, self.h, self.mode, actuator,
               self.min_subscribers))

    # -- parameters ----------------------------------------------------------------------------

    def _declare(self, name, default, descriptor):
        """Declare a parameter; a start value rclpy refuses raises ParameterError naming it."""
        rosnode.coerce_start_value(self, name, default)
        try:
            return self.declare_parameter(name, default, descriptor).value
        except ParameterException as exc:
            raise ParameterError(_refusal(name, default, descriptor, exc,
                                          getattr(self, '_parameter_overrides', {}).get(name)),
                                 field=name) from None

    def _on_set_parameters(self, params):
        for param in params:
            if param.name == 'command_timeout_periods':
                self.timeout_periods = param.value
                self.gate.set_timeout_periods(param.value)
            elif param.name == 'start_delay':
                self.start_delay = param.value
            elif param.name == 'resend_after':
                self.resend_after = param.value
            elif param.name == 'min_subscribers':
                self.min_subscribers = param.value
            elif param.name == 'min_recorders':
                self.min_recorders = param.value
            elif param.name == 'exit_delay':
                self.exit_delay = param.value
            elif param.name == 'max_missing':
                self.max_missing = param.value
        return SetParametersResult(successful=True)

    # -- life cycle ----------------------------------------------------------------------------

    def _supervise(self):
        now = time.monotonic()
        if not self._active:
            return
        if self.state == PlantStatus.STATE_WAITING:
            # matched on the writers' side: what a writer has not matched it does not send;
            # every count is of this node's own (remapped) endpoints
            others = self.min_recorders
            ready = (self.pub_meas.get_subscription_count() >= self.min_subscribers
                     and self.pub_truth.get_subscription_count() >= others
                     and (self.pub_clock is None
                          or self.pub_clock.get_subscription_count() >= others)
                     and (self.min_subscribers == 0
                          or self.sub_cmd.get_publisher_count() >= 1))
            if not ready:
                self._matched_at = None
                return
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at >= self.start_delay:
                self._start()
        elif self.state == PlantStatus.STATE_RUNNING:
            if self._held_since is not None:
                self._release(now)
            elif self.lockstep and now - self._sent_at > self.resend_after:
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
        # after a re-activation step k was published already: the measurement again only
        self._publish_step(resend=self._activations > 1 and self.session.k > 0)
        if not self.lockstep:
            self._step_timer = self.create_timer(self.h, self._on_tick)
            self._endpoints.append(('timer', self._step_timer))

    def _finish(self):
        self.state = PlantStatus.STATE_FINISHED
        self._finished_at = time.monotonic()
        if self._step_timer is not None:
            self._step_timer.cancel()
        self._publish_status()
        s, c = self.session, self.gate.counters
        self.get_logger().info(
            'scenario finished: %d steps, t = %.3f s, speed %.3f rad/s; commands rejected %d, '
            'saturated %d, late %d, stale %d; steps missing a command %d; timeouts %d'
            % (s.k, s.time, s.plant.speed, c.rejected, c.saturated, c.late, c.stale,
               c.missing, c.timeouts))
        judged = verdict.judge(verdict.Facts(
            mode=self.mode, steps=s.k, period=self.h, missing=c.missing, late=c.late,
            stale=c.stale, timeouts=c.timeouts, longest_run=self._longest_gap,
            max_missing=self.max_missing))
        if judged.degraded:
            self.get_logger().warn('verdict: %s' % judged.summary())
        else:
            self.get_logger().info('verdict: %s' % judged.summary())

    # -- stepping ------------------------------------------------------------------------------

    def _on_command(self, msg):
        if self.state != PlantStatus.STATE_RUNNING:
            return
        verdict = self.gate.receive(msg.epoch, msg.step, msg.current)
        self._log_notices()
        if self.lockstep and verdict.admitted:
            self._advance(verdict.current)
            self.gate.stepped()
            self._log_notices()

    def _on_tick(self):
        if self.state != PlantStatus.STATE_RUNNING:
            return
        missing = self.gate.counters.missing
        current = self.gate.tick()
        # the run of consecutive steps without a fresh command (the verdict's longest gap)
        self._gap = self._gap + 1 if self.gate.counters.missing > missing else 0
        self._longest_gap = max(self._longest_gap, self._gap)
        self._log_notices()
        self._advance(current)

    # -- health (/diagnostics) -----------------------------------------------------------------

    def _counts(self):
        c = self.gate.counters
        return (c.missing, c.late, c.stale, c.rejected, c.timeouts, c.saturated)

    def _health_level(self, counts=None):
        """ERROR within 1 s of a watchdog trip, WARN within 1 s of a lost command, else OK."""
        if getattr(self, 'gate', None) is None:
            return rosdiag.OK
        counts = self._counts() if counts is None else counts
        now = time.monotonic()
        seen = self._diag_seen
        if counts != seen:
            if counts[4] > seen[4]:
                self._diag_trouble[1] = now
            if any(a > b for a, b in zip(counts[:4], seen[:4])):
                self._diag_trouble[0] = now
            self._diag_seen = counts
        if now - self._diag_trouble[1] < rosdiag.PERIOD:
            return rosdiag.ERROR
        if now - self._diag_trouble[0] < rosdiag.PERIOD:
            return rosdiag.WARN
        return rosdiag.OK

    def _diagnostic_report(self):
        """Return the plant's /diagnostics report: level, message, key-values (units)."""
        if getattr(self, 'gate', None) is None:
            return rosdiag.OK, 'unconfigured', []
        s = self.session
        counts = self._counts()
        now = time.monotonic()
        then, k0, prev = self._diag_mark
        level = self._health_level(counts)
        self._diag_mark = (now, s.k, counts)
        rate = (s.k - k0) / (now - then) if now > then and s.k >= k0 else 0.0
        state = {PlantStatus.STATE_WAITING: 'waiting', PlantStatus.STATE_RUNNING: 'running',
                 PlantStatus.STATE_FINISHED: 'finished'}.get(self.state, str(self.state))
        names_ = ('missing', 'late', 'stale', 'rejected', 'watchdog trips')
        news = ['%d %s' % (a - b, n) for n, a, b in zip(names_, counts, prev) if a > b]
        message = '%s, step %d of %d (%s)%s' % (
            state, s.k, s.total_steps, self.mode,
            '; since the last report: ' + ', '.join(news) if news else '')
        values = [('rate (Hz)', rate), ('period (s)', float(self.h)),
                  ('step (count)', s.k), ('total steps (count)', s.total_steps),
                  ('missing commands (count)', counts[0]),
                  ('late commands (count)', counts[1]),
                  ('stale commands (count)', counts[2]),
                  ('rejected commands (count)', counts[3]),
                  ('watchdog trips (count)', counts[4]),
                  ('saturated commands (count)', counts[5]),
                  ('speed (rad/s)', float(s.plant.speed))]
        return level, message, values

    def _log_notices(self):
        self.diagnostics.level_is(self._health_level())
        log = self.get_logger()
        for n in self.gate.notices():
            if n.kind == 'stale':
                log.warn('stale valve command (step %d, epoch or step not current) at step %d: '
                         'not applied; counted in PlantStatus.stale_commands, not logged again '
                         'in this episode' % (n.value, n.step))
            elif n.kind == 'rejected':
                log.warn('valve command %r rejected (not finite) at step %d: valve to its safe '
                         'position; counted in PlantStatus.rejected_commands, not logged again '
                         'in this episode' % (n.value, n.step))
            elif n.kind == 'timeout':
                log.warn('no valve command answering the last %d steps at step %d: valve closed '
                         '(%g A); counted in PlantStatus.timeouts, not logged again in this '
                         'episode' % (self.gate.timeout_periods, n.step, SAFE_CURRENT))
            elif n.kind == 'resumed':
                log.info('valve commands resumed: no time-out in the last %d steps (step %d); '
                         '%d time-out(s) in that episode'
                         % (self.gate.quiet_steps, n.step, n.count))

    def _advance(self, current):
        s = self.session
        s.apply(current)
        if (self._flow is not None and self._flow.due(s.k)
                and not self._flow.acked(flow.FIRST_WAIT)):
            self._held_since = time.monotonic()     # _supervise steps on once acknowledged
            return
        self._step_on()

    def _step_on(self):
        s = self.session
        self._publish_step()
        if s.k % STATUS_EVERY == 0:
            self._publish_status()
        if s.finished:
            self._finish()
            if self._flow is not None:
                self.get_logger().info(
                    'flow control: %d waits for acknowledgements (every %d steps), %.3f s '
                    'in total' % (self._flow.waits, self._flow.every, self._flow.waited))

    def _release(self, now):
        """Flow control: publish the held step once every reader acknowledged; log a stall."""
        if not self._flow.acked(flow.RETRY_WAIT):
            if not self._stall_logged and now - self._held_since >= flow.STALL_LOG:
                self._stall_logged = True
                self.get_logger().warn(
                    'a subscriber of %s has not acknowledged for %.1f s: step %d waits for '
                    'it (lockstep flow control; logged once per stall)'
                    % (self._flow.pending, now - self._held_since, self.session.k))
            return
        if self._stall_logged:
            self.get_logger().info('subscribers caught up after %.1f s: stepping on at step %d'
                                   % (now - self._held_since, self.session.k))
        self._held_since = None
        self._stall_logged = False
        self._step_on()

    def _stamp(self):
        if self.lockstep:
            return rosnode.stamp_from_seconds(Time(), self.session.time)
        return self.get_clock().now().to_msg()

    def _publish_step(self, resend=False):
        # The measurement goes out first, so that the controller computes while the plant
        # publishes /clock and the truth (the setpoint schedule is sent ahead of its step).
        s = self.session
        stamp = self._stamp()
        if not resend and self._publish_schedule(stamp) and self.lockstep:
            self._await_setpoints()
        meas = self._meas
        meas.header.stamp = stamp
        meas.step = s.k
        meas.speed = s.measured
        self.pub_meas.publish(meas)
        self._sent_at = time.monotonic()
        if resend:
            return
        self._published = s.k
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

    def _await_setpoints(self):
        """
        Lockstep: wait until every reader acknowledged the setpoints just published.

        So the controller holds each setpoint before the measurement that follows, also
        over a lossy link that repairs it (a setpoint for step 0 lost once and repaired
        after measurement 0 made a two-host run differ from a one-host run).
        """
        from rclpy.duration import Duration
        if not self.pub_setpoint.wait_for_all_acked(Duration(seconds=SETPOINT_WAIT)):
            self.get_logger().warn('a setpoint reader has not acknowledged the setpoint for '
                                   '%.1f s: stepping on' % SETPOINT_WAIT,
                                   throttle_duration_sec=10.0)

    def _publish_schedule(self, stamp):
        if self.session.override is not None:
            return 0
        sent = 0
        k = self.session.k
        horizon = k + (self._lookahead if self.lockstep else 0)
        while self._next_sp < len(self._schedule) and self._schedule[self._next_sp][0] <= horizon:
            step, speed = self._schedule[self._next_sp]
            msg = SpeedSetpoint(step=step, speed=float(speed), source='scenario',
                                epoch=self.epoch)
            msg.header.stamp = stamp
            self.pub_setpoint.publish(msg)
            self._next_sp += 1
            sent += 1
        return sent

    def _on_setpoint(self, msg):
        """Take a setpoint request: clamp it, apply it from the next step, re-publish it."""
        if msg.source == 'scenario':
            # a schedule sample (e.g. an old bag's setpoint topic replayed): not a request
            self.get_logger().info('setpoint with source scenario ignored: only requests of '
                                   'another source override the schedule',
                                   throttle_duration_sec=10.0)
            return
        try:
            value = self.session.set_override(msg.speed)
        except ValueError as exc:
            self.get_logger().warn('setpoint override ignored: %s' % exc)
            return
        if value != msg.speed:
            self.get_logger().warn('setpoint override %.3f rad/s clamped to %.3f rad/s'
                                   % (msg.speed, value))
        # applies from the next step whose measurement goes out (0: before the first, at once)
        step = self._published + 1
        out = SpeedSetpoint(step=step, speed=float(value), source=msg.source or 'user',
                            epoch=self.epoch)
        out.header.stamp = self._stamp()
        self.pub_setpoint.publish(out)
        self.get_logger().info('setpoint override from %r: %.3f rad/s from step %d (published '
                               'on %s); the scenario schedule is no longer published'
                               % (msg.source or '?', value, step,
                                  self.pub_setpoint.topic_name))

    def _on_other_status(self, msg):
        """Report a status of another plant session on our topic (two plants here), once."""
        if msg.epoch == self.epoch or msg.epoch in self._others:
            return
        self._others.add(msg.epoch)
        if len(self._others) == 1:
            self.get_logger().error(
                'another plant publishes on %s (epoch %d, this one %d): two plants in one '
                'namespace; a controller follows one of them and drops the measurements '
                'of the other. Stop one, or start it in another namespace (-r __ns:=/rig2); '
                'logged once' % (self.pub_status.topic_name, msg.epoch, self.epoch))

    def _publish_status(self):
        s, c = self.session, self.gate.counters
        msg = PlantStatus(state=self.state, mode=self.mode, epoch=self.epoch, step=s.k,
                          total_steps=s.total_steps, period=float(self.h),
                          late_commands=c.late, missing_commands=c.missing,
                          rejected_commands=c.rejected, saturated_commands=c.saturated,
                          stale_commands=c.stale, timeouts=c.timeouts,
                          longest_missing_run=self._longest_gap)
        msg.header.stamp = self._stamp()
        self.pub_status.publish(msg)


def main(args: Optional[Sequence[str]] = None) -> int:
    """
    Run the plant node (``plant_node [--ros-args ...]``); return the exit status.

    Parameters
    ----------
    args : list of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    int
        0, or 2 with one line ``plant_node: error: ...`` for a bad parameter or file.
    """
    return rosnode.run_node(lambda stop: PlantNode(), 'plant_node',
                            errors=(ScenarioError, ParameterError), args=args, fast_acks=True,
                            description=__doc__ or '')


if __name__ == '__main__':
    sys.exit(main())
