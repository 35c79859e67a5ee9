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

"""The `live_view` node: the rig's topics on a Foxglove WebSocket, as foxglove_bridge serves them.

    live_view [--ros-args -p port:=8765 -p host:=127.0.0.1]

Open the Foxglove app, "Open connection", "Foxglove WebSocket", ``ws://localhost:8765``; a
Plot panel then plots e.g. ``/roofbolter/measured_speed.speed`` (rad/s),
``/roofbolter/active_setpoint.speed`` (rad/s) and ``/roofbolter/valve_command.current`` (A)
while a run goes (``/rig2/...`` for a rig in the namespace ``/rig2``: start the view with
``--ros-args -r __ns:=/rig2``).

Details: docs/modules.md, ``roofbolter_analysis.live_view``.
"""

import ipaddress
import sys
import threading
from typing import Any, Callable, Dict, List, Optional, Tuple

import foxglove
from foxglove import Channel
from foxglove import Schema
from foxglove.websocket import ChannelView
from foxglove.websocket import Client
from foxglove.websocket import ServerListener
from foxglove.websocket import WebSocketServer
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import PlantTruth
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_ros import names
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos as rosqos

from . import msgdefs

DEFAULT_PORT = 8765
"""TCP port the Foxglove app connects to by default (ws://localhost:8765)."""

DEFAULT_HOST = '127.0.0.1'
"""Listen address: loopback only."""

#: (topic, message class, latched) of what the live view serves.
TOPICS = (
    (names.MEASURED_SPEED, RotationMeasurement, False),
    (names.ACTIVE_SETPOINT, SpeedSetpoint, True),
    (names.VALVE_COMMAND, ValveCommand, False),
    (names.PLANT_TRUTH, PlantTruth, False),
    (names.CONTROLLER_STATE, ControllerState, False),
    (names.PLANT_STATUS, PlantStatus, True),
)


class LiveViewError(RuntimeError):
    """The live view cannot start (bad parameter, port in use, missing definition)."""


def type_name(cls: type) -> str:
    """
    Return the ROS type name 'pkg/msg/Type' of a generated message class.

    Parameters
    ----------
    cls : type
        A rosidl-generated message class, e.g. ``roofbolter_msgs.msg.SpeedSetpoint``.

    Returns
    -------
    str
        Its type name.
    """
    return '%s/msg/%s' % (cls.__module__.split('.')[0], cls.__name__)


def is_loopback(host: str) -> bool:
    """
    Tell whether ``host`` is a loopback address or 'localhost'.

    Parameters
    ----------
    host : str
        A host name or an IPv4/IPv6 address.

    Returns
    -------
    bool
        True for 'localhost' and loopback addresses; False for anything else (names too).
    """
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class _Served:
    """One served topic: its Foxglove channel, counter and (latched topics) last message."""

    __slots__ = ('topic', 'channel', 'latched', 'count', 'last')

    def __init__(self, topic: str, channel: Channel, latched: bool) -> None:
        self.topic = topic
        self.channel = channel
        self.latched = latched
        self.count = 0
        self.last: Optional[Tuple[bytes, int]] = None


class _Listener(ServerListener):
    """Note the latched channels a client subscribes to; the node re-sends their last message.

    Called on the server's thread: it only notes the channel and how many messages it had
    forwarded at that moment; the node's timer re-sends the last one if no newer message
    came since (a newer one reached the new subscriber already).
    """

    def __init__(self, served_by_channel: Dict[int, _Served]) -> None:
        self.lock = threading.Lock()
        self.pending: Dict[int, int] = {}
        self.served = served_by_channel

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        entry = self.served.get(channel.id)
        if entry is not None and entry.latched:
            with self.lock:
                self.pending[channel.id] = entry.count

    def take(self) -> Dict[int, int]:
        with self.lock:
            pending, self.pending = self.pending, {}
        return pending


