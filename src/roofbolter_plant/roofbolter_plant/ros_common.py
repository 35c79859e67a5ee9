# TEMPORARY re-export, removed at merge: the contract moved to roofbolter_ros.
"""Old home of the ROS contract: :mod:`roofbolter_ros.names`, ``.qos`` and ``.node``.

The absolute names below are the default namespace's (``/roofbolter``); new code uses the
relative names of :mod:`roofbolter_ros.names` in a node of that namespace.
"""

from roofbolter_ros import names as _names
from roofbolter_ros.node import flush_publishers  # noqa: F401
from roofbolter_ros.node import install_stop_handlers  # noqa: F401
from roofbolter_ros.node import make_executor  # noqa: F401
from roofbolter_ros.node import seconds_from_stamp  # noqa: F401
from roofbolter_ros.node import spin  # noqa: F401
from roofbolter_ros.node import stamp_from_seconds  # noqa: F401
from roofbolter_ros.node import StopFlag  # noqa: F401
from roofbolter_ros.qos import create_publisher  # noqa: F401
from roofbolter_ros.qos import create_subscription  # noqa: F401
from roofbolter_ros.qos import data_qos  # noqa: F401
from roofbolter_ros.qos import latched_qos  # noqa: F401

MEASUREMENT_TOPIC = _names.qualify(_names.MEASURED_SPEED)
COMMAND_TOPIC = _names.qualify(_names.VALVE_COMMAND)
SETPOINT_TOPIC = _names.qualify(_names.SETPOINT)
TRUTH_TOPIC = _names.qualify(_names.PLANT_TRUTH)
STATUS_TOPIC = _names.qualify(_names.PLANT_STATUS)
CONTROLLER_STATE_TOPIC = _names.qualify(_names.CONTROLLER_STATE)
DATA_DEPTH = _names.STREAM_DEPTH
