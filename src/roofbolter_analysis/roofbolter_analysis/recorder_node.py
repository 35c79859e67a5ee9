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

"""The `recorder` node: records the topics of a run into a rosbag2 bag (MCAP).

    recorder [-o BAG] [--topics T [T ...]] [--compression none|lz4|zstd]
             [--no-stop-on-finished] [--help] [--ros-args [-r __ns:=/rig2] [-p use_sim_time:=true]]

The rig's topics are subscribed by their names relative to the recorder's namespace
(default /roofbolter, so /roofbolter/measured_speed ...); /clock and /parameter_events are
absolute.  `--ros-args -r __ns:=/rig2` records rig 2 only, and the bag stores the resolved
names (/rig2/measured_speed ...).

Details: docs/modules.md, ``roofbolter_analysis.recorder_node``.
"""

import argparse
import contextlib
import json
import sys
import time
from typing import Any, Dict, Iterable, List, Optional, Sequence, Set, Tuple

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from roofbolter_ros import flow
from roofbolter_ros import names
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos as rosqos
from roofbolter_ros import realtime as rosrealtime

from . import bag as bagmod
from . import loss as lossmod
from . import msgdefs

from . import writer as writermod


# -- the rig's topic names (roofbolter_ros.names): relative to the recorder's namespace,
# except /clock and /parameter_events.
NAMESPACE = names.NAMESPACE
"""The recorder's default namespace (``/roofbolter``)."""


def _relative(name):
    prefix = NAMESPACE + '/'
    return name[len(prefix):] if name.startswith(prefix) else name


RIG_TOPICS = tuple((_relative(name), typ, kind) for name, typ, kind in names.RUN_TOPICS)
"""(name relative to the namespace, or absolute, type, QoS class) of the recorded topics."""
_KNOWN = RIG_TOPICS + tuple((_relative(n), t, k) for n, t, k in names.INPUT_TOPICS)
_TYPES = {name: typ for name, typ, _ in _KNOWN}
_KINDS = {name: kind for name, _, kind in _KNOWN}


def parse_topic_spec(spec: str) -> Tuple[str, Optional[str]]:
    """
    Split 'topic' or 'topic:pkg/msg/Type' into (topic, type or None).

    The rig's topics are known by their relative names ('plant_truth') and by their full
    names under the default namespace ('/roofbolter/plant_truth').

    Parameters
    ----------
    spec : str
        A topic spec of ``--topics``.

    Returns
    -------
    (str, str or None)
        The topic as given and its type (None: unknown, found in the graph later).
    """
    topic, _, typ = spec.partition(':')
    return topic, typ or _TYPES.get(_relative(topic))


class _Recorded:
    """One recorded topic: subscription, bag handle, what to count."""

    __slots__ = ('name', 'msgtype', 'kind', 'cls', 'handle', 'stream', 'status',
                 'subscription', 'per_step', 'clock', 'skip')

    def __init__(self, name, msgtype, kind, cls):
        self.name = name
        self.msgtype = msgtype
        self.kind = kind
        self.cls = cls
        self.handle: Any = None
        self.stream = msgtype not in (names.PLANT_STATUS_TYPE,
                                      names.PARAMETER_EVENT_TYPE)
        self.status = msgtype == names.PLANT_STATUS_TYPE
        self.subscription: Any = None
        self.per_step = msgtype in names.PER_STEP_TYPES
        self.clock = msgtype == names.CLOCK_TYPE
        self.skip: Optional[int] = 0


COMPRESSIONS = ('none', 'lz4', 'zstd')
"""The recorder's chunk compressions (`--compression`, parameter `compression`)."""
DEFAULT_COMPRESSION = 'zstd'
"""Chunk compression of a bag unless told otherwise (zstd chunks, as docs/graph.md states)."""

FOREIGN_PERIOD = 0.5
"""How often the recorder looks for publishers of a foreign type on its topics (s)."""
FOREIGN_KEY = 'recorder_foreign_messages'
"""custom_data key: JSON topic -> {type: messages} of foreign types, not recorded."""

RESERVE = 256 * 1024
"""Bytes the bag keeps free for its summary and metadata.yaml (disk full: still readable)."""


