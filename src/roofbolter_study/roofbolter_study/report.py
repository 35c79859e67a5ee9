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
The study report: statistics, figures and a verdict on the paper's claim, from runs.csv.

    study_report DIR [--tuned DIR2] [--margins margins.json] [--out OUT] [--seed 0]
                     [--resamples 2000] [--alpha 0.05]

Paired statistics per index with bootstrap confidence intervals, win rates, figures and
the verdict, from a study's runs.csv (and optionally a tuned study and margins).

Details: docs/modules.md, ``roofbolter_study.report``.
"""

import argparse
import json
import math
import os
import sys
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt
from roofbolter_control.registry import CONTROLLERS
from roofbolter_study.indices import ERROR_INDICES
from roofbolter_study.indices import INDICES
from roofbolter_study.scalar_loop import ROW_KEYS

REFERENCE = 'smc_ineso'
"""The controller the paper proposes; the paired tests compare it with every other."""

RESULT_KEYS = INDICES + ('clipped', 'diverged', 'wall_time')
PAIR_KEYS = tuple(k for k in ROW_KEYS if k not in RESULT_KEYS and k != 'controller')
"""Row keys that identify a sample (the same for every controller of a study)."""

WIN_INDICES = ('MEAE', 'MAAE')
"""Indices whose win-rate matrices the report shows."""

UNITS = dict(zip(INDICES, ('rad/s', 'rad/s', 'rad/s', 'rad s', 'A', 'A', 'A', 'A s^2')))


class ReportError(ValueError):
    """The study output cannot be reported; one-line message."""


# ---------------------------------------------------------------------------------------------
# input

def load_rows(folder: str) -> list:
    """
    Read the rows of a study folder: ``runs.csv`` (preferred) or ``runs.json``.

    Parameters
    ----------
    folder : str
        The study output folder.

    Returns
    -------
    list of dict
        The rows (keys :data:`roofbolter_study.scalar_loop.ROW_KEYS`; a diverged run's missing
        indices as inf).

    Raises
    ------
    ReportError
        Naming the file and line or field when it is missing or malformed, or holds a
        non-finite index of a run that did not diverge.
    """
    from roofbolter_study.study import read_rows

    csv_path = os.path.join(folder, 'runs.csv')
    json_path = os.path.join(folder, 'runs.json')
    if os.path.isfile(csv_path):
        try:
            rows = read_rows(csv_path)
        except (OSError, UnicodeDecodeError, ValueError) as err:
            raise ReportError(str(err).splitlines()[0] if str(err) else csv_path) from None
        where = csv_path
    elif os.path.isfile(json_path):
        rows = _read_json(json_path)
        where = json_path
    else:
        raise ReportError('%s: no runs.csv or runs.json' % folder)
    if not rows:
        raise ReportError('%s: no runs' % where)
    for number, row in enumerate(rows, start=1):
        if row['controller'] not in CONTROLLERS:
            raise ReportError('%s: run %d: unknown controller %r'
                              % (where, number, row['controller']))
        for key in INDICES:
            if not row['diverged'] and not math.isfinite(row[key]):
                raise ReportError('%s: run %d: %s is %r but the run did not diverge'
                                  % (where, number, key, row[key]))
    return rows


def _read_json(path: str) -> List[Dict[str, Any]]:
    try:
        with open(path, 'r', encoding='utf-8') as f:
            data = json.load(f)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ReportError('%s: %s' % (path, str(err).splitlines()[0])) from None
    if not isinstance(data, list):
        raise ReportError('%s: must be a JSON array of rows' % path)
    rows: List[Dict[str, Any]] = []
    for number, item in enumerate(data, start=1):
        if not isinstance(item, dict) or list(item) != list(ROW_KEYS):
            raise ReportError('%s: run %d: keys differ from a study row' % (path, number))
        row = dict(item)
        if not isinstance(row['diverged'], bool):
            raise ReportError('%s: run %d: diverged must be true or false' % (path, number))
        for key in ROW_KEYS:
            value = row[key]
            if key in ('controller', 'scenario'):
                ok = isinstance(value, str)
            elif key in ('index', 'seed', 'delay_steps'):
                ok = isinstance(value, int) and not isinstance(value, bool)
            elif key == 'diverged':
                continue
            elif value is None and key in INDICES and row['diverged']:
                row[key] = math.inf
                continue
            else:
                ok = isinstance(value, (int, float)) and not isinstance(value, bool)
                if ok:
                    try:
                        row[key] = float(value)
                    except OverflowError:       # an integer beyond the float range
                        ok = False
            if not ok:
                raise ReportError('%s: run %d: %s: bad value %r' % (path, number, key, value))
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------------
# statistics

def holm(pvalues: Sequence[float]) -> list:
    """
    Holm's step-down adjustment of ``pvalues`` (family-wise error rate).

    The i-th smallest p (i = 0, 1, ...) of m becomes ``max over j <= i of min(1, (m - j) p_j)``;
    NaN stays NaN and does not count in m.

    Parameters
    ----------
    pvalues : sequence of float
        The p-values of one family of tests.

    Returns
    -------
    list of float
        The adjusted p-values, in the order of ``pvalues``.
    """
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, math.nan)
    valid = np.flatnonzero(~np.isnan(p))
    m = len(valid)
    order = valid[np.argsort(p[valid], kind='stable')]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out.tolist()


def paired(rows: Sequence[dict],
           controllers: Sequence[str]) -> Tuple[List[tuple], Dict[str, np.ndarray], int]:
    """
    Paired samples of ``controllers`` in ``rows``.

    Parameters
    ----------
    rows : sequence of dict
        Study rows.
    controllers : sequence of str
        The controllers to pair (the columns of the arrays).

    Returns
    -------
    tuple
        ``(keys, values, dropped)``: the sample keys (tuples of :data:`PAIR_KEYS`) that every
        controller ran, ``values[index]`` an array (samples x controllers) per index (inf for
        a diverged run; the index's unit, :data:`UNITS`), and the number of rows left out
        because some controller lacks the sample.

    Raises
    ------
    ReportError
        A sample ran twice for one controller.
    """
    table: Dict[tuple, Dict[str, dict]] = {}
    for row in rows:
        key = tuple(row[k] for k in PAIR_KEYS)
        per = table.setdefault(key, {})
        if row['controller'] in per:
            raise ReportError('sample %s ran twice for %s' % (dict(zip(PAIR_KEYS, key)),
                                                              row['controller']))
        per[row['controller']] = row
    keys = sorted(k for k, per in table.items() if all(c in per for c in controllers))
    dropped = sum(len(per) for k, per in table.items()
                  if not all(c in per for c in controllers))
    values: Dict[str, np.ndarray] = {}
    for index in INDICES:
        values[index] = np.array([[math.inf if table[k][c]['diverged'] else table[k][c][index]
                                   for c in controllers] for k in keys], dtype=float)
    return keys, values, dropped


def win_rates(values: np.ndarray) -> np.ndarray:
    """
    ``W[a, b]``: share of samples (rows) where column a is lower than b; ties count 1/2.

    Parameters
    ----------
    values : numpy.ndarray
        Samples x controllers, one index (inf for a diverged run).

    Returns
    -------
    numpy.ndarray
        Controllers x controllers win rates (diagonal and no samples: NaN).
    """
    n, m = values.shape
    w = np.full((m, m), math.nan)
    if n == 0:
        return w
    for a in range(m):
        for b in range(m):
            if a == b:
                continue
            x = values[:, a]
            y = values[:, b]
            w[a, b] = (np.sum(x < y) + 0.5 * np.sum(x == y)) / n
    return w


def _finite_substitute(x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    finite = np.concatenate([x[np.isfinite(x)], y[np.isfinite(y)]])
    worst = 2.0 * float(np.max(np.abs(finite))) + 1.0 if finite.size else 1.0
    return np.where(np.isfinite(x), x, worst), np.where(np.isfinite(y), y, worst)


def wilcoxon_p(x: np.ndarray, y: np.ndarray) -> float:
    """
    Two-sided Wilcoxon signed-rank p of the paired differences x - y (scipy).

    Diverged (inf) values are replaced as the module doc says; zero differences are dropped.

    Parameters
    ----------
    x, y : numpy.ndarray
        Paired values of one index (equal lengths).

    Returns
    -------
    float
        The p-value; 1.0 when every difference is zero, NaN without samples.
    """
    from scipy.stats import wilcoxon

    if len(x) == 0:
        return math.nan
    a, b = _finite_substitute(np.asarray(x, float), np.asarray(y, float))
    d = a - b
    if not np.any(d != 0.0):
        return 1.0
    return float(wilcoxon(d, zero_method='wilcox', alternative='two-sided').pvalue)


def hodges_lehmann(x: np.ndarray, y: np.ndarray) -> float:
    """
    Hodges-Lehmann estimate of the paired differences x - y: median of the Walsh averages.

    Diverged (inf) values are replaced as for :func:`wilcoxon_p`.

    Parameters
    ----------
    x, y : numpy.ndarray
        Paired values of one index (equal lengths).

    Returns
    -------
    float
        The estimate (the index's unit); NaN without samples.
    """
    if len(x) == 0:
        return math.nan
    a, b = _finite_substitute(np.asarray(x, float), np.asarray(y, float))
    d = a - b
    i, j = np.triu_indices(len(d))
    return float(np.median(0.5 * (d[i] + d[j])))


def _hl_nonzero(x: np.ndarray, y: np.ndarray) -> float:
    """Hodges-Lehmann estimate of the nonzero paired differences (the ones Wilcoxon ranks)."""
    a, b = _finite_substitute(np.asarray(x, float), np.asarray(y, float))
    keep = a != b
    return hodges_lehmann(a[keep], b[keep])


def bootstrap_ci(values: npt.ArrayLike, seed: Union[int, np.random.SeedSequence],
                 resamples: int = 2000,
                 level: float = 0.95) -> Tuple[float, float, float, int]:
    """
    Mean and BCa bootstrap confidence interval of ``values`` (finite ones only).

    Parameters
    ----------
    values : array-like of float
        The sample (non-finite values left out).
    seed : int or numpy.random.SeedSequence
        Seed of the resampling.
    resamples : int
        Bootstrap resamples.
    level : float
        Confidence level, in (0, 1).

    Returns
    -------
    tuple
        ``(mean, low, high, n)``; low and high NaN where there are fewer than two values
        (all NaN without values); a constant sample has the interval [value, value].
    """
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(np.mean(x))
    if n < 2:
        return mean, math.nan, math.nan, n
    if np.all(x == x[0]):
        return mean, mean, mean, n
    res = bootstrap((x,), np.mean, n_resamples=resamples, confidence_level=level,
                    method='BCa', rng=np.random.default_rng(seed))
    low, high = res.confidence_interval
    return mean, float(low), float(high), n


def analyse(rows: Sequence[dict], seed: int = 0, resamples: int = 2000,
            alpha: float = 0.05) -> dict:
    """
    All statistics of the report, per scenario.

    Returns ``{scenario: {'controllers', 'samples', 'dropped', 'ci' {controller: {index:
    (mean, low, high, n)}}, 'diverged' {controller: count}, 'win' {index: matrix},
    'tests' [{'controller', 'index', 'n', 'win', 'hl', 'p', 'p_holm', 'result'}],
    'values'}}``; ``clipped`` {controller: mean clipped fraction over all its runs}.

    Parameters
    ----------
    rows : sequence of dict
        Study rows.
    seed : int
        Bootstrap seed (>= 0).
    resamples : int
        Bootstrap resamples.
    alpha : float
        Significance level of the Holm-adjusted tests.

    Returns
    -------
    dict
        As above, one entry per scenario.

    Raises
    ------
    ReportError
        A sample ran twice for one controller.
    """
    out: Dict[str, Dict[str, Any]] = {}
    for scenario in sorted({r['scenario'] for r in rows}):
        sub = [r for r in rows if r['scenario'] == scenario]
        present = {r['controller'] for r in sub}
        controllers = [c for c in CONTROLLERS if c in present]
        keys, values, dropped = paired(sub, controllers)
        ci: Dict[str, Dict[str, Tuple[float, float, float, int]]] = {}
        for ci_index, c in enumerate(controllers):
            finished = [r for r in sub if r['controller'] == c and not r['diverged']]
            ci[c] = {}
            for ii, index in enumerate(INDICES):
                ss = np.random.SeedSequence(seed, spawn_key=(list(CONTROLLERS).index(c), ii))
                ci[c][index] = bootstrap_ci([r[index] for r in finished], ss, resamples)
        diverged = {c: sum(1 for r in sub if r['controller'] == c and r['diverged'])
                    for c in controllers}
        clipped = {c: float(np.mean([r['clipped'] for r in sub if r['controller'] == c]))
                   for c in controllers}
        win = {index: win_rates(values[index]) for index in INDICES}
        tests: List[Dict[str, Any]] = []
        if REFERENCE in controllers:
            ref = controllers.index(REFERENCE)
            for j, c in enumerate(controllers):
                if j == ref:
                    continue
                for index in INDICES:
                    v = values[index]
                    tests.append({'controller': c, 'index': index, 'n': len(keys),
                                  'win': float(win[index][ref, j]) if len(keys) else math.nan,
                                  'hl': hodges_lehmann(v[:, ref], v[:, j]),
                                  'hl_nonzero': _hl_nonzero(v[:, ref], v[:, j]),
                                  'p': wilcoxon_p(v[:, ref], v[:, j])})
            for t, p in zip(tests, holm([t['p'] for t in tests])):
                t['p_holm'] = p
                if not p < alpha:
                    t['result'] = 'no significant difference'
                elif t['hl'] < 0.0 or (t['hl'] == 0.0 and t['hl_nonzero'] < 0.0):
                    t['result'] = 'better'
                elif t['hl'] > 0.0 or (t['hl'] == 0.0 and t['hl_nonzero'] > 0.0):
                    t['result'] = 'worse'
                else:
                    t['result'] = 'no significant difference'
        out[scenario] = {'controllers': controllers, 'samples': len(keys), 'dropped': dropped,
                         'ci': ci, 'diverged': diverged, 'clipped': clipped, 'win': win,
                         'tests': tests,
                         'values': values, 'runs': len(sub)}
    return out


def verdict(stats: dict, alpha: float = 0.05) -> list:
    """
    Plain-language verdict on the paper's claim for one scenario's :func:`analyse` result.

    Parameters
    ----------
    stats : dict
        One scenario's entry of :func:`analyse`.
    alpha : float
        The significance level (named in the sentences).

    Returns
    -------
    list of str
        The sentences, every number taken from ``stats``.
    """
    controllers = stats['controllers']
    if REFERENCE not in controllers:
        return ['The claim is not assessed: %s is not in this study.' % REFERENCE]
    others = [c for c in controllers if c != REFERENCE]
    if not others:
        return ['The claim is not assessed: %s is the only controller.' % REFERENCE]
    if stats['samples'] == 0:
        return ['The claim is not assessed: no sample was run by every controller.']
    lines: List[str] = []
    held: List[str] = []
    for index in INDICES:
        tests = [t for t in stats['tests'] if t['index'] == index]
        better = [t for t in tests if t['result'] == 'better']
        worse = [t for t in tests if t['result'] == 'worse']
        same = [t for t in tests if t['result'] == 'no significant difference']
        if len(better) == len(tests):
            held.append(index)
            lines.append('%s: the claim holds: %s is significantly better than all %d other '
                         'controllers (largest Holm-adjusted p %.3g, smallest win rate %.2f).'
                         % (index, REFERENCE, len(tests), max(t['p_holm'] for t in tests),
                            min(t['win'] for t in tests)))
            continue
        parts: List[str] = []
        if worse:
            parts.append('significantly worse than %s' % ', '.join(
                '%s (win rate %.2f, p %.3g)' % (t['controller'], t['win'], t['p_holm'])
                for t in worse))
        if same:
            parts.append('not distinguishable from %s' % ', '.join(
                '%s (win rate %.2f, p %.3g)' % (t['controller'], t['win'], t['p_holm'])
                for t in same))
        if better:
            parts.append('significantly better than %s' % ', '.join(
                t['controller'] for t in better))
        lines.append('%s: the claim does not hold: %s is %s.'
                     % (index, REFERENCE, '; '.join(parts)))
    n = stats['samples']
    if len(held) == len(INDICES):
        head = ("On these %d paired samples the paper's claim holds on all eight indices "
                '(Holm-adjusted alpha %g).' % (n, alpha))
    elif not held:
        head = ("On these %d paired samples the paper's claim holds on none of the eight "
                'indices (Holm-adjusted alpha %g).' % (n, alpha))
    else:
        head = ("On these %d paired samples the paper's claim holds on %d of the eight "
                'indices (%s) and not on the others (Holm-adjusted alpha %g).'
                % (n, len(held), ', '.join(held), alpha))
    return [head] + lines


# ---------------------------------------------------------------------------------------------
# figures

def _pyplot() -> Any:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_boxes(stats: dict, path: str, title: str) -> None:
    """
    Box plots of the eight indices per controller (finished runs) into PNG ``path``.

    Parameters
    ----------
    stats : dict
        One scenario's entry of :func:`analyse`.
    path : str
        The PNG file.
    title : str
        The figure title.
    """
    plt = _pyplot()
    controllers = stats['controllers']
    fig, axes = plt.subplots(2, 4, figsize=(16, 7.5))
    for ax, index in zip(axes.ravel(), INDICES):
        v = stats['values'][index]
        data = [v[:, j][np.isfinite(v[:, j])] for j in range(len(controllers))]
        ax.boxplot([d if d.size else [math.nan] for d in data], showfliers=True)
        ax.set_xticks(range(1, len(controllers) + 1), controllers, rotation=60, fontsize=7)
        sizes = [d for d in data if d.size]
        finite = np.concatenate(sizes) if sizes else np.array([])
        if finite.size and np.all(finite > 0) and finite.max() > 100 * finite.min():
            ax.set_yscale('log')
        ax.set_title('%s (%s)' % (index, UNITS[index]), fontsize=9)
        ax.grid(True, axis='y', alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_win_rates(stats: dict, path: str, title: str) -> None:
    """
    Heat maps of the win-rate matrices of :data:`WIN_INDICES` into PNG ``path``.

    Parameters
    ----------
    stats : dict
        One scenario's entry of :func:`analyse`.
    path : str
        The PNG file.
    title : str
        The figure title.
    """
    plt = _pyplot()
    controllers = stats['controllers']
    m = len(controllers)
    fig, axes = plt.subplots(1, len(WIN_INDICES), figsize=(6.5 * len(WIN_INDICES), 5.8))
    for ax, index in zip(np.atleast_1d(axes), WIN_INDICES):
        w = stats['win'][index]
        image = ax.imshow(w, vmin=0.0, vmax=1.0, cmap='RdYlGn')
        ax.set_xticks(range(m), controllers, rotation=60, fontsize=7)
        ax.set_yticks(range(m), controllers, fontsize=7)
        for a in range(m):
            for b in range(m):
                if a != b and math.isfinite(w[a, b]):
                    ax.text(b, a, '%.2f' % w[a, b], ha='center', va='center', fontsize=6)
        ax.set_title('%s: row beats column' % index, fontsize=9)
        fig.colorbar(image, ax=ax, fraction=0.046)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_margins(margins: dict, path: str) -> None:
    """
    Chart of a ``margins --out`` document's margins per controller into PNG ``path``.

    Parameters
    ----------
    margins : dict
        A ``margins --out`` document.
    path : str
        The PNG file.
    """
    plt = _pyplot()
    ctrl = margins['controllers']
    names = [c for c in CONTROLLERS if c in ctrl]
    y = np.arange(len(names))
    fig, axes = plt.subplots(1, 4, figsize=(16, 0.45 * len(names) + 2.2), sharey=True)

    def value(result: Optional[dict]) -> float:
        if not result or result.get('margin') is None:
            return math.nan
        return float(result['margin'])

    def mark(ax: Any, result: Optional[dict], yy: float, x: float) -> None:
        if result and result.get('status') == 'censored':
            ax.annotate('range end', (x, yy), fontsize=6, va='center')
        elif not result or result.get('margin') is None:
            ax.annotate('fails nominal', (1.0, yy), fontsize=6, va='center')

    ax = axes[0]
    top = 1.0
    for i, c in enumerate(names):
        r = ctrl[c].get('delay_steps')
        v = value(r)
        if not math.isnan(v):
            ax.barh(i, v, color='tab:blue')
            ax.annotate('%d' % v, (v, i), fontsize=7, va='center')
            top = max(top, v)
        mark(ax, r, i, 0.0 if math.isnan(v) else v)
    ax.set_xlim(0.0, 1.25 * top + 0.5)
    ax.set_title('delay margin (steps of h)', fontsize=9)
    for ax, factor, label in ((axes[1], 'valve_gain', 'valve gain k_v range (x nominal)'),
                              (axes[2], 'inertia', 'inertia J_t range (x nominal)')):
        for i, c in enumerate(names):
            lo = ctrl[c].get(factor + '_low')
            hi = ctrl[c].get(factor + '_high')
            a, b = value(lo), value(hi)
            if not (math.isnan(a) or math.isnan(b)):
                ax.plot([a, b], [i, i], lw=6, color='tab:green', solid_capstyle='butt')
                ax.annotate('%.3g' % a, (a, i + 0.3), fontsize=6, ha='center')
                ax.annotate('%.3g' % b, (b, i + 0.3), fontsize=6, ha='center')
            mark(ax, lo, i, a if not math.isnan(a) else 1.0)
            mark(ax, hi, i, b if not math.isnan(b) else 1.0)
        ax.axvline(1.0, color='k', lw=0.8)
        ax.set_xscale('log')
        ax.set_title(label, fontsize=9)
    ax = axes[3]
    for i, c in enumerate(names):
        r = ctrl[c].get('noise_doubling')
        v = value(r)
        if not math.isnan(v):
            ax.plot([v], [i], 'o', color='tab:orange')
            ax.annotate(' %.3g' % v, (v, i), fontsize=7, va='center')
        mark(ax, r, i, v if not math.isnan(v) else 1.0)
    ax.set_xscale('log')
    ax.set_title('noise std at 2 x noise-free MEAE (rad/s)', fontsize=9)
    axes[0].set_yticks(y, names, fontsize=8)
    axes[0].invert_yaxis()
    for ax in axes:
        ax.grid(True, axis='x', alpha=0.3)
    crit = margins.get('criteria', {})
    fig.suptitle('Robustness margins (%s, seed %s; acceptable: MEAE <= %s rad/s, clipped <= %s)'
                 % (margins.get('scenario'), margins.get('seed'), crit.get('max_meae'),
                    crit.get('max_clipped')), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# Markdown

def _g(x: Optional[float], digits: int = 4) -> str:
    return '-' if x is None or not math.isfinite(x) else '%.*g' % (digits, x)


def _ci_cell(ci: Tuple[float, float, float, int]) -> str:
    mean, low, high, n = ci
    if n == 0:
        return '-'
    if not math.isfinite(low):
        return _g(mean)
    return '%s [%s, %s]' % (_g(mean), _g(low), _g(high))


def _ci_table(stats: dict) -> List[str]:
    lines = ['| controller | runs | diverged | u clipped | ' + ' | '.join(
        '%s (%s)' % (i, UNITS[i]) for i in INDICES) + ' |',
        '| --- | ---: | ---: | ---: | ' + ' | '.join('---:' for _ in INDICES) + ' |']
    for c in stats['controllers']:
        n = stats['diverged'][c] + stats['ci'][c]['MEAE'][3]
        lines.append('| %s | %d | %d | %.1f %% | %s |' % (
            c, n, stats['diverged'][c], 100.0 * stats['clipped'][c],
            ' | '.join(_ci_cell(stats['ci'][c][i]) for i in INDICES)))
    return lines


def _win_table(stats: dict, index: str) -> List[str]:
    cs = stats['controllers']
    w = stats['win'][index]
    lines = ['| %s: row beats column | %s |' % (index, ' | '.join(cs)),
             '| --- | ' + ' | '.join('---:' for _ in cs) + ' |']
    for a, c in enumerate(cs):
        lines.append('| %s | %s |' % (c, ' | '.join(
            '-' if a == b else _g(w[a, b], 3) for b in range(len(cs)))))
    return lines


def _test_table(stats: dict) -> List[str]:
    tests = stats['tests']
    others = [c for c in stats['controllers'] if c != REFERENCE]
    lines = ['| %s vs | %s |' % (REFERENCE, ' | '.join(INDICES)),
             '| --- | ' + ' | '.join('---' for _ in INDICES) + ' |']
    for c in others:
        cells: List[str] = []
        for index in INDICES:
            t = next(t for t in tests if t['controller'] == c and t['index'] == index)
            cells.append('%s (HL %s, w %s, p %s)'
                         % (t['result'].replace('no significant difference', 'n.s.'),
                            _g(t['hl'], 3), _g(t['win'], 3), _g(t['p_holm'], 3)))
        lines.append('| %s | %s |' % (c, ' | '.join(cells)))
    return lines


def _side_by_side(default: dict, tuned: dict) -> List[str]:
    lines = ['| controller | ' + ' | '.join('%s default | %s tuned' % (i, i)
                                            for i in ERROR_INDICES) + ' |',
             '| --- | ' + ' | '.join('---: | ---:' for _ in ERROR_INDICES) + ' |']
    for c in default['controllers']:
        cells: List[str] = []
        for index in ERROR_INDICES:
            cells.append(_ci_cell(default['ci'][c][index]))
            cells.append(_ci_cell(tuned['ci'][c][index]) if c in tuned['ci'] else '-')
        lines.append('| %s | %s |' % (c, ' | '.join(cells)))
    return lines


def _margins_table(margins: dict) -> List[str]:
    from roofbolter_study.margins import format_table
    return format_table(margins['controllers']).splitlines()


def build_report(rows: Sequence[dict], out: str, tuned: Optional[Sequence[dict]] = None,
                 margins: Optional[dict] = None, seed: int = 0, resamples: int = 2000,
                 alpha: float = 0.05, source: str = '') -> dict:
    """
    Write ``out/report.md`` and its figures; return the statistics and the written paths.

    Parameters
    ----------
    rows : sequence of dict
        The study's rows (default rule).
    out : str
        The report folder (created).
    tuned : sequence of dict or None
        The rows of the tuned study.
    margins : dict or None
        A ``margins --out`` document.
    seed : int
        Bootstrap seed (>= 0).
    resamples : int
        Bootstrap resamples.
    alpha : float
        Significance level.
    source : str
        Named in the title when not empty.

    Returns
    -------
    dict
        ``stats`` and ``tuned`` (:func:`analyse` results), ``report`` (path of report.md),
        ``figures`` (paths of the PNG files).

    Raises
    ------
    ReportError
        A sample ran twice for one controller.
    OSError
        A file cannot be written.
    """
    os.makedirs(out, exist_ok=True)
    stats = analyse(rows, seed, resamples, alpha)
    tstats: Dict[str, Dict[str, Any]] = analyse(tuned, seed, resamples, alpha) if tuned else {}
    md = ['# Study report%s' % (': ' + source if source else ''), '',
          '%d runs of %d controllers on %d scenario(s); %d diverged. Bootstrap: %d resamples, '
          'seed %d; paired tests: Wilcoxon signed-rank, Holm-adjusted, alpha %g.'
          % (len(rows), len({r['controller'] for r in rows}), len(stats),
             sum(1 for r in rows if r['diverged']), resamples, seed, alpha), '']
    figures: List[str] = []
    for scenario, st in stats.items():
        slug = ''.join(ch if ch.isalnum() else '_' for ch in os.path.basename(scenario))
        md += ['## Scenario %s' % scenario, '',
               '%d paired samples (%d rows outside the pairing).'
               % (st['samples'], st['dropped']), '',
               '### Mean and 95 % bootstrap CI per index (finished runs)', '']
        md += _ci_table(st) + ['']
        box = 'boxplots-%s.png' % slug
        plot_boxes(st, os.path.join(out, box), 'Indices per controller, %s (finished runs)'
                   % scenario)
        figures.append(box)
        md += ['![box plots](%s)' % box, '', '### Win rates', '']
        for index in WIN_INDICES:
            md += _win_table(st, index) + ['']
        win = 'winrate-%s.png' % slug
        if st['samples']:
            plot_win_rates(st, os.path.join(out, win), 'Win rates, %s' % scenario)
            figures.append(win)
            md += ['![win rates](%s)' % win, '']
        if st['tests']:
            md += ['### %s against each controller' % REFERENCE, '',
                   'Result (Hodges-Lehmann estimate of %s minus the other, win rate of %s, '
                   'Holm-adjusted p); n = %d pairs.' % (REFERENCE, REFERENCE, st['samples']),
                   '']
            md += _test_table(st) + ['']
        md += ["### Verdict on the paper's claim (default rule)", '']
        md += ['- ' + s for s in verdict(st, alpha)] + ['']
        if scenario in tstats:
            ts = tstats[scenario]
            md += ['### Default rule and tuned side by side', '',
                   'Mean [95 %% CI] of the error indices; tuned: %d runs.' % ts['runs'], '']
            md += _side_by_side(st, ts) + ['']
            tbox = 'boxplots-%s-tuned.png' % slug
            plot_boxes(ts, os.path.join(out, tbox), 'Tuned gains, %s (finished runs)'
                       % scenario)
            figures.append(tbox)
            md += ['![box plots, tuned](%s)' % tbox, '',
                   "### Verdict on the paper's claim (tuned)", '']
            md += ['- ' + s for s in verdict(ts, alpha)] + ['']
    if margins:
        md += ['## Robustness margins', '',
               'Scenario %s, seed %s, criteria %s.' % (
                   margins.get('scenario'), margins.get('seed'),
                   json.dumps(margins.get('criteria', {}), sort_keys=True)), '']
        md += _margins_table(margins) + ['']
        plot_margins(margins, os.path.join(out, 'margins.png'))
        figures.append('margins.png')
        md += ['![margins](margins.png)', '']
    path = os.path.join(out, 'report.md')
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as f:
        f.write('\n'.join(md))
    os.replace(tmp, path)
    return {'stats': stats, 'tuned': tstats, 'report': path,
            'figures': [os.path.join(out, f) for f in figures]}


def _load_margins(path: str) -> dict:
    try:
        with open(path, 'r', encoding='utf-8') as f:
            doc = json.load(f)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ReportError('--margins %s: %s' % (path, str(err).splitlines()[0])) from None
    if not isinstance(doc, dict) or not isinstance(doc.get('controllers'), dict):
        raise ReportError('--margins %s: not a margins document (no controllers)' % path)
    for c, result in doc['controllers'].items():
        if c not in CONTROLLERS or not isinstance(result, dict):
            raise ReportError('--margins %s: bad entry %r' % (path, c))
    return doc


def main(argv: Optional[List[str]] = None) -> int:
    """
    Entry point of ``study_report``; returns the exit status.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 2 with one line ``study_report: error: ...`` when the input is missing or
        malformed.
    """
    ap = argparse.ArgumentParser(prog='study_report',
                                 description=__doc__.strip().splitlines()[0])
    ap.add_argument('dir', help='study output folder (runs.csv or runs.json)')
    ap.add_argument('--tuned', default=None, help='study folder of the tuned gains')
    ap.add_argument('--margins', default=None, help='margins JSON (default DIR/margins.json)')
    ap.add_argument('--out', default=None, help='report folder (default DIR/report)')
    ap.add_argument('--seed', type=int, default=0, help='bootstrap seed (default 0)')
    ap.add_argument('--resamples', type=int, default=2000, help='bootstrap resamples')
    ap.add_argument('--alpha', type=float, default=0.05, help='significance level')
    args = ap.parse_args(argv)
    start = time.perf_counter()
    try:
        if args.seed < 0:
            raise ReportError('--seed: must be >= 0, got %d' % args.seed)
        if args.resamples < 100:
            raise ReportError('--resamples: must be >= 100, got %d' % args.resamples)
        if not 0.0 < args.alpha < 1.0:
            raise ReportError('--alpha: must be in (0, 1), got %r' % args.alpha)
        rows = load_rows(args.dir)
        tuned = load_rows(args.tuned) if args.tuned else None
        mpath = args.margins
        if mpath is None and os.path.isfile(os.path.join(args.dir, 'margins.json')):
            mpath = os.path.join(args.dir, 'margins.json')
        margins = _load_margins(mpath) if mpath else None
        result = build_report(rows, args.out or os.path.join(args.dir, 'report'), tuned,
                              margins, args.seed, args.resamples, args.alpha,
                              source=args.dir)
    except ReportError as err:
        print('study_report: error: %s' % err, file=sys.stderr)
        return 2
    except OSError as err:
        print('study_report: error: %s' % err, file=sys.stderr)
        return 2
    for scenario, st in result['stats'].items():
        for line in verdict(st, args.alpha)[:1]:
            print('%s: %s' % (scenario, line))
    print('study_report: wrote %s and %d figures in %.1f s'
          % (result['report'], len(result['figures']), time.perf_counter() - start))
    return 0


if __name__ == '__main__':
    sys.exit(main())
