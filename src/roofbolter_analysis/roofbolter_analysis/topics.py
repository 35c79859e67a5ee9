# TEMPORARY re-export, removed at merge: the names moved to roofbolter_ros.names (relative
# names under the namespace /roofbolter); PAPER_LABELS goes to the control registry.
"""Old home of :mod:`roofbolter_ros.names`, with the default namespace's absolute names."""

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
PLANT_TRUTH = _names.qualify(_names.PLANT_TRUTH)
CONTROLLER_STATE = _names.qualify(_names.CONTROLLER_STATE)
PLANT_STATUS = _names.qualify(_names.PLANT_STATUS)

RUN_TOPICS = tuple((_names.qualify(name), typ, kind) for name, typ, kind in _names.RUN_TOPICS)
KNOWN_TYPES = {name: typ for name, typ, _ in RUN_TOPICS}
KNOWN_CLASSES = {name: kind for name, _, kind in RUN_TOPICS}

#: Paper labels (Tables 2-5) of the controller algorithm names (DESIGN.md); the lead moves
#: them to the control registry at merge.
PAPER_LABELS = {
    'smc_ineso': 'SMC-INESO',
    'smc_ineso_lss': 'SMC-INESO-LSS',
    'smc_ineso_prl': 'SMC-INESO-PRL',
    'smc_ineso_leso': 'SMC-INESO-LESO',
    'smc_ineso_neso': 'SMC-INESO-NESO',
    'smc_ineso_no_al': 'SMC-INESO/AL',
    'asmc': 'ASMC',
    'adrc': 'ADRC',
    'pd_ileso': 'PD-ILESO',
}


def parse_topic_spec(spec):
    """Split 'topic' or 'topic:pkg/msg/Type' into (topic, type or None)."""
    if ':' in spec:
        topic, typ = spec.split(':', 1)
        return topic, typ or None
    return spec, KNOWN_TYPES.get(spec)
