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

"""The QoS profiles of the roofbolter topics and endpoints with lean event handlers (rclpy).

Each topic class of :mod:`roofbolter_ros.names` has one profile here, so publishers,
subscribers, the recorder and the replay agree on QoS.

Details: docs/modules.md, ``roofbolter_ros.qos``.
"""

from typing import Any, Callable, Mapping, Optional, Sequence

from rclpy.qos import DurabilityPolicy
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

from . import names

COMMAND_DEPTH = 10
"""Depth of the default publisher QoS of rclpy/rclcpp and ``ros2 topic pub`` (messages)."""


def qos_for(kind: str = names.STREAM, depth: Optional[int] = None) -> QoSProfile:
    """
    Return the QoS profile of a topic of QoS class ``kind``.

    Parameters
    ----------
    kind : str
        :data:`names.STREAM` (reliable, keep_last, volatile), :data:`names.LATCHED`
        (reliable, keep_last, transient_local) or :data:`names.REQUEST` (reliable,
        keep_last, volatile: ``ros2 topic pub``'s default).
    depth : int, optional
        Queue depth (messages); default :data:`names.STREAM_DEPTH` (1000) for a stream, 1 for
        a latched topic, :data:`COMMAND_DEPTH` (10) for a request topic.

    Returns
    -------
    QoSProfile
        A new profile (the caller may change it).

    Raises
    ------
    ValueError
        For an unknown class.
    """
    if kind == names.LATCHED:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth or 1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    if kind == names.REQUEST:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth or COMMAND_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind != names.STREAM:
        raise ValueError('unknown QoS class %r: use %r, %r or %r'
                         % (kind, names.STREAM, names.LATCHED, names.REQUEST))
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth or names.STREAM_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def data_qos() -> QoSProfile:
    """Return the profile of the per-step data topics, ``qos_for(STREAM)``."""
    return qos_for(names.STREAM)


def latched_qos() -> QoSProfile:
    """Return the profile of the setpoint in force and plant status, ``qos_for(LATCHED)``."""
    return qos_for(names.LATCHED)


def request_qos() -> QoSProfile:
    """Return the default publisher profile of ``ros2 topic pub``: reliable, depth 10, volatile."""
    return qos_for(names.REQUEST)


def command_qos() -> QoSProfile:
    """Return :func:`request_qos` (the name this profile had before the REQUEST class)."""
    return request_qos()


def qos_from_recorded(profiles: Sequence[Mapping[str, Any]],
                      kind: Optional[str] = None) -> QoSProfile:
    """
    Return the offer-side QoS for replay from a bag's ``offered_qos_profiles``.

    Reliability and durability come from the recorded publishers (all must agree, as in
    rosbag2's adapt_offer_to_recorded_offers; otherwise the QoS class default is used).
    History is keep_last with the recorded depth when known, else the class default (1000
    for streams, 1 for transient_local topics).

    Parameters
    ----------
    profiles : list of dict
        The recorded profiles (rosbag2 v9 dicts: 'reliability', 'durability', 'history',
        'depth'), possibly empty.
    kind : str, optional
        The topic's QoS class (default :data:`names.STREAM`).

    Returns
    -------
    QoSProfile
        The profile to offer.
    """
    base = qos_for(kind or names.STREAM)
    if not profiles:
        return base
    rel = {p.get('reliability') for p in profiles}
    dur = {p.get('durability') for p in profiles}
    if len(rel) == 1 and len(dur) == 1:
        r = rel.pop()
        d = dur.pop()
        if r in ('reliable', 'best_effort'):
            base.reliability = (ReliabilityPolicy.RELIABLE if r == 'reliable'
                                else ReliabilityPolicy.BEST_EFFORT)
        if d in ('volatile', 'transient_local'):
            base.durability = (DurabilityPolicy.TRANSIENT_LOCAL if d == 'transient_local'
                               else DurabilityPolicy.VOLATILE)
    depths = [p.get('depth', 0) for p in profiles if p.get('history') == 'keep_last']
    if depths and max(depths) > 0:
        base.depth = max(depths)
    elif base.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        base.depth = 1
    return base


def policy_name(kind: Any) -> str:
    """
    Return the name of a QoS policy kind: ``RELIABILITY``, ``DURABILITY``, ...

    Parameters
    ----------
    kind : rclpy.qos.QoSPolicyKind or object
        The policy kind (an enum member, or anything whose ``str`` names it).

    Returns
    -------
    str
        The name without the ``RMW_QOS_POLICY_`` / ``QoSPolicyKind.`` prefix.
    """
    name = getattr(kind, 'name', None) or str(kind)
    for prefix in ('RMW_QOS_POLICY_', 'QoSPolicyKind.'):
        if name.startswith(prefix):
            name = name[len(prefix):]
    return name


