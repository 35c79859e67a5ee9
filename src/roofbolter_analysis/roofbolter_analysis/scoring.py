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

"""The eight performance indices of the paper (Section 4, Tables 2-5) computed from bags.

    score BAG [BAG ...] [--format markdown|csv|json] [--plots DIR] [--output FILE] [--current]
          [--allow-gaps]

Exit status 0, or 2 with a one-line `score: error: ...` (no traceback) when a bag is
malformed, truncated, foreign or lacks the topics scoring needs, or when it misses steps
(the recorder's loss account in metadata.yaml, see the `loss` module, or gaps in the
step indices of the scored topics): such a bag is scored only with ``--allow-gaps``, and its
row then says INCOMPLETE with the number of steps missing.
"""

import argparse
from collections import Counter
from dataclasses import dataclass
from dataclasses import field
import io
import json
import math
from pathlib import Path
import sys
from typing import Any
from typing import Dict
from typing import Iterable
from typing import List
from typing import Optional
from typing import Sequence
from typing import Union

import numpy as np
from roofbolter_control.registry import PAPER_LABELS
from roofbolter_study import indices as indices_mod

from . import bag as bagmod
from . import loss as lossmod
from . import topics as topics_mod

# the one definition of the eight indices (re-exported: callers import them from here too)
ERROR_INDICES = indices_mod.ERROR_INDICES
INPUT_INDICES = indices_mod.INPUT_INDICES
INDICES = indices_mod.INDICES
compute_indices = indices_mod.compute_indices


@dataclass
class Run:
    """The score of one bag.

    `name` is the controller algorithm (ControllerState.algorithm), `label` its paper name,
    `indices` the eight indices with u = ControllerState.u (A, before dead-zone
    compensation), `current_indices` the four input indices of the valve current commanded
    after dead-zone compensation (ControllerState.current, keys MAACI..ITACI), `n` the number
    of scored samples, `duration` t_{N-1} - t_0 (s), `series` the time series (numpy arrays:
    t, step, x_d, x_d1, x2, y, e, u, current, x2_hat, x3_hat, x4_hat, f_hat, saturated,
    observer_gain, disturbance, setpoint, jerk, acceleration: x2, acceleration, disturbance,
    setpoint and jerk from PlantTruth, the others from ControllerState of the same step).
    """

    name: str
    label: str
    path: str
    indices: dict
    current_indices: dict
    n: int
    duration: float
    series: dict = field(default_factory=dict, repr=False)
    notes: list = field(default_factory=list)
    missing: int = 0
    """Steps the bag misses (count): the recorder's loss account, or the step gaps of the
    scored topics when larger; > 0 only when scored with ``allow_gaps``."""

    incomplete: bool = False
    """Whether the bag lost data (missing steps, a write error, records `recover` skipped)."""

    @property
    def display_label(self) -> str:
        """The label, with ``(INCOMPLETE: N steps missing)`` when the bag lost data."""
        if self.missing:
            return f'{self.label} (INCOMPLETE: {self.missing} steps missing)'
        if self.incomplete:
            return f'{self.label} (INCOMPLETE: data lost)'
        return self.label


class GapError(bagmod.BagError):
    """A bag that misses steps, scored without ``allow_gaps``."""


def _span_gaps(steps):
    """Return the steps missing inside [min, max] of sorted distinct steps (count)."""
    if steps.size == 0:
        return 0
    return int(steps[-1] - steps[0] + 1 - steps.size)


_STATE_FIELDS = ('x_d', 'x_d1', 'y', 'u', 'current', 'x2_hat', 'x3_hat', 'x4_hat', 'f_hat',
                 'saturated', 'observer_gain', 'observer_input')
#: ControllerState fields a bag of an older message definition may lack: NaN there.
_NEWER_STATE_FIELDS = ('observer_input',)
_TRUTH_FIELDS = ('time', 'speed', 'acceleration', 'total_disturbance', 'setpoint', 'jerk')


