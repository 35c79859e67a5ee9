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
import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from typing import List  # noqa: E402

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

STEP_TOPICS = step_topics()
"""The per-step topics a complete bag of a rig in ``/roofbolter`` holds total_steps + 1 of."""


class PresetMismatchError(ValueError):
    """The controller preset cannot drive the scenario's plant model."""


def resolve_preset(scenario, preset=None, force=False):
    """
    Return the controller preset for ``scenario``: ``preset``, or the scenario's when None.

    :raises PresetMismatchError: the preset cannot drive the scenario's plant model, with the
        one-line reason of ``roofbolter_control.presets.check_preset_for_model`` (preset
        'hydraulic' on a reduced scenario always; 'paper' on a hydraulic one unless
        ``force``).
    """
    from roofbolter_control.presets import check_preset_for_model
    from roofbolter_control.presets import PresetError
    chosen = scenario.preset if preset is None else preset
    try:
        check_preset_for_model(chosen, scenario.model, force=force)
    except PresetError as err:
        raise PresetMismatchError('scenario %r: %s' % (scenario.name, err)) from err
    return chosen


INTERRUPTED_BASE = 128
"""Exit status of a run stopped by signal N: 128 + N (130 for Ctrl-C), as a shell reports."""


class Interrupted(LaunchError):
    """The run was stopped by a signal before it started its nodes."""


class Progress:
    """A one-line progress bar on a terminal (nothing when not a tty or quiet)."""

    def __init__(self, enabled):
        self.enabled = enabled and sys.stderr.isatty()
        self._last = ''

    def show(self, step, total, t0):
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

    def close(self):
        if self.enabled and self._last:
            sys.stderr.write('\n')


def _ros_arg(name, value):
    """Format a typed ``--set`` value for ``-p name:=value`` (a float stays a float)."""
    from roofbolter_control.params import INTEGER_PARAMS
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if name in INTEGER_PARAMS and isinstance(value, int):
        return str(value)
    if isinstance(value, (int, float)):
        return repr(float(value))
    return str(value)


def typed_params(params):
    """Type ``--set`` values (str) by the YAML 1.2 rules of the scenario files."""
    from roofbolter_ros.yamlio import parse_value
    from roofbolter_plant.errors import ParameterError
    out = {}
    for name, value in (params or {}).items():
        if isinstance(value, str):
            try:
                value = parse_value(value)
            except ValueError as exc:
                raise ParameterError('--set %s: %s' % (name, exc), field=name) from None
        out[name] = value
    return out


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


def run(controller='smc_ineso', scenario='default', realtime=False, domain=None, out=None,
        params=None, preset=None, seed=None, timeout=None, quiet=False, plots=True,
        fmt='markdown', stop=None, noise_std=None, duration=None, design_config=None,
        force=False, live=None, rigs=1, namespace=None, realtime_priority=None,
        lock_memory=False, max_missing=verdict.DEFAULT_MAX_MISSING, two_hosts=False, loss=0.0,
        rate=None, input_delay=None, valve_time_constant=None):
    """
    Run a scenario through the node graph and score its bag (each rig's bag).

    ``two_hosts``: the controller on a host of its own over a veth with ``loss`` % UDP loss
    and ``rate`` bit/s (:func:`roofbolter_analysis.netlab.placement`; ``dropped`` in the
    result counts the datagrams the loss rule dropped).

    ``preset`` None takes the scenario's (:func:`resolve_preset`, ``force`` as there);
    ``noise_std`` (rad/s), ``duration`` (s), ``input_delay`` (s) and
    ``valve_time_constant`` (s) replace the scenario's when given;
    ``design_config`` is the hydraulic parameter file the controller is designed from
    (default the scenario's). ``live``: a TCP port: serve the run on a Foxglove WebSocket
    there (the ``live_view`` node; rig K of several on port ``live + K - 1``).
    ``namespace``: the one rig's namespace (default ``/roofbolter``); ``rigs`` > 1: that many
    rigs at once in one domain (:func:`roofbolter_analysis.launch_rigs.plan_rigs`).
    ``realtime_priority``: the SCHED_FIFO priority of plant, controller and recorder in a
    real-time run (default :data:`roofbolter_ros.realtime.DEFAULT_PRIORITY`, 0 = off; a
    lockstep run asks for none); ``lock_memory``: their ``lock_memory``; ``max_missing``:
    the share of steps without a fresh command above which the run is DEGRADED.

    Return a dict with ``completed`` (bool, see the module docstring), ``bag``, ``run_dir``,
    ``scores`` (the scoring Run or None), ``table`` (str), ``elapsed`` (s), ``steps``,
    ``domain``, ``namespace``, ``status`` (the bag's last PlantStatus), ``loss`` (the bag's
    loss account, ``loss.bag_loss``), ``lost_steps`` (steps 0..total_steps the scored bag
    lacks), ``problems`` (why it is not complete; empty when it is) and ``interrupted`` (the
    signal's name) when stopped, ``verdict`` (:class:`roofbolter_ros.verdict.Verdict`, or
    None without a status; also written to ``<run dir>/verdict.yaml``). With ``rigs`` > 1
    the dict of the run has ``completed`` (every rig's), ``rigs`` (one such dict per rig),
    ``run_dir``, ``domain``, ``elapsed``, ``problems`` (each prefixed by the rig's
    namespace), ``table`` (the rigs' tables) and ``degraded`` (any rig's verdict DEGRADED).
    ``stop`` is the flag the caller's signal handlers set (default: handlers are installed
    for the call). Raises :class:`LaunchError` when a node fails or the run times out,
    :class:`Interrupted` when stopped before any node started, ValueError for a bad
    ``rigs``/``namespace``, OSError when the run directory cannot be written.
    """
    own = stop is None
    if own:
        stop = StopFlag()
    old = stop.install() if own else {}
    try:
        policy = _policy(realtime, realtime_priority, lock_memory, max_missing)
        return _run(controller, scenario, realtime, domain, out, params, preset, seed,
                    timeout, quiet, plots, fmt, stop, noise_std, duration, design_config,
                    force, live, rigs, namespace, policy, two_hosts, loss, rate,
                    input_delay=input_delay, valve_time_constant=valve_time_constant)
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _policy(realtime, priority, lock_memory, max_missing):
    """Return the nodes' ``-p`` arguments of the real-time policy and the verdict."""
    if priority is None:
        priority = rtpolicy.DEFAULT_PRIORITY if realtime else 0
    rtpolicy.Request(priority, lock_memory)           # ValueError for a bad priority
    if not 0.0 <= max_missing <= 1.0:                  # NaN too
        raise ValueError('max_missing must be a fraction in [0, 1], got %r' % (max_missing,))
    policy = ['-p', 'realtime_priority:=%d' % (priority if realtime else 0),
              '-p', 'lock_memory:=%s' % ('true' if lock_memory else 'false')]
    return {'args': policy, 'max_missing': float(max_missing)}


