"""Batch runs without ROS: a controller against the plant session, as the node graph runs it.

    python -m roofbolter_study.batch [--scenario default] [--controllers a,b]
        [--preset hydraulic|paper] [--force] [--seed N] [--design-config YAML]
        [--plant-config YAML] [--input-delay S] [--valve-time-constant S]
        [--format markdown|csv|json]

:func:`run_in_process` is the lockstep loop of the node graph in a plain loop: the same
:class:`roofbolter_plant.session.PlantSession` (seeded noise, step-indexed setpoints, command
validation), the same step logic (:class:`roofbolter_control.stepper.Stepper`, dt from the
stamps k h) and the same controller core designed for the scenario's period, so its currents
equal the ones a lockstep run records, bit for bit (``test/test_launcher.py`` checks it).

Details: docs/modules.md, ``roofbolter_study.batch``.
"""

import argparse
import json
import math
import os
import sys
from typing import Any
from typing import Dict
from typing import List
from typing import Mapping
from typing import Optional
from typing import Sequence
from typing import Tuple
from typing import Union

import numpy as np
from roofbolter_plant.scenario import Scenario
from roofbolter_study.indices import compute_indices
from roofbolter_study.indices import INDICES
from roofbolter_study.runconfig import PresetMismatchError
from roofbolter_study.runconfig import ResolvedRun
from roofbolter_study.runconfig import RunConfig

#: Keys of the index table, in order: the paper's eight (the clipped share follows them).
INDEX_KEYS = INDICES


def run_in_process(name: str, scenario: 'Scenario', *, preset: str = 'hydraulic',
                   params: Optional[dict] = None, design: Any = None,
                   seed: Optional[int] = None,
                   signals: Sequence[str] = ()) -> dict:
    """
    Run controller ``name`` on ``scenario`` as the lockstep node graph does; return arrays.

    The loop is :meth:`roofbolter_plant.session.PlantSession.run` (the project's one
    in-process loop); each step goes through :class:`roofbolter_control.stepper.Stepper`
    with the integer-ns stamps ``k h`` of a lockstep plant, as the node runs it.  The
    controller is designed for the scenario's period (``h`` = ``scenario.period``).

    Parameters
    ----------
    name : str
        Controller name (``roofbolter_control.registry.CONTROLLERS``).
    scenario : Scenario
        The scenario the plant runs.
    preset : str, optional
        Gain preset, 'hydraulic' or 'paper'.
    params : dict, optional
        Controller parameter overrides.
    design : dict, HydraulicParams or path, optional
        Plant parameters the controller is designed from (a YAML path is loaded); None =
        the scenario's own (``scenario.params``), i.e. design plant = true plant.
    seed : int, optional
        Noise seed; None = the scenario's.
    signals : sequence of str, optional
        Further controller components (``Controller.components`` keys, e.g. 'f_hat',
        'x4_hat') to record per step, as arrays under the same keys.

    Returns
    -------
    dict
        ``t`` (s), ``current`` (A, commanded), ``u`` (A, before dead-zone compensation),
        ``e`` (x_d1 - true speed, rad/s), ``speed`` (true speed at t_k, rad/s),
        ``saturated`` (bool), ``observer_gain`` (-) and the ``signals``, all per step
        k = 0 .. total_steps - 1 (at t_k, before step k is integrated); ``final_speed``
        (rad/s, after the last step), and ``last``: the same quantities (scalars) at step
        N = total_steps, which the graph also runs (the plant publishes measurement N, the
        controller answers it, nothing integrates it) and its bag holds, so :func:`indices`
        scores steps 0..N as ``score`` does; ``counters``: the Stepper's counters over steps
        0..N (:mod:`roofbolter_control.stepper`) and ``divergences``, ``divergence``: the
        core's resets after a failed step and the first reason (None).

    Raises
    ------
    ValueError
        An ``h`` in ``params`` that differs from the scenario period (the node refuses
        such a plant), or bad controller parameters.
    """
    from roofbolter_control.factory import make_controller
    from roofbolter_control.stepper import Stepper
    from roofbolter_plant.session import PlantSession

    if isinstance(design, (str, os.PathLike)):
        from roofbolter_plant.hydraulics import load_params
        design = load_params(design)
    session = PlantSession(scenario, seed=seed)
    design = scenario.params if design is None else design
    h = scenario.period
    ctrl = make_controller(name, params=dict(params or {}, h=(params or {}).get('h', h)),
                           preset=preset, plant=design)
    stepper = Stepper(ctrl, design.speed_max)
    stepper.plant_status(0, h)
    if stepper.refusing:
        raise ValueError('controller h = %r s differs from the scenario period %r s'
                         % (stepper.h, h))
    for step, speed in session.setpoint_changes():
        stepper.setpoint(step, float(speed), 'scenario')

    n = scenario.total_steps
    keys = ('current', 'u', 'e', 'speed', 'saturated', 'observer_gain') + tuple(
        k for k in signals if k not in ('current', 'u', 'e', 'speed', 'saturated',
                                        'observer_gain'))
    out: dict = {k: np.zeros(n + 1, dtype=bool if k == 'saturated' else float) for k in keys}
    extra = keys[6:]

    def answer(s):
        stamp = int(round(s.k * h * 1e9))        # ns, as roofbolter_ros.node.stamp_from_seconds
        reply: Any = stepper.measurement(0, s.k, stamp, s.measured)   # lockstep: answered
        return reply.current

    def observe(s, current):
        k = s.k
        comps = ctrl.components
        speed = s.plant.speed
        out['current'][k] = current
        out['u'][k] = comps['u']
        out['e'][k] = comps['x_d1'] - speed
        out['speed'][k] = speed
        out['saturated'][k] = comps['saturated']
        out['observer_gain'][k] = comps['observer_gain']
        for key in extra:
            out[key][k] = comps[key]
        return False

    session.run(answer, observe)
    out['final_speed'] = session.plant.speed
    last = {'t': n * h}
    for key in keys:
        last[key] = out[key][n]
        out[key] = out[key][:n]
    last['saturated'] = bool(last['saturated'])
    out['t'] = np.arange(n) * h
    out['last'] = last
    out['counters'] = dict(stepper.counters)
    out['divergences'] = ctrl.divergences
    out['divergence'] = ctrl.divergence
    return out


