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

"""How a roofbolter node runs: the stop flag, the executor, the spin loop and ``main``.

* :class:`StopFlag` / :func:`install_stop_handlers`: SIGINT and SIGTERM only set a flag,
  from the first line of ``main`` on (with ``rclpy.init(signal_handler_options=NO)``).
* :func:`make_executor`: the EventsExecutor (or the SingleThreadedExecutor).
* :func:`spin_until` is the one spin loop (``spin_once`` with a timeout, so the flag is seen
  within the period; never ``executor.spin()``: a process blocked in
  ``EventsExecutor.spin()`` ignores SIGTERM); :func:`spin` runs one node on it until the flag,
  ``node.done`` or shutdown, and flushes its publishers (:func:`flush_publishers`).
* :func:`run_node`: the one Jazzy ``main`` of every node.
* :func:`stamp_from_seconds`, :func:`seconds_from_stamp`, :func:`stamp_ns`, :func:`wall_ns`,
  :func:`message_class`.
"""

import importlib
import os
import signal
import sys
import time
from types import FrameType
from typing import Any, Callable, List, Optional, Sequence, Tuple, Type

DEFAULT_PERIOD = 0.1
"""Longest time :func:`spin` blocks in ``spin_once`` before it looks at the flag again (s)."""


class StopFlag:
    """
    Set by SIGINT/SIGTERM (see :func:`install_stop_handlers`); the spin loop polls it.

    A flag rather than an exception, so nothing is raised inside rclpy or subprocess code.
    ``bool(flag)`` is True once a signal came; ``signal`` is its number, ``name`` its name
    ('SIGINT'), both None before.
    """

    def __init__(self) -> None:
        self.signal: Optional[int] = None

    def __bool__(self) -> bool:
        return self.signal is not None

    @property
    def name(self) -> Optional[str]:
        """The name of the signal that set the flag ('SIGINT', 'SIGTERM'), or None."""
        if self.signal is None:
            return None
        try:
            return signal.Signals(self.signal).name
        except ValueError:
            return str(self.signal)

    def raise_flag(self, signum: int, frame: Optional[FrameType] = None) -> None:
        """
        Set the flag (a signal handler).

        Parameters
        ----------
        signum : int
            The signal number.
        frame : frame, optional
            The interrupted stack frame (unused).
        """
        self.signal = signum

    def install(self) -> dict:
        """
        Make SIGINT and SIGTERM set this flag.

        Returns
        -------
        dict
            The previous handlers by signal (restore them with ``signal.signal``).
        """
        return {s: signal.signal(s, self.raise_flag) for s in (signal.SIGINT, signal.SIGTERM)}


def install_stop_handlers() -> StopFlag:
    """
    Make SIGINT and SIGTERM only set a flag, from the first line of ``main`` on; return it.

    Use with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)`` and :func:`spin`.
    A signal that arrives while the node is still being built is seen by the spin loop as
    soon as it starts, so a node stops cleanly on either signal at any moment (measured: a
    process blocked in ``EventsExecutor.spin()`` ignored both signals, and rclpy's own
    SIGTERM handling killed a node that was still in its constructor).

    Returns
    -------
    StopFlag
        The flag the handlers set.
    """
    flag = StopFlag()
    flag.install()
    return flag


def make_executor(context: Any = None, name: Optional[str] = None) -> Any:
    """
    Return the executor of our nodes.

    Parameters
    ----------
    context : rclpy.context.Context, optional
        The context (default rclpy's default context).
    name : str, optional
        'events': rclpy's C++ EventsExecutor when available (measured here: 1.6 times the
        lockstep rate of the SingleThreadedExecutor), else the SingleThreadedExecutor (same
        behaviour, more Python overhead per callback); 'single': the latter. Without it the
        environment variable ``ROOFBOLTER_EXECUTOR`` (default 'events') decides.

    Returns
    -------
    rclpy.executors.Executor
        A new executor.

    Raises
    ------
    ValueError
        For another name.
    """
    from rclpy.executors import SingleThreadedExecutor
    name = name or os.environ.get('ROOFBOLTER_EXECUTOR', 'events')
    if name not in ('events', 'single'):
        raise ValueError('unknown executor %r: use events or single' % name)
    if name == 'single':
        return SingleThreadedExecutor(context=context)
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:      # rclpy before Jazzy
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def flush_publishers(node: Any, timeout: float = 1.0) -> bool:
    """
    Wait until every reliable subscriber acknowledged what ``node`` published.

    Called when a node stops: a DDS writer that is destroyed right after publishing drops
    the samples its slower readers have not acknowledged yet (measured: a recorder lost the
    last 3 commands of a run stopped with Ctrl-C while the plant had received them).

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose publishers are flushed.
    timeout : float
        Longest wait per publisher (s).

    Returns
    -------
    bool
        True when all were acknowledged.
    """
    from rclpy.duration import Duration
    done = True
    for pub in list(node.publishers):
        try:
            done = pub.wait_for_all_acked(Duration(seconds=timeout)) and done
        except Exception:  # noqa: B902 - a publisher of a shut-down context: nothing to wait for
            done = False
    return done


