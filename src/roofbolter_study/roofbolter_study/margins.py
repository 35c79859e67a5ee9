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

"""
Robustness margins per controller, by bisection over closed-loop runs.

    margins [--controllers a,b|all] [--scenario default] [--seed 1] [--gains TUNED.yaml]
            [--out margins.json] [--max-meae 1.0] [--max-clipped 0.2] [--max-delay 50]
            [--range 10] [--tol 0.02] [--noise-range 0.001,10] [--engine auto|scalar|fast]

Each controller is designed on the nominal plant; the largest extra input delay, the valve
gain and inertia ranges and the noise it tolerates are found by bisection on closed-loop
runs judged by MEAE and the clipped share.

Details: docs/modules.md, ``roofbolter_study.margins``.
"""

import argparse
import dataclasses
import json
import math
import os
import sys
from typing import Any, Callable, Dict, Generator, List, Optional, Sequence, Tuple

from roofbolter_control.registry import CONTROLLERS
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import RunError

MARGINS = ('delay_steps', 'valve_gain_low', 'valve_gain_high', 'inertia_low', 'inertia_high',
           'noise_doubling')
"""Margins computed for every controller, in output order."""

DEFAULTS = {'max_meae': 1.0, 'max_clipped': 0.2, 'max_delay': 50, 'range': 10.0,
            'tol': 0.02, 'noise_low': 1e-3, 'noise_high': 10.0}


class MarginError(ValueError):
    """A margins request is invalid; one-line message."""


def acceptable(row: dict, max_meae: float, max_clipped: float) -> bool:
    """
    Return True if the run did not diverge, MEAE <= max_meae (rad/s), clipped <= max_clipped.

    Parameters
    ----------
    row : dict
        A result row (``diverged``, ``MEAE`` in rad/s, ``clipped`` a fraction of the steps).
    max_meae : float
        Acceptable MEAE (rad/s).
    max_clipped : float
        Acceptable fraction of steps with u clipped.

    Returns
    -------
    bool
        Whether the run is acceptable.
    """
    return (not row['diverged'] and math.isfinite(row['MEAE']) and row['MEAE'] <= max_meae
            and row['clipped'] <= max_clipped)


def _converged(good: float, bad: float, scale: str, tol: float) -> bool:
    if scale == 'integer':
        return abs(bad - good) <= 1
    return abs(math.log(bad / good)) <= math.log1p(tol)


def _midpoint(good: float, bad: float, scale: str) -> float:
    if scale == 'integer':
        return (good + bad) // 2
    return math.sqrt(good * bad)


def bisect(nominal: float, far: float, scale: str,
           tol: float) -> Generator[float, bool, Dict[str, Any]]:
    """
    Bisect between ``nominal`` and ``far`` (a generator).

    Yields the value to probe next and receives, with ``send``, whether the run there was
    acceptable (bool).

    Parameters
    ----------
    nominal : float
        The end probed first (must be acceptable); in the margin's unit (steps, a factor or
        rad/s).
    far : float
        The other end of the range, same unit.
    scale : str
        'integer' (to a step of 1) or 'log' (to the relative tolerance ``tol``).
    tol : float
        Relative tolerance of a 'log' search.

    Returns
    -------
    dict
        As ``StopIteration.value``: ``margin`` (last acceptable value or None), ``bracket``
        ([acceptable, unacceptable] or None), ``status`` ('ok', 'censored': acceptable at
        ``far``, or 'fails nominal'), ``range`` ([nominal, far]) and ``probes`` (values
        probed, in order).
    """
    probes = [nominal]
    span = [nominal, far]
    if not (yield nominal):
        return {'margin': None, 'bracket': None, 'status': 'fails nominal', 'range': span,
                'probes': probes}
    probes.append(far)
    if (yield far):
        return {'margin': far, 'bracket': None, 'status': 'censored', 'range': span,
                'probes': probes}
    good, bad = nominal, far
    while not _converged(good, bad, scale, tol):
        mid = _midpoint(good, bad, scale)
        probes.append(mid)
        if (yield mid):
            good = mid
        else:
            bad = mid
    return {'margin': good, 'bracket': [good, bad], 'status': 'ok', 'range': span,
            'probes': probes}


