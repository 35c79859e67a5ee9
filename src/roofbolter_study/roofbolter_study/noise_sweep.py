"""Noise robustness: every controller at several measurement-noise levels, in process.

    python -m roofbolter_study.noise_sweep [--scenario default] [--scenario paper]
        [--levels 0,0.001,0.01,0.03] [--controllers a,b] [--seed N]
        [--format markdown|csv|json]
    noise_sweep ...   (the same, as a console script)

Details: docs/modules.md, ``roofbolter_study.noise_sweep``.
"""

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Optional, Sequence, TYPE_CHECKING, Union

import numpy as np
from roofbolter_study.indices import INDICES

if TYPE_CHECKING:
    from roofbolter_plant.scenario import Scenario

#: Default noise levels (fractions of the mean setpoint): 0, 0.1 %, 1 %, 3 %.
LEVELS = (0.0, 0.001, 0.01, 0.03)


class NoiseSweepError(Exception):
    """Bad input of the sweep (one line)."""


def mean_setpoint(scenario: 'Scenario') -> float:
    """
    Time average of the scenario's setpoint over its steps (rad/s).

    Parameters
    ----------
    scenario : Scenario
        The scenario (its period and setpoint profile).

    Returns
    -------
    float
        The mean setpoint (rad/s).
    """
    h = scenario.period
    return float(np.mean([scenario.setpoint_at(k * h) for k in range(scenario.total_steps)]))


def noise_rows(scenario: Union['Scenario', str], levels: Sequence[float] = LEVELS,
               controllers: Optional[Sequence[str]] = None, seed: Optional[int] = None,
               preset: Optional[str] = None) -> List[Dict[str, Any]]:
    """Run the sweep on one scenario (a Scenario or a name); return a list of row dicts.

    Parameters
    ----------
    scenario : Scenario or str
        The scenario, or a name or YAML path to load.
    levels : sequence of float
        Noise levels, fractions of the mean setpoint (finite, >= 0).
    controllers : sequence of str or None
        Controller names (None: all nine).
    seed : int or None
        Noise seed (None: the scenario's).
    preset : str or None
        'hydraulic' or 'paper' (None: the scenario's).

    Returns
    -------
    list of dict
        One row per level and controller, keys ``scenario``, ``preset``, ``level`` (fraction
        of the mean setpoint), ``noise_std`` (rad/s), ``controller``, the eight indices,
        ``clipped`` (fraction of steps), ``error`` ('' or why the run stopped; then the
        indices are NaN).

    Raises
    ------
    NoiseSweepError
        An unknown controller or a level that is not a finite fraction >= 0.
    ScenarioError
        The scenario cannot be loaded.
    """
    from roofbolter_study.batch import indices
    from roofbolter_study.batch import run_in_process
    from roofbolter_control.registry import CONTROLLERS
    from roofbolter_control.observers import ObserverDivergenceError
    from roofbolter_plant.scenario import Scenario

    if isinstance(scenario, str):
        scenario = Scenario.load(scenario)
    names = list(controllers or CONTROLLERS)
    for n in names:
        if n not in CONTROLLERS:
            raise NoiseSweepError('unknown controller %r; valid: %s'
                                  % (n, ', '.join(CONTROLLERS)))
    for level in levels:
        if not (isinstance(level, (int, float)) and math.isfinite(level) and level >= 0.0):
            raise NoiseSweepError('noise level must be a finite fraction >= 0, got %r'
                                  % (level,))
    chosen: str = preset if preset else getattr(scenario, 'preset', 'hydraulic')
    mean = mean_setpoint(scenario)
    rows: List[Dict[str, Any]] = []
    for level in levels:
        noisy = scenario.replace(noise_std=float(level) * mean)
        for name in names:
            row: Dict[str, Any] = {
                'scenario': scenario.name, 'preset': chosen, 'level': float(level),
                'noise_std': noisy.noise_std, 'controller': name, 'error': ''}
            try:
                row.update(indices(run_in_process(name, noisy, preset=chosen, seed=seed)))
            except (ObserverDivergenceError, OverflowError) as err:
                row['error'] = '%s: %s' % (type(err).__name__, err)
                row.update({k: math.nan for k in _KEYS})
            rows.append(row)
    return rows


_KEYS = INDICES + ('clipped',)