def _pick_topic(info, preferred, msgtype, what):
    if preferred in info.topics and info.topics[preferred].msgtype == msgtype:
        name = preferred
    else:
        names = info.topics_of_type(msgtype)
        if not names:
            raise bagmod.BagError(
                f'{info.path} has no {msgtype} topic ({preferred} or any other): {what}')
        name = names[0]
    if info.topics[name].message_count == 0:
        raise bagmod.BagError(f'{info.path}: {name} has no messages: {what}')
    return name


def _first_unique(steps):
    values, first = np.unique(steps, return_index=True)
    return values, first


def score_bag(path: Union[str, Path], allow_gaps: bool = False) -> 'Run':
    """
    Score one bag: e = x_d1 - x2 and u, joined on the control step index.

    x_d1, u and the valve current come from ControllerState (topic
    /roofbolter/controller_state, else any topic of that type), the true speed x2 and the time
    t_k (s) from PlantTruth of the same step.  Steps present in only one of the two are left
    out (and counted in `notes`); a repeated step keeps its first message.

    A bag that misses steps (its loss account in custom_data, `loss.bag_loss`, or gaps in the
    steps of the two scored topics) raises `GapError` unless ``allow_gaps``; then the run's
    `missing` says how many.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag directory (or its .mcap file).
    allow_gaps : bool, optional
        Score a bag that misses steps too (its `Run.missing` then says how many).

    Returns
    -------
    Run
        The eight indices (rad/s and A based, see :mod:`roofbolter_analysis.indices`), the
        step count, the duration (s) and notes.

    Raises
    ------
    roofbolter_analysis.bag.BagError
        The bag cannot be read or lacks ControllerState or PlantTruth.
    GapError
        The bag misses steps and ``allow_gaps`` is False (subclass of BagError).
    """
    info = bagmod.bag_info(path)
    account = lossmod.bag_loss(info.custom_data)
    cs_topic = _pick_topic(info, topics_mod.CONTROLLER_STATE, topics_mod.CONTROLLER_STATE_TYPE,
                           'x_d1 and u come from it')
    pt_topic = _pick_topic(info, topics_mod.PLANT_TRUTH, topics_mod.PLANT_TRUTH_TYPE,
                           'the true speed x2 and the time come from it')
    cs_steps: Any = []      # list of int, then np.ndarray
    cs_cols: Dict[str, List[Any]] = {k: [] for k in _STATE_FIELDS}
    algorithms: 'Counter[str]' = Counter()
    pt_steps: Any = []
    pt_cols: Dict[str, List[Any]] = {k: [] for k in _TRUTH_FIELDS}
    for topic, _, _, msg in bagmod.read_bag(path, topics=[cs_topic, pt_topic]):
        if topic == cs_topic:
            cs_steps.append(msg.step)
            for k in _STATE_FIELDS:
                cs_cols[k].append(getattr(msg, k) if k not in _NEWER_STATE_FIELDS
                                  else getattr(msg, k, math.nan))
            algorithms[msg.algorithm] += 1
        else:
            pt_steps.append(msg.step)
            for k in _TRUTH_FIELDS:
                pt_cols[k].append(getattr(msg, k))
    notes: List[str] = []
    cs_steps = np.asarray(cs_steps, dtype=np.int64)
    pt_steps = np.asarray(pt_steps, dtype=np.int64)
    cs_unique, cs_first = _first_unique(cs_steps)
    pt_unique, pt_first = _first_unique(pt_steps)
    gaps = max(_span_gaps(cs_unique), _span_gaps(pt_unique))
    missing = max(account['total'], gaps)
    if account['ranges']:
        notes.append('INCOMPLETE: steps missing: ' + '; '.join(
            f'{t}: {lossmod.format_ranges(r)}' for t, r in sorted(account['ranges'].items())))
    if account['write_error']:
        notes.append(f'INCOMPLETE: the recording stopped on a write error: '
                     f'{account["write_error"]}')
    lost_records = info.custom_data.get('recovery_lost', '') if info.custom_data else ''
    if lost_records:
        notes.append(f'INCOMPLETE: recover skipped data: {lost_records}')
    if (missing or account['incomplete']) and not allow_gaps:
        what = (lossmod.describe(account) if account['total'] >= gaps else
                f'{gaps} steps missing between the first and the last step of {cs_topic} '
                f'or {pt_topic}')
        raise GapError(f'{info.path} is INCOMPLETE: {what}; score it anyway with '
                       '--allow-gaps')
    if cs_unique.size != cs_steps.size:
        notes.append(f'{cs_steps.size - cs_unique.size} repeated steps in {cs_topic} ignored')
    if pt_unique.size != pt_steps.size:
        notes.append(f'{pt_steps.size - pt_unique.size} repeated steps in {pt_topic} ignored')
    steps, ci, pi = np.intersect1d(cs_unique, pt_unique, assume_unique=True,
                                   return_indices=True)
    if steps.size == 0:
        raise bagmod.BagError(f'{info.path}: no step index appears in both {cs_topic} and '
                              f'{pt_topic}; cannot pair x_d1 with x2')
    if steps.size < cs_unique.size:
        notes.append(f'{cs_unique.size - steps.size} steps of {cs_topic} have no PlantTruth')
    if steps.size < pt_unique.size:
        notes.append(f'{pt_unique.size - steps.size} steps of {pt_topic} have no '
                     'ControllerState')
    cs_idx = cs_first[ci]
    pt_idx = pt_first[pi]
    series = {'step': steps}
    for k in _STATE_FIELDS:
        series[k] = np.asarray(cs_cols[k], dtype=float)[cs_idx]
    t = np.asarray(pt_cols['time'], dtype=float)[pt_idx]
    series['t'] = t
    series['x2'] = np.asarray(pt_cols['speed'], dtype=float)[pt_idx]
    series['disturbance'] = np.asarray(pt_cols['total_disturbance'], dtype=float)[pt_idx]
    series['setpoint'] = np.asarray(pt_cols['setpoint'], dtype=float)[pt_idx]
    series['jerk'] = np.asarray(pt_cols['jerk'], dtype=float)[pt_idx]
    series['acceleration'] = np.asarray(pt_cols['acceleration'], dtype=float)[pt_idx]
    series['e'] = series['x_d1'] - series['x2']
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise bagmod.BagError(f'{info.path}: PlantTruth.time decreases while the step index '
                              'grows')
    name = algorithms.most_common(1)[0][0] if algorithms else ''
    if len(algorithms) > 1:
        notes.append('several algorithms in one bag: ' + ', '.join(sorted(algorithms)))
    indices = compute_indices(t, series['e'], series['u'])
    cur = compute_indices(t, series['e'], series['current'])
    current_indices = {k: cur[k] for k in INPUT_INDICES}
    return Run(name=name, label=PAPER_LABELS.get(name, name or '?'),
               path=str(path), indices=indices, current_indices=current_indices,
               n=int(steps.size), duration=float(t[-1] - t[0]), series=series, notes=notes,
               missing=missing, incomplete=bool(missing or account['incomplete']))