def spin_until(executor: Any, done: Callable[[], bool], period: float = DEFAULT_PERIOD,
               housekeeping: Optional[Callable[[], None]] = None) -> None:
    """
    Spin ``executor`` until ``done()`` is true: the one spin loop.

    Parameters
    ----------
    executor : rclpy.executors.Executor
        The executor, its nodes added.
    done : callable
        Checked before every ``spin_once`` (include ``not rclpy.ok()`` to end on shutdown,
        as :func:`spin` does).
    period : float
        ``spin_once`` timeout (s): control comes back to Python at least this often, so the
        stop flag is seen within ``period``.
    housekeeping : callable, optional
        Called after every ``spin_once``.
    """
    while not done():
        executor.spin_once(timeout_sec=period)
        if housekeeping is not None:
            housekeeping()


def spin(node: Any, stop: Optional[StopFlag] = None, period: float = DEFAULT_PERIOD,
         executor: Any = None,
         housekeeping: Optional[Callable[[], None]] = None) -> None:
    """
    Spin ``node`` until ``stop`` is set, ``node.done`` is true or rclpy shuts down.

    On the way out the node's publishers are flushed (:func:`flush_publishers`), so nothing
    it published is lost.

    Parameters
    ----------
    node : rclpy.node.Node
        The node; an attribute ``done`` that turns true ends the loop.
    stop : StopFlag, optional
        The flag of :func:`install_stop_handlers`.
    period : float
        ``spin_once`` timeout (s).
    executor : rclpy.executors.Executor, optional
        Default :func:`make_executor` (created, and shut down at the end, here).
    housekeeping : callable, optional
        Called after every ``spin_once``.
    """
    import rclpy
    context = node.context
    own = executor is None
    if own:
        executor = make_executor(context=context)
    executor.add_node(node)
    try:
        spin_until(executor, lambda: (bool(stop) or bool(getattr(node, 'done', False))
                                      or not rclpy.ok(context=context)),
                   period, housekeeping)
    finally:
        if rclpy.ok(context=context):
            flush_publishers(node)
        executor.remove_node(node)
        if own:
            executor.shutdown()


def _one_line(exc: BaseException) -> str:
    return str(exc).replace('\n', ' ') or type(exc).__name__


ROS_ARGS_HELP = """ROS arguments (after --ros-args, as `ros2 run` passes them):
  -p NAME:=VALUE        set a parameter at start (YAML typed: 1e-3 is a float)
  --params-file FILE    parameters from a YAML file (/node: ros__parameters: ...)
  -r FROM:=TO           remap a name, e.g. -r __ns:=/rig2 (the whole rig)
  --log-level LEVEL     debug, info, warn, error or fatal
  --enclave ENCLAVE     the security enclave
  -h, --help            this text (before or after --ros-args)"""
"""The `--help` text of the ROS arguments every node accepts (rcl's own options)."""


def wants_help(args: Optional[Sequence[str]] = None) -> bool:
    """
    Tell whether a command line asks for help: ``-h``/``--help``, also after ``--ros-args``.

    Parameters
    ----------
    args : sequence of str, optional
        The command line without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    bool
        True when ``-h`` or ``--help`` is an argument (not the value of ``-p`` / ``-r``).
    """
    argv = list(sys.argv[1:] if args is None else args)
    for i, arg in enumerate(argv):
        if arg in ('-h', '--help') and (i == 0 or argv[i - 1] not in (
                '-p', '--param', '-r', '--remap', '--params-file', '--log-level', '-e',
                '--enclave')):
            return True
    return False


