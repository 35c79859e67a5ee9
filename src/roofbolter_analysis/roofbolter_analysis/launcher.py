"""Run one full scenario through the real node graph: plant, controller and recorder.

    run_scenario [--controller smc_ineso] [--scenario default] [--realtime] [--domain N]
                 [--out DIR] [--plots | --no-plots] [--format markdown|csv|json]
                 [--set NAME=VALUE ...] [--preset hydraulic|paper] [--seed N] [--quiet]
                 [--noise-std S] [--duration T] [--design-config FILE] [--force]
                 [--live [PORT]]

The controller preset defaults to the scenario's (``preset`` in its file: ``paper`` for the
reduced-model scenario ``paper``, ``hydraulic`` for the others); the paper preset is the only
one a reduced (Eq. 11, paper units) scenario runs with, and it is refused on the hydraulic
plant unless ``--force`` (roofbolter_control.presets.check_preset_for_model).
``--noise-std`` (rad/s) and ``--duration`` (s) replace the scenario's values (the plant
node's parameters of the same names); ``--design-config`` is the nominal hydraulic parameter
file the controller's gains are designed from (default: the scenario's, the true plant).

What it does, in order:

1. picks a ROS domain that no other run of ours uses (a lock file per domain id under the
   temp directory, ids 1-101, the range that is safe with default ports) unless ``--domain``
   is given, and sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: two runs on one machine
   never hear each other;
2. starts the recorder, the controller and the plant as separate processes, each in its own
   process group (so a Ctrl-C reaches the launcher only and the stop order stays ours); the
   plant waits for both subscribers of its measurement before step 0; the controller gets
   the scenario's period as ``-p h:=<period>`` and the ``--set`` values, typed by the YAML 1.2
   rules of the scenario files (``k=1e-3`` is the float 0.001);
3. follows the plant's status (a progress bar on a terminal) until the recorder, which stops
   by itself once the plant reported FINISHED and it holds every step (or the topics went
   quiet), has closed the bag;
4. stops the plant and the controller (SIGINT, then SIGKILL after a grace period: no
   orphans), decides from facts that cannot race whether the run is complete, scores the
   bag, prints the table of the eight indices and where the bag and the plots are.

Complete means: not interrupted, every node exited with status 0, the bag is readable, its
last PlantStatus is ``PlantStatus.STATE_FINISHED`` at the scenario's last step, and the
recorder's loss account (``loss`` module) shows every per-step topic with every step
0..total_steps (``total_steps + 1`` messages each). A run that finished but lost messages is
scored anyway: its table says INCOMPLETE with the count, and the exit status is 1
(``lost_steps`` in the result: the steps the scored bag lacks).

``--live`` also starts the ``live_view`` node (a Foxglove WebSocket on ws://localhost:8765,
or PORT) beside the run; the plant then waits for its measurement subscription too, so the
view has the run from step 0.

The run directory also holds ``parameters.yaml`` (scenario, plant and the controller's gains
as the node builds them, with ``h`` and the ``--set`` overrides) and each node's log.

Ctrl-C (or SIGTERM) at any moment, from the first line of ``main`` on, stops the plant and
the controller first and the recorder last (the signal only sets a flag that every stage
checks), so the bag is complete and readable for what ran. An OS error on the output
directory (disk full) is one line naming the file and the error. The exit status is 0 when
the scenario ran to its end with nothing lost and the bag was scored, 1 when it did not
(interrupted, a node failed, loss, time out, disk full), 2 for bad arguments.
"""

import signal

_EARLY = []
"""Signals caught before :func:`main` installed its handlers (``python -m`` start-up)."""
if __name__ == '__main__':
    # python -m roofbolter_analysis.launcher: a Ctrl-C during the imports below stops the run
    # too (also when the shell started us with SIGINT ignored, as for a background job)
    for _sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_sig, lambda signum, frame: _EARLY.append(signum))

import argparse  # noqa: E402, I100 (the early handlers come first)
import collections  # noqa: E402
import contextlib  # noqa: E402
import fcntl  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

