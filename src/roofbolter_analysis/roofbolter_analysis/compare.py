"""The comparison report: all nine controllers on one scenario, through the node graph.

    compare [--scenario default] [--out reports/<time>] [--controllers a,b,...] [--seed N]

Each controller runs as its own full scenario (plant, controller and recorder processes,
lockstep, see :mod:`roofbolter_analysis.launcher`); the bags are scored offline into one
report directory: the paper's Tables 2-5 and Figs. 5-13 as measured, beside the printed ones,
the ranking, the parameters used and the noise sweep, so the paper's claim can be checked.

Details: docs/modules.md, ``roofbolter_analysis.compare``.
"""

import argparse
import json
import os
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Set, Tuple, TYPE_CHECKING

from roofbolter_analysis.runfiles import write_parameters
from roofbolter_control.registry import CONTROLLER_NAMES

if TYPE_CHECKING:    # the scoring stack is imported where it is used (a fast --help)
    from roofbolter_analysis.scoring import Run

# Section 4.1 compares the variants of SMC-INESO with it (Tables 2-3), Section 4.2 the other
# methods (Tables 4-5); SMC-INESO last, in the registry's order, as the paper's tables print them.
_OURS = CONTROLLER_NAMES[0]
SECTION_41 = tuple(n for n in CONTROLLER_NAMES if n.startswith(_OURS + '_')) + (_OURS,)
SECTION_42 = tuple(n for n in CONTROLLER_NAMES if not n.startswith(_OURS)) + (_OURS,)
OBSERVERS = ('smc_ineso', 'smc_ineso_leso', 'smc_ineso_neso')
ALL = CONTROLLER_NAMES     # the control registry's one list of the nine


def _rank(runs: Sequence['Run'], key: str, name: str) -> int:
    """Return the rank of run ``name`` on index ``key``: 1 + the runs strictly better."""
    mine = [r for r in runs if r.name == name][0].indices[key]
    return 1 + sum(r.indices[key] < mine for r in runs)


STARTUP = 0.5
"""Seconds after the start that the diagnostics leave out (the first setpoint step) (s)."""

RETRIES = 1
"""Times a run whose bag lacks steps (recorder losses) is run again before the report fails;
lockstep runs are deterministic, so a rerun computes the same control loop (count)."""


def diagnose(run: 'Run') -> Dict[str, float]:
    """
    Return the figures that explain a run's indices (from its scored series).

    Parameters
    ----------
    run : scoring.Run
        A scored run (its ``series``).

    Returns
    -------
    dict
        ``max_e_after``/``mean_e_after``: max and mean |e| (rad/s) after :data:`STARTUP` s;
        ``saturated``: share of steps with u clipped at its limits; ``x4_rms``: RMS of the
        observer's error x4_hat - x4 (rad/s^3) after start-up against the extended state of
        its own model, x4 = jerk - observer_input (:func:`estimation_errors`); NaN for
        controllers without an extended state (ASMC); ``observer_gain``: the median after
        start-up of the observer's gain factor (lambda_01 of Eq. 17 for INESO, the fal slope
        for NESO, 1 for a linear observer).
    """
    import numpy as np
    s = run.series
    after = s['t'] >= s['t'][0] + STARTUP
    e = np.abs(s['e'][after])
    return {'max_e_after': float(e.max()), 'mean_e_after': float(e.mean()),
            'saturated': float(np.mean(s['saturated'] > 0.5)),
            'x4_rms': estimation_errors(run)['x4_after'],
            'observer_gain': float(np.median(s['observer_gain'][after]))}


