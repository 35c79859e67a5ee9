"""Run one full scenario through the real node graph: plant, controller and recorder.

    run_scenario [--controller smc_ineso] [--scenario default] [--realtime] [--domain N]
                 [--out DIR] [--plots | --no-plots] [--format markdown|csv|json]
                 [--set NAME=VALUE ...] [--preset hydraulic|paper] [--seed N] [--quiet]
                 [--noise-std S] [--duration T] [--design-config FILE] [--force]
                 [--input-delay S] [--valve-time-constant S]
                 [--live [PORT]] [--rigs N | --namespace NS]
                 [--realtime-priority N] [--lock-memory] [--max-missing F]
                 [--two-hosts [--loss P] [--rate R]]

Details: docs/modules.md, ``roofbolter_analysis.launcher``.
"""

import signal

from roofbolter_analysis import EARLY_SIGNALS as _EARLY  # noqa: E402, I100
"""Signals caught before :func:`main` installed its handlers (start-up of the command)."""
if __name__ == '__main__':
    # python -m roofbolter_analysis.launcher: a Ctrl-C during the imports below stops the run
    # too (also when the shell started us with SIGINT ignored, as for a background job)
    for _sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_sig, lambda signum, frame: _EARLY.append(signum))

import argparse  # noqa: E402, I100 (the early handlers come first)
import contextlib  # noqa: E402
import dataclasses  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from typing import Any, Dict, List, Optional, Tuple  # noqa: E402

from roofbolter_analysis import launch_lifecycle  # noqa: E402
from roofbolter_analysis import netlab  # noqa: E402
from roofbolter_analysis.launch_check import DRAIN_LIMIT  # noqa: E402
from roofbolter_analysis.launch_check import judge as _judge  # noqa: E402
from roofbolter_analysis.launch_check import score as _score  # noqa: E402
from roofbolter_analysis.launch_check import StatusMonitor  # noqa: E402
from roofbolter_analysis.launch_check import step_topics  # noqa: E402
from roofbolter_analysis.launch_domain import DOMAIN_RANGE  # noqa: E402, F401
from roofbolter_analysis.launch_domain import LaunchError  # noqa: E402
from roofbolter_analysis.launch_domain import reserve_domain  # noqa: E402
from roofbolter_analysis.launch_domain import ros_env  # noqa: E402
from roofbolter_analysis.launch_procs import Child as _Child  # noqa: E402
from roofbolter_analysis.launch_procs import GRACE  # noqa: E402, F401
from roofbolter_analysis.launch_procs import node_command  # noqa: E402
from roofbolter_analysis.launch_rigs import plan_rigs  # noqa: E402
from roofbolter_ros import realtime as rtpolicy  # noqa: E402
from roofbolter_ros import verdict  # noqa: E402
from roofbolter_ros.node import StopFlag  # noqa: E402
from roofbolter_study.runconfig import PresetMismatchError  # noqa: E402
from roofbolter_study.runconfig import ResolvedRun  # noqa: E402
from roofbolter_study.runconfig import ros_args  # noqa: E402
from roofbolter_study.runconfig import RunConfig  # noqa: E402

STEP_TOPICS = step_topics()
"""The per-step topics a complete bag of a rig in ``/roofbolter`` holds total_steps + 1 of."""


INTERRUPTED_BASE = 128
"""Exit status of a run stopped by signal N: 128 + N (130 for Ctrl-C), as a shell reports."""


class Interrupted(LaunchError):
    """The run was stopped by a signal before it started its nodes."""


class Progress:
    """
    A one-line progress bar on a terminal (nothing when not a tty or quiet).

    Parameters
    ----------
    enabled : bool
        Show it (on a terminal only).
    """

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self._last = ''

    def show(self, step: int, total: int, t0: float) -> None:
        """
        Draw the bar at ``step`` of ``total`` (a new line only when the text changed).

        Parameters
        ----------
        step : int
            Steps done (count).
        total : int
            Steps of the run (count); 0: nothing is drawn.
        t0 : float
            ``time.monotonic()`` at the start (s), for the rate.
        """
        if not self.enabled or not total:
            return
        frac = min(1.0, step / total)
        rate = step / max(time.monotonic() - t0, 1e-9)
        bar = '#' * int(30 * frac)
        text = ('\r[%-30s] %5.1f%%  step %d/%d  %.0f steps/s'
                % (bar, 100 * frac, step, total, rate))
        if text != self._last:
            sys.stderr.write(text)
            sys.stderr.flush()
            self._last = text

    def close(self) -> None:
        """End the bar's line."""
        if self.enabled and self._last:
            sys.stderr.write('\n')