# -- tables -------------------------------------------------------------------------------
def _best(runs, key, values_of):
    values = [values_of(r).get(key, math.nan) for r in runs]
    finite = [v for v in values if not math.isnan(v)]
    if len(runs) < 2 or not finite:
        return set()
    low = min(finite)
    return {i for i, v in enumerate(values) if v == low}


def _columns(current):
    cols = [(k, lambda r: r.indices) for k in INDICES]
    if current:
        cols += [(f'{k}_i', lambda r: {f'{kk}_i': v for kk, v in r.current_indices.items()})
                 for k in INPUT_INDICES]
    return cols


def _bag_name(path):
    """Short name of a bag: its directory, or ``run/bag`` for the launcher's layout."""
    p = Path(path)
    return f'{p.parent.name}/{p.name}' if p.name == 'bag' and p.parent.name else p.name


def format_table(runs: Iterable['Run'], fmt: str = 'markdown', current: bool = False) -> str:
    """
    Format runs as a 'markdown', 'csv' or 'json' table.

    With several runs the lowest (best) value of each index is marked: bold in markdown, a
    `best` column (';'-separated index names) in CSV, `best` lists and a `best` mapping in
    JSON.  `current=True` adds the valve-current indices (MAACI_i .. ITACI_i, A / A*s^2).

    Parameters
    ----------
    runs : iterable of Run
        The scored runs.
    fmt : str, optional
        ``'markdown'``, ``'csv'`` or ``'json'``.
    current : bool, optional
        Add the valve-current indices.
    """
    runs = list(runs)
    cols = _columns(current)
    best = {key: _best(runs, key, values_of) for key, values_of in cols}
    best_of_run = [[key for key, _ in cols if i in best[key]] for i in range(len(runs))]
    if fmt == 'markdown':
        head = ['Control method'] + [k for k, _ in cols] + ['n', 'duration (s)', 'bag']
        lines = ['| ' + ' | '.join(head) + ' |',
                 '|' + '|'.join([' --- '] + [' ---: '] * (len(cols) + 2) + [' --- ']) + '|']
        for i, r in enumerate(runs):
            cells = [r.display_label]
            for key, values_of in cols:
                text = f'{values_of(r).get(key, math.nan):.4f}'
                cells.append(f'**{text}**' if i in best[key] else text)
            cells += [str(r.n), f'{r.duration:.3f}', _bag_name(r.path)]
            lines.append('| ' + ' | '.join(cells) + ' |')
        return '\n'.join(lines) + '\n'
    if fmt == 'csv':
        import csv
        out = io.StringIO()
        writer = csv.writer(out, lineterminator='\n')
        writer.writerow(['method', 'algorithm', 'bag'] + [k for k, _ in cols]
                        + ['n', 'duration_s', 'best'])
        for i, r in enumerate(runs):
            writer.writerow([r.display_label, r.name, r.path]
                            + [repr(values_of(r).get(key, math.nan)) for key, values_of in cols]
                            + [r.n, repr(r.duration), ';'.join(best_of_run[i])])
        return out.getvalue()
    if fmt == 'json':
        def clean(v):
            return None if isinstance(v, float) and math.isnan(v) else v
        data = {
            'indices': [k for k, _ in cols],
            'runs': [{
                'method': r.display_label, 'algorithm': r.name, 'bag': r.path, 'n': r.n,
                'missing_steps': r.missing,
                'duration_s': r.duration,
                'indices': {k: clean(v) for k, v in r.indices.items()},
                **({'current_indices': {k: clean(v) for k, v in r.current_indices.items()}}
                   if current else {}),
                'best': best_of_run[i],
                'notes': r.notes,
            } for i, r in enumerate(runs)],
            'best': {key: [runs[i].label for i in sorted(best[key])] for key, _ in cols
                     if best[key]},
        }
        return json.dumps(data, indent=2) + '\n'
    raise ValueError(f'unknown table format {fmt!r}: use markdown, csv or json')


