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

"""Figures like the paper's Figs. 5-13, drawn from scored runs with matplotlib (Agg).

One function per figure, all called by :func:`write_figures`; each is written as PNG and
SVG, so the comparison report (``compare``) has the paper's figures beside its tables.

Details: docs/modules.md, ``roofbolter_analysis.plots``.
"""

from pathlib import Path
from typing import Any
from typing import Dict
from typing import Iterable
from typing import List
from typing import Union

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import matplotlib.style
import numpy as np

#: Size of every figure (inches) and its PNG resolution (dots per inch): 1000 x 560 px.
FIGSIZE = (10.0, 5.6)
DPI = 100

#: Colours of the runs (matplotlib's tab10), the reference curves are black.
COLORS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2',
          '#7f7f7f', '#bcbd22', '#17becf')
BLACK = '#000000'

_STYLE = {
    'font.size': 11,
    'axes.titlesize': 13,
    'axes.labelsize': 12,
    'legend.fontsize': 10,
    'axes.grid': True,
    'grid.alpha': 0.3,
    'lines.linewidth': 1.4,
    'svg.fonttype': 'none',      # text as <text>, not paths
    'svg.hashsalt': 'roofbolter',  # reproducible ids in the SVG
    'path.simplify': True,
}


def _label(run: Any, i: int) -> str:
    if isinstance(run, dict):
        return run.get('label') or run.get('name') or f'run {i + 1}'
    return getattr(run, 'label', None) or getattr(run, 'name', None) or f'run {i + 1}'


def _series(run: Any) -> Dict[str, Any]:
    return run['series'] if isinstance(run, dict) else run.series


def _finite(values: Any) -> bool:
    return bool(np.any(np.isfinite(np.asarray(values, dtype=float))))


def line_figure(lines: Iterable[Dict[str, Any]], title: str, xlabel: str,
                ylabel: str) -> Figure:
    """
    Return a matplotlib Figure (Agg canvas) with one line chart, the legend right of it.

    Parameters
    ----------
    lines : iterable of dict
        'x', 'y' (arrays, in the units of the axis labels), 'label', optional 'color',
        'width' (points) and 'dash' (True for a dashed line). Non-finite samples leave a gap.
    title : str
        Figure title.
    xlabel : str
        x axis label, with its unit.
    ylabel : str
        y axis label, with its unit.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not yet saved).
    """
    with matplotlib.style.context(_STYLE):
        fig = Figure(figsize=FIGSIZE, dpi=DPI, layout='constrained')
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        for i, line in enumerate(lines):
            y = np.asarray(line['y'], dtype=float)
            y = np.where(np.isfinite(y), y, np.nan)
            ax.plot(np.asarray(line['x'], dtype=float), y, label=line['label'],
                    color=line.get('color', COLORS[i % len(COLORS)]),
                    linewidth=line.get('width', 1.4),
                    linestyle='--' if line.get('dash') else '-')
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                  frameon=False)
    return fig