def _resolved(node: Any, topic: str) -> str:
    try:
        return node.resolve_topic_name(topic)
    except Exception:  # noqa: B902 - an invalid name fails again, with rclpy's reason, below
        return topic


def publisher_events(node: Any, topic: str) -> Any:
    """
    Return publisher event callbacks that log an incompatible QoS naming topic and policy.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose logger warns.
    topic : str
        The topic as given to ``create_publisher`` (resolved in the node's namespace for the
        message).

    Returns
    -------
    PublisherEventCallbacks
        Only ``incompatible_qos`` (no default callbacks: each is a waitable).
    """
    from rclpy.event_handler import PublisherEventCallbacks
    full = _resolved(node, topic)

    def incompatible(event):
        node.get_logger().warning(
            'incompatible QoS on publisher %s: a subscription requests an incompatible %s '
            'policy; it gets nothing from this publisher (%d incompatible so far)'
            % (full, policy_name(event.last_policy_kind), event.total_count))
    return PublisherEventCallbacks(incompatible_qos=incompatible, use_default_callbacks=False)


def subscription_events(node: Any, topic: str,
                        on_lost: Optional[Callable[[int], None]] = None,
                        consequence: str = 'its messages are not received') -> Any:
    """
    Return subscription event callbacks: log an incompatible QoS offer, report lost messages.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose logger warns.
    topic : str
        The subscribed topic (resolved in the node's namespace for the message).
    on_lost : callable, optional
        Called with the total count of messages the middleware reports lost on ``topic``
        (rmw message_lost event); without it no message_lost handler is installed.
    consequence : str
        The end of the warning, e.g. 'its messages are not recorded'.

    Returns
    -------
    SubscriptionEventCallbacks
        ``incompatible_qos`` (and ``message_lost`` with ``on_lost``), no default callbacks.
    """
    from rclpy.event_handler import SubscriptionEventCallbacks
    full = _resolved(node, topic)

    def incompatible(event):
        node.get_logger().warning(
            'incompatible QoS on subscription %s: a publisher offers an incompatible %s '
            'policy; %s (%d incompatible so far)'
            % (full, policy_name(event.last_policy_kind), consequence, event.total_count))

    extra: dict = {}
    if on_lost is not None:
        def lost(event):
            on_lost(event.total_count)
        extra['message_lost'] = lost
    return SubscriptionEventCallbacks(incompatible_qos=incompatible,
                                      use_default_callbacks=False, **extra)


def create_publisher(node: Any, msg_type: Any, topic: str, qos: QoSProfile) -> Any:
    """
    Create a publisher with one QoS event handler instead of rclpy's default two.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    msg_type : type
        The message class.
    topic : str
        Topic name, relative (resolved in the node's namespace) or absolute.
    qos : QoSProfile
        The offered QoS.

    Returns
    -------
    rclpy.publisher.Publisher
        The publisher; the kept handler logs incompatible QoS (:func:`publisher_events`).
        Every handler is a waitable the executor polls on every wake-up.
    """
    return node.create_publisher(msg_type, topic, qos,
                                 event_callbacks=publisher_events(node, topic))


def create_subscription(node: Any, msg_type: Any, topic: str, callback: Callable[[Any], None],
                        qos: QoSProfile, **kwargs: Any) -> Any:
    """
    Create a subscription with the lean event handler of :func:`create_publisher`.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    msg_type : type
        The message class.
    topic : str
        Topic name, relative or absolute.
    callback : callable
        Called with each message.
    qos : QoSProfile
        The requested QoS.
    **kwargs
        Passed to ``node.create_subscription`` (e.g. ``raw=True``).

    Returns
    -------
    rclpy.subscription.Subscription
        The subscription (:func:`subscription_events` logs an incompatible offer).
    """
    return node.create_subscription(msg_type, topic, callback, qos,
                                    event_callbacks=subscription_events(node, topic),
                                    **kwargs)


def create_request_subscription(node: Any, msg_type: Any, topic: str,
                                callback: Callable[[Any], None], **kwargs: Any) -> Any:
    """
    Subscribe to a request topic (the setpoint) with the QoS of ``ros2 topic pub``.

    Reliable, volatile, keep_last 10 (:func:`request_qos`): it matches every reliable
    publisher, volatile or transient_local, so neither a default ``ros2 topic pub`` nor a
    latched publisher gets an incompatible-QoS warning. A best-effort publisher
    (``--qos-reliability best_effort``) is not matched: a reliable subscription cannot take a
    best-effort offer; the node logs that as an incompatible RELIABILITY policy. A request
    topic has ONE subscriber in a rig (the plant): ``ros2 topic pub --once`` publishes as soon
    as one subscription matched and exits 0.1 s later, so a second subscriber could be the
    one it waited for and the plant would miss the sample.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    msg_type : type
        The message class.
    topic : str
        The topic, relative or absolute.
    callback : callable
        Called with each message.
    **kwargs
        Passed to ``create_subscription`` (e.g. ``raw=True``).

    Returns
    -------
    rclpy.subscription.Subscription
        The subscription.
    """
    return create_subscription(node, msg_type, topic, callback, request_qos(), **kwargs)