DOMAIN_RANGE = range(1, 102)
"""ROS domain ids the launcher picks from (the ids safe with default ports)."""

GRACE = 5.0
"""Seconds a child gets after SIGINT before SIGKILL (s)."""


class LaunchError(RuntimeError):
    """A run could not be started or did not complete."""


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
    from roofbolter_plant import flow
    flow.use_profile(env)          # prompt acknowledgements for the lockstep flow control
    return env


def node_command(module, args=()):
    """Command line of a node run with this interpreter: ``python -m module args``."""
    return [sys.executable, '-m', module] + list(args)


def _stop_with_parent():
    """In the child, before exec: get SIGTERM when the launcher dies (even by SIGKILL).

    Linux ``prctl(PR_SET_PDEATHSIG)``; elsewhere nothing (the launcher's own stop still
    applies). The node then stops as on any SIGTERM: bag closed, publishers flushed.
    """
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Child:
    """A node process in its own process group, with its output in a log file.

    The last lines of its stderr are also kept in memory (``errors``), read by a thread: on a
    full disk the log file cannot hold them, and the launcher still names the cause.
    """

    def __init__(self, name, cmd, env, logdir):
        self.name = name
        self.log_path = os.path.join(logdir, name + '.log')
        self._log = open(self.log_path, 'wb')
        self.errors = collections.deque(maxlen=40)
        self.proc = subprocess.Popen(cmd, env=env, stdout=self._log, stderr=subprocess.PIPE,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=_stop_with_parent)
        self._reader = threading.Thread(target=self._read_errors, daemon=True)
        self._reader.start()

    def _read_errors(self):
        for line in self.proc.stderr:
            self.errors.append(line.decode(errors='replace').rstrip('\n'))
            with contextlib.suppress(OSError, ValueError):
                self._log.write(line)
                self._log.flush()

    def poll(self):
        return self.proc.poll()

    def signal(self, signum):
        """Send ``signum`` to the child's process group (if it still runs)."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signum)

    def stop(self, grace=GRACE):
        """SIGINT, then SIGKILL after ``grace`` s; returns the exit code."""
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.proc.wait()
        self._reader.join(grace)
        with contextlib.suppress(OSError):
            self._log.close()
        return self.proc.returncode

    def error_line(self, prefix):
        """Return the last stderr line starting with ``prefix`` (without it), or None."""
        for line in reversed(self.errors):
            if line.startswith(prefix):
                return line[len(prefix):].strip()
        return None

    def tail(self, lines=15):
        try:
            with open(self.log_path, 'rb') as f:
                return b''.join(f.readlines()[-lines:]).decode(errors='replace')
        except OSError:
            return '\n'.join(list(self.errors)[-lines:])


class _StopFlag:
    """
    Set by SIGINT/SIGTERM; every stage of :func:`run` checks it (the wait loop every 0.1 s).

    A flag rather than an exception, so nothing is raised inside rclpy or subprocess code.
    """

    def __init__(self):
        self.name = None

    def raise_flag(self, signum, frame=None):
        self.name = signal.Signals(signum).name

    def install(self):
        """Make SIGINT and SIGTERM set this flag; return the previous handlers."""
        return {s: signal.signal(s, self.raise_flag) for s in (signal.SIGINT, signal.SIGTERM)}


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
        if msg.state == PlantStatus.STATE_FINISHED:
            latest['finished'] = True      # for the progress bar and the drain limit only
        latest['state'] = msg.state
        latest['step'] = msg.step
        latest['total'] = msg.total_steps
        latest['msg'] = msg

    node.create_subscription(PlantStatus, ros_common.STATUS_TOPIC, on_status,
                             ros_common.latched_qos())
    return rclpy, node, latest


STEP_TOPICS = ('/roofbolter/measured_speed', '/roofbolter/valve_command',
               '/roofbolter/plant_truth', '/roofbolter/controller_state', '/clock')
"""The per-step topics a complete bag holds total_steps + 1 messages of."""


def _ros_arg(name, value):
    """Format a typed ``--set`` value for ``-p name:=value`` (a float stays a float)."""
    from roofbolter_control.controllers import INTEGER_PARAMS
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if name in INTEGER_PARAMS and isinstance(value, int):
        return str(value)
    if isinstance(value, (int, float)):
        return repr(float(value))
    return str(value)


def typed_params(params):
    """Type ``--set`` values (str) by the YAML 1.2 rules of the scenario files."""
    from roofbolter_plant._yamlio import parse_value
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


def run(controller='smc_ineso', scenario='default', realtime=False, domain=None, out=None,
        params=None, preset=None, seed=None, timeout=None, quiet=False, plots=True,
        fmt='markdown', stop=None, noise_std=None, duration=None, design_config=None,
        force=False, live=None):
    """
    Run a scenario through the node graph and score its bag.

    ``preset`` None takes the scenario's (:func:`resolve_preset`, ``force`` as there);
    ``noise_std`` (rad/s) and ``duration`` (s) replace the scenario's when given;
    ``design_config`` is the hydraulic parameter file the controller is designed from
    (default the scenario's). ``live``: a TCP port: serve the run on a Foxglove WebSocket
    there (the ``live_view`` node).

    Return a dict with ``completed`` (bool, see the module docstring), ``bag``, ``run_dir``,
    ``scores`` (the scoring Run or None), ``table`` (str), ``elapsed`` (s), ``steps``,
    ``domain``, ``status`` (the bag's last PlantStatus), ``loss`` (the bag's loss account,
    ``loss.bag_loss``), ``lost_steps`` (steps 0..total_steps the scored bag lacks),
    ``problems`` (why it is not complete; empty when it is) and
    ``interrupted`` (the signal's name) when stopped. ``stop`` is the flag the caller's
    signal handlers set (default: handlers are installed for the call). Raises
    :class:`LaunchError` when a node fails or the run times out, :class:`Interrupted` when
    stopped before any node started, OSError when the run directory cannot be written.
    """
    own = stop is None
    stop = stop or _StopFlag()
    old = stop.install() if own else {}
    try:
        return _run(controller, scenario, realtime, domain, out, params, preset, seed,
                    timeout, quiet, plots, fmt, stop, noise_std, duration, design_config,
                    force, live)
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _run(controller, scenario, realtime, domain, out, params, preset, seed, timeout, quiet,
         plots, fmt, stop, noise_std=None, duration=None, design_config=None, force=False,
         live=None):
    from roofbolter_plant.scenario import Scenario

    scen = Scenario.load(scenario)          # validate before starting anything
    if noise_std is not None or duration is not None:
        scen = scen.replace(noise_std=noise_std, duration=duration)
    preset = resolve_preset(scen, preset, force)
    typed = typed_params(params)
    design_params = None
    if design_config:
        from roofbolter_plant.hydraulics import load_params
        design_params = load_params(design_config)
    _check(stop)
    stamp = time.strftime('%Y%m%d-%H%M%S')
    run_dir = os.path.abspath(out or os.path.join('runs', '%s-%s-%d' % (stamp, controller,
                                                                        os.getpid())))
    bag_path = os.path.join(run_dir, 'bag')
    mode = 'realtime' if realtime else 'lockstep'
    plant_args = ['--ros-args', '-p', 'scenario:=%s' % (scen.source or scenario),
                  '-p', 'mode:=%s' % mode,
                  '-p', 'min_subscribers:=%d' % (2 if live is None else 3),
                  '-p', 'min_recorders:=1']
    if seed is not None:
        plant_args += ['-p', 'seed:=%d' % seed]
    if noise_std is not None:
        plant_args += ['-p', 'noise_std:=%r' % float(noise_std)]
    if duration is not None:
        plant_args += ['-p', 'duration:=%r' % float(duration)]
    # the controller's step size is the scenario's: one source for h
    gains = dict(typed, h=float(scen.period))
    # min_subscribers: the plant and controller writers wait until the recorder matched them
    ctrl_args = ['--ros-args', '-p', 'algorithm:=%s' % controller, '-p', 'preset:=%s' % preset,
                 '-p', 'plant_model:=%s' % scen.model, '-p', 'min_subscribers:=1']
    if force:
        ctrl_args += ['-p', 'force_preset:=true']
    design = design_config or scen.hydraulics
    if design:
        ctrl_args += ['-p', 'design_config:=%s' % os.path.abspath(design)]
    for name, value in gains.items():
        ctrl_args += ['-p', '%s:=%s' % (name, _ros_arg(name, value))]
    from roofbolter_analysis.compare import write_parameters
    os.makedirs(run_dir, exist_ok=True)
    write_parameters(os.path.join(run_dir, 'parameters.yaml'), scen, scen.params,
                     [controller], preset, overrides=gains, design=design_params)
    _check(stop)
    if timeout is None:
        per_step = scen.period if realtime else 0.02
        timeout = 60.0 + scen.total_steps * per_step
    result = {'completed': False, 'bag': bag_path, 'run_dir': run_dir, 'scores': None,
              'table': '', 'elapsed': 0.0, 'steps': 0, 'domain': None, 'mode': mode,
              'controller': controller, 'scenario': scen.name, 'status': None, 'loss': None,
              'problems': [], 'total_steps': scen.total_steps, 'lost_steps': 0}
    children = []
    codes = {}
    monitor = None
    progress = Progress(not quiet)
    try:
        with reserve_domain(domain) as dom:
            result['domain'] = dom
            env = ros_env(dom)
            _check(stop)
            if live is not None:
                children.append(Child('live_view', node_command(
                    'roofbolter_analysis.live_view', ['--ros-args', '-p', 'port:=%d' % live]),
                    env, run_dir))
            recorder = Child('recorder', node_command('roofbolter_analysis.recorder_node',
                                                      ['-o', bag_path]), env, run_dir)
            children.append(recorder)
            if stop.name is None:
                children.append(Child(
                    'controller', node_command('roofbolter_control.controller_node',
                                               ctrl_args), env, run_dir))
            if stop.name is None:
                children.append(Child('plant', node_command('roofbolter_plant.plant_node',
                                                            plant_args), env, run_dir))
            if stop.name is None:
                monitor = _status_reader(dom)
            t0 = time.monotonic()
            finished_seen = None
            while stop.name is None:
                rclpy, mon, latest = monitor
                rclpy.spin_once(mon, timeout_sec=0.1)
                progress.show(latest.get('step', 0), latest.get('total', 0), t0)
                for child in children:
                    code = child.poll()
                    if code is not None and child is not recorder:
                        raise LaunchError('%s exited with status %d before the scenario '
                                          'ended:\n%s' % (child.name, code, child.tail()))
                if recorder.poll() is not None:
                    break
                now = time.monotonic()
                if latest.get('finished') and finished_seen is None:
                    finished_seen = now
                if finished_seen is not None and now - finished_seen > DRAIN_LIMIT:
                    recorder.signal(signal.SIGINT)   # it closes the bag with what it has
                if now - t0 > timeout:
                    raise LaunchError('time out after %.0f s (step %s of %s)'
                                      % (timeout, latest.get('step'), latest.get('total')))
            result['elapsed'] = time.monotonic() - t0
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
            codes[child.name] = child.stop()
        if monitor is not None:
            monitor[1].destroy_node()
            monitor[0].try_shutdown()
    recorder_error = children[0].error_line('recorder: error:') if children else None
    if recorder_error:
        raise LaunchError('recorder: ' + recorder_error)
    _judge(result, scen, codes)
    if os.path.isdir(bag_path) and result['status'] is not None and stop.name is None:
        _score(result, plots and stop.name is None, fmt, scen.total_steps + 1)
    if stop.name is not None:
        result['interrupted'] = stop.name
        result['completed'] = False
    return result


DRAIN_LIMIT = 30.0
"""After the monitor saw FINISHED, the recorder gets this long to stop by itself (s)."""


def _judge(result, scen, codes):
    """Decide ``completed`` from the facts: exit codes, the bag's last status and counts."""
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
    status = None
    if '/roofbolter/plant_status' in info.topics:
        for _, _, _, msg in bagmod.read_bag(result['bag'], topics=['/roofbolter/plant_status']):
            status = msg
    result['status'] = status
    result['steps'] = int(status.step) if status is not None else 0
    if status is None or status.state != PlantStatus.STATE_FINISHED:
        problems.append('the plant did not report FINISHED (last status step %s of %d)'
                        % (None if status is None else status.step, scen.total_steps))
    elif status.step != scen.total_steps:
        problems.append('FINISHED at step %d, the scenario has %d'
                        % (status.step, scen.total_steps))
    if account['total']:
        problems.append('INCOMPLETE: ' + lossmod.describe(account))
    for topic in STEP_TOPICS:
        if topic == '/clock' and result['mode'] == 'realtime':
            continue                       # real time runs on the wall clock: no /clock
        count = info.topics[topic].message_count if topic in info.topics else 0
        if count < scen.total_steps + 1:
            problems.append('%s holds %d of %d messages' % (topic, count,
                                                            scen.total_steps + 1))
    result['completed'] = not problems


def _score(result, plots, fmt, expected=None):
    """Score the bag into ``result``; ``expected``: the steps a whole bag holds (count)."""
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
    ap.add_argument('--preset', choices=('hydraulic', 'paper'),
                    help="controller gain preset (default: the scenario's, e.g. paper for "
                         '--scenario paper, hydraulic for the others)')
    ap.add_argument('--noise-std', type=float, metavar='S',
                    help="measurement noise std (rad/s, the scenario's units; default the "
                         "scenario's)")
    ap.add_argument('--duration', type=float, metavar='T',
                    help="run length (s, a whole number of periods; default the scenario's)")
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
    return ap


def _os_error(exc):
    """One line for an OS error: the file and the error text."""
    where = exc.filename or ''
    text = exc.strerror or str(exc)
    return '%s: %s' % (where, text) if where else text


def main(argv=None):
    stop = _StopFlag()
    old = stop.install()       # first: a Ctrl-C at any moment stops the run
    if _EARLY:
        stop.raise_flag(_EARLY[0])
    try:
        return _main(argv, stop)
    except KeyboardInterrupt:  # a signal before the handlers (interpreter start-up)
        print('run_scenario: interrupted', file=sys.stderr)
        return 1
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _main(argv, stop):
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
                     quiet=args.quiet, plots=not args.no_plots, fmt=args.format, stop=stop,
                     noise_std=args.noise_std, duration=args.duration,
                     design_config=args.design_config, force=args.force,
                     live=args.live)
    except (ScenarioError, ParameterError, ControllerError, PresetMismatchError) as exc:
        if stop.name is not None:
            print('run_scenario: interrupted (%s)' % stop.name, file=sys.stderr)
            return 1
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 2
    except LaunchError as exc:
        print('run_scenario: error: %s' % exc, file=sys.stderr)
        return 1
    except OSError as exc:
        print('run_scenario: error: %s' % _os_error(exc), file=sys.stderr)
        return 1
    print('run: %s on %s, %s mode, domain %s, %d of %d steps in %.1f s'
          % (result['controller'], result['scenario'], result['mode'], result['domain'],
             result['steps'], result['total_steps'], result['elapsed']))
    if result['table']:
        print(result['table'])
    if not result['completed']:
        why = '; '.join(result['problems']) or 'the scenario did not finish'
        where = ('bag of what ran: %s' % result['bag'] if os.path.isdir(result['bag'])
                 else 'no bag')
        print('run_scenario: incomplete (%s); %s' % (why, where), file=sys.stderr)
        return 1
    print('bag: %s' % result['bag'])
    if result.get('plots'):
        print('plots: %s' % os.path.dirname(result['plots'][0]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
