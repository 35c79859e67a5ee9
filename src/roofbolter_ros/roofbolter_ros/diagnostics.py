"""``/diagnostics`` of a rig's nodes, as diagnostic_updater publishes it (one shared helper).

:class:`Diagnostics` publishes one DiagnosticStatus per node on ``/diagnostics`` with the
QoS and stamping of diagnostic_updater's Python ``Updater``, so the tools that read a ROS
node's diagnostics read ours.

Details: docs/modules.md, ``roofbolter_ros.diagnostics``.
"""

import math
from typing import Any, Callable, List, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from rclpy.clock import Clock
from rclpy.clock import ClockType
from rclpy.qos import QoSProfile
from roofbolter_ros import names
from roofbolter_ros import qos as rosqos

OK = 0
"""DiagnosticStatus.OK."""
WARN = 1
"""DiagnosticStatus.WARN."""
ERROR = 2
"""DiagnosticStatus.ERROR."""
STALE = 3
"""DiagnosticStatus.STALE."""

PERIOD = 1.0
"""Wall time between two publications (s), diagnostic_updater's default period."""

Report = Tuple[int, str, Sequence[Tuple[str, Any]]]


def diagnostics_qos() -> QoSProfile:
    """
    Return the QoS of ``/diagnostics``: diagnostic_updater's (reliable, volatile, depth 1).

    Returns
    -------
    QoSProfile
        ``QoSProfile(depth=1)``, what ``create_publisher(..., 1)`` gives.
    """
    return QoSProfile(depth=1)


def format_value(value: Any) -> str:
    """
    Return the text of a diagnostic value (floats with 6 significant digits).

    Parameters
    ----------
    value : object
        A number, bool or text.

    Returns
    -------
    str
        The text; a bool 'true'/'false', a non-finite float 'nan', 'inf' or '-inf'.
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        if not math.isfinite(value):
            return repr(value)
        return '%.6g' % value
    return str(value)


def make_status(name: str, hardware_id: str, level: int, message: str,
                values: Sequence[Tuple[str, Any]]) -> DiagnosticStatus:
    """
    Build one DiagnosticStatus.

    Parameters
    ----------
    name : str
        Status name (the node's fully qualified name).
    hardware_id : str
        What hardware it is about.
    level : int
        OK, WARN, ERROR or STALE (0-3).
    message : str
        One line.
    values : sequence of (str, object)
        Key (with its unit) and value.

    Returns
    -------
    DiagnosticStatus
        The status (``level`` as the message's byte).
    """
    return DiagnosticStatus(level=bytes([int(level)]), name=name, message=message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=format_value(v)) for k, v in values])


def hardware_id(node: Any) -> str:
    """
    Return the hardware_id of a rig's nodes: the rotation unit of the node's namespace.

    Parameters
    ----------
    node : rclpy.node.Node
        A plant or controller node.

    Returns
    -------
    str
        E.g. ``roofbolter/rotation`` (namespace ``/roofbolter``), ``rig2/rotation``.
    """
    ns = node.get_namespace().strip('/')
    return '%s/rotation' % ns if ns else 'rotation'


class Diagnostics:
    """
    Publish a node's health on ``/diagnostics`` at 1 Hz and on a change of level.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its fully qualified name is the status name).
    hardware_id : str
        The status's hardware_id.
    collect : callable
        ``collect() -> (level, message, [(key, value), ...])``: the report now.
    period : float, optional
        Wall time between publications (s).
    """

    def __init__(self, node: Any, hardware_id: str, collect: Callable[[], Report],
                 period: float = PERIOD) -> None:
        self.node = node
        self.name = node.get_fully_qualified_name()
        self.hardware_id = hardware_id
        self.collect = collect
        self.level = -1                 # the level last published (-1: none yet)
        self.published = 0              # DiagnosticArray messages sent (count)
        self._stamp_clock = Clock()     # system time, as diagnostic_updater stamps
        self.pub = rosqos.create_publisher(node, DiagnosticArray, names.DIAGNOSTICS,
                                           diagnostics_qos())
        self.timer = node.create_timer(period, self.publish,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def level_is(self, level: int) -> None:
        """
        Publish at once if ``level`` differs from the level last published.

        Parameters
        ----------
        level : int
            The node's level now (OK, WARN, ERROR).
        """
        if level != self.level:
            self.publish()

    def publish(self) -> None:
        """Collect the report and publish it (also the 1 Hz timer's callback)."""
        level, message, values = self.collect()
        arr = DiagnosticArray()
        arr.header.stamp = self._stamp_clock.now().to_msg()
        arr.status = [make_status(self.name, self.hardware_id, level, message, values)]
        self.pub.publish(arr)
        self.level = level
        self.published += 1

    def status_values(self) -> List[Tuple[str, str]]:
        """
        Return the key-value texts of the report now (for logs and tests).

        Returns
        -------
        list of (str, str)
            Key and formatted value.
        """
        return [(k, format_value(v)) for k, v in self.collect()[2]]