def _check(stop):
    if stop.name is not None:
        raise Interrupted('interrupted (%s) before the run started' % stop.name)


class NamespaceTaken(LaunchError):
    """A rig's namespace already has nodes in the run's ROS domain (exit status 2)."""


TAKEN_WAIT = 2.0
"""How long the launcher listens to the domain's graph before it starts a rig (s)."""


def refuse_taken_namespaces(monitor: StatusMonitor, namespaces: List[str], domain: int,
                            stop: StopFlag, wait: float = TAKEN_WAIT,
                            twice: bool = False) -> None:
    """
    Raise :class:`NamespaceTaken` when a node already runs in one of ``namespaces``.

    Parameters
    ----------
    monitor : roofbolter_analysis.launch_check.StatusMonitor
        The run's monitor node in ``domain`` (it listens for ``wait`` s, so the graph's
        discovery has reached it).
    namespaces : list of str
        The rigs' namespaces.
    domain : int
        The ROS domain id (for the message).
    stop : StopFlag
        Ends the wait early.
    wait : float
        Listening time (s); 0: look once.
    twice : bool
        Our nodes run already: only a node name present twice in a namespace counts.
    """
    wanted = set(namespaces)
    deadline = time.monotonic() + wait
    taken: List[str] = []
    while not taken and stop.name is None:
        monitor.spin_once(0.05)
        found = ['%s/%s' % (ns.rstrip('/'), name)
                 for name, ns in monitor.node.get_node_names_and_namespaces()
                 if ns in wanted]
        taken = sorted({t for t in found if not twice or found.count(t) > 1})
        if time.monotonic() >= deadline:
            break
    if taken:
        raise NamespaceTaken('namespace %s is taken in ROS domain %d: %s already running; '
                             'stop it, or use --namespace or --domain'
                             % (', '.join(sorted({t.rsplit('/', 1)[0] for t in taken})),
                                domain, ', '.join(taken)))


@dataclasses.dataclass(frozen=True)
class LaunchOptions:
    """
    How a run is launched (not what runs: that is the :class:`RunConfig`).

    Attributes
    ----------
    domain : int, optional
        ROS domain id; None: a free one (:func:`reserve_domain`).
    out : str, optional
        Run directory; None: ``runs/<time>-<controller>-<pid>``.
    timeout : float, optional
        Give up after this long (s); None: 60 s plus a budget per step.
    quiet : bool
        No progress bar.
    plots : bool
        Write the figures.
    fmt : str
        The index table's format: 'markdown', 'csv' or 'json'.
    live : int, optional
        A TCP port: serve the run on a Foxglove WebSocket there (rig K on ``live + K - 1``).
    rigs : int
        How many rigs at once in one domain (>= 1).
    namespace : str, optional
        The one rig's namespace (default ``/roofbolter``).
    two_hosts : bool
        The controller on a host of its own (:mod:`roofbolter_analysis.netlab`).
    loss : float
        With ``two_hosts``: UDP datagrams dropped at the controller's host (%).
    rate : float, optional
        With ``two_hosts``: rate limit of the link (bit/s).
    """

    domain: Optional[int] = None
    out: Optional[str] = None
    timeout: Optional[float] = None
    quiet: bool = False
    plots: bool = True
    fmt: str = 'markdown'
    live: Optional[int] = None
    rigs: int = 1
    namespace: Optional[str] = None
    two_hosts: bool = False
    loss: float = 0.0
    rate: Optional[float] = None


