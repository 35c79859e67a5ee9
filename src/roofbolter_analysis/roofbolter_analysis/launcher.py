"""Run one full scenario through the real node graph: plant, controller and recorder.

    run_scenario [--controller smc_ineso] [--scenario default] [--realtime] [--domain N]
                 [--out DIR] [--plots | --no-plots] [--format markdown|csv|json]
                 [--set NAME=VALUE ...] [--preset hydraulic|paper] [--seed N] [--quiet]
                 [--live [PORT]]

What it does, in order:

1. picks a ROS domain that no other run of ours uses (a lock file per domain id under the
   temp directory, ids 1-101, the range that is safe with default ports) unless ``--domain``
   is given, and sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: two runs on one machine
   never hear each other;
2. starts the recorder, the controller and the plant as separate processes, each in its own
   process group (so a Ctrl-C reaches the launcher only and the stop order stays ours); the
   plant waits for both subscribers of its measurement before step 0;
3. follows the plant's status (a progress bar on a terminal) until the recorder, which stops
   by itself once the plant reports FINISHED and the topics went quiet, has closed the bag;
4. stops the plant and the controller (SIGINT, then SIGKILL after a grace period: no
   orphans), scores the bag, prints the table of the eight indices and where the bag and
   the plots are.

``--live`` also starts the ``live_view`` node (a Foxglove WebSocket on ws://localhost:8765,
or PORT) beside the run; the plant then waits for its measurement subscription too, so the
view has the run from step 0.

The run directory also holds ``parameters.yaml`` (scenario, plant and the controller's gains
as the node builds them, with the ``--set`` overrides) and each node's log.

Ctrl-C (or SIGTERM) at any moment stops the plant and the controller first and the recorder
last (the signal only sets a flag that the wait loop polls), so the bag is complete and
readable for what ran. The exit status is 0 when the scenario ran to its end and the bag was
scored, 1 when it did not (interrupted, a node failed, time out), 2 for bad arguments.
"""

import argparse
import contextlib
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time

import yaml

DOMAIN_RANGE = range(1, 102)
"""ROS domain ids the launcher picks from (the ids safe with default ports)."""

GRACE = 5.0
"""Seconds a child gets after SIGINT before SIGKILL (s)."""


class LaunchError(RuntimeError):
    """A run could not be started or did not complete."""


@contextlib.contextmanager
def reserve_domain(domain=None):
    """
    Yield a ROS domain id reserved for this process (a held ``flock`` on a lock file).

    With ``domain`` given, that id is reserved (waiting if another run of ours holds it);
    otherwise the first free id of :data:`DOMAIN_RANGE`, starting at an offset from the pid
    so that concurrent runs rarely contend.
    """
    folder = os.path.join(tempfile.gettempdir(), 'roofbolter-domains')
    os.makedirs(folder, exist_ok=True)
    ids = list(DOMAIN_RANGE)
    if domain is not None:
        candidates = [int(domain)]
    else:
        start = os.getpid() % len(ids)
        candidates = ids[start:] + ids[:start]
    for candidate in candidates:
        fd = os.open(os.path.join(folder, '%d.lock' % candidate), os.O_RDWR | os.O_CREAT)
        try:
            flags = fcntl.LOCK_EX if domain is not None else fcntl.LOCK_EX | fcntl.LOCK_NB
            fcntl.flock(fd, flags)
        except OSError:
            os.close(fd)
            continue
        try:
            yield candidate
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        return
    raise LaunchError('no free ROS domain id in %d-%d' % (ids[0], ids[-1]))


def ros_env(domain, base=None):
    """Return the environment of a child: ``base`` (default os.environ) on ``domain``."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def node_command(module, args=()):
    """Command line of a node run with this interpreter: ``python -m module args``."""
    return [sys.executable, '-m', module] + list(args)


class Child:
    """A node process in its own process group, with its output in a log file."""

    def __init__(self, name, cmd, env, logdir):
        self.name = name
        self.log_path = os.path.join(logdir, name + '.log')
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)

    def poll(self):
        return self.proc.poll()

    def stop(self, grace=GRACE):
        """SIGINT, then SIGKILL after ``grace`` s; returns the exit code."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def tail(self, lines=15):
        with open(self.log_path, 'rb') as f:
            return b''.join(f.readlines()[-lines:]).decode(errors='replace')


class _StopFlag:
    """
    Set by SIGINT/SIGTERM; the wait loop sees it within 0.1 s.

    A flag rather than an exception, so nothing is raised inside rclpy or subprocess code.
    """

    def __init__(self):
        self.name = None

    def raise_flag(self, signum, frame=None):
        self.name = signal.Signals(signum).name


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


