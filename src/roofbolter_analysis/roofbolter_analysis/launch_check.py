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

"""Is a run complete? The status monitor, and the judgement and scoring of each rig's bag.

Complete means: not interrupted, every node exited with status 0, the bag is readable, its
last PlantStatus is ``PlantStatus.STATE_FINISHED`` at the scenario's last step, and the
recorder's loss account (``loss`` module) shows every per-step topic with every step
0..total_steps (``total_steps + 1`` messages each).
"""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from roofbolter_ros import names

DRAIN_LIMIT = 30.0
"""After the monitor saw FINISHED, the recorder gets this long to stop by itself (s)."""


def step_topics(namespace: str = names.NAMESPACE, clock: str = names.CLOCK) -> Tuple[str, ...]:
    """
    Return the per-step topics of a rig, fully qualified.

    Parameters
    ----------
    namespace : str
        The rig's namespace (default ``/roofbolter``).
    clock : str
        The rig's clock topic (``/clock``, or ``<ns>/clock`` when remapped).

    Returns
    -------
    tuple of str
        The topics a complete bag holds ``total_steps + 1`` messages of.
    """
    return tuple(clock if t == names.CLOCK else names.qualify(t, namespace)
                 for t in names.STEP_TOPICS)


class StatusMonitor:
    """
    A tiny node in the run's domain following each rig's PlantStatus (progress, drain).

    Parameters
    ----------
    domain : int
        The ROS domain id.
    namespaces : sequence of str
        The rigs' namespaces; ``latest[i]`` holds what rig i last reported (``state``,
        ``step``, ``total``, ``finished``).
    discovery : str, optional
        ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (``'LOCALHOST'``; ``'SUBNET'``: two hosts).
    """

    def __init__(self, domain: int, namespaces: Sequence[str],
                 discovery: str = 'LOCALHOST') -> None:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery    # SUBNET: two hosts
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        from roofbolter_msgs.msg import PlantStatus
        from roofbolter_ros import qos as rosqos
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(args=[], domain_id=domain, context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node('run_scenario_monitor', context=self.context)
        self.latest: List[Dict[str, Any]] = [{} for _ in namespaces]
        for latest, ns in zip(self.latest, namespaces):
            def on_status(msg, latest=latest):
                if msg.state == PlantStatus.STATE_FINISHED:
                    latest['finished'] = True      # for the progress bar and the drain only
                latest['state'] = msg.state
                latest['step'] = msg.step
                latest['total'] = msg.total_steps
                latest['msg'] = msg
            self.node.create_subscription(PlantStatus, names.qualify(names.PLANT_STATUS, ns),
                                          on_status, rosqos.latched_qos())
        from rclpy.executors import SingleThreadedExecutor
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)

    def client(self, srv_type: Any, name: str) -> Any:
        """
        Return a service client of this node for ``name`` (made once per name).

        Parameters
        ----------
        srv_type : type
            The service type, e.g. ``lifecycle_msgs.srv.GetState``.
        name : str
            The service's fully qualified name.

        Returns
        -------
        rclpy.client.Client
            The client.
        """
        clients = self.__dict__.setdefault('_clients', {})
        if name not in clients:
            clients[name] = self.node.create_client(srv_type, name)
        return clients[name]

    def spin_once(self, timeout: float) -> None:
        """
        Handle what arrived, waiting up to ``timeout`` s.

        Parameters
        ----------
        timeout : float
            The longest wait (s).
        """
        self._executor.spin_once(timeout_sec=timeout)

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        self._executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def unanswered_steps(mode: str, account: Mapping[str, Any], status: Any,
                     namespace: str = names.NAMESPACE) -> Dict[str, int]:
    """
    Return {topic: steps} of the controller's topics whose gaps are steps it never answered.

    In real time the controller reads the latest measurement (best effort,
    ``roofbolter_ros.qos.stream_reader_qos``): a measurement it never read has no command and
    no state, and the plant counts that step as missing. Gaps of at most the plant's
    ``missing_commands`` on ``valve_command`` and ``controller_state`` are those steps: the
    run's (its verdict judges them), not the recorder's. Larger gaps, and every gap in
    lockstep, stay losses.

    Parameters
    ----------
    mode : str
        'lockstep' or 'realtime'.
    account : dict
        The bag's loss account (``loss.bag_loss``).
    status : PlantStatus or None
        The bag's last PlantStatus.
    namespace : str
        The rig's namespace.

    Returns
    -------
    dict
        Topic -> unanswered steps (count); empty in lockstep or without a status.
    """
    if mode != 'realtime' or status is None:
        return {}
    allowed = int(status.missing_commands)
    out: Dict[str, int] = {}
    for name in (names.VALVE_COMMAND, names.CONTROLLER_STATE):
        topic = names.qualify(name, namespace)
        gap = int(account['missing'].get(topic, 0))
        if 0 < gap <= allowed:
            out[topic] = gap
    return out