class LiveViewNode(Node):
    """Forward the rig's topics, raw CDR, to a Foxglove WebSocket server."""

    def __init__(self, **kwargs: Any) -> None:
        """
        Declare the parameters, create the channels and subscriptions, start the server.

        Parameters
        ----------
        **kwargs
            Passed to ``rclpy.node.Node`` (``namespace`` defaults to ``/roofbolter``).

        Raises
        ------
        LiveViewError
            ``host`` is empty, a message definition is missing or the port cannot be bound.
        """
        kwargs.setdefault('namespace', names.NAMESPACE)
        super().__init__('live_view', **kwargs)
        port = self.declare_parameter('port', DEFAULT_PORT, ParameterDescriptor(
            description='TCP port of the Foxglove WebSocket server (0: a free port, printed '
                        'at start); the Foxglove app connects to ws://localhost:8765 by default',
            read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=65535, step=1)])).value
        self.host = self.declare_parameter('host', DEFAULT_HOST, ParameterDescriptor(
            description='address the server listens on; the default is loopback only (the '
                        'server has no authentication)', read_only=True)).value
        if not self.host:
            raise LiveViewError('host must not be empty')
        if not is_loopback(self.host):
            self.get_logger().warn(
                f'serving on {self.host}: anyone who can reach this address can watch the rig '
                '(the Foxglove WebSocket has no authentication)')
        self.context_fx = foxglove.Context()
        self.served: Dict[str, _Served] = {}
        self._by_channel: Dict[int, _Served] = {}
        # the measurement last: a plant waiting for its subscribers counts that one, and by
        # the time it matched, the endpoints announced before it have matched too
        subscribe = []
        for topic, cls, latched in TOPICS:
            subscribe.append(self._serve(topic, cls, latched))
        for make in sorted(subscribe, key=lambda make: make[0] == names.MEASURED_SPEED):
            make[1]()
        self.listener = _Listener(self._by_channel)
        self.server: Optional[WebSocketServer]
        try:
            self.server = foxglove.start_server(
                name='roofbolter live_view', host=self.host, port=port,
                context=self.context_fx, server_listener=self.listener)
        except RuntimeError as exc:
            raise LiveViewError(f'cannot serve on {self.host}:{port}: {exc}') from None
        self.port = self.server.port
        self.url = f'ws://{self.host}:{self.port}'
        self.create_timer(0.1, self._resend_latched)
        self.get_logger().info(f'serving {len(self.served)} topics on {self.url}')

    def _serve(self, topic: str, cls: type,
               latched: bool) -> Tuple[str, Callable[[], Any]]:
        """Add the Foxglove channel of ``topic``; return (topic, a function subscribing it)."""
        msgtype = type_name(cls)
        try:
            definition = msgdefs.message_definition(msgtype)
        except msgdefs.DefinitionNotFound as exc:
            raise LiveViewError(str(exc)) from None
        name = self.resolve_topic_name(topic)
        channel = Channel(name, schema=Schema(name=msgtype, encoding='ros2msg',
                                              data=definition.encode('utf-8')),
                          message_encoding='cdr', context=self.context_fx)
        entry = _Served(name, channel, latched)
        self.served[name] = entry
        self._by_channel[channel.id()] = entry
        qos = rosqos.latched_qos() if latched else rosqos.data_qos()
        return topic, lambda: rosqos.create_subscription(
            self, cls, topic, self._callback(entry), qos, raw=True)

    def _callback(self, entry: _Served) -> Callable[[bytes], None]:
        clock = self.get_clock()
        log = entry.channel.log

        def callback(data: bytes) -> None:
            stamp = clock.now().nanoseconds
            log(data, log_time=stamp)
            entry.count += 1
            if entry.latched:
                entry.last = (data, stamp)
        return callback

    def _resend_latched(self) -> None:
        for channel_id, count in self.listener.take().items():
            entry = self._by_channel[channel_id]
            if entry.last is not None and entry.count == count:
                data, stamp = entry.last
                entry.channel.log(data, log_time=stamp)

    def counts(self) -> Dict[str, int]:
        """
        Return the number of messages forwarded per topic.

        Returns
        -------
        dict
            Resolved topic name -> messages forwarded since start.
        """
        return {name: entry.count for name, entry in self.served.items()}

    def destroy_node(self) -> Any:
        """
        Stop the WebSocket server (once), then destroy the node.

        Returns
        -------
        object
            What ``rclpy.node.Node.destroy_node`` returns.
        """
        server = getattr(self, 'server', None)
        if server is not None:
            server.stop()
            self.server = None
        return super().destroy_node()


def _ready(node: LiveViewNode) -> None:
    print(f'live_view: serving {len(node.served)} topics on {node.url}', flush=True)


def _report(node: LiveViewNode) -> None:
    counts = node.counts()
    print('live_view: forwarded %d messages' % sum(counts.values()), flush=True)
    for name, count in counts.items():
        print(f'  {name}: {count}', flush=True)


def main(args: Optional[List[str]] = None) -> int:
    """
    Run the live view (``live_view [--ros-args ...]``); return the exit status.

    Parameters
    ----------
    args : list of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    int
        0, or 2 with one line ``live_view: error: ...`` (bad parameter, port in use).
    """
    return rosnode.run_node(lambda stop: LiveViewNode(), 'live_view',
                            errors=(LiveViewError, ParameterException), args=args,
                            on_ready=_ready, on_exit=_report, description=__doc__ or '')


if __name__ == '__main__':
    sys.exit(main())
