"""Benchmarks of the node graph (they print figures and assert nothing).

    python -m roofbolter_analysis.bench_graph lockstep [--scenario default] [--pingpong 5000]
    python -m roofbolter_analysis.bench_graph realtime [--scenario default] [--load N]
                                               [--policies off,on] [--duration T]

``lockstep`` reports the stepping rate against a bare rclpy ping-pong; ``realtime`` the
missing and late commands and the period jitter, per real-time policy.

Details: docs/modules.md, ``roofbolter_analysis.bench_graph``.
"""

import argparse
import contextlib
import os
import re
import signal
import subprocess
import sys
import tempfile
from typing import Any, Dict, Iterator, List, Optional, Sequence

import numpy as np
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import launcher
from roofbolter_analysis import pingpong
from roofbolter_analysis.launch_procs import _stop_with_parent
from roofbolter_ros import names
from roofbolter_ros import realtime as rtpolicy
from roofbolter_study.runconfig import RunConfig

POLICIES = {'off': (0, 'process'), 'on': (rtpolicy.DEFAULT_PRIORITY, 'process'),
            'thread': (rtpolicy.DEFAULT_PRIORITY, 'thread')}
"""Real-time policy name -> (SCHED_FIFO priority, scope) of ``bench_graph realtime``."""

MEAS = names.qualify(names.MEASURED_SPEED)


def _measurement_stamps(path):
    """Return the header stamps (s) of the bag's measurements."""
    return np.array([msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                     for _, _, _, msg in bagmod.read_bag(path, topics=[MEAS])])


def _stepping_wall_time(plant_log):
    """
    Return the wall time (s) the plant stepped: its 'running' to 'scenario finished' lines.

    A lockstep bag's log times are simulated (the recorder runs on /clock), so the wall
    time comes from the plant's log stamps (rclpy's ``[INFO] [<unix s>] [name]: text``).
    """
    with open(plant_log) as f:
        text = f.read()
    start = re.search(r'\[(\d+\.\d+)\] \[[^\]]*\]: running$', text, re.M)
    end = re.search(r'\[(\d+\.\d+)\] \[[^\]]*\]: scenario finished', text)
    if start is None or end is None:
        raise RuntimeError('%s: no running/finished lines to time the run' % plant_log)
    return float(end[1]) - float(start[1])


def bench_lockstep(scenario: str = 'default', controller: str = 'smc_ineso',
                   count: int = 5000) -> Dict[str, Any]:
    """
    Return a dict of the lockstep figures (steps/s, real-time factor, ping-pong rate).

    Parameters
    ----------
    scenario : str, optional
        The scenario's name or file.
    controller : str, optional
        The controller's name.
    count : int, optional
        Ping-pong round trips (count).

    Returns
    -------
    dict
        ``steps`` (count), ``wall`` (s), ``rate`` (steps/s), ``rtf`` (real-time factor),
        ``pingpong`` (round trips/s), ``ratio``, ``total_elapsed`` (s), ``flow_waits``,
        ``flow_every`` (counts), ``flow_waited`` (s).
    """
    with tempfile.TemporaryDirectory(prefix='bench-lockstep-') as tmp:
        result = launcher.run(RunConfig(controller=controller, scenario=scenario), out=tmp,
                              quiet=True, plots=False)
        if not result['completed']:
            raise RuntimeError('the lockstep run did not complete')
        stamps = _measurement_stamps(result['bag'])
        wall = _stepping_wall_time(os.path.join(result['run_dir'], 'plant.log'))
        with open(os.path.join(result['run_dir'], 'plant.log')) as f:
            found = re.search(r'flow control: (\d+) waits for acknowledgements \(every (\d+) '
                              r'steps\), ([0-9.]+) s', f.read())
        waits, every, waited = ((int(found[1]), int(found[2]), float(found[3])) if found
                                else (0, 0, 0.0))
        steps = len(stamps) - 1
        with launcher.reserve_domain() as domain:
            rate_pp = pingpong.measure(count, env=launcher.ros_env(domain))
    rate = steps / wall
    return {'steps': steps, 'wall': wall, 'rate': rate,
            'rtf': (stamps[-1] - stamps[0]) / wall, 'pingpong': rate_pp,
            'ratio': rate / rate_pp, 'total_elapsed': result['elapsed'],
            'flow_waits': waits, 'flow_every': every, 'flow_waited': waited}