def format_noise_rows(rows: Sequence[Dict[str, Any]], fmt: str = 'markdown') -> str:
    """
    Format :func:`noise_rows` output as 'markdown' (one table per scenario), 'csv', 'json'.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`noise_rows`.
    fmt : str
        'markdown', 'csv' or 'json' (non-finite values as null).

    Returns
    -------
    str
        The formatted text.

    Raises
    ------
    ValueError
        An unknown ``fmt``.
    """
    if fmt == 'json':
        def clean(v: Any) -> Any:
            return None if isinstance(v, float) and not math.isfinite(v) else v
        return json.dumps([{k: clean(v) for k, v in r.items()} for r in rows], indent=2) + '\n'
    if fmt == 'csv':
        import csv
        import io
        head = ('scenario', 'preset', 'level', 'noise_std', 'controller') + _KEYS + ('error',)
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator='\n')
        writer.writerow(head)
        for r in rows:
            writer.writerow([repr(r[k]) if isinstance(r[k], float) else r[k] for k in head])
        return buf.getvalue()
    if fmt != 'markdown':
        raise ValueError('unknown format %r: use markdown, csv or json' % (fmt,))
    out: List[str] = []
    for scn in dict.fromkeys(r['scenario'] for r in rows):
        sub = [r for r in rows if r['scenario'] == scn]
        levels = list(dict.fromkeys(r['level'] for r in sub))
        stds = {r['level']: r['noise_std'] for r in sub}
        out.append('Scenario `%s` (preset `%s`): MEAE (rad/s) / u clipped, per noise level '
                   '(std, %% of the mean setpoint)\n' % (scn, sub[0]['preset']))
        out.append('| controller | ' + ' | '.join('%g %% (%.3g)' % (100 * lv, stds[lv])
                                                  for lv in levels) + ' |')
        out.append('| --- |' + ' ---: |' * len(levels))
        for name in dict.fromkeys(r['controller'] for r in sub):
            cells: List[str] = []
            for lv in levels:
                r = next(x for x in sub if x['controller'] == name and x['level'] == lv)
                cells.append('diverged' if r['error'] else
                             '%.4f / %.0f %%' % (r['MEAE'], 100 * r['clipped']))
            out.append('| %s | %s |' % (name, ' | '.join(cells)))
        out.append('')
    return '\n'.join(out)


def noise_table(scenario_names: Sequence[str] = ('default', 'paper'),
                levels: Sequence[float] = LEVELS, controllers: Optional[Sequence[str]] = None,
                fmt: str = 'markdown', seed: Optional[int] = None) -> str:
    """
    Run the sweep on each named scenario and return the formatted table (str).

    Parameters
    ----------
    scenario_names : sequence of str
        Scenario names or YAML paths.
    levels : sequence of float
        Noise levels, fractions of the mean setpoint.
    controllers : sequence of str or None
        Controller names (None: all nine).
    fmt : str
        'markdown', 'csv' or 'json'.
    seed : int or None
        Noise seed (None: each scenario's).

    Returns
    -------
    str
        :func:`format_noise_rows` of all rows.

    Raises
    ------
    NoiseSweepError
        Bad input (see :func:`noise_rows`).
    """
    rows: List[Dict[str, Any]] = []
    for name in scenario_names:
        rows += noise_rows(name, levels, controllers, seed=seed)
    return format_noise_rows(rows, fmt)


def main(argv: Optional[List[str]] = None) -> int:
    """
    Run ``noise_sweep`` (see the module docstring) and print the table.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0; 1 when a run diverged; 2 with one line ``noise_sweep: error: ...`` for bad input.
    """
    from roofbolter_plant.scenario import ScenarioError

    ap = argparse.ArgumentParser(prog='noise_sweep', description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', action='append', default=None,
                    help='scenario name or YAML path (repeatable; default: default and paper)')
    ap.add_argument('--levels', default=','.join('%g' % x for x in LEVELS),
                    help='comma-separated noise levels, fractions of the mean setpoint')
    ap.add_argument('--controllers', default=None, help='comma-separated names (default: all)')
    ap.add_argument('--seed', type=int, default=None, help="noise seed (default: scenario's)")
    ap.add_argument('--format', choices=('markdown', 'csv', 'json'), default='markdown')
    args = ap.parse_args(argv)
    try:
        try:
            levels = [float(x) for x in args.levels.split(',') if x.strip()]
        except ValueError:
            raise NoiseSweepError('--levels must be comma-separated numbers, got %r'
                                  % args.levels)
        if not levels:
            raise NoiseSweepError('--levels is empty')
        if args.seed is not None and args.seed < 0:
            raise NoiseSweepError('--seed must be >= 0, got %d' % args.seed)
        names = ([n.strip() for n in args.controllers.split(',') if n.strip()]
                 if args.controllers else None)
        rows: List[Dict[str, Any]] = []
        for scn in args.scenario or ['default', 'paper']:
            rows += noise_rows(scn, levels, names, seed=args.seed)
    except (NoiseSweepError, ScenarioError) as err:
        print('noise_sweep: error: %s' % str(err).splitlines()[0], file=sys.stderr)
        return 2
    sys.stdout.write(format_noise_rows(rows, args.format))
    return 1 if any(r['error'] for r in rows) else 0


if __name__ == '__main__':
    sys.exit(main())
