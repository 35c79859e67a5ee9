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

"""The `replay` node: publish a recorded bag back onto its topics.

    replay BAG [--rate R] [--loop] [--topics T ...] [--clock] [--wait-for-subscribers N]
               [--wait-timeout S] [--ros-args ...]

Messages go out raw (the recorded CDR bytes) in log-time order, spaced by their log times
/ R, with the recorded QoS; ``--clock`` republishes the log times on /clock.

Details: docs/modules.md, ``roofbolter_analysis.replay_node``.
"""

import argparse
import sys
import time
from typing import Any, Dict, Iterable, List, Optional, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from roofbolter_ros import flow
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos as rosqos

from . import bag as bagmod
from . import topics as topics_mod


ACK_EVERY = 100
"""Messages between two waits for the subscribers' acknowledgements (count)."""


class ReplayNode(Node):
    """
    Publishers for the topics of a bag; `play()` does the timing.

    Parameters
    ----------
    bag_path : str
        The bag directory.
    topics : iterable of str, optional
        Only these topics (default every topic of the bag).
    rate : float, optional
        Playback rate (1.0: the recorded timing; <= 0: as fast as possible).
    clock : bool, optional
        Publish /clock with each message's log time (the recorded /clock is not replayed).
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``context``).
    """

    def __init__(self, bag_path: str, topics: Optional[Iterable[str]] = None, rate: float = 1.0,
                 clock: bool = False, **kwargs: Any) -> None:
        super().__init__('replay', **kwargs)
        self.bag_path = bag_path
        self.rate = float(rate)
        self.info = bagmod.bag_info(bag_path)
        wanted = list(topics) if topics else list(self.info.topics)
        missing = [t for t in wanted if t not in self.info.topics]
        if missing:
            raise bagmod.BagError(f'{bag_path} has no topic {", ".join(missing)}')
        self.clock = clock
        self.clock_pub: Any = None
        self.clock_msg: Any = None
        if clock:
            wanted = [t for t in wanted if t != topics_mod.CLOCK]
            from rosgraph_msgs.msg import Clock
            self.clock_msg = Clock()
            self.clock_pub = self.create_publisher(
                Clock, topics_mod.CLOCK, rosqos.qos_for(topics_mod.STREAM, 100))
        self.publishers_by_topic: Dict[str, Any] = {}
        for name in wanted:
            t = self.info.topics[name]
            try:
                cls = rosnode.message_class(t.msgtype)
            except LookupError as exc:
                self.get_logger().warn(f'not replaying {name}: {exc}')
                continue
            qos = rosqos.qos_from_recorded(t.offered_qos_profiles,
                                           topics_mod.KNOWN_CLASSES.get(name))
            self.publishers_by_topic[name] = self.create_publisher(cls, name, qos)
        self.published = 0

    def wait_for_subscribers(self, count: int, timeout: float, stop: Any) -> bool:
        """
        Wait until each publisher has ``count`` subscriptions.

        Parameters
        ----------
        count : int
            Subscriptions each publisher needs (count).
        timeout : float
            The longest wait (s).
        stop : roofbolter_ros.node.StopFlag
            A signal ends the wait.

        Returns
        -------
        bool
            True when all have them; False on timeout or stop.
        """
        deadline = time.monotonic() + timeout
        pubs = list(self.publishers_by_topic.values())
        while not stop:
            if all(p.get_subscription_count() >= count for p in pubs):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return False

    def subscriber_counts(self) -> Dict[str, int]:
        """Return topic -> the subscriptions matched to its publisher now (count)."""
        return {name: p.get_subscription_count()
                for name, p in self.publishers_by_topic.items()}

    def play(self, stop: Any, loop: bool = False) -> bool:
        """
        Publish the bag once (or, with ``loop``, until stopped).

        Parameters
        ----------
        stop : roofbolter_ros.node.StopFlag
            A signal ends the replay.
        loop : bool, optional
            Start again at the end.

        Returns
        -------
        bool
            True if it ran through, False when stopped.
        """
        topics = set(self.publishers_by_topic)
        if not topics:
            return True
        while True:
            start_wall = time.monotonic()
            first = None
            for m in bagmod.read_raw(self.bag_path, topics=sorted(topics)):
                if stop:
                    return False
                if first is None:
                    first = m.log_time
                if self.rate > 0:
                    target = start_wall + (m.log_time - first) / 1e9 / self.rate
                    while not stop:
                        left = target - time.monotonic()
                        if left <= 0:
                            break
                        time.sleep(min(left, 0.05))
                    if stop:
                        return False
                if self.clock_pub is not None:
                    self.clock_msg.clock.sec, self.clock_msg.clock.nanosec = divmod(
                        m.log_time, 1_000_000_000)
                    self.clock_pub.publish(self.clock_msg)
                self.publishers_by_topic[m.topic].publish(m.data)
                self.published += 1
                if self.published % ACK_EVERY == 0:
                    self.wait_acked()
            if not loop:
                return True

    def wait_acked(self, timeout: float = 5.0) -> None:
        """Wait up to ``timeout`` s per reliable publisher for its acknowledgements."""
        for p in self.publishers_by_topic.values():
            p.wait_for_all_acked(Duration(seconds=timeout))


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """
    Parse the replay command line (without the ROS arguments and the program name).

    Parameters
    ----------
    argv : sequence of str
        The arguments.

    Returns
    -------
    argparse.Namespace
        ``bag``, ``rate``, ``loop``, ``topics``, ``clock``, ``wait_for_subscribers``,
        ``wait_timeout`` (s).
    """
    parser = argparse.ArgumentParser(prog='replay',
                                     description='Publish a recorded bag back onto its topics.',
                                     epilog=rosnode.ROS_ARGS_HELP,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', metavar='BAG')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback rate (1.0 = recorded timing; <= 0: as fast as possible)')
    parser.add_argument('--loop', action='store_true', help='replay until stopped')
    parser.add_argument('--topics', nargs='+', metavar='T', help='only these topics')
    parser.add_argument('--clock', action='store_true',
                        help="publish /clock with the messages' log times")
    parser.add_argument('--wait-for-subscribers', type=int, default=1, metavar='N',
                        help='wait until every topic has N subscribers before starting '
                             '(default 1; 0: do not wait)')
    parser.add_argument('--wait-timeout', type=float, default=10.0, metavar='S',
                        help='at most this long (s, default 10), then replay anyway')
    return parser.parse_args(argv)