def estimation_errors(run: 'Run', startup: float = STARTUP) -> Dict[str, float]:
    """
    RMS errors of the observer's estimates against the plant's truth (Fig. 10), from a run.

    Parameters
    ----------
    run : scoring.Run
        A scored run (its ``series``).
    startup : float
        Start-up left out of the ``_after`` values (s).

    Returns
    -------
    dict
        RMS values over the whole run and after ``startup`` s (suffix ``_after``): ``x2`` =
        x2_hat - x2 (rad/s), ``x3`` = x3_hat - x3 (rad/s^2), ``x4`` = x4_hat - x4 (rad/s^3)
        with x4 = jerk - observer_input, the extended state of the observer's own model (the
        truth's jerk at t_k minus the input term it was fed over [t_(k-1), t_k]:
        ControllerState.observer_input, k4 f_hat u for the SMC family with the consistent
        k4 form, b0 u for ADRC), and ``gamma`` = x4_hat - gamma (rad/s^3, the plant's total
        disturbance jerk - f x_v / k_v: another quantity, off x4 by f x_v / k_v -
        observer_input).  NaN where a controller has no such estimate (ASMC: no x4_hat), and
        ``x4`` NaN for a bag recorded before ControllerState had observer_input.
    """
    import numpy as np
    s = run.series
    t = np.asarray(s['t'], dtype=float)
    pairs = {'x2': (s['x2_hat'], s['x2']), 'x3': (s['x3_hat'], s['acceleration']),
             'x4': (s['x4_hat'], s['jerk'] - s['observer_input']),
             'gamma': (s['x4_hat'], s['disturbance'])}
    after = t >= t[0] + startup
    out: Dict[str, float] = {}
    for key, (hat, true) in pairs.items():
        err = np.asarray(hat, dtype=float) - np.asarray(true, dtype=float)
        for suffix, mask in (('', slice(None)), ('_after', after)):
            part = err[mask]
            out[key + suffix] = (float(np.sqrt(np.mean(part * part)))
                                 if part.size and np.all(np.isfinite(part)) else float('nan'))
    return out


def estimation_table(runs: Sequence['Run']) -> str:
    """
    Return the Markdown table of :func:`estimation_errors` for ``runs``.

    Parameters
    ----------
    runs : sequence of scoring.Run
        The scored runs, one row each.

    Returns
    -------
    str
        The table, ending with a newline.
    """
    def cell(v: float) -> str:
        return '-' if v != v else '%.4g' % v
    out = ['| method | RMS x2_hat - x2 (rad/s) | after %.1f s | RMS x3_hat - x3 (rad/s^2) | '
           'after %.1f s | RMS x4_hat - x4 (rad/s^3) | after %.1f s | '
           "RMS x4_hat - plant's gamma (rad/s^3) | after %.1f s |" % ((STARTUP,) * 4),
           '| --- |' + ' ---: |' * 8]
    for r in runs:
        d = estimation_errors(r)
        out.append('| %s | %s |' % (r.label, ' | '.join(
            cell(d[k + sfx]) for k in ('x2', 'x3', 'x4', 'gamma') for sfx in ('', '_after'))))
    return '\n'.join(out) + '\n'


def diagnostics_table(runs: Sequence['Run']) -> str:
    """
    Return the Markdown table of :func:`diagnose` for ``runs``.

    Parameters
    ----------
    runs : sequence of scoring.Run
        The scored runs, one row each.

    Returns
    -------
    str
        The table, ending with a newline.
    """
    out = ['| method | max abs(e) after %.1f s | mean abs(e) after %.1f s | u clipped | '
           'RMS x4_hat - x4 | observer gain (median) |' % (STARTUP, STARTUP),
           '| --- | ---: | ---: | ---: | ---: | ---: |']
    for r in runs:
        d = diagnose(r)
        out.append('| %s | %.3f rad/s | %.4f rad/s | %.1f %% | %.3g rad/s^3 | %.3g |'
                   % (r.label, d['max_e_after'], d['mean_e_after'], 100 * d['saturated'],
                      d['x4_rms'], d['observer_gain']))
    return '\n'.join(out) + '\n'