def run(config: Optional[RunConfig] = None, *, domain: Optional[int] = None,
        out: Optional[str] = None, timeout: Optional[float] = None, quiet: bool = False,
        plots: bool = True, fmt: str = 'markdown', stop: Optional[StopFlag] = None,
        live: Optional[int] = None, rigs: int = 1, namespace: Optional[str] = None,
        realtime_priority: Optional[int] = None, lock_memory: bool = False,
        max_missing: float = verdict.DEFAULT_MAX_MISSING, two_hosts: bool = False,
        loss: float = 0.0, rate: Optional[float] = None) -> Dict[str, Any]:
    """
    Run a scenario through the node graph and score its bag (each rig's bag).

    Parameters
    ----------
    config : RunConfig, optional
        What runs: controller, scenario, preset, gains, plant overrides, mode, seed
        (:class:`roofbolter_study.runconfig.RunConfig`); None: ``RunConfig()``, smc_ineso on
        the default scenario in lockstep.
    domain, out, timeout, quiet, plots, fmt, live, rigs, namespace, two_hosts, loss, rate
        How it is launched (:class:`LaunchOptions`). ``two_hosts``: the controller on a
        host of its own over a veth with ``loss`` % UDP loss and ``rate`` bit/s
        (:func:`roofbolter_analysis.netlab.placement`; ``dropped`` in the result counts the
        datagrams the loss rule dropped). ``live``: a TCP port: serve the run on a Foxglove
        WebSocket there (the ``live_view`` node; rig K of several on port
        ``live + K - 1``). ``namespace``: the one rig's namespace (default
        ``/roofbolter``); ``rigs`` > 1: that many rigs at once in one domain
        (:func:`roofbolter_analysis.launch_rigs.plan_rigs`).
    stop : StopFlag, optional
        The flag the caller's signal handlers set (default: handlers are installed for the
        call).
    realtime_priority : int, optional
        The SCHED_FIFO priority of plant, controller and recorder in a real-time run
        (default :data:`roofbolter_ros.realtime.DEFAULT_PRIORITY`, 0 = off; a lockstep run
        asks for none).
    lock_memory : bool
        The nodes' ``lock_memory``.
    max_missing : float
        The share of steps without a fresh command above which the run is DEGRADED
        (fraction).

    Returns
    -------
    dict
        ``completed`` (bool, see the module docstring), ``bag``, ``run_dir``, ``scores``
        (the scoring Run or None), ``table`` (str), ``elapsed`` (s), ``steps``, ``domain``,
        ``namespace``, ``status`` (the bag's last PlantStatus), ``loss`` (the bag's loss
        account, ``loss.bag_loss``), ``lost_steps`` (steps 0..total_steps the scored bag
        lacks), ``problems`` (why it is not complete; empty when it is) and ``interrupted``
        (the signal's name) when stopped, ``verdict``
        (:class:`roofbolter_ros.verdict.Verdict`, or None without a status; also written to
        ``<run dir>/verdict.yaml``). With ``rigs`` > 1 the dict of the run has ``completed``
        (every rig's), ``rigs`` (one such dict per rig), ``run_dir``, ``domain``,
        ``elapsed``, ``problems`` (each prefixed by the rig's namespace), ``table`` (the
        rigs' tables) and ``degraded`` (any rig's verdict DEGRADED).

    Raises
    ------
    LaunchError
        A node fails or the run times out; :class:`Interrupted` when stopped before any
        node started.
    roofbolter_plant.errors.ScenarioError, roofbolter_plant.errors.ParameterError
        The run does not fit its scenario (:meth:`RunConfig.resolve`).
    PresetMismatchError
        The preset cannot drive the scenario's plant.
    ValueError
        A bad ``rigs``/``namespace`` or real-time policy.
    OSError
        The run directory cannot be written.
    """
    config = RunConfig() if config is None else config
    options = LaunchOptions(domain=domain, out=out, timeout=timeout, quiet=quiet, plots=plots,
                            fmt=fmt, live=live, rigs=rigs, namespace=namespace,
                            two_hosts=two_hosts, loss=loss, rate=rate)
    own = stop is None
    flag = StopFlag() if stop is None else stop
    old = flag.install() if own else {}
    try:
        policy = _policy(config.realtime, realtime_priority, lock_memory, max_missing)
        return _run(config, options, stop=flag, policy=policy)
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _policy(realtime: bool, priority: Optional[int], lock_memory: bool,
            max_missing: float) -> Dict[str, Any]:
    """Return the nodes' ``-p`` arguments of the real-time policy and the verdict."""
    if priority is None:
        priority = rtpolicy.DEFAULT_PRIORITY if realtime else 0
    rtpolicy.Request(priority, lock_memory)           # ValueError for a bad priority
    if not 0.0 <= max_missing <= 1.0:                  # NaN too
        raise ValueError('max_missing must be a fraction in [0, 1], got %r' % (max_missing,))
    policy = ['-p', 'realtime_priority:=%d' % (priority if realtime else 0),
              '-p', 'lock_memory:=%s' % ('true' if lock_memory else 'false')]
    return {'args': policy, 'max_missing': float(max_missing)}