@contextlib.contextmanager
def busy_loops(count: int) -> Iterator[List['subprocess.Popen[bytes]']]:
    """
    Run ``count`` busy loops (processes) for the duration of the block; kill them after.

    Parameters
    ----------
    count : int
        How many processes.

    Yields
    ------
    list of subprocess.Popen
        The busy processes.
    """
    procs: List['subprocess.Popen[bytes]'] = []
    try:
        for _ in range(count):
            procs.append(subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                                          stdin=subprocess.DEVNULL, start_new_session=True,
                                          preexec_fn=_stop_with_parent))
        yield procs
    finally:
        for proc in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def bench_realtime(scenario: str = 'default', controller: str = 'smc_ineso', policy: str = 'on',
                   duration: Optional[float] = None) -> Dict[str, Any]:
    """
    Return a dict of the real-time figures (missing, late, jitter) under ``policy``.

    Parameters
    ----------
    scenario : str, optional
        The scenario's name or file.
    controller : str, optional
        The controller's name.
    policy : str, optional
        A key of :data:`POLICIES`.
    duration : float, optional
        Run length (s; default the scenario's).

    Returns
    -------
    dict
        ``steps`` (count), ``period`` (s), ``missing`` and ``late`` (fractions of the steps),
        ``timeouts`` (count), ``jitter_p50``, ``jitter_p99``, ``jitter_max`` and
        ``longest_gap`` (s), ``policy``, ``completed``, ``problems``, ``verdict``.
    """
    priority, scope = POLICIES[policy]
    old = os.environ.get(rtpolicy.SCOPE_ENV)
    os.environ[rtpolicy.SCOPE_ENV] = scope        # the nodes' environment (ros_env)
    try:
        with tempfile.TemporaryDirectory(prefix='bench-realtime-') as tmp:
            result = launcher.run(RunConfig(controller=controller, scenario=scenario,
                                            mode='realtime', duration=duration),
                                  out=tmp, quiet=True, plots=False,
                                  realtime_priority=priority)
            status = result['status']
            if status is None:
                raise RuntimeError('the real-time run left no PlantStatus: %s'
                                   % '; '.join(result['problems']))
            stamps = _measurement_stamps(result['bag'])
    finally:
        if old is None:
            os.environ.pop(rtpolicy.SCOPE_ENV, None)
        else:
            os.environ[rtpolicy.SCOPE_ENV] = old
    steps = int(status.step)
    period = float(status.period)
    jitter = np.abs(np.diff(stamps) - period)
    return {'steps': steps, 'period': period, 'missing': status.missing_commands / steps,
            'late': status.late_commands / steps, 'timeouts': status.timeouts,
            'jitter_p50': float(np.percentile(jitter, 50)),
            'jitter_p99': float(np.percentile(jitter, 99)),
            'jitter_max': float(jitter.max()), 'policy': policy,
            'longest_gap': int(status.longest_missing_run) * period,
            'completed': result['completed'], 'problems': result['problems'],
            'verdict': result['verdict'].word if result.get('verdict') else '?'}


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``bench_graph lockstep|realtime|all [...]``: print the figures.

    Parameters
    ----------
    argv : sequence of str, optional
        The command line after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(prog='bench_graph', description=__doc__.splitlines()[0])
    ap.add_argument('which', choices=('lockstep', 'realtime', 'all'))
    ap.add_argument('--scenario', default='default')
    ap.add_argument('--controller', default='smc_ineso')
    ap.add_argument('--pingpong', type=int, default=5000, help='ping-pong round trips')
    ap.add_argument('--load', type=int, default=0, metavar='N',
                    help='realtime: run N busy loops beside the runs (default 0)')
    ap.add_argument('--policies', default='off,on',
                    help='realtime: comma-separated policies, of %s (default off,on)'
                         % ', '.join(POLICIES))
    ap.add_argument('--duration', type=float, metavar='T',
                    help="realtime: run length (s; default the scenario's)")
    args = ap.parse_args(argv)
    policies = [p for p in args.policies.split(',') if p]
    if not policies or any(p not in POLICIES for p in policies):
        ap.error('--policies takes a comma-separated list of %s' % ', '.join(POLICIES))
    if not 0 <= args.load <= 64:
        ap.error('--load must be in [0, 64], got %d' % args.load)
    if args.which in ('lockstep', 'all'):
        r = bench_lockstep(args.scenario, args.controller, args.pingpong)
        print('lockstep %s/%s with flow control: %d steps in %.2f s wall = %.0f steps/s, '
              'real-time factor %.2f' % (args.scenario, args.controller, r['steps'], r['wall'],
                                         r['rate'], r['rtf']))
        print('flow control: %d waits for acknowledgements (every %d steps), %.3f s in all'
              % (r['flow_waits'], r['flow_every'], r['flow_waited']))
        print('bare rclpy ping-pong: %.0f round trips/s; lockstep / ping-pong = %.0f%%'
              % (r['pingpong'], 100 * r['ratio']))
        print('whole run incl. start-up, drain and shut-down: %.1f s' % r['total_elapsed'])
    if args.which in ('realtime', 'all'):
        print('realtime %s/%s beside %d busy loop(s) on %d cores, policies %s'
              % (args.scenario, args.controller, args.load, os.cpu_count() or 0,
                 ', '.join(policies)), flush=True)
        with busy_loops(args.load):
            for policy in policies:
                r = bench_realtime(args.scenario, args.controller, policy, args.duration)
                print('policy %-6s h = %g s: %d steps; missing commands %.3f%%, late %.3f%%, '
                      'timeouts %d, longest gap %.1f ms; period jitter |dt - h|: median '
                      '%.1f us, p99 %.1f us, max %.1f us; verdict %s%s'
                      % (policy, r['period'], r['steps'], 100 * r['missing'], 100 * r['late'],
                         r['timeouts'], 1e3 * r['longest_gap'], 1e6 * r['jitter_p50'],
                         1e6 * r['jitter_p99'], 1e6 * r['jitter_max'], r['verdict'],
                         '' if r['completed'] else ' (incomplete: %s)'
                         % '; '.join(r['problems'])), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
