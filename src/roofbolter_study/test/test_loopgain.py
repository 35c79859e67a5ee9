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

"""Classical margins: known answers on a linear loop, the identified loop of a real run."""

import collections
import math

import numpy as np
import pytest
from roofbolter_study import loopgain
from roofbolter_study.scalar_loop import Run

H = 0.002          # s
K = 1000.0         # rad/s per A: the integrator plant x' = K v
KP = 0.0628        # A per rad/s: proportional controller i = -KP x


def _integrator_loop(delay_steps):
    """Return loop(d) of x_(k+1) = x_k + K h v_k, i_k = -KP x_(k - delay)."""
    state = {'x': 0.0}
    line = collections.deque([0.0] * delay_steps)

    def loop(d):
        i = -KP * state['x']
        if delay_steps:
            line.append(i)
            i = line.popleft()
        v = i + d
        state['x'] += K * H * v
        return i, v

    return loop


def _analytic(delay_steps):
    """Exact margins of L(z) = KP K h z^-d / (z - 1) (ZOH integrator, P control, d steps)."""
    g = KP * K * H
    wc = 2.0 * math.asin(g / 2.0) / H                   # |L| = g / (2 sin(w h / 2)) = 1
    pm = math.pi / 2.0 - wc * H / 2.0 - wc * H * delay_steps
    w180 = math.pi / (H * (2 * delay_steps + 1))        # pi/2 + w h (d + 1/2) = pi
    gm = 2.0 * math.sin(w180 * H / 2.0) / g
    return 20.0 * math.log10(gm), math.degrees(pm), wc / (2.0 * math.pi), pm / wc


@pytest.mark.parametrize('delay_steps', [1, 2, 4])
def test_a_linear_loop_gives_its_analytic_margins(delay_steps):
    excitation = loopgain.Excitation(amplitude=0.01, resolution_hz=1.0, f_low=1.0,
                                     f_high=240.0, count=120)
    omega, response, ratio = loopgain.identify(_integrator_loop(delay_steps), H, excitation)
    assert ratio < 1e-20
    z = np.exp(1j * omega * H)
    exact = KP * K * H * z ** (-delay_steps) / (z - 1.0)
    assert np.allclose(response, exact, rtol=1e-9)
    m = loopgain.margins_of(omega, response)
    gm_db, pm_deg, wc_hz, dm = _analytic(delay_steps)
    assert m.gain_margin_db == pytest.approx(gm_db, rel=0.01)
    assert m.phase_margin_deg == pytest.approx(pm_deg, rel=0.01)
    assert m.crossover_hz == pytest.approx(wc_hz, rel=0.01)
    assert m.delay_margin_s == pytest.approx(dm, rel=0.02)


def test_each_extra_step_of_delay_takes_one_period_off_the_delay_margin():
    excitation = loopgain.Excitation(count=120, f_high=240.0)
    dms = [loopgain.margins_of(*loopgain.identify(_integrator_loop(d), H, excitation)[:2])
           .delay_margin_s for d in (0, 1, 2)]
    assert dms[0] - dms[1] == pytest.approx(H, rel=0.02)
    assert dms[1] - dms[2] == pytest.approx(H, rel=0.02)


def test_a_loop_without_crossover_has_infinite_margins():
    omega = np.linspace(1.0, 100.0, 20)
    m = loopgain.margins_of(omega, 0.1 / (1j * omega / 50.0 + 1.0))
    assert math.isinf(m.phase_margin_deg) and math.isinf(m.delay_margin_s)
    assert math.isnan(m.crossover_hz)
    assert m.as_dict()['delay_margin_s'] is None


@pytest.mark.parametrize('change, message', [
    ({'amplitude': 0.0}, 'amplitude: must be a finite number > 0 A'),
    ({'amplitude': math.nan}, 'amplitude: must be a finite number > 0 A'),
    ({'resolution_hz': 3.0}, 'whole number of steps'),
    ({'f_low': 10.0, 'f_high': 5.0}, 'band: need 0 < f_low < f_high'),
    ({'count': 2}, 'fewer than 3 frequencies'),
    ({'periods': 0}, 'periods >= 1'),
])
def test_a_bad_excitation_is_one_line_error(change, message):
    fields = {'amplitude': 0.01, 'resolution_hz': 1.0, 'f_low': 1.0, 'f_high': 200.0,
              'count': 30, 'settle_periods': 1, 'periods': 2}
    fields.update(change)
    with pytest.raises(loopgain.LoopGainError, match=message):
        loopgain.Excitation(**fields).signal(H)


def test_the_multisine_has_its_peak_and_its_bins():
    ks, d = loopgain.Excitation(amplitude=0.02).signal(H)
    assert np.max(np.abs(d)) == pytest.approx(0.02)
    spectrum = np.abs(np.fft.rfft(d))
    assert set(np.flatnonzero(spectrum > 1e-9 * spectrum.max())) == set(ks)


def test_a_real_loop_is_identified_at_each_operating_point_and_is_repeatable():
    run = Run('adrc', 'step', 0, 1)
    first = loopgain.loop_margins(run)
    assert [p['point'] for p in first['points']] == ['0:coal']
    point = first['points'][0]
    assert point['crossover_hz'] > 1.0 and 0.0 < point['phase_margin_deg'] < 90.0
    assert point['delay_margin_s'] == first['delay_margin_s'] > 0.0
    assert point['distortion'] < 0.01
    assert loopgain.loop_margins(run) == first


def test_a_loop_that_does_not_answer_linearly_is_refused_not_measured():
    # PD-ILESO keeps oscillating on the step self-test (docs/development.md, Known limits)
    result = loopgain.loop_margins(Run('pd_ileso', 'step', 0, 1))
    assert 'outside the injected frequencies' in result['points'][0]['error']
    assert 'delay_margin_s' not in result


def test_a_bad_excitation_fails_the_request_not_a_point():
    with pytest.raises(loopgain.LoopGainError, match='amplitude'):
        loopgain.loop_margins(Run('adrc', 'step', 0, 1), loopgain.Excitation(amplitude=-1.0))