def node_args(resolved: ResolvedRun, *, live: Optional[int] = None,
              policy: Optional[Dict[str, Any]] = None) -> Tuple[List[str], List[str]]:
    """
    Return the plant's and the controller's command-line arguments of every rig's nodes.

    Parameters
    ----------
    resolved : roofbolter_study.runconfig.ResolvedRun
        The run (its :meth:`~roofbolter_study.runconfig.ResolvedRun.plant_parameters` and
        :meth:`~roofbolter_study.runconfig.ResolvedRun.controller_parameters`).
    live : int, optional
        The live view's port: the nodes' writers wait for one more subscriber.
    policy : dict, optional
        The real-time policy (:func:`_policy`; default that of the run's mode).

    Returns
    -------
    tuple of (list of str, list of str)
        ``--ros-args`` and the ``-p`` parameters of the plant and of the controller
        (namespace remaps aside: ``Rig.ros_args``).
    """
    if policy is None:
        policy = _policy(resolved.config.realtime, None, False, verdict.DEFAULT_MAX_MISSING)
    # managed nodes: configured and activated by the launcher (launch_lifecycle);
    # min_subscribers: the plant and controller writers wait until the recorder (and the
    # live view, with --live) matched them, so both see every step from step 0
    plant: Dict[str, Any] = {'autostart': False}
    plant.update(resolved.plant_parameters())
    plant.update(min_subscribers=2 if live is None else 3, min_recorders=1,
                 max_missing=policy['max_missing'])
    ctrl: Dict[str, Any] = {'autostart': False,
                            'min_subscribers': 1 if live is None else 2}
    ctrl.update(resolved.controller_parameters())
    return (['--ros-args'] + ros_args(plant) + policy['args'],
            ['--ros-args'] + ros_args(ctrl) + policy['args'])