def judge(result: Dict[str, Any], scen: Any, codes: Mapping[str, Optional[int]]) -> None:
    """
    Decide ``result['completed']`` from the facts: exit codes, the bag's last status, counts.

    Parameters
    ----------
    result : dict
        One rig's result (see ``launcher.run``): ``bag``, ``mode``, ``problems`` and, for a
        rig outside the default namespace, ``namespace`` and ``clock_topic``; filled with
        ``loss``, ``status``, ``steps``, ``completed`` and the reasons in ``problems``.
    scen : roofbolter_plant.scenario.Scenario
        The scenario that ran.
    codes : dict
        Exit status of each node by name ('plant', 'controller', 'recorder').
    """
    from roofbolter_analysis import bag as bagmod
    from roofbolter_analysis import loss as lossmod
    from roofbolter_msgs.msg import PlantStatus
    problems = result['problems']
    if 'interrupted' in result:
        problems.append('interrupted (%s)' % result['interrupted'])
    for name in ('plant', 'controller', 'recorder'):
        code = codes.get(name)
        if code is None:
            problems.append('%s was not started' % name)
        elif code != 0:
            problems.append('%s exited with status %d' % (name, code))
    try:
        info = bagmod.bag_info(result['bag'])
    except bagmod.BagError as exc:
        problems.append('the bag is not readable: %s' % exc)
        return
    account = lossmod.bag_loss(info.custom_data)
    result['loss'] = account
    namespace = result.get('namespace', names.NAMESPACE)
    status_topic = names.qualify(names.PLANT_STATUS, namespace)
    status: Any = None
    if status_topic in info.topics:
        for _, _, _, msg in bagmod.read_bag(result['bag'], topics=[status_topic]):
            status = msg
    result['status'] = status
    result['steps'] = int(status.step) if status is not None else 0
    if status is None or status.state != PlantStatus.STATE_FINISHED:
        problems.append('the plant did not report FINISHED (last status step %s of %d)'
                        % (None if status is None else status.step, scen.total_steps))
    elif status.step != scen.total_steps:
        problems.append('FINISHED at step %d, the scenario has %d'
                        % (status.step, scen.total_steps))
    unanswered = unanswered_steps(result['mode'], account, status, namespace)
    result['unanswered'] = unanswered
    recorder_loss = dict(account, missing={t: n for t, n in account['missing'].items()
                                           if t not in unanswered})
    recorder_loss['total'] = account['total'] - sum(unanswered.values())
    if recorder_loss['total']:
        problems.append('INCOMPLETE: ' + lossmod.describe(recorder_loss))
    # the controller's own account of its health: the last ControllerState's counts
    state_topic = names.qualify(names.CONTROLLER_STATE, namespace)
    last_state: Any = None
    if state_topic in info.topics:
        for _, _, _, msg in bagmod.read_bag(result['bag'], topics=[state_topic]):
            last_state = msg
    if last_state is not None and bool(getattr(last_state, 'diverged', 0)
                                       or getattr(last_state, 'lost_control', 0)):
        problems.append('LOST CONTROL: the controller abandoned %d step(s), %d loss(es) of '
                        'control (last ControllerState, step %d)'
                        % (last_state.diverged, last_state.lost_control, last_state.step))
    for topic in step_topics(namespace, result.get('clock_topic', names.CLOCK)):
        if topic == result.get('clock_topic', names.CLOCK) and result['mode'] == 'realtime':
            continue                       # real time runs on the wall clock: no /clock
        count = info.topics[topic].message_count if topic in info.topics else 0
        if count + unanswered.get(topic, 0) < scen.total_steps + 1:
            problems.append('%s holds %d of %d messages' % (topic, count,
                                                            scen.total_steps + 1))
    result['completed'] = not problems


def score(result: Dict[str, Any], plots: bool, fmt: str, expected: Optional[int] = None) -> None:
    """
    Score the bag of ``result`` into it (``scores``, ``table``, ``lost_steps``, ``plots``).

    Parameters
    ----------
    result : dict
        One rig's result with ``bag`` and ``run_dir``.
    plots : bool
        Write the figures under ``<run_dir>/plots``.
    fmt : str
        Table format: 'markdown', 'csv' or 'json'.
    expected : int, optional
        The steps a whole bag holds (count): fewer scored steps are ``lost_steps``.
    """
    from roofbolter_analysis import bag as bagmod
    from roofbolter_analysis import scoring
    try:
        run = scoring.score_bag(result['bag'], allow_gaps=True)
    except bagmod.BagError as exc:
        result['problems'].append('not scored: %s' % exc)
        result['completed'] = False
        return
    result['scores'] = run
    if expected is not None:
        # steps k = 0 .. total_steps each with a ControllerState and a PlantTruth in the bag:
        # fewer means the recorder lost messages (the scores then leave those steps out)
        result['lost_steps'] = expected - run.n
    result['table'] = scoring.format_table([run], fmt=fmt)
    if plots:
        from roofbolter_analysis import plots as plots_mod
        outdir = os.path.join(result['run_dir'], 'plots')
        result['plots'] = plots_mod.write_figures([run], outdir)
