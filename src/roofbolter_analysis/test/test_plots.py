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

"""The matplotlib figures: files, formats, labels, legends outside the data."""

import struct
import xml.etree.ElementTree as ET

import numpy as np
from PIL import Image

from roofbolter_analysis import plots

SVG = '{http://www.w3.org/2000/svg}'
BASE = ['fig05_reference.png', 'fig06_disturbance.png', 'fig07_outputs.png',
        'fig08_errors.png', 'fig09_inputs.png', 'fig10_disturbance_estimates.png']


def _series(estimates=False):
    t = np.linspace(0, 8, 8001)
    series = {'t': t, 'x_d': np.where(t < 4, 10.0, 20.0), 'x_d1': np.minimum(10 + t, 20),
              'x2': np.minimum(10 + t, 20) - 0.1, 'e': 0.1 + 0 * t, 'u': np.sin(t),
              'x4_hat': np.cos(t), 'disturbance': np.cos(t) + 0.05,
              'jerk': np.cos(t) + 1.0, 'observer_input': 1.0 + 0 * t}
    if estimates:
        series.update(x2_hat=series['x2'] + 0.01, x3_hat=np.gradient(series['x2'], t),
                      acceleration=np.gradient(series['x2'], t) + 0.02)
    return series


def _runs(estimates=False):
    first = _series(estimates)
    second = dict(first, e=-0.2 + 0 * first['t'], x4_hat=np.full_like(first['t'], np.nan))
    if estimates:
        second.update(x2_hat=np.full_like(first['t'], np.nan),
                      x3_hat=np.full_like(first['t'], np.nan))
    return [{'label': 'SMC-INESO', 'series': first}, {'label': 'ASMC', 'series': second}]


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    assert data[12:16] == b'IHDR'
    return struct.unpack('>II', data[16:24])


def _svg_texts(path):
    root = ET.parse(path).getroot()
    assert root.tag == SVG + 'svg'
    return [''.join(el.itertext()) for el in root.iter(SVG + 'text')]


def test_the_six_figures_are_written_as_png_and_svg(tmp_path):
    paths = plots.write_figures(_runs(), tmp_path / 'f')
    assert [p.name for p in paths] == BASE
    assert sorted(p.name for p in (tmp_path / 'f').iterdir()) == sorted(
        BASE + [n.replace('.png', '.svg') for n in BASE])
    for p in paths:
        assert _png_size(p) == (1000, 560)
        assert _svg_texts(p.with_suffix('.svg'))


def test_titles_axis_labels_with_units_and_legend_entries_are_in_the_svg(tmp_path):
    plots.write_figures(_runs(), tmp_path)
    errors = _svg_texts(tmp_path / 'fig08_errors.svg')
    for text in ('Tracking errors of 2 control method(s)', 'time t (s)',
                 'e = x_d1 - x2 (rad/s)', 'SMC-INESO', 'ASMC'):
        assert text in errors
    inputs = _svg_texts(tmp_path / 'fig09_inputs.svg')
    assert 'valve current u (A)' in inputs
    disturbance = _svg_texts(tmp_path / 'fig06_disturbance.svg')
    assert 'γ (rad/s³)' in disturbance
    # the run without a finite x4_hat has no estimate curve in Fig. 10; each estimate has
    # its own model's x4 beside it, the plant's gamma is labelled as another quantity
    estimates = _svg_texts(tmp_path / 'fig10_disturbance_estimates.svg')
    assert 'x4_hat SMC-INESO' in estimates and 'x4_hat ASMC' not in estimates
    assert 'x4 SMC-INESO (true, its model)' in estimates
    assert "plant's γ, SMC-INESO (another quantity)" in estimates
    assert 'x4_hat ASMC' not in estimates


def test_each_run_is_drawn_in_its_own_colour(tmp_path):
    plots.write_figures(_runs(), tmp_path)
    for color in plots.COLORS[:2]:
        assert _pixels(tmp_path / 'fig08_errors.png', color) > 500


def test_the_legend_is_outside_the_axes_and_inside_the_figure():
    series = _series()
    lines = [{'x': series['t'], 'y': series['x2'] + k, 'label': f'run {k} with a long name'}
             for k in range(9)]
    fig = plots.line_figure(lines, 'title', 'time t (s)', 'speed x2 (rad/s)')
    fig.canvas.draw()
    ax = fig.axes[0]
    legend = ax.get_legend().get_window_extent()
    axes = ax.get_window_extent()
    width, height = fig.canvas.get_width_height()
    assert legend.x0 >= axes.x1
    assert legend.x1 <= width and legend.y0 >= 0 and legend.y1 <= height
    assert len(ax.get_legend().get_texts()) == 9


def _pixels(path, color):
    rgb = np.asarray(Image.open(path).convert('RGB'))
    want = np.array([int(color[i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.all(rgb == want, axis=2).sum())


def test_speed_and_acceleration_estimates_when_the_series_have_them(tmp_path):
    paths = plots.write_figures(_runs(estimates=True), tmp_path)
    assert [p.name for p in paths] == BASE + ['fig10_speed_estimates.png',
                                              'fig10_acceleration_estimates.png']
    speed = _svg_texts(tmp_path / 'fig10_speed_estimates.svg')
    assert 'x2 SMC-INESO (true)' in speed and 'x2_hat SMC-INESO' in speed
    assert 'x2_hat ASMC' not in speed        # all-NaN estimate: not drawn
    # the run with estimates in its colour (truth dashed, estimate solid); the run without
    # estimates draws nothing
    assert _pixels(tmp_path / 'fig10_speed_estimates.png', plots.COLORS[0]) > 500
    assert _pixels(tmp_path / 'fig10_speed_estimates.png', plots.COLORS[1]) == 0
    accel = _svg_texts(tmp_path / 'fig10_acceleration_estimates.svg')
    assert 'x3, x3_hat (rad/s²)' in accel and 'x3 SMC-INESO (true)' in accel


def test_non_finite_samples_leave_a_gap_and_no_run_means_no_figure(tmp_path):
    runs = _runs()
    bad = dict(runs[0]['series'])
    bad['u'] = bad['u'].copy()
    bad['u'][100:200] = np.nan
    bad['u'][300] = np.inf
    fig = plots.line_figure([{'x': bad['t'], 'y': bad['u'], 'label': 'u'}], 't', 'x', 'y')
    y = fig.axes[0].lines[0].get_ydata()
    assert np.isnan(y[150]) and np.isnan(y[300]) and np.isfinite(y[299])
    assert fig.axes[0].get_ylim()[1] < 2.0          # inf did not blow up the axis
    assert plots.write_figures([], tmp_path / 'none') == []
    assert not (tmp_path / 'none').exists()


def test_the_prefix_goes_before_each_file_name(tmp_path):
    prefix = 'sec42_'
    paths = plots.write_figures(_runs()[:1], tmp_path, prefix=prefix)
    assert [p.name for p in paths] == [prefix + n for n in BASE]
    assert all(p.with_suffix('.svg').is_file() for p in paths)