def save_figure(fig: Figure, path: Union[str, Path]) -> Path:
    """
    Write ``fig`` as ``path`` (PNG) and as the same name with ``.svg``; return ``path``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, e.g. from :func:`line_figure`.
    path : str or pathlib.Path
        The PNG file (its directory must exist); the SVG goes beside it.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    with matplotlib.style.context(_STYLE):
        fig.savefig(path, format='png', dpi=DPI)
        fig.savefig(path.with_suffix('.svg'), format='svg')
    return path


def write_figures(runs_data: Iterable[Any], outdir: Union[str, Path],
                  prefix: str = '') -> List[Path]:
    """
    Write the figures of the runs into `outdir` and return the PNG paths.

    Each PNG has an SVG of the same name beside it (see the module docstring).

    Parameters
    ----------
    runs_data : iterable of scoring.Run or dict
        `scoring.Run` objects, or dicts with 'label' and 'series' (numpy arrays t (s), x_d,
        x_d1, x2, e (rad/s), u (A), x4_hat, disturbance (rad/s^3) as in
        `scoring.Run.series`, and for Fig. 10's speed and acceleration figures x2_hat
        (rad/s), x3_hat, acceleration (rad/s^2); for its disturbance figure jerk and
        observer_input (rad/s^3), when present, give each x4_hat's own truth).
    outdir : str or pathlib.Path
        Directory (created if needed).
    prefix : str, optional
        Put before each file name, e.g. 'sec42_'.

    Returns
    -------
    list of pathlib.Path
        The PNG files written, in figure order.
    """
    runs = list(runs_data)
    if not runs:
        return []
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    labels = [_label(r, i) for i, r in enumerate(runs)]
    data = [_series(r) for r in runs]
    first = data[0]
    paths: List[Path] = []

    def chart(name: str, lines: List[Dict[str, Any]], title: str, ylabel: str) -> None:
        fig = line_figure(lines, title, 'time t (s)', ylabel)
        paths.append(save_figure(fig, out / f'{prefix}{name}'))

    def each_run(key: str) -> List[Dict[str, Any]]:
        return [{'x': d['t'], 'y': d[key], 'label': lab, 'color': COLORS[i % len(COLORS)]}
                for i, (d, lab) in enumerate(zip(data, labels))]

    chart('fig05_reference.png', [
        {'x': first['t'], 'y': first['x_d'], 'label': 'x_d (setpoint)', 'color': BLACK,
         'width': 2.0},
        {'x': first['t'], 'y': first['x_d1'], 'label': 'x_d1 (transition process)',
         'color': COLORS[1], 'width': 2.0, 'dash': True},
    ], f'The signal of x_d and x_d1 ({labels[0]})', 'speed (rad/s)')
    chart('fig06_disturbance.png', each_run('disturbance'),
          'The total disturbance γ (plant truth)', 'γ (rad/s³)')
    chart('fig07_outputs.png', [
        {'x': first['t'], 'y': first['x_d1'], 'label': 'x_d1', 'color': BLACK, 'width': 2.0,
         'dash': True},
    ] + each_run('x2'), f'Outputs x2 of {len(runs)} control method(s)', 'speed x2 (rad/s)')
    chart('fig08_errors.png', each_run('e'),
          f'Tracking errors of {len(runs)} control method(s)', 'e = x_d1 - x2 (rad/s)')
    chart('fig09_inputs.png', each_run('u'),
          f'Control inputs of {len(runs)} control method(s)', 'valve current u (A)')
    colored = [(d, lab, COLORS[i % len(COLORS)]) for i, (d, lab) in enumerate(zip(data, labels))]
    observed = [(d, lab, c) for d, lab, c in colored if _finite(d['x4_hat'])]
    if observed:
        # each x4_hat against what it estimates on its own model, x4 = jerk - observer_input
        # (dashed, the run's colour); the plant's γ, another quantity, as its own black curve
        truth = observed[0][0]
        lines4: List[Dict[str, Any]] = [
            {'x': truth['t'], 'y': truth['disturbance'],
             'label': f"plant's γ, {observed[0][1]} (another quantity)", 'color': BLACK,
             'width': 1.2}]
        for d, lab, c in observed:
            if 'observer_input' in d and 'jerk' in d and _finite(d['observer_input']):
                lines4.append({'x': d['t'], 'y': d['jerk'] - d['observer_input'],
                               'label': f'x4 {lab} (true, its model)', 'color': c,
                               'width': 1.0, 'dash': True})
            lines4.append({'x': d['t'], 'y': d['x4_hat'], 'label': f'x4_hat {lab}',
                           'color': c, 'width': 1.8})
        chart('fig10_disturbance_estimates.png', lines4, 'Estimation of disturbances',
              'x4, x4_hat, γ (rad/s³)')
    for hat, true, symbol, name, title, ylabel in (
            ('x2_hat', 'x2', 'x2', 'speed', 'Estimation of the speed', 'x2, x2_hat (rad/s)'),
            ('x3_hat', 'acceleration', 'x3', 'acceleration', 'Estimation of the acceleration',
             'x3, x3_hat (rad/s²)')):
        with_hat = [(d, lab, c) for d, lab, c in colored
                    if hat in d and true in d and _finite(d[hat])]
        if not with_hat:
            continue
        # each run against its own truth (the trajectories differ between controllers):
        # the truth dashed, the estimate solid, in the run's colour
        lines: List[Dict[str, Any]] = []
        for d, lab, c in with_hat:
            lines.append({'x': d['t'], 'y': d[true], 'label': f'{symbol} {lab} (true)',
                          'color': c, 'width': 1.0, 'dash': True})
            lines.append({'x': d['t'], 'y': d[hat], 'label': f'{hat} {lab}', 'color': c,
                          'width': 1.8})
        chart(f'fig10_{name}_estimates.png', lines, title, ylabel)
    return paths
