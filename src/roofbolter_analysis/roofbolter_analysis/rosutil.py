# TEMPORARY re-export, removed at merge: moved to roofbolter_ros.qos and roofbolter_ros.node.
"""Old home of ``message_class``, ``qos_for``, ``qos_from_recorded``, ``spin_until``."""

import functools

from roofbolter_ros import qos as _qos
from roofbolter_ros.node import message_class  # noqa: F401
from roofbolter_ros.node import wall_ns  # noqa: F401
from roofbolter_ros.qos import qos_for  # noqa: F401
from roofbolter_ros.qos import qos_from_recorded  # noqa: F401

subscription_events = functools.partial(_qos.subscription_events,
                                        consequence='its messages are not recorded')


def spin_until(executor, done, period=0.05, housekeeping=None):
    """Spin until `done()` is true, calling `housekeeping()` between spins."""
    from roofbolter_ros.node import spin_until as _spin_until
    _spin_until(executor, done, period, housekeeping)