def run_config(config: RunConfig, *, resolved: Optional[ResolvedRun] = None,
               signals: Sequence[str] = ()) -> dict:
    """
    Run ``config`` as the lockstep node graph does (:func:`run_in_process`); return arrays.

    Parameters
    ----------
    config : RunConfig
        The run (controller, scenario, preset, gains, plant overrides, seed; the mode is
        lockstep whatever ``config.mode``).
    resolved : ResolvedRun, optional
        ``config.resolve()`` when the caller has it (its controller is not used: a batch
        of controllers on one scenario resolves once).
    signals : sequence of str, optional
        Further controller components to record (as in :func:`run_in_process`).

    Returns
    -------
    dict
        What :func:`run_in_process` returns.

    Raises
    ------
    roofbolter_plant.errors.ScenarioError, roofbolter_plant.errors.ParameterError
        The run does not fit its scenario (:meth:`RunConfig.resolve`).
    roofbolter_study.runconfig.PresetMismatchError
        The preset cannot drive the scenario's plant model.
    """
    r = config.resolve() if resolved is None else resolved
    return run_in_process(config.controller, r.scenario, preset=r.preset, params=r.gains,
                          design=r.design, seed=config.seed, signals=signals)


def not_answered(result: Dict[str, Any]) -> str:
    """
    Return a one-line reason when some step of ``result`` was not an ordinary update, else ''.

    A step the core could not complete (it reset itself and held the last current) or a
    measurement it rejected makes the run's indices not the controller's: the caller reports
    the run as diverged.

    Parameters
    ----------
    result : dict
        What :func:`run_in_process` returned (its ``counters`` and ``divergence``).

    Returns
    -------
    str
        The reason ('' when every measurement was an ordinary update).
    """
    c = result['counters']
    bad = {k: c[k] for k in ('diverged', 'rejected', 'stale', 'jumps', 'refused', 'repeats')
           if c[k]}
    if not bad and c['updates'] == c['measurements']:
        return ''
    text = ', '.join('%s %d' % kv for kv in sorted(bad.items()))
    if result.get('divergence'):
        text += ' (first: %s)' % result['divergence']
    return '%d of %d steps not updated: %s' % (c['measurements'] - c['updates'],
                                               c['measurements'], text)