def _say(text, error=False):
    """Print a line (stdout, or stderr); a full disk under the log file is no crash."""
    with contextlib.suppress(OSError):
        print(text, file=sys.stderr if error else sys.stdout, flush=True)


def default_bag_path() -> str:
    """Return the default bag directory, ``bags/run_<YYYYmmdd_HHMMSS>`` (local time)."""
    return 'bags/run_' + time.strftime('%Y%m%d_%H%M%S')


class RecorderNode(Node):
    """
    Record raw messages of the configured topics into a `bag.BagWriter`.

    The arguments are the defaults of the parameters of the same names (see the module
    docstring; ``--ros-args -p`` overrides them).

    Parameters
    ----------
    bag_path : str, optional
        The bag directory to create (default :func:`default_bag_path`).
    topics : iterable of str, optional
        Topic specs (:func:`parse_topic_spec`; default the run's topics).
    compression : str, optional
        One of :data:`COMPRESSIONS` (None: :data:`DEFAULT_COMPRESSION`).
    stop_on_finished : bool, optional
        Drain and stop once the plant reports FINISHED.
    namespace : str, optional
        The rig's namespace (default ``/roofbolter``).
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``context``).
    """

    def __init__(self, bag_path: Optional[str] = None, topics: Optional[Iterable[str]] = None,
                 compression: Optional[str] = DEFAULT_COMPRESSION,
                 stop_on_finished: bool = True,
                 namespace: str = NAMESPACE, **kwargs: Any) -> None:
        super().__init__('recorder', namespace=namespace, **kwargs)
        specs = list(topics) if topics else [t[0] for t in RIG_TOPICS]
        self.declare_parameter('bag_path', bag_path or '')
        self.declare_parameter('topics', specs)
        self.declare_parameter('stop_on_finished', bool(stop_on_finished))
        self.declare_parameter('drain_quiet', 2.0)
        self.declare_parameter('drain_timeout', 10.0)
        self.declare_parameter('compression', compression or DEFAULT_COMPRESSION)
        self.declare_parameter('flush_period', 0.5)
        self.declare_parameter('executor', 'events')
        self.declare_parameter('queue_depth', names.STREAM_DEPTH)
        self.declare_parameter('keep_all', True)
        # the real-time policy (roofbolter_ros.realtime), applied by main once built
        try:
            self.realtime_request = rosrealtime.Request(*(
                self.declare_parameter(name, rosrealtime.PARAMETERS[name][0],
                                       rosrealtime.descriptor(name)).value
                for name in ('realtime_priority', 'lock_memory')))
        except ParameterException as exc:       # main: one line, exit 2
            raise ValueError(str(exc).replace('\n', ' ')) from None
        p = self.get_parameter
        self.stop_on_finished = p('stop_on_finished').value
        self.drain_quiet = float(p('drain_quiet').value)
        self.drain_timeout = float(p('drain_timeout').value)
        self.sim_time = bool(p('use_sim_time').value)
        self.executor_name = p('executor').value
        if self.executor_name not in ('single', 'events'):
            raise ValueError(f'executor must be single or events, not {self.executor_name!r}')
        self.queue_depth = int(p('queue_depth').value)
        self.keep_all = bool(p('keep_all').value)
        path = p('bag_path').value or default_bag_path()
        compression = p('compression').value
        self._writer_args = (None if compression == 'none' else compression,
                             float(p('flush_period').value))
        self.writer = writermod.BagWriter(path, self._writer_args[0],
                                          flush_interval=self._writer_args[1],
                                          reserve=RESERVE)
        self.bag_path = self.writer.path
        self.first_bag = self.bag_path
        self.session = 1            # plant sessions recorded: bag N > 1 is <bag>-session<N>
        self._epochs: Set[int] = set()   # the plant sessions (PlantStatus.epoch) seen
        self.finished_at: Optional[float] = None
        self.last_stream_rx = time.monotonic()
        self.last_step_rx = self.last_stream_rx
        self._last_log = 0
        self._closed = False
        self.lost: Dict[str, int] = {}
        self.tally = lossmod.Tally()
        self.write_error: Optional[str] = None
        self._pending: List[str] = []
        self.foreign: Dict[str, Dict[str, int]] = {}    # topic -> {foreign type: messages}
        self._foreign_subs: Dict[Tuple[str, str], Any] = {}
        self._foreign_checked = 0.0
        self.recorded: Dict[str, _Recorded] = {}
        for spec in p('topics').value:
            name, msgtype = parse_topic_spec(spec)
            if msgtype is None:
                self._pending.append(name)
                continue
            self._subscribe(name, msgtype)
        self._discover()
        self.get_logger().info(
            f'recording {len(self.recorded)} topics into {self.bag_path}'
            + (f'; waiting for the type of {", ".join(self._pending)}' if self._pending else ''))

    # -- subscriptions ---------------------------------------------------------------------
    def _subscribe(self, name, msgtype):
        try:
            cls = rosnode.message_class(msgtype)
        except LookupError as exc:
            self.get_logger().error(f'not recording {name}: {exc}')
            return
        kind = _KINDS.get(_relative(name), names.STREAM)
        try:
            full = self.resolve_topic_name(name)
        except Exception as exc:  # rclpy raises assorted errors on an invalid name
            self.get_logger().error(f'not recording {name}: {exc}')
            return
        if full in self.recorded:
            return
        entry = _Recorded(full, msgdefs.full_name(msgtype), kind, cls)
        qos = rosqos.qos_for(kind, self.queue_depth)
        if self.keep_all:
            qos.history = HistoryPolicy.KEEP_ALL

        def on_lost(total: int, name: str = full) -> None:
            self.lost.__setitem__(name, total)

        entry.subscription = self.create_subscription(
            cls, full, self._callback(entry), qos, raw=True,
            event_callbacks=rosqos.subscription_events(
                self, full, on_lost, consequence='its messages are not recorded'))
        self.tally.track(full, entry.msgtype)
        self.recorded[full] = entry

    def _discover(self):
        """Subscribe to configured topics whose type was unknown once the graph shows it."""
        if not self._pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for name in list(self._pending):
            try:
                types = graph.get(self.resolve_topic_name(name))
            except Exception:  # an invalid name: _subscribe reports it
                types = ['?']
            if types:
                self._pending.remove(name)
                self._subscribe(name, types[0])

    def _watch_foreign(self):
        """Count the messages of a foreign type on a recorded topic; warn once per type.

        A publisher of another type on a recorded topic (`ros2 topic pub /roofbolter/setpoint
        std_msgs/msg/Float64 ...`) never matches the recorder's subscription, so its messages
        would vanish without a word: the graph is checked every `FOREIGN_PERIOD` s, and each
        foreign (topic, type) gets one warning and a raw subscription that only counts
        (custom_data `recorder_foreign_messages`, printed at exit).
        """
        now = time.monotonic()
        if now - self._foreign_checked < FOREIGN_PERIOD:
            return
        self._foreign_checked = now
        try:
            graph = self.get_topic_names_and_types()
        except Exception:  # graph queries can fail during shutdown
            return
        for name, types in graph:
            entry = self.recorded.get(name)
            if entry is None:
                continue
            for typ in types:
                if msgdefs.full_name(typ) == entry.msgtype or (name, typ) in self._foreign_subs:
                    continue
                self._foreign_subs[(name, typ)] = None
                counts = self.foreign.setdefault(name, {})
                counts.setdefault(typ, 0)
                self.get_logger().warn(
                    f'{name} has a publisher of type {typ}, not {entry.msgtype}: its messages '
                    'are not recorded (counted in recorder_foreign_messages)')
                try:
                    cls = rosnode.message_class(typ)
                except LookupError:
                    continue
                # reliable, volatile: matches every reliable publisher (`ros2 topic pub`'s
                # default) and loses none of its messages; a best-effort one is only warned
                qos = QoSProfile(depth=self.queue_depth,
                                 reliability=ReliabilityPolicy.RELIABLE)

                def count(_data, name=name, typ=typ):
                    self.foreign[name][typ] += 1

                # one topic has one type per participant (Fast DDS refuses a second):
                # the counter is a node of its own context
                context = rclpy.Context()
                try:
                    rclpy.init(context=context,
                               signal_handler_options=SignalHandlerOptions.NO)
                    counter = rclpy.create_node('recorder_foreign_counter', context=context,
                                                start_parameter_services=False)
                    counter.create_subscription(cls, name, count, qos, raw=True)
                    executor = SingleThreadedExecutor(context=context)
                    executor.add_node(counter)
                except Exception as exc:  # rclpy raises assorted errors here
                    self.get_logger().warn(f'cannot count the {typ} messages on {name}: {exc}')
                    rclpy.try_shutdown(context=context)
                    continue
                self._foreign_subs[(name, typ)] = (context, counter, executor)

    def _spin_foreign(self):
        """Take what the foreign-type counters received (no waiting)."""
        for item in self._foreign_subs.values():
            if item is not None:
                for _ in range(1000):
                    before = sum(sum(t.values()) for t in self.foreign.values())
                    item[2].spin_once(timeout_sec=0.0)
                    if sum(sum(t.values()) for t in self.foreign.values()) == before:
                        break

    def _close_foreign(self):
        for item in self._foreign_subs.values():
            if item is not None:
                context, counter, executor = item
                with contextlib.suppress(Exception):
                    executor.shutdown()
                    counter.destroy_node()
                rclpy.try_shutdown(context=context)
        self._foreign_subs = {}

    def _open_channel(self, entry):
        offers = []
        digest = None
        try:
            for info in self.get_publishers_info_by_topic(entry.name):
                offers.append(info.qos_profile)
                digest = digest or getattr(info, 'topic_type_hash', None)
        except Exception as exc:  # graph queries can fail during shutdown
            self.get_logger().warn(f'no publisher QoS for {entry.name}: {exc}')
        entry.handle = self.writer.add_topic(entry.name, entry.msgtype, offers)
        if entry.per_step:
            entry.skip = msgdefs.step_field_index(entry.handle.definition)
        if digest and str(digest) != entry.handle.type_hash:
            self.get_logger().warn(
                f'{entry.name}: publisher type hash {digest} differs from the installed '
                f'{entry.msgtype} ({entry.handle.type_hash}); rebuild the workspace')

    def _callback(self, entry):
        """Return the subscription callback of `entry` (see the `executor` parameter)."""
        read_stamp = msgdefs.read_stamp_ns
        read_step = msgdefs.read_header_step
        wall = time.time_ns
        monotonic = time.monotonic
        clock = self.get_clock()
        sim = self.sim_time

        def record(data, info):
            if entry.status:
                self._check_session(data, entry.cls)    # a new plant: a new bag first
            if self._closed:
                return
            writer, tally = self.writer, self.tally
            if sim:
                log = clock.now().nanoseconds
            elif info is not None:
                log = info['received_timestamp']
            else:
                log = wall()
            sent = info['source_timestamp'] if info is not None else log
            if log < self._last_log:
                log = self._last_log
            self._last_log = log
            if entry.handle is None:
                self._open_channel(entry)
            try:
                writer.write(entry.handle, log, data, sent)
            except OSError as exc:
                self._write_failed(exc)
                return
            if entry.per_step:
                tally.add_step(entry.name, None if entry.skip is None
                               else read_step(data, entry.skip))
                self.last_step_rx = monotonic()
            elif entry.clock:
                tally.add_clock(entry.name, read_stamp(data))
            if entry.stream:
                self.last_stream_rx = monotonic()
            if entry.status:
                self._on_status(data, entry.cls)

        if self.executor_name == 'events':
            return lambda data: record(data, None)
        return record

    def _check_session(self, data, cls):
        """
        Start a new bag when a new plant session (epoch) begins after one was recorded.

        A plant restarted (by hand, after SIGKILL, or a lifecycle cleanup + configure)
        publishes its status with a new epoch before its first step; its steps start again
        at 0. They go into a bag of their own, ``<bag>-session<N>``, so no bag mixes two
        sessions (each bag's loss account is its session's; the cut one shows its missing
        tail). Two live plants in one namespace (an error both plants log) start one new
        bag, not one per message.
        """
        try:
            epoch = deserialize_message(data, cls).epoch
        except Exception:  # noqa: B902 - a foreign PlantStatus: _on_status reports it
            return
        if epoch in self._epochs:
            return
        self._epochs.add(epoch)
        if len(self._epochs) == 1 or self._closed or not any(
                self.writer.message_counts.get(e.name, 0)
                for e in self.recorded.values() if e.per_step):
            return                  # the first session, or nothing of the last one recorded
        old = self.bag_path
        self.close()
        self.session += 1
        self.writer = writermod.BagWriter('%s-session%d' % (self.first_bag, self.session),
                                          self._writer_args[0],
                                          flush_interval=self._writer_args[1],
                                          reserve=RESERVE)
        self.bag_path = self.writer.path
        self.tally = lossmod.Tally()
        for entry in self.recorded.values():
            entry.handle = None
            self.tally.track(entry.name, entry.msgtype)
        self._closed = False
        self._last_log = 0
        self.finished_at = None
        self.get_logger().warn(f'a new plant session (epoch {epoch}) began: {old} closed, '
                               f'recording it into {self.bag_path}')

    def _on_status(self, data, cls):
        try:
            msg = deserialize_message(data, cls)
            state = msg.state
            self.tally.add_status(state, msg.step, msg.period, msg.mode)
        except Exception as exc:  # a foreign PlantStatus definition
            self.get_logger().warn(f'cannot read PlantStatus: {exc}')
            return
        if state == names.STATE_FINISHED and self.finished_at is None:
            self.finished_at = time.monotonic()
            self.get_logger().info('plant reports FINISHED' + (
                '; draining' if self.stop_on_finished else ''))

    # -- loop ------------------------------------------------------------------------------
    def _write_failed(self, exc):
        """Stop recording after an OS error writing the bag (disk full); `close` reports it."""
        if self.write_error is None:
            where = exc.filename or self.bag_path
            self.write_error = f'cannot write {where}: {exc.strerror or exc}'
            self.get_logger().error(self.write_error + '; recording stopped')
        self._closed = True
        self.writer.release_reserve()     # room for the summary of what is on disk

    def housekeeping(self) -> None:
        """Write an idle chunk to disk and look for topics whose type was pending."""
        if not self._closed:
            try:
                self.writer.flush_if_due()
            except OSError as exc:
                self._write_failed(exc)
                return
            if self._pending:
                self._discover()
            self._watch_foreign()
            self._spin_foreign()

    def finished(self) -> bool:
        """Tell whether the recording should end (write error; FINISHED and drained)."""
        if self.write_error is not None:
            return True
        if not self.stop_on_finished or self.finished_at is None:
            return False
        if self.tally.complete():
            return True
        now = time.monotonic()
        return (now - self.last_stream_rx >= self.drain_quiet
                or now - max(self.finished_at, self.last_step_rx) >= self.drain_timeout)

    def drain(self, executor: Any, limit: int = 100000) -> None:
        """
        Take what has already arrived (after a stop request), without waiting.

        Parameters
        ----------
        executor : rclpy.executors.Executor
            The executor the node is added to.
        limit : int, optional
            The most callbacks taken (count).
        """
        for _ in range(limit):
            before = sum(self.writer.message_counts.values())
            executor.spin_once(timeout_sec=0.0)
            if sum(self.writer.message_counts.values()) == before:
                break

    def close(self) -> bool:
        """Close the bag (idempotent) and print the per-topic counts and the loss.

        After a write error the bag gets its summary when there is room for it; else it is
        left without one (recoverable).  Returns True when the bag is complete and readable.
        """
        if self.writer.closed:
            return self.write_error is None
        self._closed = True
        if self.write_error is None:
            for entry in self.recorded.values():
                if entry.handle is None:     # no message came: the topic is still listed
                    self._open_channel(entry)
        missing = self.tally.missing()
        custom = self.tally.custom_data(self.lost, self.write_error)
        self._spin_foreign()
        self._close_foreign()
        if self.foreign:
            custom[FOREIGN_KEY] = json.dumps(self.foreign)
        for key, value in custom.items():
            self.writer.set_custom_data(key, value)
        summary = True
        try:
            self.writer.close()
        except OSError as exc:
            self._write_failed(exc)
            self.writer.abort()
            summary = False
        ranges = {}
        if summary and self.write_error is not None:
            missing, ranges = self._recount(custom, missing)
        counts = self.writer.message_counts
        _say(f'recorder: closed {self.bag_path}: {sum(counts.values())} messages')
        for name in self.recorded:
            _say(f'  {name}: {counts.get(name, 0)}')
        for name, count in missing.items():
            if count:
                where = (f' (steps {lossmod.format_ranges(ranges[name])}: not written)'
                         if ranges.get(name) else ' (messages lost)')
                _say(f'recorder: warning: {count} steps missing on {name}{where}',
                     error=True)
        for name, types in self.foreign.items():
            for typ, count in types.items():
                _say(f'recorder: warning: {count} messages of the foreign type {typ} on {name} '
                     'not recorded', error=True)
        for name, total in self.lost.items():
            _say(f'recorder: warning: the middleware reports {total} messages lost on {name}',
                 error=True)
        if self.write_error is not None:
            state = ('the bag holds what was written before, with its summary' if summary
                     else f'the bag has no summary: free space, then run `recover '
                          f'{self.bag_path}`')
            _say(f'recorder: error: {self.write_error}; {state}', error=True)
        return summary and self.write_error is None

    def _recount(self, custom, missing):
        """After a write error: the account of what the bag holds, not what was received.

        The messages of the chunk that failed never reached the disk; the bag's account is
        recounted from its messages, the run's final step still expected
        (`bag_repair.recount_written`).  Returns the missing steps per topic and their ranges.
        """
        from . import bag_repair
        try:
            merged = bag_repair.recount_written(self.bag_path, custom)
        except (bagmod.BagError, OSError) as exc:
            _say(f'recorder: error: cannot recount the loss of {self.bag_path}: {exc}; run '
                 f'`recover {self.bag_path}`', error=True)
            return missing, {}
        account = lossmod.bag_loss(merged)
        return account['missing'], account['ranges']

    def destroy_node(self) -> None:
        """Close the bag (see :meth:`close`), then destroy the node."""
        self.close()
        return super().destroy_node()


