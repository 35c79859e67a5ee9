"""ROS 2 node ``controller``: a rotary speed controller of the roofbolter (glue only).

Topics are relative names (:mod:`roofbolter_ros.names`) in the node's namespace, default
``/roofbolter`` (``--ros-args -r __ns:=/rig2`` moves them all).

Details: docs/modules.md, ``roofbolter_control.controller_node``.
"""

import sys
import time
from typing import Any, cast, Dict, List, Optional, Sequence, Set, Tuple

from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNode
from rclpy.lifecycle import TransitionCallbackReturn
from roofbolter_control import registry
from roofbolter_control.errors import ControllerError
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.factory import controller_params
from roofbolter_control.factory import make_controller
from roofbolter_control.factory import validate_params
from roofbolter_control.params_ros import core_value as _core_value
from roofbolter_control.params_ros import param_descriptor as _param_descriptor
from roofbolter_control.params_ros import ros_value as _ros_value
from roofbolter_control.presets import check_preset_for_model
from roofbolter_control.presets import preset_banner
from roofbolter_control.presets import PresetError
from roofbolter_control.sessions import SessionFollower
from roofbolter_control.stepper import Stepper
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.hydraulics import load_params
from roofbolter_ros import diagnostics as rosdiag
from roofbolter_ros import flow
from roofbolter_ros import lifecycle as roslifecycle
from roofbolter_ros import names
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos as rosqos
from roofbolter_ros import realtime

SAFE_CURRENT = 0.0
"""Valve current of the safe position (A): no flow (the plant's SAFE_CURRENT)."""

_STATE_FLOATS = ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'y', 'e', 'e_dot', 'e_int', 's', 'x2_hat',
                 'x3_hat', 'x4_hat', 'observer_input', 'observer_gain', 'e4_hat', 'f_hat', 'u0',
                 'u', 'current')
_READ_ONLY = ('algorithm', 'preset', 'design_config', 'plant_config', 'plant_model',
              'force_preset', 'h')