def summarize(groups: Sequence[Tuple[str, Sequence['Run']]],
              f_nominal: Optional[float] = None) -> str:
    """
    Return the ranking text of the report (Markdown), from the measured indices only.

    Parameters
    ----------
    groups : sequence of (str, sequence of scoring.Run)
        Section title and its runs; a group without SMC-INESO is left out.
    f_nominal : float or None
        The nominal input gain ((rad/s^3)/A); None leaves out the diagnostics and the
        observer estimates.

    Returns
    -------
    str
        The Markdown text of ``summary.md``.
    """
    from roofbolter_analysis.scoring import INDICES
    out = ['# Ranking as measured', '']
    holds_everywhere = True
    for title, runs in groups:
        names = [r.name for r in runs]
        if 'smc_ineso' not in names:
            continue
        out.append('## %s' % title)
        out.append('')
        out.append('| index | best | SMC-INESO rank | SMC-INESO | best value |')
        out.append('| --- | --- | ---: | ---: | ---: |')
        lost: List[str] = []
        for key in INDICES:
            best = min(runs, key=lambda r: r.indices[key])
            mine = [r for r in runs if r.name == 'smc_ineso'][0].indices[key]
            rank = _rank(runs, key, 'smc_ineso')
            if rank != 1:
                lost.append(key)
            out.append('| %s | %s | %d of %d | %.4g | %.4g |'
                       % (key, best.label, rank, len(runs), mine, best.indices[key]))
        out.append('')
        if lost:
            holds_everywhere = False
            out.append('SMC-INESO is not the best on %s here.' % ', '.join(lost))
        else:
            out.append('SMC-INESO is the best on all eight indices here, as in the paper.')
        out.append('')
    out.append("**The paper's ranking (SMC-INESO best on every index) %s on this scenario.**"
               % ('holds' if holds_everywhere else 'does not hold everywhere'))
    out.append('')
    if f_nominal is not None:
        seen: Set[str] = set()
        every: List['Run'] = []
        for _, runs in groups:
            for r in runs:
                if r.name not in seen:
                    seen.add(r.name)
                    every.append(r)
        out.append('## What the indices are made of')
        out.append('')
        out.append(diagnostics_table(every))
        out.append(_explain(every))
        out.append('')
        out.append('## Observer estimates against the truth (Fig. 10)')
        out.append('')
        out.append(estimation_table(every))
        out.append("x2 and x3 are the plant's true speed and acceleration (PlantTruth), at the "
                   'step the estimate belongs to. x4 is what each x4_hat estimates on its own '
                   "model: the plant's jerk minus the input term the observer was fed "
                   '(ControllerState.observer_input: k4 f_hat u for the SMC family, b0 u for '
                   "ADRC and PD-ILESO). The plant's gamma (total disturbance, jerk - f x_v / "
                   'k_v) is another quantity, off x4 by f x_v / k_v - observer_input; its '
                   'column is kept for reference only. "-": the controller has no such '
                   'estimate.')
        out.append('')
    return '\n'.join(out)


def _explain(runs: Sequence['Run']) -> str:
    """Return the paragraph under the diagnostics table, its numbers taken from ``runs``."""
    import numpy as np
    first = runs[0].series
    x_d = np.asarray(first['x_d'], dtype=float)
    x2 = np.asarray(first['x2'], dtype=float)
    held: List[float] = []
    for r in runs:
        after = np.asarray(r.series['t']) >= r.series['t'][0] + STARTUP
        if after.any():
            held.append(float(np.median(np.abs(r.series['u'][after]))))
    parts = ['MAAE is the largest |e| of the whole run; where it is well above the column '
             '"max abs(e) after %.1f s", it comes from the start (the first setpoint %.4g '
             'rad/s from a speed of %.4g rad/s).' % (STARTUP, x_d[0], x2[0])]
    if held:
        parts.append('The input indices are dominated by the input that holds the speed '
                     'against the load (median |u| after %.1f s: %.4g-%.4g), the same for '
                     'every controller that tracks.' % (STARTUP, min(held), max(held)))
    parts.append('The observer gain column shows where INESO runs: with alpha_1 < 0, '
                 'lambda_01 = exp(k_1 |e_2|^alpha_1) is largest when the observer error is '
                 'smallest, and it is capped at lambda_max (see DEVIATIONS.md of '
                 'roofbolter_control for lambda_max and the MEAE it gives).')
    return ' '.join(parts)