def _run(config: RunConfig, options: LaunchOptions, *, stop: StopFlag,
         policy: Dict[str, Any]) -> Dict[str, Any]:
    from roofbolter_analysis.runfiles import write_parameters
    from roofbolter_analysis.runfiles import write_verdict

    resolved = config.resolve()             # validate before starting anything
    scen, preset, gains = resolved.scenario, resolved.preset, resolved.gains
    controller, realtime, mode = config.controller, config.realtime, config.mode
    live, quiet, two_hosts = options.live, options.quiet, options.two_hosts
    _check(stop)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    run_dir = os.path.abspath(options.out or os.path.join(
        'runs', '%s-%s-%d' % (stamp, controller, os.getpid())))
    plan = plan_rigs(run_dir, options.rigs, options.namespace)
    plant_args, ctrl_args = node_args(resolved, live=live, policy=policy)
    os.makedirs(run_dir, exist_ok=True)
    write_parameters(os.path.join(run_dir, 'parameters.yaml'), scen, scen.params,
                     [controller], preset, overrides=gains, design=resolved.design)
    for rig in plan:
        os.makedirs(rig.run_dir, exist_ok=True)
    _check(stop)
    timeout = options.timeout
    if timeout is None:
        per_step = scen.period if realtime else 0.02 * len(plan)
        timeout = 60.0 + scen.total_steps * per_step
    results: List[Dict[str, Any]] = []
    for rig in plan:
        results.append({
            'completed': False, 'bag': rig.bag, 'run_dir': rig.run_dir, 'scores': None,
            'table': '', 'elapsed': 0.0, 'steps': 0, 'domain': None, 'mode': mode,
            'controller': controller, 'scenario': scen.name, 'status': None, 'loss': None,
            'problems': [], 'total_steps': scen.total_steps, 'lost_steps': 0,
            'namespace': rig.namespace, 'clock_topic': rig.clock_topic})
    procs: List[Dict[str, Any]] = [{} for _ in plan]    # per rig: node name -> Child
    monitor = None
    progress = Progress(not quiet)
    placed = contextlib.ExitStack()         # the hosts (netlab), removed after the nodes
    hosts: Any = placed.enter_context(netlab.placement(two_hosts, options.loss,
                                                       options.rate))
    if two_hosts and not quiet:
        print(hosts.describe(), file=sys.stderr)

    def Child(name, cmd, env, logdir):      # noqa: N802 (the node on its host)
        role = netlab.HOST_OF[name]
        return _Child(name, hosts.command(role, cmd), hosts.env(role, env), logdir)
    try:
        with reserve_domain(options.domain) as dom:
            env = ros_env(dom)
            for res in results:
                res['domain'] = dom
            _check(stop)
            with hosts.environ('plant'):
                monitor = StatusMonitor(dom, [rig.namespace for rig in plan],
                                        discovery=hosts.discovery)
            netlab.note_ros_context('run_scenario monitor')
            refuse_taken_namespaces(monitor, [rig.namespace for rig in plan], dom, stop)
            for i, rig in enumerate(plan):
                if stop.name is not None:
                    break
                ros = rig.ros_args()
                if live is not None:
                    procs[i]['live_view'] = Child('live_view', node_command(
                        'roofbolter_analysis.live_view',
                        ['--ros-args', '-p', 'port:=%d' % (live + i)] + ros),
                        env, rig.run_dir)
                procs[i]['recorder'] = Child('recorder', node_command(
                    'roofbolter_analysis.recorder_node',
                    rig.recorder_args(sim_time=not realtime) + policy['args']), env,
                    rig.run_dir)
                if stop.name is None:
                    procs[i]['controller'] = Child('controller', node_command(
                        'roofbolter_control.controller_node', ctrl_args + ros), env,
                        rig.run_dir)
                if stop.name is None:
                    procs[i]['plant'] = Child('plant', node_command(
                        'roofbolter_plant.plant_node', plant_args + ros), env, rig.run_dir)
            if stop.name is None:
                for rig, nodes in zip(plan, procs):
                    try:
                        launch_lifecycle.bring_up(monitor, rig.namespace, nodes, stop)
                    except LaunchError:
                        # discovery slower than TAKEN_WAIT: a node name twice is a taken ns
                        refuse_taken_namespaces(monitor, [rig.namespace], dom, stop,
                                                wait=0.0, twice=True)
                        raise
            t0 = time.monotonic()
            _supervise(monitor, procs, results, progress, stop, t0, timeout)
            for res in results:
                res['elapsed'] = time.monotonic() - t0
    finally:
        progress.close()
        codes = _stop_all(procs)
        if monitor is not None:
            monitor.close()
        dropped = hosts.dropped()
        placed.close()
    for i, res in enumerate(results):
        res['dropped'] = dropped
        if stop.name is not None:
            res['interrupted'] = stop.name
        recorder = procs[i].get('recorder')
        recorder_error = recorder.error_line('recorder: error:') if recorder else None
        if recorder_error:
            raise LaunchError('recorder: ' + recorder_error)
        _judge(res, scen, codes[i])
        res['verdict'] = _verdict(res, policy['max_missing'])
        if res['verdict'] is not None:
            write_verdict(os.path.join(res['run_dir'], 'verdict.yaml'), res['verdict'])
        if os.path.isdir(res['bag']) and res['status'] is not None and stop.name is None:
            _score(res, options.plots and stop.name is None, options.fmt,
                   scen.total_steps + 1)
        if stop.name is not None:
            res['completed'] = False
    if len(results) == 1:
        return results[0]
    return _combine(results, run_dir)


def _verdict(result, max_missing, checks=None):
    """
    Return the verdict on one rig (:func:`roofbolter_ros.verdict.judge`), None without status.

    The facts are the counters of the bag's last PlantStatus; ``checks`` extends or replaces
    :data:`roofbolter_ros.verdict.CHECKS`.
    """
    status = result.get('status')
    if status is None:
        return None
    facts = verdict.Facts(
        mode=result['mode'], steps=int(status.step), period=float(status.period),
        missing=int(status.missing_commands), late=int(status.late_commands),
        stale=int(status.stale_commands), timeouts=int(status.timeouts),
        longest_run=int(status.longest_missing_run), max_missing=max_missing)
    return verdict.judge(facts, checks)


def _supervise(monitor, procs, results, progress, stop, t0, timeout):
    """Follow the rigs until every recorder closed its bag (or stop, failure, time out)."""
    finished_seen: List[Optional[float]] = [None] * len(procs)
    while stop.name is None and monitor is not None:
        monitor.spin_once(0.1)
        latest = monitor.latest
        progress.show(sum(d.get('step', 0) for d in latest),
                      sum(d.get('total', 0) for d in latest), t0)
        for rig in procs:
            for name, child in rig.items():
                code = child.poll()
                if code is not None and name != 'recorder':
                    raise LaunchError('%s exited with status %d before the scenario '
                                      'ended:\n%s' % (child.name, code, child.tail()))
        if all(rig['recorder'].poll() is not None for rig in procs):
            break
        now = time.monotonic()
        for i, rig in enumerate(procs):
            if latest[i].get('finished') and finished_seen[i] is None:
                finished_seen[i] = now
            seen = finished_seen[i]
            if seen is not None and now - seen > DRAIN_LIMIT:
                rig['recorder'].signal(signal.SIGINT)   # it closes the bag with what it has
        if now - t0 > timeout:
            where = ', '.join('step %s of %s' % (d.get('step'), d.get('total'))
                              for d in latest)
            raise LaunchError('time out after %.0f s (%s)' % (timeout, where))