def _probe_run(base: Run, margin: str, value: float) -> Run:
    import dataclasses

    if margin == 'delay_steps':
        return dataclasses.replace(base, delay_steps=int(value))
    if margin == 'noise_doubling':
        return dataclasses.replace(base, noise_std=float(value))
    factor = margin.rsplit('_', 1)[0]
    factors = dict(base.factors)
    factors[factor] = float(value)
    return dataclasses.replace(base, factors=tuple(sorted(factors.items())))


def _search_ends(margin: str, opts: Dict[str, Any]) -> Tuple[float, float, str]:
    if margin == 'delay_steps':
        return 0, int(opts['max_delay']), 'integer'
    if margin == 'noise_doubling':
        return opts['noise_low'], opts['noise_high'], 'log'
    if margin.endswith('_low'):
        return 1.0, 1.0 / opts['range'], 'log'
    return 1.0, float(opts['range']), 'log'


def _check_opts(opts: Dict[str, Any]) -> None:
    for key in ('max_meae', 'range', 'tol', 'noise_low', 'noise_high'):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v <= 0:
            raise MarginError('%s: must be a finite number > 0, got %r' % (key, v))
    if not 0.0 <= opts['max_clipped'] <= 1.0:
        raise MarginError('max_clipped: must be in [0, 1], got %r' % opts['max_clipped'])
    if opts['range'] <= 1.0:
        raise MarginError('range: must be > 1, got %r' % opts['range'])
    if not opts['noise_low'] < opts['noise_high']:
        raise MarginError('noise range: low must be < high, got %r, %r'
                          % (opts['noise_low'], opts['noise_high']))
    d = opts['max_delay']
    if isinstance(d, bool) or not isinstance(d, int) or d < 1:
        raise MarginError('max_delay: must be an integer >= 1, got %r' % (d,))


def compute_margins(bases: Sequence[Run], evaluate: Callable[[List[Run]], Sequence[dict]],
                    **options: float) -> dict:
    """
    Margins of every run in ``bases`` (one per controller: the nominal run, its gains).

    Parameters
    ----------
    bases : sequence of Run
        The nominal run of each controller (no factors, no delay; its noise seed and gains).
    evaluate : callable
        ``evaluate(runs) -> rows`` as ``study.run_batch``.
    **options
        ``max_meae`` (rad/s), ``max_clipped``, ``max_delay`` (steps), ``range``, ``tol``,
        ``noise_low``, ``noise_high`` (rad/s); defaults :data:`DEFAULTS`.

    Returns
    -------
    dict
        ``{controller: {margin: result of bisect, 'nominal_meae': rad/s,
        'noise_free_meae': rad/s}}``, plus ``rounds`` and ``runs`` (counts) under the key
        ``'_counts'``.

    Raises
    ------
    MarginError
        An unknown or invalid option, or two base runs of one controller.
    """
    opts: Dict[str, Any] = dict(DEFAULTS)
    unknown = sorted(set(options) - set(opts))
    if unknown:
        raise MarginError('unknown option %s' % ', '.join(unknown))
    opts.update(options)
    _check_opts(opts)
    names = [b.controller for b in bases]
    if len(set(names)) != len(names):
        raise MarginError('one base run per controller, got %s' % ', '.join(names))
    searches: Dict[Tuple[str, str], Tuple[Generator[float, bool, Dict[str, Any]], Run]] = {}
    pending: Dict[Tuple[str, str], float] = {}
    results: Dict[str, Any] = {c: {} for c in names}
    baseline: Dict[str, Run] = {}
    for base in bases:
        # the noise-free MEAE the noise margin doubles, from one run first
        baseline[base.controller] = _probe_run(base, 'noise_doubling', 0.0)
    counts = {'rounds': 0, 'runs': 0}
    rows0 = _evaluate_unique(list(baseline.values()), evaluate, counts)
    for base, row in zip(bases, rows0):
        results[base.controller]['noise_free_meae'] = (math.inf if row['diverged']
                                                       else row['MEAE'])
    for base in bases:
        for margin in MARGINS:
            nominal, far, scale = _search_ends(margin, opts)
            gen = bisect(nominal, far, scale, opts['tol'])
            key = (base.controller, margin)
            searches[key] = (gen, base)
            pending[key] = next(gen)

    def ok(controller: str, margin: str, row: dict) -> bool:
        if margin == 'noise_doubling':
            m0 = results[controller]['noise_free_meae']
            return (not row['diverged'] and math.isfinite(m0)
                    and row['MEAE'] < 2.0 * m0)
        return acceptable(row, opts['max_meae'], opts['max_clipped'])

    while pending:
        keys = list(pending)
        runs = [_probe_run(searches[k][1], k[1], pending[k]) for k in keys]
        rows = _evaluate_unique(runs, evaluate, counts)
        for key, run, row in zip(keys, runs, rows):
            controller, margin = key
            if margin == 'delay_steps' and run.delay_steps == 0:
                results[controller]['nominal_meae'] = (math.inf if row['diverged']
                                                       else row['MEAE'])
            gen = searches[key][0]
            try:
                pending[key] = gen.send(ok(controller, margin, row))
            except StopIteration as stop:
                del pending[key]
                results[controller][margin] = stop.value
    results['_counts'] = counts
    return results


