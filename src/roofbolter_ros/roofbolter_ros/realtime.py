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

"""The real-time policy of a node process: SCHED_FIFO at a priority, and mlockall.

A node that steps on the wall clock asks for SCHED_FIFO on every thread of its process
(and mlockall with ``lock_memory``), as ros2_control's controller_manager does; a refusal
is one warning, never a failure.

Details: docs/modules.md, ``roofbolter_ros.realtime``.
"""

import ctypes
import errno as errnos
import os
import resource
from typing import Any, List, Optional, Tuple

DEFAULT_PRIORITY = 50
"""SCHED_FIFO priority asked for by default (1-99; ros2_control's ``thread_priority``)."""

MAX_PRIORITY = 99
"""Highest SCHED_FIFO priority on Linux."""

SCOPE_ENV = 'ROOFBOLTER_REALTIME_SCOPE'
"""Environment variable: 'process' (default, every thread) or 'thread' (the caller only)."""

PARAMETERS = {
    'realtime_priority': (
        DEFAULT_PRIORITY,
        'SCHED_FIFO priority of the whole node process when it steps on the wall clock '
        "(1-99, as ros2_control's thread_priority; count); 0 = off (default policy). Where "
        'the OS refuses (RLIMIT_RTPRIO, no CAP_SYS_NICE), one warning and the run goes on. '
        'The plant applies it in realtime mode only.'),
    'lock_memory': (
        False,
        'Lock the process memory (mlockall MCL_CURRENT|MCL_FUTURE) so no page fault stalls '
        'a step (true/false); refused without CAP_IPC_LOCK or a large enough memlock limit: '
        'one warning, the run goes on.'),
}
"""The policy's node parameters: name -> (default, description)."""

_MCL_CURRENT = 1
_MCL_FUTURE = 2
_CAP_SYS_NICE = 23
_CAP_IPC_LOCK = 14


class Request:
    """
    What a node asks for: a SCHED_FIFO priority (0 = off) and whether to lock memory.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority, 1-99; 0 leaves the scheduling policy alone.
    lock_memory : bool
        Ask for ``mlockall(MCL_CURRENT | MCL_FUTURE)``.
    off_reason : str
        Why the priority is not applied although asked (e.g. 'lockstep mode'), for the log.
    """

    def __init__(self, priority: int = 0, lock_memory: bool = False,
                 off_reason: str = '') -> None:
        if isinstance(priority, bool) or not isinstance(priority, int):
            raise ValueError('realtime_priority must be an integer, got %r' % (priority,))
        if not 0 <= priority <= MAX_PRIORITY:
            raise ValueError('realtime_priority must be in [0, %d], got %d'
                             % (MAX_PRIORITY, priority))
        self.priority = priority
        self.lock_memory = bool(lock_memory)
        self.off_reason = off_reason


class Outcome:
    """
    What :func:`apply` got.

    ``fifo`` (bool), ``priority``, ``threads`` (count set), ``locked`` (bool), ``warnings``
    (one line per refusal) and ``info`` (one line).
    """

    def __init__(self) -> None:
        self.fifo = False
        self.priority = 0
        self.threads = 0
        self.locked = False
        self.warnings: List[str] = []
        self.info = ''


def thread_ids() -> List[int]:
    """
    Return the thread ids (TIDs) of this process.

    Returns
    -------
    list of int
        From ``/proc/self/task``; ``[0]`` (the calling thread) where there is no /proc.
    """
    try:
        return sorted(int(t) for t in os.listdir('/proc/self/task'))
    except OSError:
        return [0]


def _has_capability(bit: int) -> bool:
    try:
        with open('/proc/self/status') as f:
            for line in f:
                if line.startswith('CapEff:'):
                    return bool(int(line.split()[1], 16) >> bit & 1)
    except (OSError, ValueError, IndexError):
        pass
    return False


def _limit_text(value: int) -> str:
    return 'unlimited' if value == resource.RLIM_INFINITY else str(value)


def refusal_text(priority: int, err: int) -> str:
    """
    Return the one warning line of a refused SCHED_FIFO request: why, and how to allow it.

    Parameters
    ----------
    priority : int
        The priority asked for (1-99).
    err : int
        The OS error number (EPERM, EINVAL, ...).

    Returns
    -------
    str
        One line.
    """
    soft, hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    cap = _has_capability(_CAP_SYS_NICE)
    why = 'RLIMIT_RTPRIO is %s (hard %s), %s CAP_SYS_NICE' % (
        _limit_text(soft), _limit_text(hard), 'with' if cap else 'no')
    if cap or soft >= priority:
        why += ('; the cgroup may have no real-time runtime (cpu.rt_runtime_us, '
                'CONFIG_RT_GROUP_SCHED)')
    return ('real-time policy refused: SCHED_FIFO priority %d: %s (%s); allow it with '
            '`ulimit -r %d` (hard limit: a line `@realtime - rtprio 99` in '
            '/etc/security/limits.conf, then log in again as a member of group realtime) or '
            'CAP_SYS_NICE (`setcap cap_sys_nice+ep` on the interpreter, `docker run '
            '--cap-add SYS_NICE --ulimit rtprio=99`); running on with the default policy'
            % (priority, os.strerror(err), why, max(priority, 99 if hard >= 99 else priority)))