def _stop_all(procs):
    """
    Stop every rig's nodes in order; return each rig's exit codes by name.

    The plants first (they drive the loops), the controllers, the recorders last (they
    close the bags), then the live views. Each node flushes its publishers before it
    exits; the monitor lives until then (a reader that vanishes first would make a plant
    wait for its acknowledgements).
    """
    codes: List[Dict[str, int]] = [{} for _ in procs]
    for name in ('plant', 'controller', 'recorder', 'live_view'):
        for i, rig in enumerate(procs):
            if name in rig:
                codes[i][name] = rig[name].stop()
    return codes


def _combine(results, run_dir):
    """Return the result of a run of several rigs (see :func:`run`)."""
    problems = ['%s: %s' % (r['namespace'], p) for r in results for p in r['problems']]
    tables = ['%s:\n%s' % (r['namespace'], r['table']) for r in results if r['table']]
    out = {'completed': all(r['completed'] for r in results), 'rigs': results,
           'run_dir': run_dir, 'domain': results[0]['domain'],
           'elapsed': max(r['elapsed'] for r in results), 'problems': problems,
           'table': '\n\n'.join(tables), 'mode': results[0]['mode'],
           'controller': results[0]['controller'], 'scenario': results[0]['scenario'],
           'total_steps': results[0]['total_steps'],
           'steps': min(r['steps'] for r in results),
           'degraded': any(r.get('verdict') is not None and r['verdict'].degraded
                           for r in results)}
    if any('interrupted' in r for r in results):
        out['interrupted'] = next(r['interrupted'] for r in results if 'interrupted' in r)
    return out


def _parse_set(items):
    out = {}
    for item in items or ():
        name, sep, value = item.partition('=')
        if not sep or not name:
            raise argparse.ArgumentTypeError('--set takes NAME=VALUE, got %r' % item)
        out[name] = value
    return out


EXIT_STATUS = ('exit status: 0 the scenario ran to its end, nothing lost, verdict OK; '
               '1 failed, lossy or timed out; 2 bad arguments or files; '
               '3 DEGRADED (complete, but a real-time run missed more than --max-missing of '
               'its commands: see verdict.yaml in the run directory); 128 + N stopped by '
               'signal N (130: Ctrl-C)')
"""The exit statuses of ``run_scenario`` (its ``--help`` epilog)."""