class ControllerNode(LifecycleNode):
    """
    The controller node; see the module docstring.

    Parameters
    ----------
    stop : roofbolter_ros.node.StopFlag, optional
        Set by SIGINT/SIGTERM: ends a flow-control wait (default a flag of its own).
    **kwargs
        Passed to ``rclpy.lifecycle.LifecycleNode`` (e.g. ``context``, ``namespace``).

    Notes
    -----
    The ``on_*`` lifecycle callbacks take the state the transition starts from
    (``rclpy.lifecycle.LifecycleState``) and return ``TransitionCallbackReturn``.
    """

    def __init__(self, stop: Optional[rosnode.StopFlag] = None, **kwargs: Any) -> None:
        kwargs.setdefault('namespace', names.NAMESPACE)
        super().__init__('controller', **kwargs)
        self._stop = stop if stop is not None else rosnode.StopFlag()
        ro = ParameterDescriptor
        algorithm = self._declare(
            'algorithm', 'smc_ineso',
            ro(description='Controller: one of %s.' % ', '.join(registry.CONTROLLER_NAMES),
               read_only=True))
        preset = self._declare(
            'preset', 'hydraulic',
            ro(description="Gain preset: 'hydraulic' (scaled to the plant configuration) or "
                           "'paper' (the paper's values, literal units).",
               read_only=True))
        design_config = self._declare(
            'design_config', '',
            ro(description='Nominal hydraulic parameter YAML the controller is designed from '
                           '(preset hydraulic: sigma from w_h, nominal gain f, f range, dead '
                           'zone, limits; setpoint clamp speed_max); empty = plant_config, '
                           'else the packaged default.', read_only=True))
        plant_config = self._declare(
            'plant_config', '',
            ro(description='Deprecated alias of design_config (kept for old launch files); '
                           "the simulated plant file is the plant node's.",
               read_only=True))
        self.min_subscribers = self._declare(
            'min_subscribers', 0,
            ro(description='Subscribers besides the plant (e.g. a recorder) that the command '
                           'and state writers must have matched before the node answers its '
                           'first measurement (count); the launcher sets 1, so its bag holds '
                           'every command and state from step 0.',
               read_only=True,
               integer_range=[IntegerRange(from_value=0, to_value=100, step=1)]))
        plant_model = self._declare(
            'plant_model', 'hydraulic',
            ro(description="Plant model the controller drives: 'hydraulic' (Eq. 1-6) or "
                           "'reduced' (Eq. 11 in paper units); preset 'paper' is refused on "
                           "'hydraulic' unless force_preset.", read_only=True))
        force_preset = self._declare(
            'force_preset', False,
            ro(description="Run preset 'paper' on the hydraulic plant anyway (true/false).",
               read_only=True))
        self.mode = self._declare(
            'mode', 'lockstep',
            ro(description="The plant's mode, 'lockstep' or 'realtime': selects the QoS of "
                           'the measurement subscription (roofbolter_ros.qos.'
                           'stream_reader_qos: realtime = best effort, latest value).',
               read_only=True))
        if self.mode not in rosqos.MODES:
            raise ParameterError('mode: must be one of %s, got %r'
                                 % (rosqos.MODES, self.mode), field='mode')
        # the real-time policy (roofbolter_ros.realtime), applied by run_node once built
        self.realtime_request = realtime.Request(
            self._declare('realtime_priority', realtime.DEFAULT_PRIORITY,
                          realtime.descriptor('realtime_priority')),
            self._declare('lock_memory', False, realtime.descriptor('lock_memory')),
            off_reason='lockstep mode: simulated time, no deadline' if self.mode == 'lockstep'
            else '')
        if design_config and plant_config and design_config != plant_config:
            raise ParameterError('design_config %r and its alias plant_config %r differ: '
                                 'give one' % (design_config, plant_config))
        try:
            check_preset_for_model(preset, plant_model, force=force_preset)
        except PresetError as err:
            raise PresetError('%s (force_preset:=true runs it anyway)' % err) from None
        self.plant = load_params(design_config or plant_config or None)
        # the start values' names, defaults and declared ranges come from the preset; the
        # core is built from them once, in on_configure (the plant node's way)
        defaults = controller_params(algorithm, preset=preset, plant=self.plant)
        # every value given at start is declared here; k1 last: its declared range ends at
        # the design limit of the other start values
        given = {name: _core_value(name, self._declare(name, _ros_value(name, value),
                                                       _param_descriptor(name, value)))
                 for name, value in defaults.items() if name != 'k1'}
        if 'k1' in defaults:
            k1 = defaults['k1']
            given['k1'] = _core_value('k1', self._declare(
                'k1', _ros_value('k1', k1), _param_descriptor('k1', k1, dict(defaults, **given))))
        errors, warnings = rosnode.unknown_parameters(self, allowed=('autostart',))
        if errors:
            raise ControllerParameterError('; '.join(errors))
        for text in warnings:
            self.get_logger().warn(text)
        self._defaults = defaults
        self._force_preset = force_preset
        self.controller: Any = None        # the core: built in on_configure
        self.stepper: Any = None           # its step logic: made with the core
        self.counters: Dict[str, int] = {}
        self._early_setpoints: List[Tuple[int, float, str]] = []   # before the first core
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.algorithm = algorithm
        self._preset = preset
        self.h = float(given['h'])

        q = rosqos
        data = q.data_qos()
        self.pub_cmd = q.create_publisher(self, ValveCommand, names.VALVE_COMMAND, data)
        self.pub_state = q.create_publisher(self, ControllerState, names.CONTROLLER_STATE, data)
        q.create_subscription(self, RotationMeasurement, names.MEASURED_SPEED,
                              self._on_measurement, q.stream_reader_qos(self.mode))
        self._mode_warned = False
        q.create_subscription(self, SpeedSetpoint, names.ACTIVE_SETPOINT, self._on_setpoint,
                              q.qos_for(names.LATCHED, q.COMMAND_DEPTH))
        q.create_subscription(self, PlantStatus, names.PLANT_STATUS, self._on_status,
                              q.latched_qos())
        self._last_cmd: Any = None
        self._state = ControllerState(algorithm=algorithm)
        # lockstep flow control of the controller's own per-step writers (see _hold)
        self._lockstep = False
        self._flow = flow.AckGate([self.pub_cmd, self.pub_state], lame=self._stale_plant)
        self._stale_logged = False
        self._stall_logged = False
        # a measurement held until the writers matched their subscribers (min_subscribers)
        self._matched = self.min_subscribers == 0
        self._deferred: Any = None
        self._match_timer: Any = (None if self._matched
                                  else self.create_timer(0.01, self._on_match))
        self._diag_mark = (time.monotonic(), 0)     # (s, measurements) at the last report
        self.diagnostics = rosdiag.Diagnostics(self, rosdiag.hardware_id(self),
                                               self._diagnostic_report)
        self._init_lifecycle()

    # -- life cycle (managed node) -------------------------------------------------------------

    def _init_lifecycle(self):
        autostart = self.declare_parameter('autostart', True, ParameterDescriptor(
            description='Configure and activate at start (true: one command, `ros2 run`); '
                        'false: wait in unconfigured for the lifecycle services '
                        '(<node>/change_state), as the launcher does.',
            read_only=True)).value
        # an invalid change_state request: success false, the node goes on (rclcpp's way)
        roslifecycle.refuse_invalid_transitions(self)
        self.done = False
        self.configure_error: Optional[ControllerParameterError] = None
        self._active = False
        self._fresh = True          # the core has not run since it was built or reset
        self._status: Optional[Tuple[int, float]] = None   # (epoch, period s), last PlantStatus
        self._last_seen: Any = None  # the last measurement received
        # the plant session followed; the others' measurements dropped, inputs held
        self._sessions = SessionFollower()
        self._foreign_epochs: Set[int] = set()
        self._autostarting = bool(autostart)   # a failed configure is then the exit's line
        if autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                # None when on_configure raised something else (rclpy swallows it, ERROR)
                raise self.configure_error or ControllerParameterError(
                    'configure failed: unexpected error in on_configure')
            self.trigger_activate()
        self._autostarting = False

    def _new_stepper(self):
        """Make a fresh Stepper around the core, keeping the setpoint and the plant's period."""
        x_d = None if self.stepper is None else self.stepper.x_d
        self.stepper = Stepper(self.controller, self.plant.speed_max, log=self._log)
        if x_d is not None:
            self.stepper.x_d = x_d
        if self._status is not None:
            self.stepper.plant_status(*self._status)
        for item in self._early_setpoints:     # received before the first core
            self.stepper.setpoint(*item)
        self._early_setpoints = []
        self.counters = self.stepper.counters

    def _start_values(self):
        """Return the controller's parameters as declared now (core units)."""
        return {name: _core_value(name, self.get_parameter(name).value)
                for name in self._defaults}

    def on_configure(self, state: Any) -> TransitionCallbackReturn:
        """Read and validate the parameters; build the core from them (the one build)."""
        values = self._start_values()
        try:
            core = make_controller(self.algorithm, params=values, preset=self._preset,
                                   plant=self.plant)
        except (ControllerError, ValueError) as exc:
            self.configure_error = ControllerParameterError(str(exc))
            if not self._autostarting:      # else the node ends with this one line
                self.get_logger().error('configure failed: %s' % exc)
            return TransitionCallbackReturn.FAILURE
        self.configure_error = None
        first = self.controller is None
        self.controller = core
        if self.stepper is not None and self.counters['measurements'] == 0:
            self.stepper.controller = core     # nothing ran yet: keep what it received
        else:
            self._new_stepper()
        self._fresh = True
        if first:
            for line in preset_banner(self._preset, force=self._force_preset):
                self.get_logger().info(line)       # once the start is valid
            defaults = self._defaults
            changed = sorted(k for k in defaults if values[k] != defaults[k])
            self.get_logger().info('controller %r (preset %r) ready, h = %g s%s' % (
                self.algorithm, self._preset, self.h, '; set at start: ' + ', '.join(
                    '%s = %r' % (k, values[k]) for k in changed) if changed else ''))
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: Any) -> TransitionCallbackReturn:
        """Reset the observers and integrators (unless fresh) and answer measurements."""
        if not self._fresh:
            self.controller.reset()
            self._new_stepper()
            self._fresh = True
        self._active = True
        self.get_logger().info('active: answering measurements')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: Any) -> TransitionCallbackReturn:
        """Stop answering; publish one safe command (0 A) for the last measurement."""
        self._active = False
        last = self._last_seen
        cmd = ValveCommand(epoch=0 if last is None else last.epoch,
                           step=0 if last is None else last.step, current=SAFE_CURRENT)
        if last is not None:
            cmd.header.stamp = last.header.stamp
        self.pub_cmd.publish(cmd)
        self._last_cmd = None
        self.get_logger().info('inactive: valve command %g A (safe) sent for step %d'
                               % (SAFE_CURRENT, cmd.step))
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: Any) -> TransitionCallbackReturn:
        """Flush the publishers (back to unconfigured; a configure rebuilds the core)."""
        rosnode.flush_publishers(self)
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: Any) -> TransitionCallbackReturn:
        """Flush the publishers; the process then exits."""
        self._active = False
        rosnode.flush_publishers(self)
        self.done = True
        return TransitionCallbackReturn.SUCCESS

    # -- parameters ----------------------------------------------------------------------------

    def _declare(self, name, value, descriptor):
        """Declare ``name``; return its value (the start override, if any, else ``value``)."""
        rosnode.coerce_start_value(self, name, value)
        try:
            return self.declare_parameter(name, value, descriptor).value
        except InvalidParameterTypeException:
            got = getattr(self, '_parameter_overrides', {}).get(name)   # what -p gave
            given = '' if got is None else ', got %s %r' % (type(got.value).__name__, got.value)
            raise ControllerParameterError('parameter %s: must be of type %s like its default '
                                           '%r%s' % (name, type(value).__name__, value,
                                                     given)) from None
        except ParameterException as exc:
            text = str(exc)
            if text.endswith(': ' + name):
                text = text[:-len(name) - 2]
            raise ControllerParameterError('parameter %s: %s' % (name, text)) from None

    def _on_set_parameters(self, params):
        changes = {}
        for param in params:
            if param.name in self._defaults and param.name not in _READ_ONLY:
                changes[param.name] = _core_value(param.name, param.value)
        if not changes:
            return SetParametersResult(successful=True)
        try:
            if self.controller is None:     # not configured yet: the core's validation only
                validate_params(self.algorithm, self._start_values(), changes)
            else:
                self.controller.set_params(**changes)
        except ControllerParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.get_logger().info('gains changed: %s' % ', '.join(
            '%s = %r' % kv for kv in sorted(changes.items())))
        return SetParametersResult(successful=True)

    # -- health (/diagnostics) -----------------------------------------------------------------

    def _health_level(self):
        if self.stepper is None:
            return rosdiag.OK
        if self.stepper.refusing:
            return rosdiag.ERROR
        return self.stepper.monitor.last.level

    def _diagnostic_report(self):
        """Return the controller's /diagnostics report: level, message, key-values (units)."""
        if self.stepper is None:
            return rosdiag.OK, 'unconfigured: no controller core yet', []
        st = self.stepper
        c = self.counters
        mon = st.monitor
        now = time.monotonic()
        then, seen = self._diag_mark
        self._diag_mark = (now, c['measurements'])
        rate = (c['measurements'] - seen) / (now - then) if now > then else 0.0
        level = self._health_level()
        if st.refusing:
            message = 'refusing: the plant period differs from h = %g s' % self.h
        elif not self._active:
            message = 'inactive: not answering measurements'
        else:
            message = mon.last.reason or 'tracking'
        ctrl = self.controller
        o = ctrl.observer
        b = mon.bounds
        observer = 'none' if o is None else mon.observer_health
        values = [('rate (Hz)', rate), ('measurements (count)', c['measurements']),
                  ('updates (count)', c['updates']), ('rejected (count)', c['rejected']),
                  ('stale (count)', c['stale']), ('jumps (count)', c['jumps']),
                  ('repeats (count)', c['repeats']), ('refused (count)', c['refused']),
                  ('restarts (count)', c['restarts']),
                  ('late setpoints (count)', c['late_setpoints']),
                  ('rejected setpoints (count)', c['rejected_setpoints']),
                  ('diverged (count)', c['diverged']),
                  ('lost control (count)', c['lost_control']),
                  ('saturation share (fraction)', mon.saturation_share),
                  ('tracking error (rad/s)', mon.error),
                  ('tracking error band (rad/s)', b.error_band),
                  ('observer health', observer)]
        if o is not None:
            values += [('observer gain (dimensionless)', ctrl.components['observer_gain']),
                       ('x3_hat (rad/s^2)', o.x3_hat),
                       ('x3_hat bound (rad/s^2)', b.acceleration),
                       ('x4_hat (rad/s^3)', o.x4_hat),
                       ('x4_hat bound (rad/s^3)', b.disturbance)]
        return level, message, values

    # -- callbacks -----------------------------------------------------------------------------

    def _log(self, level, text):
        # one call site per severity: rclpy refuses to change a call site's severity
        logger = self.get_logger()
        if level == 'error':
            logger.error(text)
        elif level == 'warn':
            logger.warning(text)
        else:
            logger.info(text)

    @property
    def foreign(self) -> int:
        """Measurements of a second live plant session, dropped (count)."""
        return self._sessions.foreign

    def _on_status(self, msg):
        if self._sessions.other_input(msg.epoch, msg):
            self._apply_status(msg)

    def _apply_status(self, msg):
        self._status = (msg.epoch, msg.period)
        if self.stepper is not None:        # else the core's stepper takes it when made
            self.stepper.plant_status(msg.epoch, msg.period)
        self._lockstep = msg.mode == 'lockstep'
        if msg.mode != self.mode and msg.mode in rosqos.MODES and not self._mode_warned:
            self._mode_warned = True
            self.get_logger().warning(
                'the plant runs %s, this controller was started with mode %s: its measurement '
                'subscription has the %s QoS (start it with -p mode:=%s)'
                % (msg.mode, self.mode, self.mode, msg.mode))

    def _hold(self, step):
        """
        Lockstep flow control: every ``flow.FLOW_EVERY`` steps, wait for the acknowledgements.

        The plant gates its own writers (``roofbolter_ros.flow``); this covers the two the
        controller publishes per step (command and state, reliable keep_last(1000)), so a
        recorder that falls behind holds the loop instead of losing samples. The wait blocks
        this callback (the plant waits for the command meanwhile) and ends on acknowledgement
        or on SIGINT/SIGTERM; a stall of ``flow.STALL_LOG`` s is logged once.
        """
        # the step before the plant's own wait (flow.AckGate.due(step + 1)): both hold at
        # once, so the plant, holding its step, does not resend a measurement meanwhile
        if not (self._lockstep and self._flow.due(step + 1)):
            return
        start = time.monotonic()
        try:
            self._wait_acked(start, step)
        finally:
            # the time this callback held is not silence of the followed plant
            self._sessions.heard(time.monotonic())

    def _wait_acked(self, start, step):
        while not self._flow.acked(flow.FIRST_WAIT):
            if self._stop or not rclpy.ok():
                return
            if not self._stall_logged and time.monotonic() - start >= flow.STALL_LOG:
                self._stall_logged = True
                self.get_logger().warning(
                    'a subscriber of %s has not acknowledged for %.1f s: holding step %d '
                    '(logged once)' % (self._flow.pending, time.monotonic() - start, step))

    def _stale_plant(self):
        """Flow control: the command writer while two plants read it (one is a dead one)."""
        if flow.peer_readers(self, self.pub_cmd.topic_name, names.PLANT_NODE) > 1:
            if not self._stale_logged:
                self._stale_logged = True
                self.get_logger().warning(
                    'two plant readers of %s (a plant restarted; the old one stays in the '
                    'graph until its lease expires): not waiting for their acknowledgements '
                    'meanwhile (logged once)' % self.pub_cmd.topic_name)
            return (self.pub_cmd,)
        return ()

    def _on_setpoint(self, msg):
        if self._sessions.other_input(msg.epoch, msg):
            self._take_setpoint(msg.step, msg.speed, msg.source)

    def _take_setpoint(self, step, speed, source):
        if self.stepper is None:            # before the first core: kept for its stepper
            self._early_setpoints.append((step, speed, source))
        else:
            self.stepper.setpoint(step, speed, source)

    def _writers_matched(self):
        n = self.min_subscribers
        return (self.pub_state.get_subscription_count() >= n
                and self.pub_cmd.get_subscription_count() >= n + 1)     # + the plant

    def _on_match(self):
        if self._deferred is None or not self._writers_matched():
            return
        self._matched = True
        self._match_timer.cancel()
        msg, self._deferred = self._deferred, None
        self._on_measurement(msg)

    def _second_plant(self, epoch):
        """
        Tell whether a measurement of ``epoch`` comes from a second live plant (drop it).

        The controller follows one plant session (:class:`~roofbolter_control.sessions.
        SessionFollower`). A measurement of another epoch while the followed session was heard
        less than ``sessions.SESSION_QUIET`` s ago is a second plant in this namespace:
        dropped (``foreign``), one ERROR per epoch, no reset (before, two plants made the
        controller reset on every message); its setpoints and statuses are held, not applied.
        After ``SESSION_QUIET`` s of silence, another epoch is a restarted plant: followed,
        what it published meanwhile applied, and the Stepper restarts.
        """
        followed = self._sessions.epoch
        foreign, released = self._sessions.measurement(epoch, time.monotonic())
        if foreign:
            if epoch not in self._foreign_epochs:
                self._foreign_epochs.add(epoch)
                self.get_logger().error(
                    'measurements of a second plant session (epoch %d) while plant epoch %d '
                    'is running: two plants in one namespace? following epoch %d, dropping '
                    'the measurements of the other (counted in foreign) and holding its '
                    'setpoints and statuses; logged once per epoch'
                    % (epoch, cast(int, followed), cast(int, followed)))  # foreign: one followed
            return True
        for item in released:
            if isinstance(item, PlantStatus):
                self._apply_status(item)
            else:
                self._take_setpoint(item.step, item.speed, item.source)
        return False

    def _on_measurement(self, msg):
        if self._second_plant(msg.epoch):
            return
        self._last_seen = msg
        if not self._active:
            return                                     # unconfigured or inactive: no answer
        self._fresh = False
        if not self._matched:
            if self._writers_matched():
                self._matched = True
                self._match_timer.cancel()
            else:
                self._deferred = msg                   # answered once the writers matched
                return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec   # ns
        t0 = time.perf_counter()
        answer = self.stepper.measurement(msg.epoch, msg.step, stamp, msg.speed)
        elapsed = time.perf_counter() - t0
        self.diagnostics.level_is(self._health_level())
        if answer is None:
            return
        if answer.kind == 'repeat' and self._last_cmd is not None:
            self.pub_cmd.publish(self._last_cmd)     # a repeated step: answer it again
            return
        cmd = ValveCommand(epoch=msg.epoch, step=msg.step, current=float(answer.current))
        cmd.header.stamp = msg.header.stamp
        self.pub_cmd.publish(cmd)
        self._last_cmd = cmd
        state = self._state
        state.header.stamp = msg.header.stamp
        state.step = msg.step
        comps = self.controller.components
        for name in _STATE_FLOATS:
            setattr(state, name, float(comps[name]))
        state.saturated = bool(comps['saturated'])
        state.compute_time = elapsed
        state.health = self._health_level()
        state.diverged = self.counters['diverged']
        state.lost_control = self.counters['lost_control']
        self.pub_state.publish(state)
        self._hold(msg.step)


def _report(node):
    print('controller_node: counters: %s' % node.counters, file=sys.stderr)
    if node.foreign:
        print('controller_node: %d measurements of a second plant dropped' % node.foreign,
              file=sys.stderr)
    if node._flow.waits:
        print('controller_node: flow control: %d waits (every %d steps), %.2f s in total'
              % (node._flow.waits, node._flow.every, node._flow.waited), file=sys.stderr)


def main(args: Optional[Sequence[str]] = None) -> int:
    """
    Run the controller node (``controller_node [--ros-args ...]``); return the exit status.

    Parameters
    ----------
    args : list of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    int
        0, or 2 with one line ``controller_node: error: ...`` for an invalid start value.
    """
    return rosnode.run_node(lambda stop: ControllerNode(stop=stop), 'controller_node',
                            errors=(ControllerError, ParameterError, PresetError, ValueError),
                            args=args, fast_acks=True, on_exit=_report,
                            description=__doc__ or '')


if __name__ == '__main__':
    sys.exit(main())