def main(args: Optional[List[str]] = None) -> int:
    """
    Run the replay node (``replay BAG [...] [--ros-args ...]``); return the exit status.

    Parameters
    ----------
    args : list of str, optional
        The full command line, program name first (default ``sys.argv``).

    Returns
    -------
    int
        0 at the end or when stopped, 2 for a bag it cannot read or a refused command line.
    """
    full = list(sys.argv if args is None else args)
    if rosnode.wants_help(full[1:]):        # also after --ros-args: usage, exit 0
        parse_args(['--help'])
    argv = rosnode.non_ros_args('replay', full)
    if argv is None:
        return 2
    options = parse_args(argv)
    stop = rosnode.install_stop_handlers()      # first, as in every node (roofbolter_ros)
    flow.use_profile()     # prompt acknowledgements: the flow control waits for them
    if not rosnode.init_or_report('replay', args):
        return 2
    node = None
    code = 0
    try:
        node = ReplayNode(options.bag, topics=options.topics, rate=options.rate,
                          clock=options.clock)
        want = options.wait_for_subscribers
        if want > 0:
            matched = node.wait_for_subscribers(want, options.wait_timeout, stop)
            counts = node.subscriber_counts()
            print('replay: subscribers: ' + ', '.join(
                f'{name}: {n}' for name, n in sorted(counts.items())), flush=True)
            if not matched and not stop:
                short = sorted(name for name, n in counts.items() if n < want)
                node.get_logger().warn(
                    f'{", ".join(short)} had fewer than {want} subscriber(s) after '
                    f'{options.wait_timeout} s; replaying anyway (what they miss is lost)')
        done = node.play(stop, loop=options.loop) if not stop else False
        if done:
            node.wait_acked()
        print(f'replay: published {node.published} messages'
              + ('' if done else ' (stopped)'), flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except bagmod.BagError as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