def build_report(out: str, scenario: str = 'default', controllers: Sequence[str] = ALL,
                 preset: Optional[str] = None, seed: Optional[int] = None,
                 quiet: bool = False, duration: Optional[float] = None,
                 noise_std: Optional[float] = None, force: bool = False) -> Dict[str, 'Run']:
    """
    Run the controllers, write the report into ``out``; return ``{name: scoring.Run}``.

    Parameters
    ----------
    out : str
        The report directory (created if needed).
    scenario : str
        A scenario name or YAML file.
    controllers : sequence of str
        The controllers to run, in order.
    preset : str or None
        'hydraulic' or 'paper'; None takes the scenario's.
    seed : int or None
        Seed of the measurement noise (None: the scenario's).
    quiet : bool
        Print no progress.
    duration : float or None
        Run length (s) replacing the scenario's.
    noise_std : float or None
        Measurement noise standard deviation (rad/s) replacing the scenario's.
    force : bool
        Run preset 'paper' on a hydraulic plant anyway.

    Returns
    -------
    dict
        Controller name -> its scored run.

    Raises
    ------
    ScenarioError
        The scenario cannot be loaded.
    PresetMismatchError
        ``preset`` does not fit the scenario's plant (and not ``force``).
    LaunchError
        A run did not complete, or its bag lacked steps in every attempt.
    """
    from roofbolter_analysis import launcher
    from roofbolter_plant.scenario import Scenario
    from roofbolter_study.runconfig import resolve_preset
    from roofbolter_study.runconfig import RunConfig

    scen = Scenario.load(scenario)
    if duration is not None or noise_std is not None:
        scen = scen.replace(duration=duration, noise_std=noise_std)
    preset = resolve_preset(scen, preset, force)
    os.makedirs(out, exist_ok=True)
    runs: Dict[str, 'Run'] = {}
    for i, name in enumerate(controllers):
        if not quiet:
            print('[%d/%d] %s ...' % (i + 1, len(controllers), name), flush=True)
        for attempt in range(1 + RETRIES):
            run_dir = os.path.join(out, 'runs', name if attempt == 0
                                   else '%s-retry%d' % (name, attempt))
            result = launcher.run(RunConfig(controller=name, scenario=scenario, preset=preset,
                                            seed=seed, duration=duration,
                                            noise_std=noise_std, force=force),
                                  out=run_dir, quiet=True, plots=False)
            lost = result.get('lost_steps') or 0
            if not result['completed'] and not lost:
                raise launcher.LaunchError('%s did not complete: see %s'
                                           % (name, result['run_dir']))
            if not lost:
                break
            print('        %s: the bag lacks %d steps (recorder lost messages, %s)%s'
                  % (name, result['lost_steps'], os.path.join(run_dir, 'recorder.log'),
                     ': running it again' if attempt < RETRIES else ''), flush=True)
        else:
            raise launcher.LaunchError('%s: the bag lacks %d steps in %d runs: see %s'
                                       % (name, result['lost_steps'], 1 + RETRIES,
                                          result['run_dir']))
        runs[name] = result['scores']
        if not quiet:
            r = result['scores'].indices
            print('        MAAE %.4f  MEAE %.4f  MEACI %.4f  (%.1f s)'
                  % (r['MAAE'], r['MEAE'], r['MEACI'], result['elapsed']), flush=True)
    _write_outputs(out, scen, preset, controllers, runs)
    return runs


