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

"""The PNG rasteriser and the figures."""

import struct
import zlib

import numpy as np

from roofbolter_analysis import plots
from roofbolter_analysis import png


def _decode_png(path):
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    pos = 8
    chunks = {}
    while pos < len(data):
        (n,) = struct.unpack('>I', data[pos:pos + 4])
        tag = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack('>I', data[pos + 8 + n:pos + 12 + n])
        assert zlib.crc32(tag + body) == crc
        chunks.setdefault(tag, b'')
        chunks[tag] += body
        pos += 12 + n
    w, h, depth, color, _, _, _ = struct.unpack('>IIBBBBB', chunks[b'IHDR'])
    assert (depth, color) == (8, 2)
    raw = np.frombuffer(zlib.decompress(chunks[b'IDAT']), dtype=np.uint8).reshape(h, 1 + 3 * w)
    assert np.all(raw[:, 0] == 0)
    assert b'IEND' in chunks
    return raw[:, 1:].reshape(h, w, 3)


def test_png_roundtrip(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 256, size=(17, 23, 3), dtype=np.uint8)
    png.write_png(tmp_path / 'x.png', rgb)
    assert np.array_equal(_decode_png(tmp_path / 'x.png'), rgb)
    assert png.read_png_size(tmp_path / 'x.png') == (23, 17)


def test_font_and_text():
    assert len(png.FONT) == 95
    assert png.FONT['I'][:, 2].sum() == 7 and png.FONT[' '].sum() == 0
    c = png.Canvas(60, 20)
    c.text(1, 1, 'A1', png.BLACK)
    ink = np.argwhere(np.all(c.pixels == 0, axis=2))
    assert ink[:, 1].min() >= 1 and ink[:, 1].max() <= 1 + 2 * png.ADVANCE
    v = png.Canvas(20, 60)
    v.text(2, 30, 'AB', png.BLACK, vertical=True, anchor='center')
    ink = np.argwhere(np.all(v.pixels == 0, axis=2))
    assert ink[:, 0].max() - ink[:, 0].min() > ink[:, 1].max() - ink[:, 1].min()


def test_polyline_colours_and_nan_break():
    c = png.Canvas(50, 50)
    c.polyline([5, 45], [10, 10], (255, 0, 0), width=1)
    assert np.all(c.pixels[10, 5:46] == (255, 0, 0))
    c.polyline([5, 20, np.nan, 30, 45], [30, 30, 30, 30, 30], (0, 0, 255), width=3)
    assert np.all(c.pixels[30, 5:21] == (0, 0, 255))
    assert np.all(c.pixels[30, 22:29] == 255)
    assert np.all(c.pixels[29:32, 35] == (0, 0, 255))


def test_ticks():
    assert png.nice_ticks(0, 10, 6) == [0, 2, 4, 6, 8, 10]
    ticks = png.nice_ticks(-0.37, 0.81, 6)
    assert ticks[0] >= -0.37 and ticks[-1] <= 0.81 and len(ticks) >= 4
    assert png.format_tick(0.25, 0.25) == '0.25'
    assert png.format_tick(2.0, 0.5) == '2.0'
    assert png.format_tick(200.0, 50.0) == '200'
    assert png.format_tick(-4e6, 1e6) == '-4e6'
    assert png.format_tick(2.5e-5, 5e-6) == '2.5e-5'


def test_line_chart_and_figures(tmp_path):
    t = np.linspace(0, 8, 8001)
    series = {'t': t, 'x_d': np.where(t < 4, 10.0, 20.0), 'x_d1': np.minimum(10 + t, 20),
              'x2': np.minimum(10 + t, 20) - 0.1, 'e': 0.1 + 0 * t, 'u': np.sin(t),
              'x4_hat': np.cos(t), 'disturbance': np.cos(t) + 0.05}
    nan_run = dict(series, x4_hat=np.full_like(t, np.nan), e=-0.2 + 0 * t)
    paths = plots.write_figures([{'label': 'SMC-INESO', 'series': series},
                                 {'label': 'ASMC', 'series': nan_run}], tmp_path / 'f')
    names = [p.name for p in paths]
    assert names == ['fig05_reference.png', 'fig06_disturbance.png', 'fig07_outputs.png',
                     'fig08_errors.png', 'fig09_inputs.png',
                     'fig10_disturbance_estimates.png']
    for p in paths:
        img = _decode_png(p)
        assert img.shape == (560, 1000, 3)
    errors = _decode_png(tmp_path / 'f' / 'fig08_errors.png')
    for color in png.PALETTE[:2]:
        assert np.all(errors == color, axis=2).sum() > 100  # both runs drawn in their colour
    assert plots.write_figures([], tmp_path / 'none') == []


def test_fig10_draws_the_speed_and_acceleration_estimates_against_the_truth(tmp_path):
    t = np.linspace(0, 2, 2001)
    series = {'t': t, 'x_d': 5 + 0 * t, 'x_d1': 5 + 0 * t, 'x2': np.sin(t), 'e': 0 * t,
              'u': 0 * t, 'x4_hat': np.cos(t), 'disturbance': np.cos(t),
              'x2_hat': np.sin(t) + 0.01, 'x3_hat': np.cos(t) - 0.01,
              'acceleration': np.cos(t)}
    no_observer = dict(series, x2_hat=np.full_like(t, np.nan), x3_hat=np.full_like(t, np.nan),
                       x4_hat=np.full_like(t, np.nan))
    paths = plots.write_figures([{'label': 'SMC-INESO', 'series': series},
                                 {'label': 'none', 'series': no_observer}], tmp_path / 'f')
    names = [p.name for p in paths]
    assert names[-3:] == ['fig10_disturbance_estimates.png', 'fig10_speed_estimates.png',
                          'fig10_acceleration_estimates.png']
    speed = _decode_png(tmp_path / 'f' / 'fig10_speed_estimates.png')
    # the run with estimates in its colour (truth dashed, estimate solid); the run without
    # estimates draws nothing
    assert np.all(speed == png.PALETTE[1], axis=2).sum() > 100
    assert np.all(speed == png.PALETTE[2], axis=2).sum() == 0
