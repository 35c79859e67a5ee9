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

"""Drive the managed nodes of a run through their standard lifecycle services.

The plant and the controller start with ``autostart:=false`` and wait, unconfigured; the
launcher then calls ``<node>/change_state`` (``lifecycle_msgs/srv/ChangeState``) with the
transitions ``configure`` and ``activate``, as ``ros2 lifecycle set <node> configure`` does,
and reads ``<node>/get_state`` (``lifecycle_msgs/srv/GetState``). A transition that fails
(e.g. an invalid parameter: the node logs why) is a :class:`LaunchError`.
"""

import time
from typing import Any, Callable, Mapping, Optional

from roofbolter_analysis.launch_domain import LaunchError
from roofbolter_ros import names

SERVICE_WAIT = 120.0
"""Longest wait for a node's lifecycle service to appear and answer (s): it is starting."""

ANSWER_WAIT = 5.0
"""Wait for one answer before asking again (s). A service's response is dropped when its
writer has not matched the client's reader yet (measured: rmw_fastrtps logs ``failed to send
response (timeout)`` and the client never hears back), so an unanswered request is followed
by a ``get_state``: the transition happened, or it is requested again."""

#: Transition label -> the state it ends in (lifecycle_msgs/msg/State labels).
GOALS = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
         'cleanup': 'unconfigured', 'shutdown': 'finalized'}


class _NoAnswer(Exception):
    """No answer within ANSWER_WAIT (the request may or may not have been served)."""


def _call(monitor, client, request, what, stop, alive, deadline):
    while not client.service_is_ready():
        if stop:
            return None
        if not alive() or time.monotonic() > deadline:
            raise LaunchError('%s: no lifecycle service %s (the node did not start)'
                              % (what, client.srv_name))
        monitor.spin_once(0.05)
    future = client.call_async(request)
    give_up = min(deadline, time.monotonic() + ANSWER_WAIT)
    while not future.done():
        if stop:
            return None
        if not alive():
            raise LaunchError('%s exited during its lifecycle transition' % what)
        if time.monotonic() > give_up:
            client.remove_pending_request(future)
            if give_up >= deadline:
                raise LaunchError('%s: no answer from %s' % (what, client.srv_name))
            raise _NoAnswer()
        monitor.spin_once(0.05)
    return future.result()


def _state(monitor, node_name, stop, alive, deadline):
    from lifecycle_msgs.srv import GetState
    client = monitor.client(GetState, node_name + '/get_state')
    while True:
        try:
            response = _call(monitor, client, GetState.Request(), node_name, stop, alive,
                             deadline)
        except _NoAnswer:
            continue
        return None if response is None else response.current_state.label


def transition(monitor: Any, node_name: str, label: str, stop: Any,
               alive: Callable[[], bool] = lambda: True, timeout: float = SERVICE_WAIT) -> bool:
    """
    Trigger the transition ``label`` ('configure', 'activate', ...) of a managed node.

    Parameters
    ----------
    monitor : roofbolter_analysis.launch_check.StatusMonitor
        The launcher's node (its executor is spun while waiting).
    node_name : str
        The node's fully qualified name, e.g. ``/roofbolter/plant``.
    label : str
        A transition label of lifecycle_msgs/msg/Transition (a key of :data:`GOALS`).
    stop : StopFlag
        A signal ends the wait (returns False).
    alive : callable
        False once the node's process has exited (then LaunchError).
    timeout : float
        Longest wait for the service and its answer (s).

    Returns
    -------
    bool
        True when the node made the transition, False when stopped by a signal.

    Raises
    ------
    LaunchError
        The node has no lifecycle service, exited, or refused the transition.
    """
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    client = monitor.client(ChangeState, node_name + '/change_state')
    request = ChangeState.Request(transition=Transition(label=label))
    deadline = time.monotonic() + timeout
    while True:
        try:
            response = _call(monitor, client, request, node_name, stop, alive, deadline)
        except _NoAnswer:
            state = _state(monitor, node_name, stop, alive, deadline)
            if state is None:
                return False
            if state == GOALS[label]:
                return True          # it was served; only the answer was lost
            continue                 # not served (or still starting): ask again
        if response is None:
            return False
        if not response.success:
            raise LaunchError('%s refused the lifecycle transition %r (its log says why)'
                              % (node_name, label))
        return True


def get_state(monitor: Any, node_name: str, stop: Any, alive: Callable[[], bool] = lambda: True,
              timeout: float = SERVICE_WAIT) -> Optional[str]:
    """
    Return the lifecycle state label of a managed node ('unconfigured', 'active', ...).

    Parameters
    ----------
    monitor : roofbolter_analysis.launch_check.StatusMonitor
        The launcher's node (its executor is spun while waiting).
    node_name : str
        The node's fully qualified name, e.g. ``/roofbolter/plant``.
    stop : StopFlag
        A signal ends the wait (returns None).
    alive : callable
        False once the node's process has exited (then LaunchError).
    timeout : float
        Longest wait for the service and its answer (s).

    Returns
    -------
    str or None
        The state's label; None when stopped by a signal.
    """
    return _state(monitor, node_name, stop, alive, time.monotonic() + timeout)


def bring_up(monitor: Any, namespace: str, nodes: Mapping[str, Any], stop: Any) -> None:
    """
    Configure and activate a rig's controller, then its plant.

    Parameters
    ----------
    monitor : roofbolter_analysis.launch_check.StatusMonitor
        The launcher's node.
    namespace : str
        The rig's namespace.
    nodes : dict
        The rig's processes by node name (``launch_procs.Child``).
    stop : StopFlag
        A signal ends the bring-up early.

    Raises
    ------
    LaunchError
        A node exited or refused a transition (with the tail of its log).
    """
    for name in ('controller', 'plant'):
        child = nodes.get(name)
        if child is None or stop:
            return
        for label in ('configure', 'activate'):
            try:
                if not transition(monitor, names.qualify(name, namespace), label, stop,
                                  alive=lambda: child.poll() is None):
                    return
            except LaunchError as exc:
                code = child.poll()
                if code is not None:
                    raise LaunchError('%s exited with status %d before the scenario ended:\n%s'
                                      % (name, code, child.tail())) from None
                raise LaunchError('%s:\n%s' % (exc, child.tail())) from None