def help_text(prog: str, description: str = '') -> str:
    """
    Return the ``--help`` text of a node: usage, its description, the ROS arguments.

    Parameters
    ----------
    prog : str
        The program name, e.g. 'plant_node'.
    description : str
        What the node does and its parameters (e.g. its module docstring).

    Returns
    -------
    str
        The text, ending in a newline.
    """
    head = f'usage: {prog} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] ' \
        '[-r FROM:=TO ...]]'
    parts = [head]
    if description.strip():
        parts.append(description.strip('\n'))
    parts.append(ROS_ARGS_HELP)
    return '\n\n'.join(parts) + '\n'


def init_or_report(prog: str, args: Optional[Sequence[str]] = None) -> bool:
    """
    ``rclpy.init`` without rclpy's signal handlers; a refused command line is one line.

    Parameters
    ----------
    prog : str
        Program name of the error line.
    args : sequence of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    bool
        True when initialised; False after printing ``<prog>: error: <reason>`` (an
        unreadable ``--params-file``, an unknown ROS argument): exit with status 2.
    """
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions
    try:
        rclpy.init(args=None if args is None else list(args),
                   signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.UnknownROSArgsError as exc:
        print('%s: error: unknown ROS argument(s) after --ros-args: %s (see %s --help)'
              % (prog, _one_line(exc), prog), file=sys.stderr)
        return False
    except _rclpy.RCLError as exc:
        # rcl's message ends in ', at <source file>:<line>': not the user's business
        print('%s: error: %s' % (prog, _one_line(exc).split(', at ')[0]), file=sys.stderr)
        return False
    return True


def non_ros_args(prog: str, args: Optional[Sequence[str]] = None) -> Optional[List[str]]:
    """
    Return the command line without its ROS arguments and program name (rclpy's rules).

    Parameters
    ----------
    prog : str
        Program name of the error line.
    args : sequence of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    list of str or None
        The arguments for the program's own parser; None after printing one line
        ``<prog>: error: unknown ROS argument(s) ...`` (exit with status 2).
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.utilities import remove_ros_args
    try:
        return list(remove_ros_args(args=list(sys.argv if args is None else args)))[1:]
    except _rclpy.UnknownROSArgsError as exc:
        print('%s: error: unknown ROS argument(s) after --ros-args: %s (see %s --help)'
              % (prog, _one_line(exc), prog), file=sys.stderr)
        return None


_PARAM_FLAGS = ('-p', '--param')
_FILE_FLAGS = ('--params-file',)
PARAMS_FILE_LIMIT = 1 << 20
"""Largest parameter file read for the unknown-name check (bytes): 1 MiB."""


def _ros_part(argv: Sequence[str]) -> List[str]:
    """Return the arguments inside ``--ros-args ... [--]`` sections."""
    out: List[str] = []
    inside = False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside:
            out.append(arg)
    return out


def _file_sections(path: str) -> List[Tuple[str, List[str]]]:
    """Return (node key, top-level parameter names) of a ROS 2 parameter file.

    Read as a YAML event stream (no recursion: a 10000-deep map is no crash); a file that
    is missing, too large or not YAML gives [] (rcl itself refuses it first).
    """
    import yaml
    try:
        if os.path.getsize(path) > PARAMS_FILE_LIMIT:
            return []
        with open(path, 'rb') as f:
            text = f.read()
    except OSError:
        return []
    sections: List[Tuple[str, List[str]]] = []
    frames: List[List[Any]] = []    # [is a mapping, a key comes next, its key, parent key]
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                parent = None
                if frames and frames[-1][0]:
                    parent = frames[-1][2]
                    frames[-1][1] = True
                frames.append([isinstance(event, yaml.MappingStartEvent), True, None, parent])
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                frames.pop()
            elif isinstance(event, yaml.ScalarEvent) and frames and frames[-1][0]:
                top = frames[-1]
                if top[1]:                   # a key
                    top[2] = str(event.value)
                    top[1] = False
                    if len(frames) == 1:
                        sections.append((top[2], []))
                    elif len(frames) == 3 and top[3] == 'ros__parameters' and sections:
                        sections[-1][1].append(top[2])
                else:                        # a value
                    top[1] = True
    except yaml.YAMLError:
        return sections
    return sections


def _names_node(key: str, node_name: str, full_name: str) -> bool:
    """Tell whether a parameter file's node key names this node (not only a wildcard)."""
    key = key.strip()
    if key in (node_name, full_name, full_name.lstrip('/')):
        return True
    return key.endswith('/' + node_name) and key not in ('/**', '**')


def coerce_start_value(node: Any, name: str, default: Any) -> None:
    """
    Give a float parameter's start value the type of its default where it is a number.

    rcl types ``-p k:=5e-324`` as a string (its ``strtod`` reports the subnormal as a range
    error) and ``-p k:=1`` as an integer; for a parameter whose default is a float, such a
    start value is replaced by the float it spells (YAML 1.2 number rules: exponents,
    subnormals, integers), so every declared range end can be set.  Anything else is left
    for ``declare_parameter`` to refuse.

    Parameters
    ----------
    node : rclpy.node.Node
        The node, before it declares ``name``.
    name : str
        The parameter.
    default : object
        Its default value (only a float default is coerced).
    """
    if not isinstance(default, float):
        return
    overrides = getattr(node, '_parameter_overrides', None)
    given = overrides.get(name) if overrides else None
    if given is None:
        return
    from rclpy.parameter import Parameter
    value = given.value
    if isinstance(value, bool):
        return
    if isinstance(value, int):
        number = float(value)
    elif isinstance(value, str):
        from .yamlio import parse_value
        try:
            parsed = parse_value(value.strip())
        except ValueError:
            return
        if isinstance(parsed, bool) or not isinstance(parsed, (int, float)):
            return
        number = float(parsed)
    else:
        return
    if overrides is not None:
        overrides[name] = Parameter(name, Parameter.Type.DOUBLE, number)


def unknown_parameters(node: Any, argv: Optional[Sequence[str]] = None,
                       allowed: Sequence[str] = ()) -> Tuple[List[str], List[str]]:
    """
    Return the start values given for names the node does not declare: (errors, warnings).

    An unknown name given with ``-p`` after ``--ros-args``, or in a parameter file section
    that names this node (``/roofbolter/controller:``, ``controller:``,
    ``/**/controller:``), is an error; one only in a wildcard section (``/**:``, shared by
    several nodes, as ROS convention has it) is a warning.

    Parameters
    ----------
    node : rclpy.node.Node
        The node, after it declared its parameters.
    argv : sequence of str, optional
        The command line (default ``sys.argv``).
    allowed : sequence of str
        Names the node declares later (not unknown).

    Returns
    -------
    tuple of (list of str, list of str)
        One-line messages: errors, warnings.
    """
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    unknown = sorted(n for n in overrides if not node.has_parameter(n) and n not in allowed)
    if not unknown:
        return [], []
    ros = _ros_part(sys.argv if argv is None else argv)
    given = set()
    files = []
    for i, arg in enumerate(ros):
        nxt = ros[i + 1] if i + 1 < len(ros) else ''
        if arg in _PARAM_FLAGS:
            given.add(nxt.split(':=', 1)[0])
        elif arg in _FILE_FLAGS:
            files.append(nxt)
    specific = set()
    for path in files:
        for key, params in _file_sections(path):
            if _names_node(key, node.get_name(), node.get_fully_qualified_name()):
                specific.update(params)
    errors, warnings = [], []
    who = node.get_fully_qualified_name()
    for name in unknown:
        top = name.split('.', 1)[0]
        shown = name if len(name) <= 60 else name[:57] + '...'
        if name in given or name in specific or top in specific:
            errors.append('unknown parameter %r: %s has no such parameter' % (shown, who))
        else:
            warnings.append('ignoring parameter %r of a shared parameter file: %s has no '
                            'such parameter' % (shown, who))
    return errors, warnings


def run_node(build: Callable[[StopFlag], Any], prog: str,
             errors: Tuple[Type[BaseException], ...] = (),
             args: Optional[Sequence[str]] = None,
             fast_acks: bool = False,
             on_ready: Optional[Callable[[Any], None]] = None,
             on_exit: Optional[Callable[[Any], None]] = None,
             period: float = DEFAULT_PERIOD, description: str = '') -> int:
    """
    Run a node the one Jazzy way; the ``main`` of every roofbolter node.

    In order: stop handlers (first, so a signal at any moment stops cleanly), the Fast DDS
    acknowledgement profile (``fast_acks``, before ``rclpy.init``), ``rclpy.init(args,
    signal_handler_options=NO)``, ``build(stop)``, the node's real-time policy
    (:func:`roofbolter_ros.realtime.apply_to_node`: its ``realtime_request``, every thread of
    the process, DDS's included), ``on_ready(node)``, :func:`spin` until the flag,
    ``node.done`` or shutdown, ``on_exit(node)``, destroy, shutdown.

    Parameters
    ----------
    build : callable
        ``build(stop)`` returns the node (it may keep the flag to end long waits).
    prog : str
        Program name of the error line, e.g. 'plant_node'.
    errors : tuple of exception classes
        Configuration errors of ``build`` (bad parameter, unreadable file): one line
        ``<prog>: error: <reason>`` on stderr and exit status 2, no traceback.
    args : sequence of str, optional
        The command line for rclpy (default ``sys.argv``).
    fast_acks : bool
        Use the lockstep flow control's Fast DDS profile (:func:`roofbolter_ros.flow.use_profile`).
    on_ready, on_exit : callable, optional
        Called with the node once built / after spinning (before destroy).
    period : float
        ``spin_once`` timeout (s).
    description : str
        The node's description for ``--help`` (:func:`help_text`).

    Returns
    -------
    int
        The exit status: 0 after ``--help`` (before or after ``--ros-args``: the help is
        printed, no node starts); 2 for a configuration error or a command line rclpy refuses
        (e.g. an unreadable ``--params-file``, an unknown ROS argument), else
        ``node.exit_code`` if the node has one, else 0.
    """
    argv = list(sys.argv if args is None else args)
    if wants_help(argv[1:]):
        sys.stdout.write(help_text(prog, description))
        return 0
    stop = install_stop_handlers()
    if fast_acks:
        from . import flow
        flow.use_profile()      # prompt acknowledgements for the flow control: before init
    import rclpy
    from rclpy.executors import ExternalShutdownException
    if not init_or_report(prog, args):
        return 2
    node = None
    code = 0
    try:
        try:
            node = build(stop)
        except errors as exc:
            print('%s: error: %s' % (prog, _one_line(exc)), file=sys.stderr)
            return 2
        from . import realtime
        realtime.apply_to_node(node)     # the node's real-time policy, before it spins
        if on_ready is not None:
            on_ready(node)
        spin(node, stop, period)
        code = int(getattr(node, 'exit_code', 0) or 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def stamp_from_seconds(stamp: Any, seconds: float) -> Any:
    """
    Fill a ``builtin_interfaces/Time`` from a time in seconds.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        Filled in place.
    seconds : float
        The time (s), rounded to the nanosecond.

    Returns
    -------
    builtin_interfaces.msg.Time
        ``stamp``.
    """
    ns = int(round(seconds * 1e9))
    stamp.sec = ns // 1_000_000_000
    stamp.nanosec = ns % 1_000_000_000
    return stamp


def seconds_from_stamp(stamp: Any) -> float:
    """
    Return a ``builtin_interfaces/Time`` as seconds (s).

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        The time (``sec`` in s, ``nanosec`` in ns).

    Returns
    -------
    float
        The time (s).
    """
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_ns(stamp: Any) -> int:
    """
    Return a ``builtin_interfaces/Time`` as integer nanoseconds (ns).

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        The time (``sec`` in s, ``nanosec`` in ns).

    Returns
    -------
    int
        The time (ns).
    """
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def wall_ns() -> int:
    """Return the wall-clock time (ns since the Unix epoch)."""
    return time.time_ns()


def message_class(msgtype: str) -> Any:
    """
    Import the Python class of a message type.

    Parameters
    ----------
    msgtype : str
        'pkg/msg/Type' (or 'pkg/Type').

    Returns
    -------
    type
        The message class.

    Raises
    ------
    LookupError
        When the name is malformed or the type is not installed.
    """
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3:
        raise LookupError(f'{msgtype!r} is not a type name like pkg/msg/Type')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise LookupError(f'message type {msgtype} is not installed (source the workspace)') \
            from None