def main(args: Optional[Sequence[str]] = None) -> int:
    """
    Run the ``score`` command line: score bags and print the table.

    Parameters
    ----------
    args : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, or 2 with a one-line error on stderr.
    """
    parser = argparse.ArgumentParser(
        prog='score', description="Compute the paper's eight performance indices from bags.")
    parser.add_argument('bags', nargs='+', metavar='BAG')
    parser.add_argument('--format', choices=('markdown', 'csv', 'json'), default='markdown')
    parser.add_argument('--plots', metavar='DIR', help='also write Figs. 5-10 style PNGs here')
    parser.add_argument('--output', metavar='FILE', help='write the table here, not stdout')
    parser.add_argument('--current', action='store_true',
                        help='add the indices of the valve current (after dead-zone '
                             'compensation)')
    parser.add_argument('--allow-gaps', action='store_true',
                        help='score bags that miss steps too (their rows say INCOMPLETE)')
    options = parser.parse_args(args)
    try:
        runs = [score_bag(p, allow_gaps=options.allow_gaps) for p in options.bags]
        text = format_table(runs, options.format, current=options.current)
        if options.output:
            Path(options.output).write_text(text, encoding='utf-8')
        else:
            sys.stdout.write(text)
        for r in runs:
            for note in r.notes:
                print(f'score: note: {Path(r.path).name}: {note}', file=sys.stderr)
        if options.plots:
            from . import plots
            for p in plots.write_figures(runs, options.plots):
                print(f'score: wrote {p}', file=sys.stderr)
    except bagmod.BagError as exc:
        print(f'score: error: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'score: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