def parse_args(argv: Sequence[str], epilog: bool = True) -> argparse.Namespace:
    """
    Parse the recorder command line (without the ROS arguments and the program name).

    Parameters
    ----------
    argv : sequence of str
        The arguments.
    epilog : bool, optional
        Show the ``--ros-args`` help below the usage.

    Returns
    -------
    argparse.Namespace
        ``output``, ``topics``, ``compression``, ``no_stop_on_finished``.
    """
    parser = argparse.ArgumentParser(
        prog='recorder', description='Record the roofbolter run topics into a rosbag2 bag.',
        epilog=rosnode.ROS_ARGS_HELP if epilog else None,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('-o', '--output', help='bag directory to create')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='topics (name or name:pkg/msg/Type); default: all run topics')
    parser.add_argument('--compression', choices=COMPRESSIONS, default=DEFAULT_COMPRESSION,
                        help=f'MCAP chunk compression (default {DEFAULT_COMPRESSION})')
    parser.add_argument('--no-stop-on-finished', action='store_true',
                        help='keep recording after the plant reports FINISHED')
    return parser.parse_args(argv)


def main(args: Optional[List[str]] = None) -> int:
    """
    Run the recorder node (``recorder [...] [--ros-args ...]``); return the exit status.

    Parameters
    ----------
    args : list of str, optional
        The full command line, program name first (default ``sys.argv``).

    Returns
    -------
    int
        0 with a complete bag, 1 after a write error (disk full), 2 for a refused command
        line or parameter.
    """
    full = list(sys.argv if args is None else args)
    if rosnode.wants_help(full[1:]):        # also after --ros-args: usage, exit 0
        parse_args(['--help'], epilog=True)
    argv = rosnode.non_ros_args('recorder', full)
    if argv is None:
        return 2
    options = parse_args(argv)
    stop = rosnode.install_stop_handlers()
    flow.use_profile()     # acknowledge promptly: the lockstep plant waits for it
    if not rosnode.init_or_report('recorder', args):
        return 2
    node = None
    code = 0
    try:
        node = RecorderNode(bag_path=options.output, topics=options.topics,
                            compression=options.compression,
                            stop_on_finished=not options.no_stop_on_finished)
        rosrealtime.apply_to_node(node)
        executor = rosnode.make_executor(name=node.executor_name)
        executor.add_node(node)
        rosnode.spin_until(executor, lambda: bool(stop) or node.finished(), period=0.05,
                           housekeeping=node.housekeeping)
        node.drain(executor)
        if stop:
            node.get_logger().info(f'stopping on signal {stop.signal}')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (bagmod.BagError, ValueError) as exc:
        print(f'recorder: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.close()
            if node.write_error is not None:
                code = 1
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