def _evaluate_unique(runs: List[Run], evaluate: Callable[[List[Run]], Sequence[dict]],
                     counts: Dict[str, int]) -> List[dict]:
    unique = list(dict.fromkeys(runs))
    rows = list(evaluate(unique))
    if len(rows) != len(unique):
        raise RuntimeError('evaluate returned %d rows for %d runs' % (len(rows), len(unique)))
    by_run = dict(zip(unique, rows))
    counts['rounds'] += 1
    counts['runs'] += len(unique)
    return [by_run[r] for r in runs]


# ---------------------------------------------------------------------------------------------
# output

def _fmt(result: Optional[Dict[str, Any]], margin: str) -> str:
    if result is None:
        return '-'
    status = result['status']
    if status == 'fails nominal':
        if margin == 'noise_doubling':
            return '< %g' % result['range'][0]
        return 'fails nominal'
    m = result['margin']
    text = ('%d' % m) if margin == 'delay_steps' else ('%.4g' % m)
    if status == 'censored':
        return ('<= ' if margin.endswith('_low') else '>= ') + text
    return text


def format_table(results: dict) -> str:
    """
    Markdown table of :func:`compute_margins` results.

    Parameters
    ----------
    results : dict
        :func:`compute_margins` output (keys starting with '_' are left out), or the
        ``controllers`` of a ``--out`` document (non-finite values as null).

    Returns
    -------
    str
        The table, one row per controller.
    """
    lines = ['| controller | nominal MEAE (rad/s) | delay margin (steps) | valve gain range | '
             'inertia range | noise at 2x MEAE (rad/s) | GM (dB) | PM (deg) | crossover (Hz) '
             '| delay margin (ms) | MEAE at 0.7 / 1.5 x it (rad/s) |',
             '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    for c, r in results.items():
        if c.startswith('_'):
            continue
        meae = r.get('nominal_meae', math.nan)
        if meae is None:        # read from --out JSON: the inf of a diverged nominal run
            meae = math.inf
        lines.append('| %s | %.4g | %s | %s - %s | %s - %s | %s | %s |' % (
            c, meae, _fmt(r.get('delay_steps'), 'delay_steps'),
            _fmt(r.get('valve_gain_low'), 'valve_gain_low'),
            _fmt(r.get('valve_gain_high'), 'valve_gain_high'),
            _fmt(r.get('inertia_low'), 'inertia_low'),
            _fmt(r.get('inertia_high'), 'inertia_high'),
            _fmt(r.get('noise_doubling'), 'noise_doubling'), _fmt_loop(r)))
    return '\n'.join(lines)


def _fmt_loop(r: Dict[str, Any]) -> str:
    def number(key: str, scale: float = 1.0) -> str:
        value = r.get(key)
        if value is None:
            return '-' if key not in r else 'inf'
        return '%.3g' % (value * scale)

    check = r.get('delay_check_meae')
    if check:
        checked = '%s / %s (%s)' % (
            '%.3g' % check[0] if check[0] is not None else 'inf',
            '%.3g' % check[1] if check[1] is not None else 'inf',
            'holds' if r.get('delay_margin_confirmed') else 'does not hold')
    else:
        checked = '-'
    return ' | '.join((number('gain_margin_db'), number('phase_margin_deg'),
                       number('crossover_hz'), number('delay_margin_s', 1e3), checked))


def add_loop_margins(results: dict, bases: Sequence[Run], amplitude: float) -> None:
    """
    Add each controller's classical margins (:mod:`roofbolter_study.loopgain`) to ``results``.

    Fields ``gain_margin_db`` (dB), ``phase_margin_deg`` (deg), ``crossover_hz`` (Hz) and
    ``delay_margin_s`` (s) are the smallest over the scenario's operating points (the gain
    margin nearest 0 dB), ``loop_points`` lists every point; None where infinite or absent.

    Parameters
    ----------
    results : dict
        The results by controller, updated in place.
    bases : sequence of Run
        The nominal run of each controller.
    amplitude : float
        The multisine's amplitude (A, at the plant input).
    """
    from roofbolter_study.loopgain import Excitation
    from roofbolter_study.loopgain import LoopGainError
    from roofbolter_study.loopgain import loop_margins

    for base in bases:
        try:
            loop = loop_margins(base, Excitation(amplitude=amplitude))
        except LoopGainError as err:
            raise MarginError('loop margins: %s' % err) from None
        entry = results[base.controller]
        for key in ('gain_margin_db', 'phase_margin_deg', 'crossover_hz', 'delay_margin_s'):
            entry[key] = loop.get(key)
        entry['loop_points'] = loop['points']
        entry['loop_amplitude_a'] = loop['amplitude_a']


CHECK_FACTORS = (0.7, 1.5)
"""The input delays (x the predicted delay margin) at which the prediction is checked."""


def check_delay_margins(results: dict, bases: Sequence[Run],
                        evaluate: Callable[[List[Run]], Sequence[dict]],
                        max_meae: float = 1.0) -> None:
    """
    Check each predicted ``delay_margin_s`` in closed loop (is it real?).

    The nominal run is simulated with the plant's continuous input delay
    (``Run.input_delay``) at 0.7 x and 1.5 x the margin. The prediction holds when the first
    run stays on track (MEAE <= ``max_meae`` rad/s, not diverged) and the second does not.
    Adds ``delay_check_meae`` (rad/s at each factor of :data:`CHECK_FACTORS`, inf when
    diverged) and ``delay_margin_confirmed`` (bool) to each controller with a finite
    positive margin; None for the others (no margin to check).

    Parameters
    ----------
    results : dict
        The results by controller (with ``delay_margin_s``), updated in place.
    bases : sequence of Run
        The nominal run of each controller.
    evaluate : callable
        Runs -> rows (:func:`roofbolter_study.compiled_loop.run_many` or a cluster's).
    max_meae : float, optional
        The MEAE (rad/s) of a run on track.
    """
    todo = []
    for base in bases:
        entry = results[base.controller]
        dm = entry.get('delay_margin_s')
        if dm is None or not (math.isfinite(dm) and dm > 0.0):
            entry['delay_check_meae'] = None
            entry['delay_margin_confirmed'] = None
            continue
        todo += [(base.controller, dataclasses.replace(base, input_delay=f * dm))
                 for f in CHECK_FACTORS]
    if not todo:
        return
    rows = evaluate([run for _, run in todo])
    n = len(CHECK_FACTORS)
    for k in range(0, len(todo), n):
        meae = [math.inf if row['diverged'] else float(row['MEAE']) for row in rows[k:k + n]]
        entry = results[todo[k][0]]
        entry['delay_check_meae'] = meae
        entry['delay_margin_confirmed'] = bool(meae[0] <= max_meae and not meae[1] <= max_meae)


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def load_gains(path: Optional[str]) -> dict:
    """
    Read ``{controller: {gain: value}}`` from a tune ``tuned.yaml`` (None: {}).

    Parameters
    ----------
    path : str or None
        The file written by ``tune``; None or '' reads nothing.

    Returns
    -------
    dict
        Controller name -> gain name -> value (the gains' units, see PARAMETERS.md).

    Raises
    ------
    MarginError
        The file cannot be read or is not a tune result.
    """
    if not path:
        return {}
    from roofbolter_study.tune import load_start
    from roofbolter_study.tune import TuneError

    try:
        return load_start(path)
    except TuneError as err:
        raise MarginError(str(err).replace('--start', '--gains')) from None


def main(argv: Optional[List[str]] = None) -> int:
    """
    Entry point of ``margins``; returns the exit status.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0; 2 with one line ``margins: error: ...`` for bad input; 130 when interrupted.
    """
    from roofbolter_study.study import resolve_engine
    from roofbolter_study.study import run_batch
    from roofbolter_study.study import StudyError

    ap = argparse.ArgumentParser(prog='margins', description=__doc__.strip().splitlines()[0])
    ap.add_argument('--controllers', default='all', help="comma-separated names or 'all'")
    ap.add_argument('--scenario', default='default', help='packaged name or YAML path')
    ap.add_argument('--seed', type=int, default=1, help='noise seed of the runs (default 1)')
    ap.add_argument('--preset', default='hydraulic', choices=('hydraulic', 'paper'))
    ap.add_argument('--gains', default=None, help='tuned.yaml of tune: margins of tuned gains')
    ap.add_argument('--out', default=None, help='write the margins as JSON here')
    ap.add_argument('--max-meae', type=float, default=DEFAULTS['max_meae'],
                    help='acceptable MEAE (rad/s, default %(default)s)')
    ap.add_argument('--max-clipped', type=float, default=DEFAULTS['max_clipped'],
                    help='acceptable clipped fraction (default %(default)s)')
    ap.add_argument('--max-delay', type=int, default=DEFAULTS['max_delay'],
                    help='delay search range (steps, default %(default)s)')
    ap.add_argument('--range', type=float, default=DEFAULTS['range'],
                    help='factor search range [1/R, R] (default %(default)s)')
    ap.add_argument('--tol', type=float, default=DEFAULTS['tol'],
                    help='relative tolerance of the log-scale searches (default %(default)s)')
    ap.add_argument('--noise-range', default='%g,%g' % (DEFAULTS['noise_low'],
                                                        DEFAULTS['noise_high']),
                    help='noise search range LOW,HIGH (rad/s, default %(default)s)')
    ap.add_argument('--engine', default='auto', choices=('auto', 'scalar', 'fast'))
    ap.add_argument('--amplitude', type=float, default=0.05,
                    help='peak of the multisine injected at the plant input for the classical '
                         'margins (A, default %(default)s)')
    ap.add_argument('--no-loop', action='store_true',
                    help='skip the classical margins (loop gain identification)')
    args = ap.parse_args(argv)
    try:
        names = (list(CONTROLLERS) if args.controllers == 'all'
                 else [c.strip() for c in args.controllers.split(',')])
        for c in names:
            if c not in CONTROLLERS:
                raise MarginError('--controllers: unknown %r; valid: %s'
                                  % (c, ', '.join(CONTROLLERS)))
        try:
            low, high = (float(x) for x in args.noise_range.split(','))
        except ValueError:
            raise MarginError('--noise-range: expected LOW,HIGH, got %r' % args.noise_range)
        if not (args.amplitude > 0.0 and math.isfinite(args.amplitude)):
            raise MarginError('--amplitude: must be a finite number > 0 A, got %r'
                              % args.amplitude)
        gains = load_gains(args.gains)
        bases = [Run(c, args.scenario, 0, args.seed,
                     gains=tuple(sorted(gains.get(c, {}).items())), preset=args.preset)
                 for c in names]
        engine = resolve_engine(args.engine)
        results = compute_margins(
            bases, lambda runs: run_batch(runs, engine), max_meae=args.max_meae,
            max_clipped=args.max_clipped, max_delay=args.max_delay, range=args.range,
            tol=args.tol, noise_low=low, noise_high=high)
        if not args.no_loop:
            add_loop_margins(results, bases, args.amplitude)
            check_delay_margins(results, bases, lambda runs: run_batch(runs, engine),
                                args.max_meae)
    except (MarginError, RunError, StudyError) as err:
        print('margins: error: %s' % err, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('margins: interrupted', file=sys.stderr)
        return 130
    counts = results.pop('_counts')
    print(format_table(results))
    print('margins: %d runs in %d rounds (scenario %s, seed %d, MEAE <= %g rad/s, clipped '
          '<= %g)' % (counts['runs'], counts['rounds'], args.scenario, args.seed,
                      args.max_meae, args.max_clipped))
    if args.out:
        doc = {'scenario': args.scenario, 'seed': args.seed, 'preset': args.preset,
               'gains': args.gains, 'criteria': {
                   'max_meae': args.max_meae, 'max_clipped': args.max_clipped,
                   'max_delay': args.max_delay, 'range': args.range, 'tol': args.tol,
                   'noise_range': [low, high]},
               'counts': counts, 'controllers': _json_safe(results)}
        try:
            folder = os.path.dirname(os.path.abspath(args.out))
            os.makedirs(folder, exist_ok=True)
            with open(args.out, 'w', encoding='utf-8') as f:
                json.dump(doc, f, indent=1, allow_nan=False)
                f.write('\n')
        except OSError as err:
            print('margins: error: %s' % err, file=sys.stderr)
            return 2
        print('margins: wrote %s' % args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
