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

"""Benchmark: plant and controller on two hosts over a lossy link (issue 19; figures, no asserts).

    bench_net [--scenario default] [--duration T] [--loss 0 1 5]
              [--options best_effort reliable_tuned reliable] [--lockstep-loss 5]

Runs the scenario in real time over the two-host bed (:mod:`roofbolter_analysis.netlab`,
root) once per real-time reader profile (:data:`roofbolter_ros.qos.REALTIME_OPTIONS`,
selected with ``ROOFBOLTER_REALTIME_QOS``; ``reliable_tuned`` also with the Fast DDS profile
``roofbolter_ros.flow.TUNED_PROFILE``) and loss, and prints one row each: steps without a
command, late and stale commands, valve time-outs (the plant's PlantStatus counters), the
final true speed, the datagrams the loss rule dropped and the steps the bag lacks. Then
lockstep at ``--lockstep-loss`` over the bed against one host: the eight indices must be
equal to the last digit (printed), and the wall times.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, Mapping, Optional, Sequence

from roofbolter_analysis import bag as bagmod
from roofbolter_ros import flow
from roofbolter_ros import names
from roofbolter_ros import qos


def option_env(option: str, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """
    Return the environment that selects real-time reader profile ``option``.

    Parameters
    ----------
    option : str
        The reader profile.
    base : mapping, optional
        The environment to start from (default os.environ).
    """
    env = dict(os.environ if base is None else base)
    env[qos.REALTIME_QOS_ENV] = option
    if option == 'reliable_tuned':
        env[flow.PROFILE_ENV] = flow.profile_path(flow.TUNED_PROFILE)
    return env


def final_speed(bag: str) -> float:
    """Return the last true speed (rad/s) in a bag's PlantTruth, or NaN."""
    speed = float('nan')
    topic = names.qualify(names.PLANT_TRUTH, names.NAMESPACE)
    for _, _, _, msg in bagmod.read_bag(bag, topics=[topic]):
        speed = float(msg.speed)
    return speed


def run_cli(out: str, realtime: bool = False, loss: float = 0.0, two_hosts: bool = False,
            scenario: str = 'default', duration: Optional[float] = None,
            env: Optional[Mapping[str, str]] = None, timeout: float = 900.0) -> Dict[str, Any]:
    """
    Run ``run_scenario`` in a fresh process (as a user does); return what its bag says.

    A two-host run needs a process of its own (:func:`roofbolter_analysis.netlab.placement`).

    Parameters
    ----------
    out : str
        The output directory.
    realtime : bool, optional
        Run in real time (else lockstep).
    loss : float, optional
        The datagram loss (%) of the bed.
    two_hosts : bool, optional
        Run over a two-host bed (:mod:`roofbolter_analysis.netlab`).
    scenario : str, optional
        The scenario.
    duration : float, optional
        The run's duration (s; default the scenario's).
    env : mapping, optional
        The process's environment.
    timeout : float, optional
        The time allowed (s).

    Returns
    -------
    dict
        ``code`` (exit status), ``output`` (stdout + stderr), ``wall`` (s), ``bag``,
        ``status`` (the bag's last PlantStatus or None), ``loss`` (the bag's loss account),
        ``counts`` (messages per topic), ``dropped`` (datagrams the loss rule dropped, or
        None), ``total_steps``.
    """
    from roofbolter_analysis import loss as lossmod
    from roofbolter_plant.scenario import Scenario
    cmd = [sys.executable, '-m', 'roofbolter_analysis.launcher', '--quiet', '--no-plots',
           '--scenario', scenario, '--out', out]
    if realtime:
        cmd.append('--realtime')
    if duration is not None:
        cmd += ['--duration', repr(float(duration))]
    if two_hosts:
        cmd += ['--two-hosts', '--loss', repr(float(loss))]
    t0 = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else dict(env), stdin=subprocess.DEVNULL)
    wall = time.monotonic() - t0
    scen = Scenario.load(scenario)
    if duration is not None:
        scen = scen.replace(duration=duration)
    res: Dict[str, Any] = {
        'code': done.returncode, 'output': done.stdout + done.stderr, 'wall': wall,
        'bag': os.path.join(out, 'bag'), 'status': None, 'loss': None, 'counts': {},
        'dropped': None, 'total_steps': scen.total_steps}
    m = re.search(r'the loss rule dropped (\d+)', done.stdout)
    if m:
        res['dropped'] = int(m.group(1))
    if os.path.isdir(res['bag']):
        info = bagmod.bag_info(res['bag'])
        res['loss'] = lossmod.bag_loss(info.custom_data)
        res['counts'] = {t: i.message_count for t, i in info.topics.items()}
        topic = names.qualify(names.PLANT_STATUS, names.NAMESPACE)
        for _, _, _, msg in bagmod.read_bag(res['bag'], topics=[topic]):
            res['status'] = msg
    return res


