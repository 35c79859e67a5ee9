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
A verdict campaign: SMC-INESO against each rival, in every scenario x condition cell.

    verdict SPEC.yaml --out DIR [--workers N] [--scheduler tcp://HOST:PORT]
                      [--engine auto|scalar|fast]

Every cell scores the same held-out runs for every controller under one condition (preset
gains, tuned, real actuators), so cells are paired; a diverged run or one above
``failure_meae`` is a failure.

Details: docs/modules.md, ``roofbolter_study.campaign``.
"""

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from roofbolter_control.presets import preset_params
from roofbolter_control.registry import CONTROLLERS
from roofbolter_control.registry import PAPER_LABELS
from roofbolter_ros import yamlio
from roofbolter_study.indices import ERROR_INDICES
from roofbolter_study.indices import INDICES
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import RunError
from roofbolter_study.spec import make_runs
from roofbolter_study.spec import parse_spec
from roofbolter_study.spec import SpecError

CONDITIONS = ('untuned', 'tuned', 'robust-tuned', 'delay', 'valve-lag', 'paper-normalisation')
"""Every condition a campaign may name."""

TUNING = {'tuned': {'evaluations', 'train', 'box'},
          'robust-tuned': {'evaluations', 'train', 'box'}}
"""Conditions that tune -> their options."""

ACTUATORS = {'delay': {'delay_max': 0.002},
             'valve-lag': {'lag_low': 0.002, 'lag_high': 0.008},
             'robust-tuned': {'delay_max': 0.002, 'lag_low': 0.002, 'lag_high': 0.008}}
"""Conditions with real actuators -> their options and defaults (s)."""

ACTUATOR_MAX = 0.1
"""Largest input delay or valve time constant a condition may sample (s)."""

_ACTUATOR_STREAM = 15          # the issue number: a stream of its own, apart from the spec's

REFERENCE = 'smc_ineso'
ALPHA = 0.05
RESAMPLES = 2000
CSV_KEYS = ('scenario', 'condition', 'controller', 'run', 'seed') + tuple(INDICES) + ('failed',)
_VERDICT_KEYS = ('conditions', 'failure_meae', 'scenarios')
_MAX_BYTES = 8 << 30


class VerdictError(ValueError):
    """A campaign spec or option is invalid; one-line message."""


@dataclasses.dataclass(frozen=True)
class Cell:
    """One (scenario, condition) of a campaign: its study spec and the condition's options."""

    scenario: str
    condition: str
    options: Tuple[Tuple[str, Any], ...]
    spec: Any


def _number(value: Any, field: str, low: float, integer: bool = False) -> float:
    ok = not isinstance(value, bool) and isinstance(value, int if integer else (int, float))
    if not ok or not math.isfinite(value) or value < low:
        raise VerdictError('%s: must be %s >= %g, got %r'
                           % (field, 'an integer' if integer else 'a number', low, value))
    return value


def parse_campaign(data: Any, source: str = '') -> Tuple[List[Cell], dict]:
    """
    Validate a campaign spec (a mapping as read from YAML) and return its cells and settings.

    Parameters
    ----------
    data : object
        The campaign spec (a mapping as read from YAML).
    source : str, optional
        The file it came from (in the messages).

    Raises
    ------
    VerdictError
        Any problem, with the field first; nothing has run.
    """
    if not isinstance(data, dict):
        raise VerdictError('spec: must be a mapping, got %s' % type(data).__name__)
    conditions = data.get('conditions')
    if not isinstance(conditions, dict) or not conditions:
        raise VerdictError('conditions: must be a non-empty mapping of %s'
                           % ', '.join(CONDITIONS))
    parsed = {}
    for name, options in conditions.items():
        if name not in CONDITIONS:
            raise VerdictError('conditions.%s: unknown condition; valid: %s'
                               % (name, ', '.join(CONDITIONS)))
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise VerdictError('conditions.%s: must be a mapping of options' % name)
        allowed = TUNING.get(name, set()) | set(ACTUATORS.get(name, {}))
        for key in options:
            if key not in allowed:
                raise VerdictError('conditions.%s.%s: unknown option%s' % (
                    name, key, '; valid: ' + ', '.join(sorted(allowed)) if allowed else ''))
        if name in TUNING:
            for key in ('evaluations', 'train'):
                if key not in options:
                    raise VerdictError('conditions.%s.%s: a tuning condition needs its budget '
                                       '(evaluations and train)' % (name, key))
            _number(options['evaluations'], 'conditions.%s.evaluations' % name, 2, True)
            _number(options['train'], 'conditions.%s.train' % name, 1, True)
            box = _number(options.get('box', 4.0), 'conditions.%s.box' % name, 1.0)
            if box <= 1.0:
                raise VerdictError('conditions.%s.box: must be > 1, got %r' % (name, box))
        if name in ACTUATORS:
            options = dict(ACTUATORS[name], **options)
            for key in ACTUATORS[name]:
                value = _number(options[key], 'conditions.%s.%s' % (name, key), 0.0)
                if value > ACTUATOR_MAX:
                    raise VerdictError('conditions.%s.%s: at most %g s, got %r'
                                       % (name, key, ACTUATOR_MAX, value))
            if 'lag_low' in options and options['lag_high'] < options['lag_low']:
                raise VerdictError('conditions.%s.lag_high: must be >= lag_low (%r s), got %r'
                                   % (name, options['lag_low'], options['lag_high']))
        parsed[name] = tuple(sorted(options.items()))
    failure = _number(data.get('failure_meae', 5.0), 'failure_meae', 0.0)
    train = max([dict(o)['train'] for c, o in parsed.items() if c in TUNING] or [0])
    entries = data.get('scenarios')
    if not isinstance(entries, list) or not entries:
        raise VerdictError('scenarios: must be a non-empty list of names or {name, preset}')
    base = {k: v for k, v in data.items() if k not in _VERDICT_KEYS}
    runs = base.get('runs')
    cells = []
    skipped: List[str] = []
    for k, entry in enumerate(entries):
        if isinstance(entry, str):
            entry = {'name': entry}
        if not isinstance(entry, dict) or set(entry) - {'name', 'preset', 'plant'} \
                or 'name' not in entry:
            raise VerdictError('scenarios[%d]: a name or {name, preset, plant}, got %r'
                               % (k, entry))
        study = dict(base, scenarios=[entry['name']])
        for key in ('preset', 'plant'):
            if key in entry:
                study[key] = entry[key]
        if isinstance(runs, int) and not isinstance(runs, bool):
            study['runs'] = runs + train
        try:
            spec = parse_spec(study, source=source)
            make_runs(spec)         # every sampled plant is valid before anything runs
        except (SpecError, RunError) as err:
            raise VerdictError('scenarios[%d] (%s): %s' % (k, entry['name'], err)) from None
        if REFERENCE not in spec.controllers or len(spec.controllers) < 2:
            raise VerdictError('controllers: needs %s and at least one rival' % REFERENCE)
        reduced = _reduced(spec.scenarios[0])
        for name, options in parsed.items():
            if name in ACTUATORS and reduced:
                skipped.append('%s/%s: the reduced model (Eq. 11) has no valve and no input '
                               'delay' % (os.path.basename(entry['name']), name))
                continue
            cells.append(Cell(spec.scenarios[0], name, options, spec))
    if not cells:
        raise VerdictError('conditions: no cell to run (%s)' % '; '.join(skipped))
    settings = {'failure_meae': float(failure), 'train': train, 'runs': runs,
                'skipped': skipped}
    _check_memory(cells, settings)
    return cells, settings


def _check_memory(cells: Sequence[Cell], settings: dict) -> None:
    """Refuse a campaign whose rows or per-run arrays would not fit in memory."""
    from roofbolter_study.scalar_loop import nominal_scenario

    rows = 0
    for cell in cells:
        steps = nominal_scenario(cell.scenario).total_steps + 1
        if steps * 16 * 4 > _MAX_BYTES // 8:
            raise VerdictError('scenarios: %s has %d steps a run, too many to hold (at most '
                               '%d)' % (cell.scenario, steps, _MAX_BYTES // 8 // 64))
        rows += cell.spec.total_runs
    if rows * 2048 > _MAX_BYTES:
        raise VerdictError('runs: %d rows in all would exceed %d GiB' % (rows, _MAX_BYTES >> 30))


def load_campaign(path: str) -> Tuple[List[Cell], dict]:
    """Read and validate a campaign spec file (:func:`parse_campaign`)."""
    if not os.path.isfile(path):
        raise VerdictError('spec: no such file %r' % path)
    try:
        data = yamlio.load_yaml(path, VerdictError)
    except UnicodeDecodeError as err:
        raise VerdictError('spec: %s: not UTF-8 text: %s' % (path, err)) from None
    return parse_campaign(data, source=path)


def _reduced(scenario: str) -> bool:
    """Tell whether ``scenario`` runs the reduced model (Eq. 11: no valve, no delay)."""
    from roofbolter_study.scalar_loop import nominal_scenario

    return nominal_scenario(scenario).model == 'reduced'


def actuated(run: Run, options: Sequence[Tuple[str, Any]], seed: int) -> Run:
    """
    Return ``run`` with the condition's input delay and valve lag (s) drawn for its index.

    Parameters
    ----------
    run : Run
        A run of the cell.
    options : sequence of (str, value)
        The condition's options (``delay_max``, ``lag_low``, ``lag_high``, in s).
    seed : int
        The spec's seed. The delay and then the lag come from one stream of (seed, run
        index), whatever the controller or condition, so the runs stay paired.
    """
    opts = dict(options)
    rng = np.random.default_rng([int(seed), int(run.index), _ACTUATOR_STREAM])
    delay = float(rng.uniform(0.0, 1.0))
    lag = float(rng.uniform(0.0, 1.0))
    if 'delay_max' in opts:
        run = dataclasses.replace(run, input_delay=delay * float(opts['delay_max']))
    if 'lag_low' in opts:
        low, high = float(opts['lag_low']), float(opts['lag_high'])
        run = dataclasses.replace(run, valve_time_constant=low + lag * (high - low))
    return run


def _paper_normalised(run: Run) -> Run:
    params = preset_params(run.controller, run.preset)
    if 'ineso_error_scale' not in params:
        return run
    gains = dict(run.gains)
    gains['ineso_error_scale'] = 1.0
    return dataclasses.replace(run, gains=tuple(sorted(gains.items())))


def cell_runs(cell: Cell, settings: dict, tuned: Optional[Dict[str, dict]] = None
              ) -> List[Run]:
    """
    Return the held-out runs a cell scores, with the condition applied.

    Parameters
    ----------
    cell : Cell
        The cell.
    settings : dict
        The campaign's settings (``train``: the training runs).
    tuned : dict, optional
        The tuned gains by controller (for a tuning condition).
    """
    runs = _actuated_runs(cell, lambda r: r.index >= settings['train'])
    if cell.condition == 'paper-normalisation':
        return [_paper_normalised(r) for r in runs]
    if cell.condition in TUNING:
        out = []
        for r in runs:
            gains = dict(r.gains)
            gains.update((tuned or {})[r.controller])
            out.append(dataclasses.replace(r, gains=tuple(sorted(gains.items()))))
        return out
    return runs


def training_runs(cell: Cell, controller: str) -> List[Run]:
    """
    Return runs 0 .. train - 1 of ``controller`` in the cell's scenario.

    Parameters
    ----------
    cell : Cell
        The cell.
    controller : str
        The controller.
    """
    train = dict(cell.options)['train']
    return _actuated_runs(cell, lambda r: r.controller == controller and r.index < train)


def _actuated_runs(cell: Cell, keep: Callable[[Run], bool]) -> List[Run]:
    """Return the cell's runs that ``keep`` selects, with its condition's actuators."""
    runs = [r for r in make_runs(cell.spec) if keep(r)]
    if cell.condition in ACTUATORS:
        runs = [actuated(r, cell.options, cell.spec.seed) for r in runs]
    return runs


def _rank_values(x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    from roofbolter_study.report import _finite_substitute

    return _finite_substitute(np.asarray(x, float), np.asarray(y, float))


def median_ci(d: np.ndarray, seed: int, resamples: int = RESAMPLES,
              level: float = 0.95) -> Tuple[float, float, float]:
    """
    Return the median of ``d`` and its percentile bootstrap CI (seeded).

    Parameters
    ----------
    d : numpy.ndarray
        The samples (the paired differences).
    seed : int
        The bootstrap's seed.
    resamples : int, optional
        The bootstrap resamples.
    level : float, optional
        The confidence level.
    """
    if d.size == 0:
        return math.nan, math.nan, math.nan
    med = float(np.median(d))
    if d.size < 2 or np.all(d == d[0]):
        return med, med, med
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, d.size, size=(resamples, d.size))
    meds = np.median(d[picks], axis=1)
    tail = (1.0 - level) / 2.0
    return med, float(np.quantile(meds, tail)), float(np.quantile(meds, 1.0 - tail))


def compare(x: Sequence[float], y: Sequence[float], seed: int) -> dict:
    """
    Compare paired samples: ``x`` (SMC-INESO) against ``y`` (a rival), a win = a lower value.

    Returns ``n_pairs``, ``win_rate`` (wins / n_pairs, ties not counted as wins), ``ties``,
    ``median_diff`` (of x - y), ``ci_low``, ``ci_high``, ``p_raw`` (Wilcoxon signed-rank,
    two-sided; 1.0 when every difference is 0).

    Parameters
    ----------
    x, y : sequence of float
        The paired samples.
    seed : int
        The bootstrap's seed.
    """
    from roofbolter_study.report import wilcoxon_p

    a, b = _rank_values(np.asarray(x, float), np.asarray(y, float))
    d = a - b
    n = int(d.size)
    med, low, high = median_ci(d, seed)
    return {'n_pairs': n, 'win_rate': float(np.sum(d < 0)) / n if n else math.nan,
            'ties': int(np.sum(d == 0)), 'median_diff': med, 'ci_low': low, 'ci_high': high,
            'p_raw': wilcoxon_p(np.asarray(x, float), np.asarray(y, float))}


def outcome(entry: dict, alpha: float = ALPHA) -> str:
    """
    Return 'better', 'worse' or 'tie' from the CI of the median difference and p_holm.

    Parameters
    ----------
    entry : dict
        A comparison (:func:`compare`) with its ``p_holm``.
    alpha : float, optional
        The significance level.
    """
    if not entry['p_holm'] < alpha:
        return 'tie'
    if entry['ci_high'] < 0.0:
        return 'better'
    if entry['ci_low'] > 0.0:
        return 'worse'
    return 'tie'


def judge(rows: Sequence[dict], failure_meae: float, seed: int = 0) -> dict:
    """
    Compute the verdict matrix and the failure table from campaign rows (``runs.csv`` rows).

    Returns ``{'matrix': [...], 'failures': [...]}`` (see the module doc).

    Parameters
    ----------
    rows : sequence of dict
        The campaign's rows.
    failure_meae : float
        The MEAE (rad/s) above which a run failed.
    seed : int, optional
        The bootstrap's seed (comparison k uses ``seed + k``).
    """
    from roofbolter_study.report import holm

    groups: Dict[Tuple[str, str], Dict[str, Dict[int, dict]]] = {}
    for row in rows:
        cell = groups.setdefault((row['scenario'], row['condition']), {})
        cell.setdefault(row['controller'], {})[int(row['run'])] = row
    matrix, failures = [], []
    for (scenario, condition), per in groups.items():
        for controller, by_run in per.items():
            meae = np.array([r['MEAE'] for r in by_run.values()], float)
            failed = [bool(r['failed']) for r in by_run.values()]
            failures.append({'scenario': scenario, 'condition': condition,
                             'controller': controller, 'runs': len(failed),
                             'failure_rate': sum(failed) / len(failed),
                             'p95_meae': float(np.quantile(meae, 0.95, method='inverted_cdf')),
                             'worst_meae': float(np.max(meae))})
        mine = per.get(REFERENCE, {})
        for rival in (c for c in CONTROLLERS if c in per and c != REFERENCE):
            common = sorted(set(mine) & set(per[rival]))
            for k, index in enumerate(INDICES):
                x = [mine[i][index] for i in common]
                y = [per[rival][i][index] for i in common]
                entry: Dict[str, Any] = {'scenario': scenario, 'condition': condition,
                                         'rival': rival, 'index': index}
                entry.update(compare(x, y, seed + k))
                matrix.append(entry)
    adjusted = holm([float(e['p_raw']) for e in matrix])
    for entry, p in zip(matrix, adjusted):
        entry['p_holm'] = p
        entry['outcome'] = outcome(entry)
    return {'matrix': matrix, 'failures': failures}


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def format_markdown(result: dict, settings: dict) -> str:
    """
    Return ``verdict.md``: per cell a rival x index table of outcomes, then the failures.

    Parameters
    ----------
    result : dict
        The verdict (:func:`judge`).
    settings : dict
        The campaign's settings.
    """
    out = ['# Verdict: %s against each rival' % PAPER_LABELS[REFERENCE], '',
           'Cell entries: outcome (win rate). better/worse: the bootstrap CI of the median '
           'paired difference excludes 0 and Holm-corrected Wilcoxon p < %g; else tie. '
           'Failure: diverged or MEAE > %g rad/s.' % (ALPHA, settings['failure_meae']), '']
    if settings.get('skipped'):
        out += ['Not run: ' + '; '.join(settings['skipped']) + '.', '']
    cells: Dict[Tuple[str, str], list] = {}
    for e in result['matrix']:
        cells.setdefault((e['scenario'], e['condition']), []).append(e)
    for (scenario, condition), entries in cells.items():
        out += ['## %s, %s' % (os.path.basename(scenario), condition), '',
                '| rival | ' + ' | '.join(INDICES) + ' |',
                '| --- |' + ' --- |' * len(INDICES)]
        for rival in dict.fromkeys(e['rival'] for e in entries):
            row = {e['index']: e for e in entries if e['rival'] == rival}
            out.append('| %s | %s |' % (PAPER_LABELS[rival], ' | '.join(
                '%s (%.2f)' % (row[i]['outcome'], row[i]['win_rate']) for i in INDICES)))
        out.append('')
    out += ['## Failures', '', '| scenario | condition | controller | failure rate | '
            'p95 MEAE (rad/s) | worst MEAE (rad/s) |', '| --- | --- | --- | ---: | ---: | ---: |']
    for f in result['failures']:
        out.append('| %s | %s | %s | %.3f | %.4g | %.4g |' % (
            os.path.basename(f['scenario']), f['condition'], PAPER_LABELS[f['controller']],
            f['failure_rate'], f['p95_meae'], f['worst_meae']))
    return '\n'.join(out) + '\n'


def headline(result: dict, settings: dict) -> str:
    """
    Return the headline of a verdict (Markdown): one sentence, then a table of the cells.

    For each (scenario, condition): how many of the rival x error-index comparisons
    SMC-INESO wins (``better``), ties and loses (``worse``), the same for the input indices,
    its failure rate and the controller with the lowest one. The sentence names the cells
    where SMC-INESO is better than worse on the error indices, the others, and the range of
    its failure rate. README's verdict section is this text (``headline.md``).

    Parameters
    ----------
    result : dict
        The verdict (:func:`judge`).
    settings : dict
        The campaign's settings.
    """
    cells: Dict[Tuple[str, str], Dict[str, List[int]]] = {}
    for e in result['matrix']:
        key = (os.path.basename(e['scenario']), e['condition'])
        part = 'error' if e['index'] in ERROR_INDICES else 'input'
        counts = cells.setdefault(key, {'error': [0, 0, 0], 'input': [0, 0, 0]})[part]
        counts[('better', 'tie', 'worse').index(e['outcome'])] += 1
    fails: Dict[Tuple[str, str], Dict[str, float]] = {}
    for f in result['failures']:
        key = (os.path.basename(f['scenario']), f['condition'])
        fails.setdefault(key, {})[f['controller']] = f['failure_rate']
    good = [k for k, c in cells.items() if c['error'][0] > c['error'][2]]
    bad = [k for k in cells if k not in good]
    mine = {k: v.get(REFERENCE, math.nan) for k, v in fails.items()}

    def names(keys: Sequence[Tuple[str, str]]) -> str:
        return ', '.join('%s/%s' % k for k in keys) or 'none'

    worst = max(mine, key=lambda k: mine[k]) if mine else None
    out = ['On the error indices SMC-INESO is better than worse against its eight rivals in %d '
           'of %d cells (%s); not in %s. Its failure rate (diverged or MEAE > %g rad/s) is '
           '%.1f-%.1f %% (highest: %s).'
           % (len(good), len(cells), names(good), names(bad), settings['failure_meae'],
              100 * min(mine.values(), default=math.nan),
              100 * max(mine.values(), default=math.nan),
              '%s/%s' % worst if worst else '-'), '',
           '| scenario | condition | error indices: better / tie / worse | input indices: '
           'better / tie / worse | SMC-INESO failure rate | lowest failure rate |',
           '| --- | --- | ---: | ---: | ---: | --- |']
    for key, c in cells.items():
        rates = fails.get(key, {})
        best = min(rates, key=lambda k: (rates[k], k)) if rates else None
        err, inp = c['error'], c['input']
        out.append('| %s | %s | %d / %d / %d | %d / %d / %d | %.1f %% | %s %s |' % (
            key[0], key[1], err[0], err[1], err[2], inp[0], inp[1], inp[2],
            100 * mine.get(key, math.nan), PAPER_LABELS[best] if best else '-',
            '%.1f %%' % (100 * rates[best]) if best else ''))
    if settings.get('skipped'):
        out += ['', 'Not run: ' + '; '.join(settings['skipped']) + '.']
    return '\n'.join(out) + '\n'


def _csv_row(cell: Cell, row: dict, failure: float) -> dict:
    out = {'scenario': os.path.basename(cell.scenario), 'condition': cell.condition,
           'controller': row['controller'], 'run': row['index'], 'seed': row['seed']}
    for index in INDICES:
        out[index] = row[index]
    out['failed'] = bool(row['diverged'] or not row['MEAE'] <= failure)
    return out


def run_campaign(cells: Sequence[Cell], settings: dict, out: str,
                 evaluate: Callable[[Sequence[Run]], List[dict]], seed: int = 0) -> dict:
    """
    Run every cell (tuning first where the condition tunes), write DIR = ``out``.

    ``evaluate(runs) -> rows`` runs closed loops (cached by the caller). Returns the verdict
    (:func:`judge`).

    Parameters
    ----------
    cells : sequence of Cell
        The cells.
    settings : dict
        The campaign's settings.
    out : str
        The output directory DIR.
    evaluate : callable
        Runs -> rows.
    seed : int, optional
        The bootstrap's seed (:func:`judge`).
    """
    from roofbolter_study.tune import tune_controller

    rows = []
    tuning = {}
    for cell in cells:
        tuned = None
        if cell.condition in TUNING:
            opts = dict(cell.options)
            tuned = {}
            for controller in cell.spec.controllers:
                res = tune_controller(controller, training_runs(cell, controller), evaluate,
                                      opts['evaluations'], cell.spec.seed,
                                      float(opts.get('box', 4.0)))
                tuned[controller] = res['gains']
                tuning['%s/%s/%s' % (os.path.basename(cell.scenario), cell.condition,
                                     controller)] = {
                    'gains': res['gains'], 'train_start': res['train_start'],
                    'train_tuned': res['train_tuned']}
        runs = cell_runs(cell, settings, tuned)
        rows += [_csv_row(cell, r, settings['failure_meae']) for r in evaluate(runs)]
    result = judge(rows, settings['failure_meae'], seed)
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, 'runs.csv'), 'w', encoding='utf-8', newline='') as f:
        w = csv.DictWriter(f, fieldnames=CSV_KEYS)
        w.writeheader()
        for row in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    doc = {'settings': settings, 'tuning': tuning, **result}
    with open(os.path.join(out, 'verdict.json'), 'w', encoding='utf-8') as f:
        json.dump(_json_safe(doc), f, indent=1, allow_nan=False)
        f.write('\n')
    with open(os.path.join(out, 'verdict.md'), 'w', encoding='utf-8') as f:
        f.write(format_markdown(result, settings))
    with open(os.path.join(out, 'headline.md'), 'w', encoding='utf-8') as f:
        f.write(headline(result, settings))
    return result


class CachedEvaluator:
    """
    ``evaluate(runs)``: rows from ``out/cache.jsonl``, the others run on one Dask cluster.

    A context manager: the cluster (``study._Dask``: ``workers`` local processes or the
    scheduler at ``scheduler``) lives as long as the campaign, so the optimizer's many small
    batches do not each start one. Every finished run is cached at once (a campaign that is
    interrupted resumes).

    Parameters
    ----------
    out : str
        The campaign's directory (its ``cache.jsonl``).
    engine : str
        The engine the runs go through.
    workers : int, optional
        Local worker processes (default: as the study's).
    scheduler : str, optional
        The address of a Dask scheduler (instead of local workers).
    """

    def __init__(self, out: str, engine: str, workers: Optional[int] = None,
                 scheduler: Optional[str] = None) -> None:
        from roofbolter_study.cache import RunCache
        from roofbolter_study.study import default_workers
        from roofbolter_study.study import DEFAULT_BATCH

        os.makedirs(out, exist_ok=True)
        self.cache = RunCache(os.path.join(out, 'cache.jsonl'))
        self.engine = engine
        self.batch = DEFAULT_BATCH[engine]
        self.workers = workers or default_workers()
        self.scheduler = scheduler
        self.dask: Any = None
        self.executed = 0
        self.reused = 0

    def __enter__(self) -> 'CachedEvaluator':
        from roofbolter_study.study import _Dask

        self.dask = _Dask(self.workers, self.scheduler)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.dask.__exit__(*exc)

    def __call__(self, runs: Sequence[Run]) -> List[dict]:
        """Return the rows of ``runs`` in their order (cached, or run now)."""
        from roofbolter_study.study import run_batch
        from roofbolter_study.study import StudyFailed

        runs = list(runs)
        keys = [r.key() for r in runs]
        rows: List[Optional[dict]] = [self.cache.get(k, self.engine) for k in keys]
        todo: Dict[str, Run] = {}
        for i, row in enumerate(rows):
            if row is None:
                todo.setdefault(keys[i], runs[i])
        self.reused += len(runs) - len(todo)
        unique = list(todo)
        chunks = [unique[i:i + self.batch] for i in range(0, len(unique), self.batch)]
        futures = [self.dask.client.submit(run_batch, [todo[k] for k in chunk], self.engine,
                                           pure=False) for chunk in chunks]
        got = {}
        failures = []
        for chunk, future in zip(chunks, futures):
            try:
                result = future.result()
            except Exception as err:  # noqa: B902 - a task's failure, reported per run
                failures += [(todo[k], '%s: %s' % (type(err).__name__, err)) for k in chunk]
                continue
            for key, row in zip(chunk, result):
                self.cache.put(key, self.engine, row)
                got[key] = row
        if failures:
            raise StudyFailed(failures)
        self.executed += len(unique)
        return [row if row is not None else got[key] for row, key in zip(rows, keys)]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``verdict``; returns the exit status."""
    from roofbolter_study.study import resolve_engine
    from roofbolter_study.study import StudyError
    from roofbolter_study.study import StudyFailed
    from roofbolter_study.tune import TuneError

    ap = argparse.ArgumentParser(prog='verdict', description=__doc__.strip().splitlines()[0])
    ap.add_argument('spec', help='campaign spec (YAML; studies/verdict.yaml)')
    ap.add_argument('--out', required=True, help='output directory (resumes from its cache)')
    ap.add_argument('--workers', type=int, default=None, help='local Dask worker processes')
    ap.add_argument('--scheduler', default=None, help='address of a running Dask scheduler')
    ap.add_argument('--engine', default='auto', choices=('auto', 'scalar', 'fast'))
    args = ap.parse_args(argv)
    try:
        if args.workers is not None and args.workers < 1:
            raise VerdictError('--workers: must be >= 1, got %d' % args.workers)
        cells, settings = load_campaign(args.spec)
        engine = resolve_engine(args.engine)
        with CachedEvaluator(args.out, engine, args.workers, args.scheduler) as evaluate:
            result = run_campaign(cells, settings, args.out, evaluate)
    except (VerdictError, StudyError, TuneError, RunError) as err:
        print('verdict: error: %s' % err, file=sys.stderr)
        return 2
    except StudyFailed as err:
        print('verdict: %s' % err, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('verdict: interrupted (finished runs are cached in %s)' % args.out,
              file=sys.stderr)
        return 130
    counts: Dict[str, int] = {}
    for e in result['matrix']:
        counts[e['outcome']] = counts.get(e['outcome'], 0) + 1
    print('verdict: %d closed-loop runs (%d run now, %d from the cache); %d comparisons: %s; '
          'wrote %s' % (evaluate.executed + evaluate.reused, evaluate.executed, evaluate.reused,
                        len(result['matrix']),
                        ', '.join('%d %s' % (n, k) for k, n in sorted(counts.items())),
                        os.path.join(args.out, 'verdict.md')))
    return 0


if __name__ == '__main__':
    sys.exit(main())
