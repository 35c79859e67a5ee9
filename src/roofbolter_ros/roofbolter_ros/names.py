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

"""The topics of a roofbolter rig: names, types, QoS classes, plant states (no ROS import).

The one place a topic name, message type or QoS class is written: every node, the recorder
and the analysis read them from here (relative names, resolved in the node's namespace).

Details: docs/modules.md, ``roofbolter_ros.names``.
"""

from typing import Optional, Tuple

STREAM = 'stream'
LATCHED = 'latched'
REQUEST = 'request'

NAMESPACE = '/roofbolter'
"""The default namespace of a rig's nodes (so the default names are ``/roofbolter/...``)."""

PLANT_NODE = 'plant'
"""The plant node's name (``/roofbolter/plant``)."""

MEASURED_SPEED = 'measured_speed'
VALVE_COMMAND = 'valve_command'
SETPOINT = 'setpoint'
"""The setpoint requests (SpeedSetpoint, rad/s; QoS REQUEST): only the plant subscribes."""
ACTIVE_SETPOINT = 'active_setpoint'
"""The setpoint in force (SpeedSetpoint, rad/s; QoS LATCHED): published by the plant only."""
PLANT_TRUTH = 'plant_truth'
PLANT_STATUS = 'plant_status'
CONTROLLER_STATE = 'controller_state'
CLOCK = '/clock'
PARAMETER_EVENTS = '/parameter_events'
DIAGNOSTICS = '/diagnostics'
"""Absolute, like diagnostic_updater's: every node's health (roofbolter_ros.diagnostics)."""

ROTATION_MEASUREMENT_TYPE = 'roofbolter_msgs/msg/RotationMeasurement'
VALVE_COMMAND_TYPE = 'roofbolter_msgs/msg/ValveCommand'
SPEED_SETPOINT_TYPE = 'roofbolter_msgs/msg/SpeedSetpoint'
PLANT_TRUTH_TYPE = 'roofbolter_msgs/msg/PlantTruth'
CONTROLLER_STATE_TYPE = 'roofbolter_msgs/msg/ControllerState'
PLANT_STATUS_TYPE = 'roofbolter_msgs/msg/PlantStatus'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
PARAMETER_EVENT_TYPE = 'rcl_interfaces/msg/ParameterEvent'

#: (topic, type, QoS class) of everything a run publishes, in the recorder's default order;
#: the rig's topics relative (resolve them with :func:`qualify`).
RUN_TOPICS = (
    (MEASURED_SPEED, ROTATION_MEASUREMENT_TYPE, STREAM),
    (VALVE_COMMAND, VALVE_COMMAND_TYPE, STREAM),
    (ACTIVE_SETPOINT, SPEED_SETPOINT_TYPE, LATCHED),
    (PLANT_TRUTH, PLANT_TRUTH_TYPE, STREAM),
    (CONTROLLER_STATE, CONTROLLER_STATE_TYPE, STREAM),
    (PLANT_STATUS, PLANT_STATUS_TYPE, LATCHED),
    (CLOCK, CLOCK_TYPE, STREAM),
    (PARAMETER_EVENTS, PARAMETER_EVENT_TYPE, STREAM),
)

#: (topic, type, QoS class) of the rig's inputs from outside (not recorded by default: a
#: second subscriber of ``setpoint`` could be the one ``ros2 topic pub --once`` waits for,
#: and the plant would miss the sample; what the plant accepted is on ACTIVE_SETPOINT).
INPUT_TOPICS = (
    (SETPOINT, SPEED_SETPOINT_TYPE, REQUEST),
)

KNOWN_TYPES = {name: typ for name, typ, _ in RUN_TOPICS + INPUT_TOPICS}
"""Topic (as in :data:`RUN_TOPICS` and :data:`INPUT_TOPICS`) -> type name."""

KNOWN_CLASSES = {name: kind for name, _, kind in RUN_TOPICS + INPUT_TOPICS}
"""Topic (as in :data:`RUN_TOPICS` and :data:`INPUT_TOPICS`) -> QoS class."""