def lock_refusal_text(err: int) -> str:
    """
    Return the one warning line of a refused ``mlockall``: why, and how to allow it.

    Parameters
    ----------
    err : int
        The OS error number (EPERM, ENOMEM, ...).

    Returns
    -------
    str
        One line.
    """
    soft, hard = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    return ('lock_memory refused: mlockall(MCL_CURRENT|MCL_FUTURE): %s (RLIMIT_MEMLOCK %s '
            'bytes, hard %s, %s CAP_IPC_LOCK); allow it with `ulimit -l unlimited` (a line '
            '`@realtime - memlock unlimited` in /etc/security/limits.conf) or CAP_IPC_LOCK; '
            'running on with pageable memory'
            % (os.strerror(err), _limit_text(soft), _limit_text(hard),
               'with' if _has_capability(_CAP_IPC_LOCK) else 'no'))


def _set_fifo(tids: List[int], priority: int) -> Tuple[int, Optional[int]]:
    """Set SCHED_FIFO on every tid; return (count set, errno of the first refusal)."""
    param = os.sched_param(priority)
    done = 0
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            done += 1
        except ProcessLookupError:      # the thread ended meanwhile
            continue
        except OSError as exc:
            return done, exc.errno or errnos.EPERM
    return done, None


def apply(priority: int, lock_memory: bool = False, scope: Optional[str] = None) -> Outcome:
    """
    Ask the OS for SCHED_FIFO at ``priority`` and (optionally) locked memory.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority, 1-99; 0 = off (the policy is left alone).
    lock_memory : bool
        Also ``mlockall(MCL_CURRENT | MCL_FUTURE)``.
    scope : str, optional
        'process' (every thread of the process; default) or 'thread' (the calling thread);
        default the environment variable ``ROOFBOLTER_REALTIME_SCOPE``, else 'process'.

    Returns
    -------
    Outcome
        What was set, and one warning line per refusal (never raises for a refusal).

    Raises
    ------
    ValueError
        For a priority outside [0, 99] or an unknown scope.
    """
    scope = scope or os.environ.get(SCOPE_ENV, 'process') or 'process'
    if scope not in ('process', 'thread'):
        raise ValueError('%s must be process or thread, got %r' % (SCOPE_ENV, scope))
    Request(priority, lock_memory)          # validates
    out = Outcome()
    parts = []
    if priority > 0:
        if scope == 'thread':
            done, err = _set_fifo([0], priority)
        else:
            seen: set = set()
            done, err = 0, None
            for _ in range(5):      # threads started while we set the others: set them too
                new = [t for t in thread_ids() if t not in seen]
                if not new:
                    break
                n, err = _set_fifo(new, priority)
                done += n
                seen.update(new)
                if err is not None:
                    break
        if err is None:
            out.fifo, out.priority, out.threads = True, priority, done
            parts.append('SCHED_FIFO priority %d on %s' % (
                priority, 'the stepping thread' if scope == 'thread'
                else '%d thread(s) (the whole process)' % done))
        else:
            out.warnings.append(refusal_text(priority, err))
    else:
        parts.append('scheduling policy left alone (realtime_priority 0)')
    if lock_memory:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            out.locked = True
            parts.append('memory locked')
        else:
            out.warnings.append(lock_refusal_text(ctypes.get_errno()))
    out.info = 'real-time policy: ' + ', '.join(parts) if parts else ''
    return out


def apply_to_node(node: Any) -> Optional[Outcome]:
    """
    Apply the node's :class:`Request` (attribute ``realtime_request``) and log the outcome.

    One info line with what was set, or one warning per refusal; a node without a request
    (or asking for nothing) is left alone.

    Parameters
    ----------
    node : rclpy.node.Node
        The built node.

    Returns
    -------
    Outcome or None
        None when the node asked for nothing.
    """
    request = getattr(node, 'realtime_request', None)
    if request is None:
        return None
    logger = node.get_logger()
    if request.off_reason:
        logger.info('real-time policy: off (%s)' % request.off_reason)
        if not request.lock_memory:
            return None
        outcome = apply(0, request.lock_memory)
    elif request.priority == 0 and not request.lock_memory:
        return None
    else:
        outcome = apply(request.priority, request.lock_memory)
    for line in outcome.warnings:
        logger.warning(line)
    if outcome.fifo or outcome.locked:
        logger.info(outcome.info)
    return outcome


def current(tid: int = 0) -> Tuple[str, int]:
    """
    Return the scheduling policy name and priority of a thread (or process) id.

    Parameters
    ----------
    tid : int
        A thread or process id; 0 = the calling thread.

    Returns
    -------
    tuple of (str, int)
        ('SCHED_FIFO', 50), ('SCHED_OTHER', 0), ...
    """
    policy = os.sched_getscheduler(tid)
    names = {os.SCHED_OTHER: 'SCHED_OTHER', os.SCHED_FIFO: 'SCHED_FIFO',
             os.SCHED_RR: 'SCHED_RR', os.SCHED_BATCH: 'SCHED_BATCH',
             os.SCHED_IDLE: 'SCHED_IDLE'}
    return names.get(policy, str(policy)), os.sched_getparam(tid).sched_priority


def descriptor(name: str) -> Any:
    """
    Return the ROS ParameterDescriptor of a policy parameter (read-only; the range).

    Parameters
    ----------
    name : str
        'realtime_priority' or 'lock_memory'.

    Returns
    -------
    rcl_interfaces.msg.ParameterDescriptor
        Description from :data:`PARAMETERS`, read-only, integer range [0, 99] for the
        priority.
    """
    from rcl_interfaces.msg import IntegerRange
    from rcl_interfaces.msg import ParameterDescriptor
    d = ParameterDescriptor(description=PARAMETERS[name][1], read_only=True)
    if name == 'realtime_priority':
        d.integer_range = [IntegerRange(from_value=0, to_value=MAX_PRIORITY, step=1)]
    return d