def _node_args(scen, scenario, mode, controller, preset, typed, seed, noise_std, duration,
               design, force, live, policy, input_delay=None, valve_time_constant=None):
    """Return (plant args, controller args, gains) of every rig's nodes."""
    # managed nodes: configured and activated by the launcher (launch_lifecycle)
    plant_args = ['--ros-args', '-p', 'autostart:=false',
                  '-p', 'scenario:=%s' % (scen.source or scenario),
                  '-p', 'mode:=%s' % mode,
                  '-p', 'min_subscribers:=%d' % (2 if live is None else 3),
                  '-p', 'min_recorders:=1',
                  '-p', 'max_missing:=%r' % policy['max_missing']] + policy['args']
    if seed is not None:
        plant_args += ['-p', 'seed:=%d' % seed]
    if noise_std is not None:
        plant_args += ['-p', 'noise_std:=%r' % float(noise_std)]
    if duration is not None:
        plant_args += ['-p', 'duration:=%r' % float(duration)]
    if input_delay is not None:
        plant_args += ['-p', 'input_delay:=%r' % float(input_delay)]
    if valve_time_constant is not None:
        plant_args += ['-p', 'valve_time_constant:=%r' % float(valve_time_constant)]
    # the controller's step size is the scenario's: one source for h
    gains = dict(typed, h=float(scen.period))
    # min_subscribers: the plant and controller writers wait until the recorder (and the
    # live view, with --live) matched them, so both see every step from step 0
    ctrl_args = ['--ros-args', '-p', 'autostart:=false',
                 '-p', 'algorithm:=%s' % controller, '-p', 'preset:=%s' % preset,
                 '-p', 'plant_model:=%s' % scen.model,
                 '-p', 'min_subscribers:=%d' % (1 if live is None else 2),
                 '-p', 'mode:=%s' % mode] + policy['args']
    if force:
        ctrl_args += ['-p', 'force_preset:=true']
    if design:
        ctrl_args += ['-p', 'design_config:=%s' % os.path.abspath(design)]
    for name, value in gains.items():
        ctrl_args += ['-p', '%s:=%s' % (name, _ros_arg(name, value))]
    return plant_args, ctrl_args, gains