#: Types with one message per control step: Header, then `uint64 step` counting 0, 1, 2, ...
PER_STEP_TYPES = frozenset((ROTATION_MEASUREMENT_TYPE, VALVE_COMMAND_TYPE, PLANT_TRUTH_TYPE,
                            CONTROLLER_STATE_TYPE))

STEP_TOPICS = (MEASURED_SPEED, VALVE_COMMAND, PLANT_TRUTH, CONTROLLER_STATE, CLOCK)
"""The topics with one message per step k = 0..total_steps in a complete run (relative)."""

#: Stream queue depth (messages).
STREAM_DEPTH = 1000

#: PlantStatus.state values (roofbolter_msgs/msg/PlantStatus.msg).
STATE_WAITING = 0
STATE_RUNNING = 1
STATE_FINISHED = 2


def check_namespace(namespace: str) -> str:
    """
    Return ``namespace`` normalised (leading '/', no trailing '/') or raise ValueError.

    Parameters
    ----------
    namespace : str
        A ROS namespace such as ``/rig2`` or ``rig2`` (tokens of letters, digits and '_',
        not starting with a digit, separated by '/').

    Returns
    -------
    str
        The absolute namespace, e.g. ``/rig2``; ``/`` for the root namespace.

    Raises
    ------
    ValueError
        With a one-line reason when the name is not a valid ROS namespace.
    """
    text = namespace.strip()
    if not text.startswith('/'):
        text = '/' + text
    text = text.rstrip('/') or '/'
    if text == '/':
        return text
    for token in text.split('/')[1:]:
        if not token or not (token[0].isalpha() or token[0] == '_') or not all(
                c.isalnum() or c == '_' for c in token) or not token.isascii():
            raise ValueError('%r is not a valid ROS namespace (tokens of letters, digits '
                             "and '_', not starting with a digit, separated by '/')"
                             % namespace)
    return text


def qualify(name: str, namespace: str = NAMESPACE) -> str:
    """
    Return the fully qualified name of topic ``name`` in ``namespace``.

    Parameters
    ----------
    name : str
        A relative name (``measured_speed``) or an absolute one (``/clock``, returned as is).
    namespace : str
        The namespace of the nodes (default :data:`NAMESPACE`).

    Returns
    -------
    str
        E.g. ``qualify('setpoint', '/rig2') == '/rig2/setpoint'``.
    """
    if name.startswith('/'):
        return name
    ns = check_namespace(namespace)
    return ('%s/%s' % (ns, name)) if ns != '/' else '/' + name


def relative(name: str, namespace: str = NAMESPACE) -> str:
    """
    Return the name a qualified topic has relative to ``namespace`` (the inverse of qualify).

    Parameters
    ----------
    name : str
        A fully qualified name, e.g. ``/rig2/setpoint``.
    namespace : str
        The namespace (default :data:`NAMESPACE`).

    Returns
    -------
    str
        ``setpoint`` for ``('/rig2/setpoint', '/rig2')``; a name outside ``namespace`` is
        returned unchanged.
    """
    ns = check_namespace(namespace)
    prefix = '/' if ns == '/' else ns + '/'
    return name[len(prefix):] if name.startswith(prefix) else name


def parse_topic_spec(spec: str, namespace: str = NAMESPACE) -> Tuple[str, Optional[str]]:
    """
    Split 'topic' or 'topic:pkg/msg/Type' into (qualified topic, type or None).

    Parameters
    ----------
    spec : str
        A topic, relative or absolute, optionally followed by ``:pkg/msg/Type``. A name of
        the rig's known topics (relative, or qualified in ``namespace``) gets its known type
        when none is given.
    namespace : str
        The namespace relative names resolve in (default :data:`NAMESPACE`).

    Returns
    -------
    tuple of (str, str or None)
        The fully qualified topic and its type name (None: unknown, to be looked up).
    """
    topic, sep, typ = spec.partition(':')
    full = qualify(topic, namespace)
    if sep and typ:
        return full, typ
    return full, KNOWN_TYPES.get(relative(full, namespace))
