"""ROS 2 node ``controller``: a rotary speed controller of the roofbolter (glue only).

Event driven: every ``/roofbolter/measured_speed`` message (step k) goes through the step
logic of :class:`roofbolter_control.stepper.Stepper` (setpoint schedule, restart, stale and
plausibility rules, dt from the integer stamps) around the core of
:mod:`roofbolter_control.controllers`, and the node publishes ``/roofbolter/valve_command``
answering step k (with the measurement's stamp and plant session ``epoch``) and
``/roofbolter/controller_state``. ``dt`` (s) is the difference of the measurements' header
stamps, so the node works unchanged with the plant's lockstep (simulated stamps) and
real-time (wall stamps) modes. ``/roofbolter/plant_status`` tells the plant's period: if it
differs from ``h`` the node refuses to answer (see the Stepper).

Setpoints (``/roofbolter/setpoint``, rad/s) apply from their ``step`` on (0 = at once); a value
outside ``[0, speed_max]`` of the plant configuration is clamped and warned. Before any
setpoint x_d = 0 rad/s. Bad input never poisons the state nor stops the loop: the rules and
counters are the Stepper's; the counters are printed when the node stops.

Parameters: ``algorithm``, ``preset``, ``plant_config`` and ``h`` are read-only (set them at
start); every gain of the algorithm is a parameter of its own name. Every value given at start
(``-p``, ``--params-file``) is validated by the core's rules and built into the core before
the first update: an invalid one ends the node with exit status 2 and one line naming it.
Declared ranges are the core's intervals (an open end, e.g. ``k4`` in (0, 1), is declared
closed and enforced by the core, which rejects the end value with its reason). A value set at
run time is validated and applied atomically and bumplessly, or rejected with the reason.
"""

import sys
import time

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from roofbolter_control import controllers
from roofbolter_control.controllers import ControllerError
from roofbolter_control.controllers import ControllerParameterError
from roofbolter_control.controllers import make_controller
from roofbolter_control.controllers import param_rule
from roofbolter_control.presets import PresetError
from roofbolter_control.stepper import Stepper
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant import ros_common
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.hydraulics import load_params

_STATE_FLOATS = ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'y', 'e', 'e_dot', 'e_int', 's', 'x2_hat',
                 'x3_hat', 'x4_hat', 'observer_gain', 'e4_hat', 'f_hat', 'u0', 'u', 'current')
_AUTO = 0.0
"""ROS value of ``lambda_max`` that means the automatic bound (the core's None)."""
_DBL_MAX = sys.float_info.max
_INT64_MAX = 2 ** 63 - 1
_READ_ONLY = ('algorithm', 'preset', 'plant_config', 'h')


def _param_description(name):
    rule = param_rule(name)
    text = controllers.PARAM_DOCS[name]
    if name == 'h':
        text = ('Control period h (s) the controller is designed for: the dt of the first '
                'step, the base of the automatic INESO bound and of the plausibility rules '
                "of the step logic; must equal the plant's period (the node refuses to answer "
                'a plant with another); the update itself uses the measurement stamps')
    rule_text = rule[4] if rule else ''
    if name == 'lambda_max':
        rule_text += '; 0 = automatic bound from the discrete stability limit'
    if rule and (rule[2] or rule[3]):
        rule_text += ' (the declared range is closed; its open end is enforced by the core)'
    return '%s; %s' % (text, rule_text) if rule_text else text


def _param_descriptor(name, value):
    """
    Return the descriptor of parameter ``name`` (declared with ``value``).

    The range is the core's interval (:func:`~roofbolter_control.controllers.param_rule`),
    an unbounded end declared as the largest double (inf and NaN are outside the range, as
    the core requires finite values); ``lambda_max`` also admits 0 (automatic).
    """
    d = ParameterDescriptor(description=_param_description(name), read_only=name == 'h')
    rule = param_rule(name)
    if rule is None or isinstance(value, bool):
        return d
    lo, hi = rule[0], rule[1]
    if name == 'lambda_max':
        lo = _AUTO
    if isinstance(value, int):
        d.integer_range = [IntegerRange(from_value=int(max(lo, -_INT64_MAX)),
                                        to_value=int(min(hi, _INT64_MAX)), step=1)]
    else:
        d.floating_point_range = [FloatingPointRange(
            from_value=max(float(lo), -_DBL_MAX), to_value=min(float(hi), _DBL_MAX),
            step=0.0)]
    return d