def realtime_row(option: str, loss: float, out: str, scenario: str = 'default',
                 duration: Optional[float] = None) -> str:
    """
    Run real time over the bed with ``option`` at ``loss`` %; return the table row.

    Parameters
    ----------
    option : str
        The reader profile.
    loss : float
        The datagram loss (%).
    out : str
        The output directory.
    scenario : str, optional
        The scenario.
    duration : float, optional
        The run's duration (s).
    """
    res = run_cli(out, True, loss, True, scenario, duration, env=option_env(option))
    st = res['status']
    total = res['total_steps']
    if st is None:
        return '| %s | %g %% | run failed (status %d): %s |' % (
            option, loss, res['code'], res['output'].strip().splitlines()[-1:])
    lost = res['loss']['total'] if res['loss'] else 0
    missing = st.missing_commands
    return ('| %s | %g %% | %d of %d (%.2f %%) | %d | %d | %d | %.3f | %s | %d |'
            % (option, loss, missing, total, 100.0 * missing / max(total, 1),
               st.late_commands, st.stale_commands, st.timeouts, final_speed(res['bag']),
               res['dropped'], lost))


def _scores(bag: str) -> Any:
    from roofbolter_analysis import scoring
    return scoring.score_bag(bag, allow_gaps=False)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the benchmark; print the figures. Returns 0 (2: bad arguments)."""
    ap = argparse.ArgumentParser(prog='bench_net', description=__doc__.split('\n')[0])
    ap.add_argument('--scenario', default='default')
    ap.add_argument('--duration', type=float, help="run length (s; default the scenario's)")
    ap.add_argument('--loss', type=float, nargs='+', default=[0.0, 1.0, 5.0],
                    help='UDP loss at the controller host (%%), one run each')
    ap.add_argument('--options', nargs='+', default=list(qos.REALTIME_OPTIONS),
                    choices=qos.REALTIME_OPTIONS)
    ap.add_argument('--lockstep-loss', type=float, default=5.0,
                    help='loss of the lockstep comparison (%%; negative: skip it)')
    args = ap.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix='bench_net-')
    print('real time over two hosts, %s scenario%s; chosen profile: %s; %d cores, load '
          'average %.1f at start' % (args.scenario, '' if args.duration is None else
                                     ', %g s' % args.duration, qos.REALTIME_CHOICE,
                                     os.cpu_count() or 0, os.getloadavg()[0]))
    print('| real-time reader QoS | UDP loss | steps without a command | late | stale | '
          'valve timeouts | final speed (rad/s) | datagrams dropped | steps the bag lacks | '
          'load average (1 min) |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    one = run_cli(os.path.join(tmp, 'rt0'), True, 0.0, False, args.scenario, args.duration)
    st = one['status']
    if st is not None:
        print('| one host (%s, shared memory) | - | %d of %d (%.2f %%) | %d | %d | %d | %.3f | '
              '- | %d | %.1f |' % (qos.REALTIME_CHOICE, st.missing_commands,
                                   one['total_steps'],
                                   100.0 * st.missing_commands / max(one['total_steps'], 1),
                                   st.late_commands, st.stale_commands, st.timeouts,
                                   final_speed(one['bag']),
                                   one['loss']['total'] if one['loss'] else 0,
                                   os.getloadavg()[0]), flush=True)
    n = 0
    for option in args.options:
        for loss in args.loss:
            n += 1
            row = realtime_row(option, loss, os.path.join(tmp, 'rt%d' % n), args.scenario,
                               args.duration)
            print('%s %.1f |' % (row, os.getloadavg()[0]), flush=True)
    if args.lockstep_loss >= 0:
        one = run_cli(os.path.join(tmp, 'one'), False, 0.0, False, args.scenario,
                      args.duration)
        two = run_cli(os.path.join(tmp, 'two'), False, args.lockstep_loss, True,
                      args.scenario, args.duration)
        same = False
        if one['code'] == 0 and two['code'] == 0:
            a, b = _scores(one['bag']), _scores(two['bag'])
            same = a.indices == b.indices and a.n == b.n
        print('lockstep, one host: exit %d, wall %.1f s; two hosts at %g %% loss: exit %d, '
              'wall %.1f s, %s datagrams dropped; eight indices %s'
              % (one['code'], one['wall'], args.lockstep_loss, two['code'], two['wall'],
                 two['dropped'], 'EQUAL' if same else 'DIFFERENT'))
        print('final speed: one host %.6f rad/s, two hosts %.6f rad/s'
              % (final_speed(one['bag']), final_speed(two['bag'])))
    print('bags under %s' % tmp)
    return 0


if __name__ == '__main__':
    sys.exit(main())