def _status_reader(domain):
    """Return ``(rclpy, node, latest)``: a tiny node following the plant's status."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.node import Node
    from roofbolter_msgs.msg import PlantStatus
    from roofbolter_plant import ros_common

    rclpy.init(args=[], domain_id=domain,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node('run_scenario_monitor')
    latest = {}

    def on_status(msg):
        latest['state'] = msg.state
        latest['step'] = msg.step
        latest['total'] = msg.total_steps
        latest['msg'] = msg

    node.create_subscription(PlantStatus, ros_common.STATUS_TOPIC, on_status,
                             ros_common.latched_qos())
    return rclpy, node, latest


def run(controller='smc_ineso', scenario='default', realtime=False, domain=None, out=None,
        params=None, preset='hydraulic', seed=None, timeout=None, quiet=False, plots=True,
        fmt='markdown', live=None):
    """
    Run a scenario through the node graph and score its bag.

    Return a dict with ``completed`` (bool), ``bag``,
    ``run_dir``, ``scores`` (the scoring Run or None), ``table`` (str), ``elapsed`` (s),
    ``steps`` and ``domain``. ``live``: a TCP port: serve the run on a Foxglove WebSocket
    there (the ``live_view`` node). Raises :class:`LaunchError` when a node fails to start.
    """
    from roofbolter_plant.scenario import Scenario

    scen = Scenario.load(scenario)          # validate before starting anything
    stamp = time.strftime('%Y%m%d-%H%M%S')
    run_dir = os.path.abspath(out or os.path.join('runs', '%s-%s-%d' % (stamp, controller,
                                                                        os.getpid())))
    os.makedirs(run_dir, exist_ok=True)
    bag_path = os.path.join(run_dir, 'bag')
    mode = 'realtime' if realtime else 'lockstep'
    plant_args = ['--ros-args', '-p', 'scenario:=%s' % (scen.source or scenario),
                  '-p', 'mode:=%s' % mode,
                  '-p', 'min_subscribers:=%d' % (2 if live is None else 3)]
    if seed is not None:
        plant_args += ['-p', 'seed:=%d' % seed]
    ctrl_args = ['--ros-args', '-p', 'algorithm:=%s' % controller, '-p', 'preset:=%s' % preset,
                 '-p', 'plant_config:=%s' % scen.hydraulics]
    for name, value in (params or {}).items():
        ctrl_args += ['-p', '%s:=%s' % (name, value)]
    from roofbolter_analysis.compare import write_parameters
    typed = {k: yaml.safe_load(str(v)) for k, v in (params or {}).items()}
    write_parameters(os.path.join(run_dir, 'parameters.yaml'), scen, scen.params,
                     [controller], preset, overrides=typed)
    if timeout is None:
        per_step = scen.period if realtime else 0.02
        timeout = 60.0 + scen.total_steps * per_step
    result = {'completed': False, 'bag': bag_path, 'run_dir': run_dir, 'scores': None,
              'table': '', 'elapsed': 0.0, 'steps': 0, 'domain': None, 'mode': mode,
              'controller': controller, 'scenario': scen.name}
    stop = _StopFlag()
    old = {s: signal.signal(s, stop.raise_flag) for s in (signal.SIGINT, signal.SIGTERM)}
    children = []
    monitor = None
    progress = Progress(not quiet)
    try:
        with reserve_domain(domain) as dom:
            result['domain'] = dom
            env = ros_env(dom)
            if live is not None:
                children.append(Child('live_view', node_command(
                    'roofbolter_analysis.live_view', ['--ros-args', '-p', 'port:=%d' % live]),
                    env, run_dir))
            recorder = Child('recorder', node_command('roofbolter_analysis.recorder_node',
                                                      ['-o', bag_path]), env, run_dir)
            children.append(recorder)
            children.append(Child('controller',
                                  node_command('roofbolter_control.controller_node', ctrl_args),
                                  env, run_dir))
            plant = Child('plant', node_command('roofbolter_plant.plant_node', plant_args),
                          env, run_dir)
            children.append(plant)
            monitor = _status_reader(dom)
            rclpy, mon, latest = monitor
            t0 = time.monotonic()
            while stop.name is None:
                rclpy.spin_once(mon, timeout_sec=0.1)
                progress.show(latest.get('step', 0), latest.get('total', 0), t0)
                for child in children:
                    code = child.poll()
                    if code is not None and child is not recorder:
                        raise LaunchError('%s exited with status %d before the scenario '
                                          'ended:\n%s' % (child.name, code, child.tail()))
                if recorder.poll() is not None:
                    break
                if time.monotonic() - t0 > timeout:
                    raise LaunchError('time out after %.0f s (step %s of %s)'
                                      % (timeout, latest.get('step'), latest.get('total')))
            result['elapsed'] = time.monotonic() - t0
            status = latest.get('msg')
            result['steps'] = latest.get('step', 0)
            result['completed'] = (stop.name is None and recorder.poll() == 0
                                   and status is not None and latest.get('state') == 2)
            result['status'] = status
    finally:
        if stop.name is not None:
            result['interrupted'] = stop.name
        progress.close()
        # stop order: the plant (it drives the loop), the controller, the recorder last (it
        # closes the bag); each node flushes its publishers before it exits
        # (the monitor lives until then: a reader that vanishes first would make the plant
        # wait for its acknowledgements)
        order = {'plant': 0, 'controller': 1, 'recorder': 2, 'live_view': 3}
        for child in sorted(children, key=lambda c: order[c.name]):
            child.stop()
        if monitor is not None:
            monitor[1].destroy_node()
            monitor[0].try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)
    if os.path.isdir(bag_path) and result['completed']:
        _score(result, plots, fmt)
    return result


def _score(result, plots, fmt):
    from roofbolter_analysis import scoring
    run = scoring.score_bag(result['bag'])
    result['scores'] = run
    result['table'] = scoring.format_table([run], fmt=fmt)
    if plots:
        from roofbolter_analysis import plots as plots_mod
        outdir = os.path.join(result['run_dir'], 'plots')
        result['plots'] = plots_mod.write_figures([run], outdir)


def _parse_set(items):
    out = {}
    for item in items or ():
        name, sep, value = item.partition('=')
        if not sep or not name:
            raise argparse.ArgumentTypeError('--set takes NAME=VALUE, got %r' % item)
        out[name] = value
    return out


def build_parser():
    ap = argparse.ArgumentParser(
        prog='run_scenario',
        description='Run a drilling scenario through plant, controller and recorder nodes, '
                    'then score the bag.')
    ap.add_argument('--controller', default='smc_ineso',
                    help='controller algorithm (default smc_ineso)')
    ap.add_argument('--scenario', default='default',
                    help='packaged scenario name or YAML path (default: default)')
    ap.add_argument('--realtime', action='store_true',
                    help='step on the wall clock at h instead of lockstep simulated time')
    ap.add_argument('--domain', type=int, help='ROS domain id (default: a free one)')
    ap.add_argument('--out', help='run directory (default runs/<time>-<controller>-<pid>)')
    ap.add_argument('--preset', default='hydraulic', choices=('hydraulic', 'paper'))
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
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        params = _parse_set(args.set)
    except argparse.ArgumentTypeError as exc:
        ap.error(str(exc))
    if args.live is not None and not 1 <= args.live <= 65535:
        ap.error('--live takes a TCP port in 1-65535, got %d' % args.live)
    from roofbolter_control.controllers import CONTROLLERS
    if args.controller not in CONTROLLERS:
        ap.error('unknown controller %r; valid: %s' % (args.controller, ', '.join(CONTROLLERS)))
    from roofbolter_control.controllers import ControllerError
    from roofbolter_plant.errors import ParameterError
    from roofbolter_plant.errors import ScenarioError
    if args.live is not None:
        print('run_scenario: live view on ws://localhost:%d (Foxglove WebSocket)' % args.live,
              file=sys.stderr)
    try:
        result = run(controller=args.controller, scenario=args.scenario,
                     realtime=args.realtime, domain=args.domain, out=args.out, params=params,
                     preset=args.preset, seed=args.seed, timeout=args.timeout,
                     quiet=args.quiet, plots=not args.no_plots, fmt=args.format,
                     live=args.live)
    except (ScenarioError, ParameterError, ControllerError) as exc:
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 2
    except LaunchError as exc:
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 1
    print('run: %s on %s, %s mode, domain %s, %d steps in %.1f s'
          % (result['controller'], result['scenario'], result['mode'], result['domain'],
             result['steps'], result['elapsed']))
    if not result['completed']:
        why = result.get('interrupted', 'the scenario did not finish')
        print('run_scenario: incomplete (%s); bag of what ran: %s' % (why, result['bag']),
              file=sys.stderr)
        return 1
    print(result['table'])
    print('bag: %s' % result['bag'])
    if result.get('plots'):
        print('plots: %s' % os.path.dirname(result['plots'][0]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
