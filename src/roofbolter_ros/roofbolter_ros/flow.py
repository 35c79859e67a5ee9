"""Lockstep flow control: the plant never runs ahead of a reliable subscriber (ROS glue).

Every ``FLOW_EVERY`` steps the plant waits until its reliable subscribers acknowledged
what it sent, so a slow recorder never has samples overwritten in the writer's history.

Details: docs/modules.md, ``roofbolter_ros.flow``.
"""

import hashlib
import os
import tempfile
import time
from typing import Any, Callable, Iterable, MutableMapping, Optional

FLOW_EVERY = 250
"""Steps between two waits for the subscribers' acknowledgements (count); depth is 1000."""

FIRST_WAIT = 0.05
"""How long a step waits for acknowledgements before the node spins again (s)."""

RETRY_WAIT = 0.01
"""How long each later check waits, from the node's supervision timer (s)."""

STALL_LOG = 2.0
"""A subscriber that has not acknowledged for this long is logged, once per stall (s)."""

PROFILE_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
_OTHER_ENV = 'FASTDDS_DEFAULT_PROFILES_FILE'

PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- roofbolter: prompt acknowledgements for lockstep flow control (roofbolter_ros.flow) -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="roofbolter_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
  <data_reader profile_name="roofbolter_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>1000000</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
"""


TUNED_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- roofbolter: real-time option reliable_tuned (roofbolter_ros.qos.stream_reader_qos):
     repair a lost sample within about one 2 ms step -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="roofbolter_writer_rt" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>2000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
      <nackSupressionDuration><sec>0</sec><nanosec>0</nanosec></nackSupressionDuration>
    </times>
  </data_writer>
  <data_reader profile_name="roofbolter_reader_rt" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
"""
"""Fast DDS profile of the real-time option ``reliable_tuned``: heartbeats every 2 ms (one
step of the default scenario), NACKs answered and heartbeats responded to at once. Only the
benchmark (``roofbolter_analysis.bench_net``) points ``FASTRTPS_DEFAULT_PROFILES_FILE`` at it."""


def profile_path(text: str = PROFILE) -> str:
    """
    Write a Fast DDS profile (once, content-addressed, under the temp dir); return it.

    Parameters
    ----------
    text : str, optional
        The profile's XML (default :data:`PROFILE`).

    Returns
    -------
    str
        The path of the profile file.
    """
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    path = os.path.join(tempfile.gettempdir(), 'roofbolter-fastdds-%s.xml' % digest)
    if not os.path.isfile(path):
        tmp = '%s.%d.tmp' % (path, os.getpid())
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(text)
        os.replace(tmp, path)
    return path


def use_profile(env: Optional[MutableMapping[str, str]] = None) -> MutableMapping[str, str]:
    """
    Set ``FASTRTPS_DEFAULT_PROFILES_FILE`` in ``env`` (default ``os.environ``) to our profile.

    Nothing changes when the user already set a profile file or another RMW is chosen.
    Call before ``rclpy.init`` in the process it is meant for.

    Parameters
    ----------
    env : mapping of str to str, optional
        The environment to change (default ``os.environ``).

    Returns
    -------
    mapping of str to str
        ``env`` (``os.environ`` when None).
    """
    env = os.environ if env is None else env
    rmw = env.get('RMW_IMPLEMENTATION', '')
    if PROFILE_ENV in env or _OTHER_ENV in env or (rmw and 'fastrtps' not in rmw):
        return env
    try:
        env[PROFILE_ENV] = profile_path()
    except OSError:        # no writable temp dir: run with the 3 s heartbeats
        pass
    return env


class AckGate:
    """
    Wait, every ``every`` steps, until the matched readers acknowledged ``publishers``.

    ``due(k)`` tells whether step k waits; ``acked(timeout)`` waits up to ``timeout`` s per
    publisher and returns True when all acknowledged (False: check again later, the node
    keeps spinning). ``waits`` and ``waited`` (s) count what the gate cost. ``lame``
    (optional): a function returning the publishers not to wait for now (a stale reader,
    see the module docstring); ``skipped`` counts those skipped waits.

    Parameters
    ----------
    publishers : iterable of rclpy.publisher.Publisher
        The reliable per-step writers to wait for.
    every : int, optional
        Steps between two waits (count, default :data:`FLOW_EVERY`).
    lame : callable, optional
        Returns the publishers not to wait for now (a stale reader in the graph).
    """

    def __init__(self, publishers: Iterable[Any], every: int = FLOW_EVERY,
                 lame: Optional[Callable[[], Iterable[Any]]] = None) -> None:
        self.publishers = list(publishers)
        self.every = int(every)
        self.lame = lame
        self.waits = 0
        self.waited = 0.0
        self.skipped = 0
        self.pending: Optional[str] = None

    def due(self, step: int) -> bool:
        """
        Tell whether step ``step`` waits for the acknowledgements.

        Parameters
        ----------
        step : int
            The step (count); step 0 never waits.

        Returns
        -------
        bool
            True every ``every`` steps.
        """
        return step > 0 and step % self.every == 0

    def acked(self, timeout: float) -> bool:
        """
        Wait up to ``timeout`` s for each publisher's acknowledgements.

        Parameters
        ----------
        timeout : float
            The longest wait per publisher (s).

        Returns
        -------
        bool
            True when all acknowledged (a lame publisher's wait skipped); False: check again
            later (``pending`` names the topic waited for).
        """
        from rclpy.duration import Duration
        start = time.monotonic()
        wait = Duration(seconds=timeout)
        try:
            for pub in self.publishers:
                if not pub.wait_for_all_acked(wait):
                    if self.lame is not None and pub in self.lame():
                        self.skipped += 1        # a stale peer never acknowledges
                        continue
                    self.pending = pub.topic_name
                    return False
        finally:
            self.waited += time.monotonic() - start
        self.pending = None
        self.waits += 1
        return True


def peer_readers(node: Any, topic: str, peer: str) -> int:
    """
    Count the subscriptions of ``topic`` in the graph made by nodes named ``peer``.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose graph cache is read.
    topic : str
        The fully qualified topic (e.g. a publisher's ``topic_name``).
    peer : str
        The node name, e.g. ``'plant'``.

    Returns
    -------
    int
        How many; a reader of a process killed with SIGKILL counts until its lease expires.
    """
    try:
        infos = node.get_subscriptions_info_by_topic(topic)
    except Exception:  # noqa: B902 - graph queries can fail during shutdown: no stale reader
        return 0
    return sum(1 for info in infos if info.node_name == peer)
