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
             [--timestamp header|receive] [--no-stop-on-finished] [--ros-args ...]

Parameters (the CLI options set their defaults; `--ros-args -p` overrides them):

* `bag_path` (str): bag directory to create; default `bags/run_<YYYYmmdd_HHMMSS>`.
* `topics` (str[]): topics to record, `name` for the run's topics (topics.RUN_TOPICS) or
  `name:pkg/msg/Type` for others; default all eight run topics.
* `stop_on_finished` (bool, true): when PlantStatus.state is FINISHED, drain and exit: at
  once when every per-step topic holds every step up to FINISHED's, else once no stream
  message came for `drain_quiet`, or `drain_timeout` after FINISHED.
* `drain_quiet` (s, 2.0): after FINISHED with steps still missing, stop once no stream
  message came for this long.
* `drain_timeout` (s, 10.0): after FINISHED, stop after this long in any case.
* `timestamp` ('header'): the bag (log) time of each message.  'header': the message's
  stamp (std_msgs/Header or leading builtin_interfaces/Time, read from the CDR bytes without
  deserialising); in lockstep that is simulated time t_k = k*h (so 0 is a valid stamp), the
  time axis the analysis wants, in real time it is wall time.  /parameter_events (stamped by
  each node's own clock, often wall time even in lockstep) and types without a stamp take
  the latest log time so far; those that come before the first stamped message are held
  back and logged at that message's stamp (at their receive time if none ever comes), so a
  lockstep bag never mixes wall-clock and simulated times.  'receive': the wall-clock
  receive time, as `ros2 bag record` does.  The MCAP publish time always holds the
  wall-clock receive time (ns).
* `compression` ('none'), `flush_period` (s, 0.5: a chunk older than this is written, which
  bounds what a hard kill loses), `executor` ('events' or 'single'), `queue_depth` (1000,
  the subscriptions' keep_last depth when `keep_all` is false), `keep_all` (true: keep_all
  subscriptions: a sample the recorder has not taken yet is never evicted on its side; when
  its reader cache is full it does not acknowledge, so a publisher that waits for
  acknowledgements, as the lockstep plant does, waits for the recorder).

Subscriptions are raw (serialized CDR bytes, no deserialisation), reliable, keep_all;
setpoint and plant status are transient_local.  A topic's channel is added to the bag
when its first message arrives, with the publishers' offered QoS and type hash from the graph.
SIGINT and SIGTERM close the bag completely (summary and metadata.yaml); the per-topic counts
are printed at exit.

Loss check (`loss` module): on the per-step topics (measurement, command, truth, controller
state: `step` read from the CDR bytes; /clock: its stamp over the plant's period) the
recorder counts every step of 0..final it did not receive, the tail after the last received
step included (final: the step of FINISHED, else the highest step of the plant's topics);
the counts are printed as warnings and stored in metadata.yaml custom_data
`recorder_missing_steps` (JSON, topic -> steps missing), next to `recorder_lost_messages`
(the middleware's message_lost counts), `recorder_final_step`, `recorder_finished`,
`recorder_unexpected_steps` and `recorder_repeated_steps`.  After SIGKILL, `recover BAG`
rebuilds the bag and recounts them from what it holds.

Disk full (any OS error writing the bag): the recorder stops recording, cuts the file back
to its last complete chunk, writes the summary and metadata.yaml if there is room (else the
bag is left for `recover`), prints one line naming the file and the error and exits 1.
"""

import argparse
import contextlib
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from roofbolter_plant import flow
from roofbolter_plant import ros_common

from . import bag as bagmod
from . import loss as lossmod
from . import msgdefs
from . import rosutil
from . import topics as topics_mod


class _Recorded:
    """One recorded topic: subscription, bag handle, stamp rule."""

    __slots__ = ('name', 'msgtype', 'kind', 'cls', 'handle', 'stamped', 'stream', 'status',
                 'subscription', 'per_step', 'clock', 'skip')

    def __init__(self, name, msgtype, kind, cls):
        self.name = name
        self.msgtype = msgtype
        self.kind = kind
        self.cls = cls
        self.handle = None
        self.stamped = False
        self.stream = name not in (topics_mod.PLANT_STATUS, topics_mod.PARAMETER_EVENTS)
        self.status = msgtype == topics_mod.PLANT_STATUS_TYPE
        self.subscription = None
        self.per_step = msgtype in topics_mod.PER_STEP_TYPES
        self.clock = msgtype == topics_mod.CLOCK_TYPE
        self.skip = 0


RESERVE = 256 * 1024
"""Bytes the bag keeps free for its summary and metadata.yaml (disk full: still readable)."""


def _say(text, error=False):
    """Print a line (stdout, or stderr); a full disk under the log file is no crash."""
    with contextlib.suppress(OSError):
        print(text, file=sys.stderr if error else sys.stdout, flush=True)


def default_bag_path():
    return 'bags/run_' + time.strftime('%Y%m%d_%H%M%S')


class RecorderNode(Node):
    """Record raw messages of the configured topics into a `bag.BagWriter`."""

    def __init__(self, bag_path=None, topics=None, compression='none', timestamp='header',
                 stop_on_finished=True, **kwargs):
        super().__init__('recorder', **kwargs)
        specs = list(topics) if topics else [t[0] for t in topics_mod.RUN_TOPICS]
        self.declare_parameter('bag_path', bag_path or '')
        self.declare_parameter('topics', specs)
        self.declare_parameter('stop_on_finished', bool(stop_on_finished))
        self.declare_parameter('drain_quiet', 2.0)
        self.declare_parameter('drain_timeout', 10.0)
        self.declare_parameter('timestamp', timestamp)
        self.declare_parameter('compression', compression or 'none')
        self.declare_parameter('flush_period', 0.5)
        self.declare_parameter('executor', 'events')
        self.declare_parameter('queue_depth', topics_mod.STREAM_DEPTH)
        self.declare_parameter('keep_all', True)
        p = self.get_parameter
        self.stop_on_finished = p('stop_on_finished').value
        self.drain_quiet = float(p('drain_quiet').value)
        self.drain_timeout = float(p('drain_timeout').value)
        self.timestamp_mode = p('timestamp').value
        if self.timestamp_mode not in ('header', 'receive'):
            raise ValueError(f'timestamp must be header or receive, not {self.timestamp_mode!r}')
        self.executor_name = p('executor').value
        self.queue_depth = int(p('queue_depth').value)
        self.keep_all = bool(p('keep_all').value)
        path = p('bag_path').value or default_bag_path()
        compression = p('compression').value
        self.writer = bagmod.BagWriter(path, None if compression == 'none' else compression,
                                       flush_interval=float(p('flush_period').value),
                                       reserve=RESERVE)
        self.bag_path = self.writer.path
        self.finished_at = None
        self.last_stream_rx = time.monotonic()
        self._last_log = None
        self._early = []
        self._closed = False
        self.lost = {}
        self.tally = lossmod.Tally()
        self.write_error = None
        self._pending = []
        self.recorded = {}
        for spec in p('topics').value:
            name, msgtype = topics_mod.parse_topic_spec(spec)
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
            cls = rosutil.message_class(msgtype)
        except LookupError as exc:
            self.get_logger().error(f'not recording {name}: {exc}')
            return
        kind = topics_mod.KNOWN_CLASSES.get(name, topics_mod.STREAM)
        entry = _Recorded(name, msgdefs.full_name(msgtype), kind, cls)
        self.tally.track(name, entry.msgtype)
        qos = rosutil.qos_for(kind, self.queue_depth)
        if self.keep_all:
            qos.history = HistoryPolicy.KEEP_ALL
        entry.subscription = self.create_subscription(
            cls, name, self._callback(entry), qos, raw=True,
            event_callbacks=rosutil.subscription_events(
                self, name, lambda total, name=name: self.lost.__setitem__(name, total)))
        self.recorded[name] = entry

    def _discover(self):
        """Subscribe to configured topics whose type was unknown once the graph shows it."""
        if not self._pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for name in list(self._pending):
            types = graph.get(name)
            if types:
                self._pending.remove(name)
                self._subscribe(name, types[0])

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
        entry.stamped = (msgdefs.leading_stamp(entry.handle.definition)
                         and entry.msgtype != topics_mod.PARAMETER_EVENT_TYPE)
        if entry.per_step:
            entry.skip = msgdefs.step_field_index(entry.handle.definition)
        if digest and str(digest) != entry.handle.type_hash:
            self.get_logger().warn(
                f'{entry.name}: publisher type hash {digest} differs from the installed '
                f'{entry.msgtype} ({entry.handle.type_hash}); rebuild the workspace')

    def _callback(self, entry):
        writer = self.writer
        header_mode = self.timestamp_mode == 'header'
        read_stamp = msgdefs.read_stamp_ns
        read_step = msgdefs.read_header_step
        wall = time.time_ns
        monotonic = time.monotonic

        tally = self.tally

        def callback(data):
            received = wall()
            if self._closed:
                return
            if entry.handle is None:
                self._open_channel(entry)
            if header_mode:
                if entry.stamped:
                    stamp = max(read_stamp(data), 0)
                    if self._last_log is None:
                        self._last_log = stamp
                        self._write_early(stamp)
                    self._last_log = stamp
                elif self._last_log is not None:
                    stamp = self._last_log
                else:
                    self._early.append((entry, data, received))
                    return
            else:
                stamp = received
            try:
                writer.write(entry.handle, stamp, data, received)
            except OSError as exc:
                self._write_failed(exc)
                return
            if entry.per_step:
                tally.add_step(entry.name, None if entry.skip is None
                               else read_step(data, entry.skip))
            elif entry.clock:
                tally.add_clock(entry.name, read_stamp(data))
            if entry.stream:
                self.last_stream_rx = monotonic()
            if entry.status:
                self._on_status(data, entry.cls)
        return callback

    def _write_early(self, stamp):
        """Write the messages without a stamp that came before the first stamped one."""
        early, self._early = self._early, []
        for entry, data, received in early:
            self.writer.write(entry.handle, received if stamp is None else stamp, data,
                              received)

    def _on_status(self, data, cls):
        try:
            msg = deserialize_message(data, cls)
            state = msg.state
            self.tally.add_status(state, msg.step, msg.period, msg.mode)
        except Exception as exc:  # a foreign PlantStatus definition
            self.get_logger().warn(f'cannot read PlantStatus: {exc}')
            return
        if state == topics_mod.STATE_FINISHED and self.finished_at is None:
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

    def housekeeping(self):
        """Write an idle chunk to disk and look for topics whose type was pending."""
        if not self._closed:
            try:
                self.writer.flush_if_due()
            except OSError as exc:
                self._write_failed(exc)
                return
            if self._pending:
                self._discover()

    def finished(self):
        """Tell whether the recording should end (write error; FINISHED and drained)."""
        if self.write_error is not None:
            return True
        if not self.stop_on_finished or self.finished_at is None:
            return False
        if self.tally.complete():
            return True
        now = time.monotonic()
        return (now - self.last_stream_rx >= self.drain_quiet
                or now - self.finished_at >= self.drain_timeout)

    def drain(self, executor, limit=100000):
        """Take what has already arrived (after a stop request), without waiting."""
        for _ in range(limit):
            before = sum(self.writer.message_counts.values())
            executor.spin_once(timeout_sec=0.0)
            if sum(self.writer.message_counts.values()) == before:
                break

    def close(self):
        """Close the bag (idempotent) and print the per-topic counts and the loss.

        After a write error the bag gets its summary when there is room for it; else it is
        left without one (recoverable).  Returns True when the bag is complete and readable.
        """
        if self.writer.closed:
            return self.write_error is None
        self._closed = True
        try:
            if self.write_error is None:
                self._write_early(None)
        except OSError as exc:
            self._write_failed(exc)
        missing = self.tally.missing()
        for key, value in self.tally.custom_data(self.lost, self.write_error).items():
            self.writer.set_custom_data(key, value)
        summary = True
        try:
            self.writer.close()
        except OSError as exc:
            self._write_failed(exc)
            self.writer.abort()
            summary = False
        counts = self.writer.message_counts
        _say(f'recorder: closed {self.bag_path}: {sum(counts.values())} messages')
        for name in self.recorded:
            _say(f'  {name}: {counts.get(name, 0)}')
        for name, count in missing.items():
            if count:
                _say(f'recorder: warning: {count} steps missing on {name} (messages lost)',
                     error=True)
        for name, total in self.lost.items():
            _say(f'recorder: warning: the middleware reports {total} messages lost on {name}',
                 error=True)
        if self.write_error is not None:
            state = ('the bag holds what was written before, with its summary' if summary
                     else f'the bag has no summary: free space, then run `recover '
                          f'{self.bag_path}`')
            _say(f'recorder: error: {self.write_error}; {state}', error=True)
        return summary and self.write_error is None

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='recorder', description='Record the roofbolter run topics into a rosbag2 bag.')
    parser.add_argument('-o', '--output', help='bag directory to create')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='topics (name or name:pkg/msg/Type); default: all run topics')
    parser.add_argument('--compression', choices=('none', 'lz4', 'zstd'), default='none')
    parser.add_argument('--timestamp', choices=('header', 'receive'), default='header')
    parser.add_argument('--no-stop-on-finished', action='store_true',
                        help='keep recording after the plant reports FINISHED')
    return parser.parse_args(argv)


def main(args=None):
    argv = remove_ros_args(args=sys.argv if args is None else args)[1:]
    options = parse_args(argv)
    stop = ros_common.install_stop_handlers()
    flow.use_profile()     # acknowledge promptly: the lockstep plant waits for it
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = RecorderNode(bag_path=options.output, topics=options.topics,
                            compression=options.compression, timestamp=options.timestamp,
                            stop_on_finished=not options.no_stop_on_finished)
        executor = ros_common.make_executor(name=node.executor_name)
        executor.add_node(node)
        rosutil.spin_until(executor, lambda: bool(stop) or node.finished(),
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