def _fraction(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError('not a number: %r' % text) from None
    if not 0.0 <= value <= 1.0:          # NaN and inf too
        raise argparse.ArgumentTypeError('must be a fraction in [0, 1], got %r' % text)
    return value


def build_parser() -> argparse.ArgumentParser:
    """
    Return the parser of ``run_scenario``'s command line.

    Returns
    -------
    argparse.ArgumentParser
        Its options (module docstring) and :data:`EXIT_STATUS` as the epilog.
    """
    ap = argparse.ArgumentParser(
        prog='run_scenario',
        description='Run a drilling scenario through plant, controller and recorder nodes, '
                    'then score the bag.', epilog=EXIT_STATUS)
    ap.add_argument('--controller', default='smc_ineso',
                    help='controller algorithm (default smc_ineso)')
    ap.add_argument('--scenario', default='default',
                    help='packaged scenario name or YAML path (default: default)')
    ap.add_argument('--realtime', action='store_true',
                    help='step on the wall clock at h instead of lockstep simulated time')
    ap.add_argument('--realtime-priority', type=int, metavar='N',
                    help='SCHED_FIFO priority (1-99) of plant, controller and recorder in a '
                         '--realtime run (default %d, 0 = off; where the OS refuses, one '
                         'warning per node and the run goes on)' % rtpolicy.DEFAULT_PRIORITY)
    ap.add_argument('--lock-memory', action='store_true',
                    help='--realtime: the nodes lock their memory (mlockall)')
    ap.add_argument('--max-missing', type=_fraction, default=verdict.DEFAULT_MAX_MISSING,
                    metavar='F',
                    help='share of steps without a fresh command (fraction) above which a '
                         'real-time run is DEGRADED: exit status 3 (default %g)'
                         % verdict.DEFAULT_MAX_MISSING)
    ap.add_argument('--domain', type=int, help='ROS domain id (default: a free one)')
    ap.add_argument('--out', help='run directory (default runs/<time>-<controller>-<pid>)')
    ap.add_argument('--preset', choices=('hydraulic', 'paper'),
                    help="controller gain preset (default: the scenario's, e.g. paper for "
                         '--scenario paper, hydraulic for the others)')
    ap.add_argument('--noise-std', type=float, metavar='S',
                    help="measurement noise std (rad/s, the scenario's units; default the "
                         "scenario's)")
    ap.add_argument('--duration', type=float, metavar='T',
                    help="run length (s, a whole number of periods; default the scenario's)")
    ap.add_argument('--input-delay', type=float, metavar='S',
                    help='input delay of the valve (s, >= 0, any value; the plant applies at t '
                         "the command given at t - S; default the scenario's, 0 = none)")
    ap.add_argument('--valve-time-constant', type=float, metavar='S',
                    help='time constant of the spool first-order lag (s, >= 0; default the '
                         "plant file's, 0 = the static valve)")
    ap.add_argument('--design-config', metavar='FILE',
                    help='hydraulic parameter file the controller is designed from (default '
                         "the scenario's)")
    ap.add_argument('--force', action='store_true',
                    help='run preset paper on the hydraulic plant anyway')
    ap.add_argument('--set', action='append', metavar='NAME=VALUE',
                    help='controller parameter override (repeatable)')
    ap.add_argument('--seed', type=int, help='measurement noise seed (default: scenario seed)')
    ap.add_argument('--timeout', type=float, help='give up after this many seconds (s)')
    ap.add_argument('--format', default='markdown', choices=('markdown', 'csv', 'json'))
    ap.add_argument('--no-plots', action='store_true', help='do not write the figures')
    ap.add_argument('--quiet', action='store_true', help='no progress bar')
    ap.add_argument('--live', nargs='?', type=int, const=8765, metavar='PORT',
                    help='serve the run live on a Foxglove WebSocket, ws://localhost:PORT '
                         '(default 8765)')
    ap.add_argument('--rigs', type=int, default=1, metavar='N',
                    help='run N rigs at once in one domain, in /rig1 .. /rigN (default 1)')
    ap.add_argument('--namespace', metavar='NS',
                    help='namespace of the rig (default /roofbolter)')
    ap.add_argument('--two-hosts', action='store_true',
                    help='controller on a second host: two network namespaces joined by a '
                         'veth pair (root; roofbolter_analysis.netlab)')
    ap.add_argument('--loss', type=float, default=0.0, metavar='P',
                    help='with --two-hosts: UDP datagrams dropped at the controller host '
                         '(%%, nftables; default 0)')
    ap.add_argument('--rate', metavar='R',
                    help='with --two-hosts: rate limit of the link (bit/s, e.g. 10M; tc tbf)')
    return ap


def _os_error(exc):
    """One line for an OS error: the file and the error text."""
    where = exc.filename or ''
    text = exc.strerror or str(exc)
    return '%s: %s' % (where, text) if where else text


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run ``run_scenario`` with the command line ``argv``; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 complete, 1 not (a node failed, loss, time out, disk full), 2 bad arguments,
        3 complete but DEGRADED (:data:`EXIT_STATUS`), 128 + N when stopped by signal N
        (130: Ctrl-C, 143: SIGTERM), at any moment.
    """
    stop = StopFlag()
    old = stop.install()       # first: a Ctrl-C at any moment stops the run
    if _EARLY:
        stop.raise_flag(_EARLY[0])
    try:
        code = _main(argv, stop)
    except KeyboardInterrupt:  # a signal before the handlers (interpreter start-up)
        print('run_scenario: interrupted (SIGINT)', file=sys.stderr)
        return INTERRUPTED_BASE + signal.SIGINT
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if stop.signal is not None and code != 2:
        return INTERRUPTED_BASE + int(stop.signal)    # the shell's convention: 130 for SIGINT
    return code


def _main(argv, stop):
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        params = _parse_set(args.set)
    except argparse.ArgumentTypeError as exc:
        ap.error(str(exc))
    if args.realtime_priority is not None:
        if not args.realtime:
            ap.error('--realtime-priority applies to --realtime runs only')
        if not 0 <= args.realtime_priority <= rtpolicy.MAX_PRIORITY:
            ap.error('--realtime-priority must be in [0, %d], got %d'
                     % (rtpolicy.MAX_PRIORITY, args.realtime_priority))
    if args.lock_memory and not args.realtime:
        ap.error('--lock-memory applies to --realtime runs only')
    if not args.two_hosts and (args.loss or args.rate is not None):
        ap.error('--loss and --rate need --two-hosts')
    try:
        netlab.check_loss(args.loss)
        rate = None if args.rate is None else netlab.parse_rate(args.rate)
    except netlab.NetlabError as exc:
        ap.error(str(exc))
    if args.live is not None and not 1 <= args.live <= 65535:
        ap.error('--live takes a TCP port in 1-65535, got %d' % args.live)
    try:
        plan_rigs('.', args.rigs, args.namespace)
    except ValueError as exc:
        ap.error(str(exc))
    from roofbolter_control.errors import ControllerError
    from roofbolter_control.errors import UnknownControllerError
    from roofbolter_plant.errors import ParameterError
    from roofbolter_plant.errors import ScenarioError
    try:
        config = RunConfig(
            controller=args.controller, scenario=args.scenario, preset=args.preset,
            gains=tuple(params.items()), seed=args.seed,
            mode='realtime' if args.realtime else 'lockstep', noise_std=args.noise_std,
            duration=args.duration, input_delay=args.input_delay,
            valve_time_constant=args.valve_time_constant, design_config=args.design_config,
            force=args.force)
    except UnknownControllerError as exc:
        ap.error(exc.args[0])
    except ParameterError as exc:
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 2
    if args.live is not None:
        print('run_scenario: live view on ws://localhost:%d (Foxglove WebSocket)' % args.live,
              file=sys.stderr)
    try:
        result = run(config, domain=args.domain, out=args.out, timeout=args.timeout,
                     quiet=args.quiet, plots=not args.no_plots, fmt=args.format, stop=stop,
                     live=args.live, rigs=args.rigs, namespace=args.namespace,
                     realtime_priority=args.realtime_priority, lock_memory=args.lock_memory,
                     max_missing=args.max_missing, two_hosts=args.two_hosts, loss=args.loss,
                     rate=rate)
    except (ScenarioError, ParameterError, ControllerError, PresetMismatchError,
            netlab.NetlabError) as exc:
        if stop.name is not None:
            print('run_scenario: interrupted (%s)' % stop.name, file=sys.stderr)
            return 1
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 2
    except NamespaceTaken as exc:
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 2
    except LaunchError as exc:
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 1
    except OSError as exc:
        print('run_scenario: error: %s' % _os_error(exc), file=sys.stderr)
        return 1
    rigs = result.get('rigs', [result])
    for r in rigs:      # the verdict first
        if r.get('verdict') is not None:
            print('verdict%s: %s' % ('' if len(rigs) == 1 else ' ' + r['namespace'],
                                     r['verdict'].summary()))
    print('run: %s on %s, %s mode, domain %s, %d of %d steps in %.1f s%s'
          % (result['controller'], result['scenario'], result['mode'], result['domain'],
             result['steps'], result['total_steps'], result['elapsed'],
             ', %d rigs' % len(result['rigs']) if 'rigs' in result else ''))
    if result.get('dropped') is not None:
        print('netlab: the loss rule dropped %d UDP datagrams' % result['dropped'])
    if result['table']:
        print(result['table'])
    if not result['completed']:
        why = '; '.join(result['problems']) or 'the scenario did not finish'
        bags = [r['bag'] for r in rigs if os.path.isdir(r['bag'])]
        where = 'bag of what ran: %s' % ', '.join(bags) if bags else 'no bag'
        print('run_scenario: incomplete (%s); %s' % (why, where), file=sys.stderr)
        return 1
    for r in rigs:
        print('bag: %s' % r['bag'])
        if r.get('plots'):
            print('plots: %s' % os.path.dirname(r['plots'][0]))
    degraded = [r for r in rigs if r.get('verdict') is not None and r['verdict'].degraded]
    if degraded:
        print('run_scenario: DEGRADED (%s); see %s' % (
            '; '.join('; '.join(r['verdict'].reasons) for r in degraded),
            ', '.join(os.path.join(r['run_dir'], 'verdict.yaml') for r in degraded)),
            file=sys.stderr)
        return 3
    return 0


if __name__ == '__main__':
    sys.exit(main())
