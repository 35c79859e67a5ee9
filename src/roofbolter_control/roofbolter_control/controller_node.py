"""ROS 2 node ``controller``: a rotary speed controller of the roofbolter (glue only).

Event driven: every ``/roofbolter/measured_speed`` message (step k) runs one
``Controller.update(x_d, y, dt)`` of :mod:`roofbolter_control.controllers` and publishes
``/roofbolter/valve_command`` answering step k and ``/roofbolter/controller_state``. ``dt`` (s)
is the difference of the measurements' header stamps, so the node works unchanged with the
plant's lockstep (simulated stamps) and real-time (wall stamps) modes.

Setpoints (``/roofbolter/setpoint``, rad/s) apply from their ``step`` on (0 = at once); a value
outside ``[0, speed_max]`` of the plant configuration is clamped and warned. Before any
setpoint arrives x_d = 0 rad/s.

Bad input never poisons the state: a NaN/inf measurement is rejected by the core (the last
command is held and counted), a measurement whose step is not newer than the last one is stale
(a repeat of the last step gets the last command again; an older one is dropped), a stamp that
does not advance is stale too; each kind is logged once and counted in ``counters``.

Parameters: ``algorithm``, ``preset``, ``design_config`` (the nominal plant file the gains are
designed from; ``plant_config`` is its deprecated alias), ``plant_model`` and
``force_preset`` are read-only; preset 'paper' with ``plant_model`` 'hydraulic' is refused at
start (exit 2, one line) unless ``force_preset``; the preset's departures from the paper are
logged at start. Every gain of the algorithm is a parameter of its own name (see the core's
rules), validated when set and applied bumplessly; an invalid value is rejected with the
core's reason. The controller's e and e_dot are x_d1 - x2_hat and x_d2 - x3_hat (observer
estimates), not differences of the measured speed.
"""

import math
import sys
import time

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from roofbolter_control import controllers
from roofbolter_control.controllers import ControllerError
from roofbolter_control.controllers import make_controller
from roofbolter_control.presets import check_preset_for_model
from roofbolter_control.presets import preset_banner
from roofbolter_control.presets import PresetError
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant import ros_common
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.hydraulics import load_params

_STATE_FLOATS = ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'y', 'e', 'e_dot', 'e_int', 's', 'x2_hat',
                 'x3_hat', 'x4_hat', 'observer_gain', 'e4_hat', 'f_hat', 'u0', 'u', 'current')
_AUTO = 0.0
"""ROS value of ``lambda_max`` / ``ineso_bandwidth_max`` that means the automatic bound."""
_AUTO_NAMES = ('lambda_max', 'ineso_bandwidth_max')


def _param_description(name):
    rules = getattr(controllers, '_RULES', {})
    rule = rules.get(name, (None, ''))[1]
    text = getattr(controllers, 'PARAM_DOCS', {}).get(name, 'gain %s of the controller' % name)
    if name in _AUTO_NAMES:
        rule += '; 0 = automatic bound (observers.ineso_bounds)'
    return '%s; %s' % (text, rule) if rule else text


_UNIT_INTERVAL = ('a', 'b', 'phi', 'k4', 'a21', 'b21', 'neso_delta', 'neso_alpha1',
                  'neso_alpha2', 'neso_alpha3')


def _param_descriptor(name, value):
    """
    Return the descriptor of gain ``name``.

    The description carries the core's rule; a range is declared where the rule has natural
    bounds (open ends are enforced by the core, which rejects them with its reason).
    """
    d = ParameterDescriptor(description=_param_description(name))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return d
    if name in _UNIT_INTERVAL:
        d.floating_point_range = [FloatingPointRange(from_value=0.0, to_value=1.0, step=0.0)]
    elif name == 'observer_substeps':
        d.integer_range = [IntegerRange(from_value=1, to_value=1000, step=1)]
    elif isinstance(value, float) and value >= 0.0 and name not in ('u_max', 'delta_r_hat'):
        d.floating_point_range = [FloatingPointRange(from_value=0.0, to_value=1.0e12,
                                                     step=0.0)]
    return d