def _ros_value(name, value):
    if name == 'lambda_max' and value is None:
        return _AUTO
    if name in controllers.INTEGER_PARAMS:
        return int(value)
    return value


def _core_value(name, value):
    if name == 'lambda_max' and value == _AUTO:
        return None
    return value


class ControllerNode(Node):
    """The controller node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        ro = ParameterDescriptor
        algorithm = self._declare(
            'algorithm', 'smc_ineso',
            ro(description='Controller: one of %s.' % ', '.join(controllers.CONTROLLERS),
               read_only=True))
        preset = self._declare(
            'preset', 'hydraulic',
            ro(description="Gain preset: 'hydraulic' (scaled to the plant configuration) or "
                           "'paper' (the paper's values, literal units).",
               read_only=True))
        plant_config = self._declare(
            'plant_config', '',
            ro(description='Hydraulic parameter YAML the gains are scaled from (nominal gain '
                           'f, ranges, dead zone); empty = the packaged default.',
               read_only=True))
        self.plant = load_params(plant_config or None)
        defaults = make_controller(algorithm, preset=preset, plant=self.plant).params
        # every value given at start, validated together by the core and built into it
        values = {name: _core_value(name, self._declare(name, _ros_value(name, value),
                                                        _param_descriptor(name, value)))
                  for name, value in defaults.items()}
        self.controller = make_controller(algorithm, params=values, preset=preset,
                                          plant=self.plant)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.algorithm = algorithm
        self.stepper = Stepper(self.controller, self.plant.speed_max, log=self._log)
        self.h = self.stepper.h
        self.counters = self.stepper.counters

        rc = ros_common
        data = rc.data_qos()
        self.pub_cmd = rc.create_publisher(self, ValveCommand, rc.COMMAND_TOPIC, data)
        self.pub_state = rc.create_publisher(self, ControllerState, rc.CONTROLLER_STATE_TOPIC,
                                             data)
        rc.create_subscription(self, RotationMeasurement, rc.MEASUREMENT_TOPIC,
                               self._on_measurement, data)
        rc.create_subscription(self, SpeedSetpoint, rc.SETPOINT_TOPIC, self._on_setpoint,
                               rc.latched_qos())
        rc.create_subscription(self, PlantStatus, rc.STATUS_TOPIC, self._on_status,
                               rc.latched_qos())
        self._last_cmd = None
        self._state = ControllerState(algorithm=algorithm)
        changed = sorted(k for k in defaults if values[k] != defaults[k])
        self.get_logger().info('controller %r (preset %r) ready, h = %g s%s' % (
            algorithm, preset, self.h, '; set at start: ' + ', '.join(
                '%s = %r' % (k, values[k]) for k in changed) if changed else ''))

    # -- parameters ----------------------------------------------------------------------------

    def _declare(self, name, value, descriptor):
        """Declare ``name``; return its value (the start override, if any, else ``value``)."""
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
            if param.name in self.controller.params and param.name not in _READ_ONLY:
                changes[param.name] = _core_value(param.name, param.value)
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self.controller.set_params(**changes)
        except ControllerParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.get_logger().info('gains changed: %s' % ', '.join(
            '%s = %r' % kv for kv in sorted(changes.items())))
        return SetParametersResult(successful=True)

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

    def _on_status(self, msg):
        self.stepper.plant_status(msg.epoch, msg.period)

    def _on_setpoint(self, msg):
        self.stepper.setpoint(msg.step, msg.speed, msg.source)

    def _on_measurement(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec   # ns
        t0 = time.perf_counter()
        answer = self.stepper.measurement(msg.epoch, msg.step, stamp, msg.speed)
        elapsed = time.perf_counter() - t0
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
        self.pub_state.publish(state)


def main(args=None):
    stop = ros_common.install_stop_handlers()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        try:
            node = ControllerNode()
        except (ControllerError, ParameterError, PresetError, ValueError) as exc:
            print('controller_node: error: %s' % str(exc).replace('\n', ' '), file=sys.stderr)
            return 2
        ros_common.spin(node, stop)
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