def _run(controller, scenario, realtime, domain, out, params, preset, seed, timeout, quiet,
         plots, fmt, stop, noise_std=None, duration=None, design_config=None, force=False,
         live=None, rigs=1, namespace=None, policy=None, two_hosts=False, loss=0.0,
         rate=None, input_delay=None, valve_time_constant=None):
    from roofbolter_analysis.runfiles import write_parameters
    from roofbolter_analysis.runfiles import write_verdict
    policy = policy or _policy(realtime, None, False, verdict.DEFAULT_MAX_MISSING)
    from roofbolter_plant.scenario import Scenario

    scen = Scenario.load(scenario)          # validate before starting anything
    if noise_std is not None or duration is not None or input_delay is not None \
            or valve_time_constant is not None:
        scen = scen.replace(noise_std=noise_std, duration=duration, input_delay=input_delay,
                            valve_time_constant=valve_time_constant)
    preset = resolve_preset(scen, preset, force)
    typed = typed_params(params)
    if 'h' in typed and typed['h'] != scen.period:
        from roofbolter_plant.errors import ParameterError
        raise ParameterError('--set h=%r: the controller runs at the period of the scenario '
                             '(%g s); change the period of the scenario instead'
                             % (typed['h'], scen.period), field='h')
    design_params = None
    if design_config:
        from roofbolter_plant.hydraulics import load_params
        design_params = load_params(design_config)
    _check(stop)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    run_dir = os.path.abspath(out or os.path.join('runs', '%s-%s-%d' % (stamp, controller,
                                                                        os.getpid())))
    plan = plan_rigs(run_dir, rigs, namespace)
    mode = 'realtime' if realtime else 'lockstep'
    design = design_config or scen.hydraulics
    plant_args, ctrl_args, gains = _node_args(scen, scenario, mode, controller, preset, typed,
                                              seed, noise_std, duration, design, force, live,
                                              policy, input_delay, valve_time_constant)
    os.makedirs(run_dir, exist_ok=True)
    write_parameters(os.path.join(run_dir, 'parameters.yaml'), scen, scen.params,
                     [controller], preset, overrides=gains, design=design_params)
    for rig in plan:
        os.makedirs(rig.run_dir, exist_ok=True)
    _check(stop)
    if timeout is None:
        per_step = scen.period if realtime else 0.02 * len(plan)
        timeout = 60.0 + scen.total_steps * per_step
    results = []
    for rig in plan:
        results.append({
            'completed': False, 'bag': rig.bag, 'run_dir': rig.run_dir, 'scores': None,
            'table': '', 'elapsed': 0.0, 'steps': 0, 'domain': None, 'mode': mode,
            'controller': controller, 'scenario': scen.name, 'status': None, 'loss': None,
            'problems': [], 'total_steps': scen.total_steps, 'lost_steps': 0,
            'namespace': rig.namespace, 'clock_topic': rig.clock_topic})
    procs = [{} for _ in plan]          # per rig: node name -> Child
    monitor = None
    progress = Progress(not quiet)
    placed = contextlib.ExitStack()         # the hosts (netlab), removed after the nodes
    hosts = placed.enter_context(netlab.placement(two_hosts, loss, rate))
    if two_hosts and not quiet:
        print(hosts.describe(), file=sys.stderr)

    def Child(name, cmd, env, logdir):      # noqa: N802 (the node on its host)
        role = netlab.HOST_OF[name]
        return _Child(name, hosts.command(role, cmd), hosts.env(role, env), logdir)
    try:
        with reserve_domain(domain) as dom:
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
            _score(res, plots and stop.name is None, fmt, scen.total_steps + 1)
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
    finished_seen = [None] * len(procs)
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
            if finished_seen[i] is not None and now - finished_seen[i] > DRAIN_LIMIT:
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
    codes = [{} for _ in procs]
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


def build_parser():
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


def main(argv=None):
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
    from roofbolter_control.registry import CONTROLLERS
    if args.controller not in CONTROLLERS:
        ap.error('unknown controller %r; valid: %s' % (args.controller, ', '.join(CONTROLLERS)))
    from roofbolter_control.errors import ControllerError
    from roofbolter_plant.errors import ParameterError
    from roofbolter_plant.errors import ScenarioError
    if args.live is not None:
        print('run_scenario: live view on ws://localhost:%d (Foxglove WebSocket)' % args.live,
              file=sys.stderr)
    try:
        result = run(controller=args.controller, scenario=args.scenario,
                     realtime=args.realtime, domain=args.domain, out=args.out, params=params,
                     preset=args.preset, seed=args.seed, timeout=args.timeout,
                     quiet=args.quiet, plots=not args.no_plots, fmt=args.format, stop=stop,
                     noise_std=args.noise_std, duration=args.duration,
                     design_config=args.design_config, force=args.force,
                     live=args.live, rigs=args.rigs, namespace=args.namespace,
                     realtime_priority=args.realtime_priority, lock_memory=args.lock_memory,
                     max_missing=args.max_missing, two_hosts=args.two_hosts, loss=args.loss,
                     rate=rate, input_delay=args.input_delay,
                     valve_time_constant=args.valve_time_constant)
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