def indices(result: dict) -> dict:
    """
    Return the eight indices of a run and ``clipped``.

    Parameters
    ----------
    result : dict
        A :func:`run_in_process` result (or a :func:`roofbolter_study.reduced_loop.
        run_closed_loop` one: arrays ``t``, ``e``, ``u``, ``saturated``).

    Returns
    -------
    dict
        :func:`roofbolter_study.indices.compute_indices` of (t, e, u) over steps 0..N
        (with ``result['last']`` when present: the samples a lockstep bag holds), the same
        function that scores bags, and ``clipped``: the fraction of those steps with u
        clipped.
    """
    cols = {k: np.asarray(result[k]) for k in ('t', 'e', 'u', 'saturated')}
    last = result.get('last')
    if last is not None:
        cols = {k: np.append(v, last[k]) for k, v in cols.items()}
    m = compute_indices(cols['t'], cols['e'], cols['u'])
    m['clipped'] = float(np.mean(cols['saturated']))
    return m


def format_rows(rows: Mapping[str, Mapping[str, float]], fmt: str = 'markdown') -> str:
    """
    Format ``{controller: {index: value}}`` as 'markdown', 'csv' or 'json' text.

    Markdown and CSV: one row per controller, the eight indices (4 decimals in Markdown,
    full precision in CSV) and ``clipped`` (percent in Markdown, fraction in CSV); JSON: an
    object keyed by controller name, then index name (``clipped`` a fraction); NaN -> null.

    Parameters
    ----------
    rows : mapping
        ``{controller: {index: value}}``.
    fmt : str, optional
        ``'markdown'``, ``'csv'`` or ``'json'``.
    """
    keys = INDEX_KEYS + ('clipped',)
    if fmt == 'json':
        def clean(v):
            return None if not math.isfinite(v) else v
        return json.dumps({name: {k: clean(m[k]) for k in keys} for name, m in rows.items()},
                          indent=2) + '\n'
    if fmt == 'csv':
        lines = ['controller,' + ','.join(keys)]
        for name, m in rows.items():
            lines.append(name + ',' + ','.join(repr(float(m[k])) for k in keys))
        return '\n'.join(lines) + '\n'
    if fmt == 'markdown':
        lines = ['| controller | ' + ' | '.join(INDEX_KEYS) + ' | u clipped |',
                 '| --- |' + ' ---: |' * (len(INDEX_KEYS) + 1)]
        for name, m in rows.items():
            lines.append('| %s | %s | %.1f %% |' % (
                name, ' | '.join('%.4f' % m[k] for k in INDEX_KEYS), 100.0 * m['clipped']))
        return '\n'.join(lines) + '\n'
    raise ValueError('unknown format %r: use markdown, csv or json' % (fmt,))


def with_plant_config(scenario: Scenario, path: Union[str, 'os.PathLike[str]']) -> Scenario:
    """
    Return ``scenario`` with its true plant read from the hydraulic file ``path``.

    Parameters
    ----------
    scenario : Scenario
        A hydraulic-model scenario.
    path : str or os.PathLike
        The hydraulic parameter file of the true plant (SI units).

    Returns
    -------
    Scenario
        The copy (validated again).

    Raises
    ------
    roofbolter_plant.errors.ScenarioError
        The file or one of its values is bad.
    """
    return scenario.replace(hydraulics=os.path.abspath(os.fspath(path)))


class BatchError(Exception):
    """Bad input of the batch command (one line, exit status 2)."""