class ControllerNode(Node):
    """The controller node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        ro = ParameterDescriptor
        algorithm = self.declare_parameter(
            'algorithm', 'smc_ineso',
            ro(description='Controller: one of %s.' % ', '.join(controllers.CONTROLLERS),
               read_only=True)).value
        preset = self.declare_parameter(
            'preset', 'hydraulic',
            ro(description="Gain preset: 'hydraulic' (scaled to the plant configuration) or "
                           "'paper' (the paper's values, literal units).",
               read_only=True)).value
        design_config = self.declare_parameter(
            'design_config', '',
            ro(description='Nominal hydraulic parameter YAML the controller is designed from '
                           '(preset hydraulic: sigma from w_h, nominal gain f, f range, dead '
                           'zone, limits; setpoint clamp speed_max); empty = plant_config, '
                           'else the packaged default.', read_only=True)).value
        plant_config = self.declare_parameter(
            'plant_config', '',
            ro(description='Deprecated alias of design_config (kept for old launch files); '
                           "the simulated plant file is the plant node's.",
               read_only=True)).value
        plant_model = self.declare_parameter(
            'plant_model', 'hydraulic',
            ro(description="Plant model the controller drives: 'hydraulic' (Eq. 1-6) or "
                           "'reduced' (Eq. 11 in paper units); preset 'paper' is refused on "
                           "'hydraulic' unless force_preset.", read_only=True)).value
        force_preset = self.declare_parameter(
            'force_preset', False,
            ro(description="Run preset 'paper' on the hydraulic plant anyway.",
               read_only=True)).value
        if design_config and plant_config and design_config != plant_config:
            raise ParameterError('design_config %r and its alias plant_config %r differ: '
                                 'give one' % (design_config, plant_config))
        try:
            check_preset_for_model(preset, plant_model, force=force_preset)
        except PresetError as err:
            raise PresetError('%s (force_preset:=true runs it anyway)' % err)
        self.plant = load_params(design_config or plant_config or None)
        self.controller = make_controller(algorithm, preset=preset, plant=self.plant)
        for line in preset_banner(preset, force=force_preset):
            self.get_logger().info(line)
        self.algorithm = algorithm
        self.h = float(self.controller.params['h'])
        self._declare_gains()
        self.add_on_set_parameters_callback(self._on_set_parameters)

        rc = ros_common
        data = rc.data_qos()
        self.pub_cmd = rc.create_publisher(self, ValveCommand, rc.COMMAND_TOPIC, data)
        self.pub_state = rc.create_publisher(self, ControllerState, rc.CONTROLLER_STATE_TOPIC,
                                             data)
        rc.create_subscription(self, RotationMeasurement, rc.MEASUREMENT_TOPIC,
                               self._on_measurement, data)
        rc.create_subscription(self, SpeedSetpoint, rc.SETPOINT_TOPIC, self._on_setpoint,
                               rc.latched_qos())
        self.x_d = 0.0
        self._pending = []            # [(step, rad/s)] setpoints not yet in force
        self._last = None             # (step, stamp ns, ValveCommand)
        self.counters = {'measurements': 0, 'stale': 0, 'rejected': 0, 'late_setpoints': 0,
                         'clamped_setpoints': 0}
        self._warned = set()
        self._state = ControllerState(algorithm=algorithm)
        self.get_logger().info('controller %r (preset %r) ready, h = %g s'
                               % (algorithm, preset, self.h))

    # -- parameters ----------------------------------------------------------------------------

    def _declare_gains(self):
        self._gain_names = []
        for name, value in self.controller.params.items():
            if name == 'h':
                self.declare_parameter('h', value, ParameterDescriptor(
                    description='Nominal control period h (s): the dt of the first step and '
                                'the step of the transition process (Eq. 12); the update '
                                'itself uses the measurement stamps.', read_only=True))
                continue
            if name in _AUTO_NAMES and value is None:
                value = _AUTO
            if isinstance(value, float) and name == 'observer_substeps':
                value = int(value)
            self.declare_parameter(name, value, _param_descriptor(name, value))
            self._gain_names.append(name)

    def _on_set_parameters(self, params):
        changes = {}
        for param in params:
            if param.name not in self._gain_names:
                continue
            value = param.value
            if param.name in _AUTO_NAMES and value == _AUTO:
                value = None
            changes[param.name] = value
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self.controller.set_params(**changes)
        except (ControllerError, ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.get_logger().info('gains changed: %s' % ', '.join(
            '%s = %r' % kv for kv in sorted(changes.items())))
        return SetParametersResult(successful=True)

    # -- callbacks -----------------------------------------------------------------------------

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warn(text + ' (logged once; see counters)')

    def _on_setpoint(self, msg):
        speed = msg.speed
        top = self.plant.speed_max
        if not math.isfinite(speed):
            self._warn_once('nan_setpoint', 'setpoint %r is not finite: ignored' % speed)
            return
        if speed < 0.0 or speed > top:
            clamped = min(max(speed, 0.0), top)
            self.counters['clamped_setpoints'] += 1
            self.get_logger().warn('setpoint %.3f rad/s outside the plant range [0, %.3f] '
                                   'rad/s: clamped to %.3f' % (speed, top, clamped))
            speed = clamped
        last_step = self._last[0] if self._last else -1
        if msg.step != 0 and msg.step <= last_step:
            self.counters['late_setpoints'] += 1
            self._warn_once('late_setpoint', 'setpoint for step %d arrived at step %d: '
                                             'applied at once' % (msg.step, last_step))
        if msg.step == 0 or msg.step <= last_step + 1:
            self._pending = [(s, v) for s, v in self._pending if s > last_step + 1]
            self.x_d = speed
            self.get_logger().info('setpoint x_d = %.3f rad/s from %r (at once)'
                                   % (speed, msg.source))
        else:
            self._pending.append((msg.step, speed))
            self._pending.sort()

    def _on_measurement(self, msg):
        k = msg.step
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec   # ns
        last = self._last
        if last is not None and (k <= last[0] or stamp <= last[1]):
            self.counters['stale'] += 1
            if k == last[0]:
                self.pub_cmd.publish(last[2])     # a repeated step: answer it again
            else:
                self._warn_once('stale', 'stale measurement (step %d after %d): dropped'
                                % (k, last[0]))
            return
        # dt from the integer stamps: lockstep stamps k h give exactly h (s)
        dt = self.h if last is None else (stamp - last[1]) * 1e-9
        while self._pending and self._pending[0][0] <= k:
            self.x_d = self._pending.pop(0)[1]
        ctrl = self.controller
        rejected = ctrl.rejected_inputs
        t0 = time.perf_counter()
        current = ctrl.update(self.x_d, msg.speed, dt)
        elapsed = time.perf_counter() - t0
        if ctrl.rejected_inputs != rejected:
            self.counters['rejected'] += 1
            self._warn_once('rejected', 'measurement %r at step %d is not finite: last command '
                                        'held' % (msg.speed, k))
        self.counters['measurements'] += 1
        cmd = ValveCommand(step=k, current=float(current))
        cmd.header.stamp = msg.header.stamp
        self.pub_cmd.publish(cmd)
        self._last = (k, stamp, cmd)
        state = self._state
        state.header.stamp = msg.header.stamp
        state.step = k
        comps = ctrl.components
        for name in _STATE_FLOATS:
            setattr(state, name, float(comps[name]))
        state.saturated = bool(comps['saturated'])
        state.compute_time = elapsed
        self.pub_state.publish(state)


def main(args=None):
    stop = ros_common.install_stop_handlers()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = ControllerNode()
        ros_common.spin(node, stop)
    except (ControllerError, ParameterError, PresetError, ValueError) as exc:
        print('controller_node: error: %s' % exc, file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            print('controller_node: counters: %s' % node.counters, file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
