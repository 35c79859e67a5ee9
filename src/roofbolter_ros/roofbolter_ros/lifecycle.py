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

"""Invalid lifecycle requests refused as rclcpp_lifecycle refuses them (rclpy glue).

rclpy's ``LifecycleNode`` (Jazzy, rclpy 7.1) answers ``<node>/change_state`` with a transition
id that is not valid from the current state (configure twice, activate when active) by raising
``RCLError`` inside the service callback: the executor re-raises it and the node dies with a
traceback. rclcpp_lifecycle's ``LifecycleNode`` logs "Unable to start transition ... from
current state ..." and answers ``success: false``; the node goes on in its state.

:func:`refuse_invalid_transitions` wraps the node's change_state service callback so the
request is checked against the transitions available from the current state first: an
invalid one (by id or by label) is logged as one warning naming the request, the state and
the valid transitions, answered ``success: false``, and nothing changes. A valid one goes to
rclpy's own handler.
"""

from typing import Any, List, Tuple

from lifecycle_msgs.msg import Transition

_REQUEST_LABELS = {
    Transition.TRANSITION_CONFIGURE: 'configure',
    Transition.TRANSITION_CLEANUP: 'cleanup',
    Transition.TRANSITION_ACTIVATE: 'activate',
    Transition.TRANSITION_DEACTIVATE: 'deactivate',
    Transition.TRANSITION_UNCONFIGURED_SHUTDOWN: 'shutdown',
    Transition.TRANSITION_INACTIVE_SHUTDOWN: 'shutdown',
    Transition.TRANSITION_ACTIVE_SHUTDOWN: 'shutdown',
}


def available(node: Any) -> List[Tuple[int, str]]:
    """
    Return the transitions valid from ``node``'s current state.

    Parameters
    ----------
    node : rclpy.lifecycle.LifecycleNode
        The managed node.

    Returns
    -------
    list of (int, str)
        (transition id, label) of each, e.g. ``[(3, 'activate'), (2, 'cleanup'), ...]``.
    """
    return [(int(t[0]), str(t[1])) for t in node._state_machine.available_transitions]


def current_state(node: Any) -> str:
    """Return the label of ``node``'s current lifecycle state, e.g. ``'inactive'``."""
    return str(node._state_machine.current_state[1])


def check(node: Any, transition_id: int = 0, label: str = '') -> bool:
    """
    Tell whether a change_state request is valid now; log one warning when it is not.

    Parameters
    ----------
    node : rclpy.lifecycle.LifecycleNode
        The managed node.
    transition_id : int
        The requested transition id (lifecycle_msgs/Transition; used when ``label`` is empty).
    label : str
        The requested transition label (``ros2 lifecycle set`` sends both).

    Returns
    -------
    bool
        True when a transition of that label (or id) is available from the current state.
    """
    valid = available(node)
    if label:
        ok = any(lab == label for _, lab in valid)
        what = repr(label)
    else:
        ok = any(tid == transition_id for tid, _ in valid)
        what = '%r (id %d)' % (_REQUEST_LABELS.get(transition_id, '?'), transition_id)
    if not ok:
        node.get_logger().warning(
            'lifecycle: unable to start transition %s from current state %r: refused '
            '(success: false), the node stays %s; valid from here: %s'
            % (what, current_state(node), current_state(node),
               ', '.join(sorted({lab for _, lab in valid})) or 'none'))
    return ok


def refuse_invalid_transitions(node: Any) -> None:
    """
    Make ``node``'s ``change_state`` service refuse invalid transitions (``success: false``).

    Parameters
    ----------
    node : rclpy.lifecycle.LifecycleNode
        The managed node, after ``LifecycleNode.__init__`` (its services exist).
    """
    service = node._service_change_state
    original = service.callback

    def on_change_state(request, response):
        transition = request.transition
        if not check(node, int(transition.id), str(transition.label)):
            response.success = False
            return response
        return original(request, response)

    service.callback = on_change_state