# -- real-time streams (issue 19) ---------------------------------------------------------------

REALTIME_QOS_ENV = 'ROOFBOLTER_REALTIME_QOS'
"""Environment variable that selects a real-time reader profile other than the chosen one
(for the benchmark that compares them, ``roofbolter_analysis.bench_net``)."""

REALTIME_OPTIONS = ('best_effort', 'reliable_tuned', 'reliable')
"""The real-time reader profiles measured over the two-host bed (see :func:`stream_reader_qos`)."""

REALTIME_CHOICE = 'best_effort'
"""The profile chosen by measurement (``bench_net``, docs/two-hosts.md): best effort,
keep_last 1 on the control path; a lost sample costs one step, never a cascade."""

MODES = ('lockstep', 'realtime')
"""The plant's modes, which select the profile of the control path's readers (s. below)."""


def realtime_option(env: Optional[Mapping[str, str]] = None) -> str:
    """
    Return the real-time reader profile in force: ``$ROOFBOLTER_REALTIME_QOS`` or the choice.

    Parameters
    ----------
    env : mapping, optional
        The environment (default ``os.environ``).

    Returns
    -------
    str
        One of :data:`REALTIME_OPTIONS`.

    Raises
    ------
    ValueError
        For another value of the variable (one line naming it and the options).
    """
    import os
    value = (os.environ if env is None else env).get(REALTIME_QOS_ENV, '') or REALTIME_CHOICE
    if value not in REALTIME_OPTIONS:
        raise ValueError('%s=%r: one of %s' % (REALTIME_QOS_ENV, value,
                                               ', '.join(REALTIME_OPTIONS)))
    return value


def stream_reader_qos(mode: str, option: Optional[str] = None, depth: int = 1) -> QoSProfile:
    """
    Return the QoS of a node's reader of the control path: measurement or valve command.

    The control path is what the loop needs on time: the controller's subscription to
    ``measured_speed`` and the plant's to ``valve_command``. Every writer keeps
    :func:`data_qos` (reliable, keep_last 1000) in every mode, so a reliable reader (the
    recorder) still gets every sample, repaired, and a best-effort reader matches too.

    * ``lockstep``: :func:`data_qos`; lossless, in order (lockstep waits for each step).
    * ``realtime`` with ``best_effort`` (the choice, :data:`REALTIME_CHOICE`): best effort,
      keep_last ``depth``, volatile: a lost datagram loses that one sample, and the next one
      is delivered as soon as it arrives. The controller reads the latest value (depth 1: a
      controller that fell behind answers the newest measurement, not a backlog); the plant
      keeps every command that arrived (depth 1000: each is admitted or counted, the
      latest admitted one is applied). Measured over the two-host bed
      (docs/two-hosts.md), 20 s default scenario at 1 % / 5 % loss.
    * ``realtime`` with ``reliable_tuned``: reliable, keep_last ``depth``, volatile (with a
      Fast DDS profile of short heartbeat and NACK delays, ``flow.TUNED_PROFILE``): a lost
      sample is repaired, and the later ones wait for the repair.
    * ``realtime`` with ``reliable``: :func:`data_qos`, as before issue 19.

    Parameters
    ----------
    mode : str
        'lockstep' or 'realtime'.
    option : str, optional
        One of :data:`REALTIME_OPTIONS` (default :func:`realtime_option`).
    depth : int
        Queue depth of a real-time best effort or tuned reader (messages).

    Returns
    -------
    QoSProfile
        A new profile.

    Raises
    ------
    ValueError
        For an unknown mode or option.
    """
    if mode not in MODES:
        raise ValueError('mode %r: one of %s' % (mode, ', '.join(MODES)))
    if mode == 'lockstep':
        return data_qos()
    option = realtime_option() if option is None else option
    if option not in REALTIME_OPTIONS:
        raise ValueError('real-time QoS %r: one of %s' % (option, ', '.join(REALTIME_OPTIONS)))
    if option == 'reliable':
        return data_qos()
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=(ReliabilityPolicy.BEST_EFFORT if option == 'best_effort'
                                   else ReliabilityPolicy.RELIABLE),
                      durability=DurabilityPolicy.VOLATILE)