def _write_outputs(out: str, scen: Any, preset: str, controllers: Sequence[str],
                   runs: Dict[str, 'Run']) -> None:
    """Write the report's files (see the module docstring) from the scored ``runs``."""
    from roofbolter_analysis import paper_tables
    from roofbolter_analysis import plots
    from roofbolter_analysis import scoring
    groups = [('Section 4.1: effectiveness of the proposed strategies (Tables 2-3)',
               [runs[n] for n in SECTION_41 if n in runs]),
              ('Section 4.2: effectiveness of SMC-INESO (Tables 4-5)',
               [runs[n] for n in SECTION_42 if n in runs])]
    tables: Dict[str, List[Tuple[str, str]]] = {'markdown': [], 'csv': [], 'json': []}
    for title, group in groups:
        if not group:
            continue
        for fmt in tables:
            tables[fmt].append((title, scoring.format_table(group, fmt=fmt)))
    with open(os.path.join(out, 'tables.md'), 'w') as f:
        f.write('# Performance indices (scenario %r, preset %r)\n\n' % (scen.name, preset))
        if scen.model == 'reduced':
            f.write("Reduced model Eq. 11 in the paper's units (speed unit 'rad/s', input "
                    "unit 'A' as the paper's preset reads them). ")
        f.write('e = x_d1 - x2 (rad/s, x2 the true speed), u the control input before '
                'dead-zone compensation (A); best value of each column in bold.\n\n')
        for title, text in tables['markdown']:
            f.write('## %s\n\n%s\n' % (title, text))
    with open(os.path.join(out, 'tables.csv'), 'w') as f:
        for title, text in tables['csv']:
            f.write('# %s\n%s' % (title, text))
    with open(os.path.join(out, 'tables.json'), 'w') as f:
        json.dump({title: json.loads(text) for title, text in tables['json']}, f, indent=2)
    figdir = os.path.join(out, 'figures')
    plots.write_figures([runs[n] for n in SECTION_41 if n in runs], figdir, prefix='sec41_')
    plots.write_figures([runs[n] for n in SECTION_42 if n in runs], figdir, prefix='sec42_')
    plots.write_figures([runs[n] for n in OBSERVERS if n in runs], figdir, prefix='observers_')
    write_parameters(os.path.join(out, 'parameters.yaml'), scen, scen.params, controllers,
                     preset)
    with open(os.path.join(out, 'summary.md'), 'w') as f:
        f.write(summarize(groups, scen.params.f_nominal))
    with open(os.path.join(out, 'paper_tables.md'), 'w') as f:
        f.write(paper_tables.report_markdown({n: r.indices for n, r in runs.items()},
                                             scen.name))
    from roofbolter_study import noise_sweep
    with open(os.path.join(out, 'noise.md'), 'w') as f:     # in process, the same loop
        f.write('# Noise sweep (scenario %r, preset %r)\n\n' % (scen.name, preset))
        rows = noise_sweep.noise_rows(scen, controllers=list(runs), preset=preset)
        f.write(noise_sweep.format_noise_rows(rows))


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run ``compare`` (see the module docstring); print the report.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0; 1 when a run failed; 2 (one line ``compare: error: ...``) for a bad scenario or
        preset.
    """
    ap = argparse.ArgumentParser(prog='compare', description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='default')
    ap.add_argument('--out', help='report directory (default reports/<time>)')
    ap.add_argument('--controllers', default=','.join(ALL),
                    help='comma-separated controller names (default: all nine)')
    ap.add_argument('--preset', choices=('hydraulic', 'paper'),
                    help="controller gain preset (default: the scenario's)")
    ap.add_argument('--seed', type=int)
    ap.add_argument('--duration', type=float, metavar='T',
                    help="run length (s; default the scenario's)")
    ap.add_argument('--noise-std', type=float, metavar='S',
                    help="measurement noise std (rad/s; default the scenario's)")
    ap.add_argument('--force', action='store_true',
                    help='run preset paper on the hydraulic plant anyway')
    args = ap.parse_args(argv)
    from roofbolter_analysis.launcher import LaunchError
    from roofbolter_study.runconfig import PresetMismatchError
    from roofbolter_control.registry import CONTROLLERS
    from roofbolter_plant.errors import ScenarioError
    names = [n.strip() for n in args.controllers.split(',') if n.strip()]
    if not names:
        ap.error('--controllers: no controller named in %r' % args.controllers)
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown:
        ap.error('unknown controller(s) %s; valid: %s'
                 % (', '.join(unknown), ', '.join(CONTROLLERS)))
    out = args.out or os.path.join('reports', time.strftime('%Y%m%d-%H%M%S'))
    try:
        build_report(out, args.scenario, names, args.preset, args.seed,
                     duration=args.duration, noise_std=args.noise_std, force=args.force)
    except (ScenarioError, PresetMismatchError) as exc:
        print('compare: error: %s' % exc, file=sys.stderr)
        return 2
    except LaunchError as exc:
        print('compare: error: %s' % exc, file=sys.stderr)
        return 1
    with open(os.path.join(out, 'summary.md')) as f:
        print(f.read())
    with open(os.path.join(out, 'tables.md')) as f:
        print(f.read())
    with open(os.path.join(out, 'paper_tables.md')) as f:
        print(f.read())
    print('report: %s' % os.path.abspath(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
