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

"""Figures like the paper's Figs. 5-13, drawn from scored runs with the `png` rasteriser.

| file                              | paper      | content                                      |
| --------------------------------- | ---------- | -------------------------------------------- |
| fig05_reference.png               | Fig. 5     | x_d and x_d1 (rad/s) of the first run        |
| fig06_disturbance.png             | Fig. 6     | the plant's true total disturbance (rad/s^3) |
| fig07_outputs.png                 | Figs. 7/11 | true speed x2 of every run, x_d1 dashed      |
| fig08_errors.png                  | Figs. 8/12 | tracking error e = x_d1 - x2 (rad/s)         |
| fig09_inputs.png                  | Figs. 9/13 | control input u (A) of every run             |
| fig10_disturbance_estimates.png   | Fig. 10    | observers' x4_hat vs the true disturbance    |
| fig10_speed_estimates.png         | Fig. 10    | each x2_hat vs its run's true speed (dashed) |
| fig10_acceleration_estimates.png  | Fig. 10    | each x3_hat vs its run's true x3 (dashed)    |

The last two are written when the series have ``x2_hat``, ``x3_hat`` and ``acceleration``
(every scored bag has them); the RMS errors of the three estimates are
:func:`roofbolter_analysis.compare.estimation_errors`.

Figs. 11-13 are Figs. 7-9 for the second group of controllers: call `write_figures` with
that group and another `prefix` (or directory).
"""

from pathlib import Path

import numpy as np

from . import png


def _label(run, i):
    if isinstance(run, dict):
        return run.get('label') or run.get('name') or f'run {i + 1}'
    return getattr(run, 'label', None) or getattr(run, 'name', None) or f'run {i + 1}'


def _series(run):
    return run['series'] if isinstance(run, dict) else run.series


def write_figures(runs_data, outdir, prefix=''):
    """Write the PNG figures of the runs into `outdir` and return their paths.

    :param runs_data: `scoring.Run` objects, or dicts with 'label' and 'series' (numpy
        arrays t, x_d, x_d1, x2, e, u, x4_hat, disturbance as in `scoring.Run.series`).
    :param outdir: directory (created if needed).
    :param prefix: put before each file name, e.g. 'sec42_'.
    """
    runs = list(runs_data)
    if not runs:
        return []
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    labels = [_label(r, i) for i, r in enumerate(runs)]
    data = [_series(r) for r in runs]
    first = data[0]
    paths = []

    def chart(name, series, title, ylabel):
        paths.append(png.line_chart(out / f'{prefix}{name}', series, title=title,
                                    xlabel='time t (s)', ylabel=ylabel))

    chart('fig05_reference.png', [
        {'x': first['t'], 'y': first['x_d'], 'label': 'x_d', 'color': png.BLACK, 'width': 2},
        {'x': first['t'], 'y': first['x_d1'], 'label': 'x_d1', 'color': png.PALETTE[1],
         'width': 2, 'dash': (10, 6)},
    ], f'The signal of x_d and x_d1 ({labels[0]})', 'speed (rad/s)')
    chart('fig06_disturbance.png', [
        {'x': d['t'], 'y': d['disturbance'], 'label': lab}
        for d, lab in zip(data, labels)
    ], 'The total disturbance gamma (plant truth)', 'gamma (rad/s^3)')
    chart('fig07_outputs.png', [
        {'x': first['t'], 'y': first['x_d1'], 'label': 'x_d1', 'color': png.BLACK,
         'width': 2, 'dash': (10, 6)},
    ] + [
        {'x': d['t'], 'y': d['x2'], 'label': lab} for d, lab in zip(data, labels)
    ], f'Outputs x2 of {len(runs)} control method(s)', 'speed x2 (rad/s)')
    chart('fig08_errors.png', [
        {'x': d['t'], 'y': d['e'], 'label': lab} for d, lab in zip(data, labels)
    ], f'Tracking errors of {len(runs)} control method(s)', 'e = x_d1 - x2 (rad/s)')
    chart('fig09_inputs.png', [
        {'x': d['t'], 'y': d['u'], 'label': lab} for d, lab in zip(data, labels)
    ], f'Control inputs of {len(runs)} control method(s)', 'u (A)')
    observed = [(d, lab) for d, lab in zip(data, labels)
                if np.any(np.isfinite(np.asarray(d['x4_hat'], dtype=float)))]
    if observed:
        truth = observed[0][0]
        chart('fig10_disturbance_estimates.png', [
            {'x': truth['t'], 'y': truth['disturbance'], 'label': 'gamma (true)',
             'color': png.BLACK, 'width': 3},
        ] + [
            {'x': d['t'], 'y': d['x4_hat'], 'label': f'x4_hat {lab}'} for d, lab in observed
        ], 'Estimation of disturbances', 'gamma, x4_hat (rad/s^3)')
    for hat, true, title, ylabel in (
            ('x2_hat', 'x2', 'Estimation of the speed', 'x2, x2_hat (rad/s)'),
            ('x3_hat', 'acceleration', 'Estimation of the acceleration',
             'x3, x3_hat (rad/s^2)')):
        with_hat = [(d, lab) for d, lab in zip(data, labels)
                    if hat in d and true in d
                    and np.any(np.isfinite(np.asarray(d[hat], dtype=float)))]
        if not with_hat:
            continue
        # each run against its own truth (the trajectories differ between controllers):
        # the truth dashed, the estimate solid, in the run's colour
        name = 'speed' if hat == 'x2_hat' else 'acceleration'
        symbol = 'x2' if hat == 'x2_hat' else 'x3'
        lines = []
        for i, (d, lab) in enumerate(with_hat):
            color = png.PALETTE[(i + 1) % len(png.PALETTE)]
            lines.append({'x': d['t'], 'y': d[true], 'label': f'{symbol} {lab} (true)',
                          'color': color, 'width': 1, 'dash': (8, 5)})
            lines.append({'x': d['t'], 'y': d[hat], 'label': f'{hat} {lab}',
                          'color': color, 'width': 2})
        chart('fig10_%s_estimates.png' % name, lines, title, ylabel)
    return paths