def _parser():
    from roofbolter_control.registry import CONTROLLERS

    ap = argparse.ArgumentParser(prog='batch', description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='default', help='packaged scenario name or YAML path')
    ap.add_argument('--controllers', default=','.join(CONTROLLERS),
                    help='comma-separated controller names (default: all nine)')
    ap.add_argument('--preset', choices=('hydraulic', 'paper'), default=None,
                    help="gain preset (default: the scenario's, 'hydraulic' for the drilling "
                         "scenarios, 'paper' for scenario paper)")
    ap.add_argument('--force', action='store_true',
                    help="run preset 'paper' on a hydraulic-model scenario anyway")
    ap.add_argument('--seed', type=int, default=None,
                    help="measurement noise seed (default: the scenario's)")
    ap.add_argument('--design-config', default=None, metavar='YAML',
                    help='nominal hydraulic parameter file the controllers are designed from '
                         "(default: the scenario's plant file)")
    ap.add_argument('--plant-config', default=None, metavar='YAML',
                    help='hydraulic parameter file the plant simulates (default: the '
                         "scenario's)")
    ap.add_argument('--input-delay', type=float, default=None, metavar='S',
                    help='input delay of the valve (s, >= 0; any value, not only whole '
                         "periods; default: the scenario's, 0 = none)")
    ap.add_argument('--valve-time-constant', type=float, default=None, metavar='S',
                    help='time constant of the spool first-order lag (s, >= 0; default: the '
                         "plant file's, 0 = the static valve)")
    ap.add_argument('--format', choices=('markdown', 'csv', 'json'), default='markdown')
    return ap


def prepare(args: argparse.Namespace) -> Tuple[ResolvedRun, List[RunConfig]]:
    """
    Resolve the command's arguments: one :class:`RunConfig` per controller.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    tuple of (ResolvedRun, list of RunConfig)
        The run resolved once (scenario with the overrides, preset, gains, design plant;
        the same for every controller) and the controllers' runs, in order.

    Raises
    ------
    BatchError
        With a one-line reason.
    """
    from roofbolter_control.errors import UnknownControllerError
    from roofbolter_control.registry import CONTROLLERS
    from roofbolter_plant.errors import ParameterError
    from roofbolter_plant.scenario import ScenarioError

    names = [n.strip() for n in args.controllers.split(',') if n.strip()]
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown or not names:
        raise BatchError('unknown controller %s; valid: %s'
                         % (', '.join(map(repr, unknown)) or "''", ', '.join(CONTROLLERS)))
    if args.seed is not None and args.seed < 0:
        raise BatchError('--seed must be >= 0, got %d' % args.seed)
    try:
        base = RunConfig(controller=names[0], scenario=args.scenario, preset=args.preset,
                         seed=args.seed, input_delay=args.input_delay,
                         valve_time_constant=args.valve_time_constant,
                         design_config=args.design_config, plant_config=args.plant_config,
                         force=args.force)
        if args.plant_config or args.design_config:
            model = getattr(Scenario.load(args.scenario), 'model', 'hydraulic')
            if model != 'hydraulic':
                raise BatchError('--plant-config/--design-config need a hydraulic-model '
                                 'scenario; %r is the %s model' % (args.scenario, model))
        resolved = base.resolve()
    except PresetMismatchError as err:
        raise BatchError('%s (--force runs it anyway)' % (err.__cause__ or err))
    except (UnknownControllerError, ScenarioError, ParameterError, OSError) as err:
        raise BatchError(str(err).splitlines()[0] if str(err) else type(err).__name__)
    return resolved, [base.replace(controller=name) for name in names]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the ``batch`` command line; print the index table.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0, 1 when a controller diverged (its row is NaN), 2 on bad input (one line).
    """
    from roofbolter_control.errors import ControllerError
    from roofbolter_control.observers import ObserverDivergenceError
    from roofbolter_control.presets import preset_banner
    from roofbolter_control.presets import PresetError

    args = _parser().parse_args(argv)
    try:
        resolved, configs = prepare(args)
        for line in preset_banner(resolved.preset, force=args.force):
            print('batch: ' + line, file=sys.stderr)
        rows = {}
        failed = 0
        for config in configs:
            name = config.controller
            try:
                result = run_config(config, resolved=resolved)
                why = not_answered(result)
            except (ObserverDivergenceError, OverflowError) as err:
                why = '%s: %s' % (type(err).__name__, err)
            if why:
                failed += 1
                print('batch: error: %s diverged (%s); its row is NaN' % (name, why),
                      file=sys.stderr)
                rows[name] = dict.fromkeys(INDEX_KEYS + ('clipped',), math.nan)
            else:
                rows[name] = indices(result)
    except (BatchError, ControllerError, PresetError) as err:
        print('batch: error: %s' % err, file=sys.stderr)
        return 2
    sys.stdout.write(format_rows(rows, args.format))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
