"""The default rig's topics as a bag names them: derived from :mod:`roofbolter_ros.names`.

Nothing is defined here: the rig's relative names, types and QoS classes are
:mod:`roofbolter_ros.names`'; this module only qualifies them in the default namespace
(``/roofbolter/measured_speed``, ...) for the analysis tools and tests that look topics up in
a bag of the default rig.
"""

from roofbolter_ros import names as _names
from roofbolter_ros.names import CLOCK  # noqa: F401
from roofbolter_ros.names import CLOCK_TYPE  # noqa: F401
from roofbolter_ros.names import CONTROLLER_STATE_TYPE  # noqa: F401
from roofbolter_ros.names import LATCHED  # noqa: F401
from roofbolter_ros.names import PARAMETER_EVENT_TYPE  # noqa: F401
from roofbolter_ros.names import PARAMETER_EVENTS  # noqa: F401
from roofbolter_ros.names import PER_STEP_TYPES  # noqa: F401
from roofbolter_ros.names import PLANT_STATUS_TYPE  # noqa: F401
from roofbolter_ros.names import PLANT_TRUTH_TYPE  # noqa: F401
from roofbolter_ros.names import ROTATION_MEASUREMENT_TYPE  # noqa: F401
from roofbolter_ros.names import SPEED_SETPOINT_TYPE  # noqa: F401
from roofbolter_ros.names import STATE_FINISHED  # noqa: F401
from roofbolter_ros.names import STATE_RUNNING  # noqa: F401
from roofbolter_ros.names import STATE_WAITING  # noqa: F401
from roofbolter_ros.names import STREAM  # noqa: F401
from roofbolter_ros.names import STREAM_DEPTH  # noqa: F401
from roofbolter_ros.names import VALVE_COMMAND_TYPE  # noqa: F401

MEASURED_SPEED = _names.qualify(_names.MEASURED_SPEED)
VALVE_COMMAND = _names.qualify(_names.VALVE_COMMAND)
SETPOINT = _names.qualify(_names.SETPOINT)
ACTIVE_SETPOINT = _names.qualify(_names.ACTIVE_SETPOINT)
PLANT_TRUTH = _names.qualify(_names.PLANT_TRUTH)
CONTROLLER_STATE = _names.qualify(_names.CONTROLLER_STATE)
PLANT_STATUS = _names.qualify(_names.PLANT_STATUS)

RUN_TOPICS = tuple((_names.qualify(name), typ, kind) for name, typ, kind in _names.RUN_TOPICS)
INPUT_TOPICS = tuple((_names.qualify(name), typ, kind)
                     for name, typ, kind in _names.INPUT_TOPICS)
KNOWN_TYPES = {name: typ for name, typ, _ in RUN_TOPICS + INPUT_TOPICS}
KNOWN_CLASSES = {name: kind for name, _, kind in RUN_TOPICS + INPUT_TOPICS}
