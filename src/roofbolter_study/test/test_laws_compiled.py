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

"""Each law exists once: compiled by the engine, it computes what it computes in Python.

The engine compiles ``roofbolter_control.laws.control_step`` and
``roofbolter_plant.equations.plant_step`` from their source (its registration of the law
modules); here the compiled and the interpreted function get the same seeded random states,
extreme ones included, and must agree exactly: every output, and the status, where Python
raises an ArithmeticError the compiled function reports a status other than OK.
"""

import math

import numba
import numpy as np
import pytest
from roofbolter_control import laws
from roofbolter_control.factory import make_controller
from roofbolter_control.observers import OK
from roofbolter_control.registry import CONTROLLERS
from roofbolter_plant.equations import delayed_commands
from roofbolter_plant.equations import plant_step
from roofbolter_plant.hydraulics import HydraulicPlant
from roofbolter_plant.hydraulics import load_params
from roofbolter_study import compiled_loop

VARIANTS = [(name, {}) for name in CONTROLLERS] + [
    ('smc_ineso', {'literal_ineso': True}),          # the unbounded gain: LITERAL_GAIN
    ('smc_ineso', {'literal_reaching': True}),       # exp(|s|^a) unbounded: LAW_NOT_FINITE
    ('smc_ineso', {'observer_method': 'euler', 'observer_substeps': 3}),
    ('smc_ineso_neso', {'observer_method': 'euler'}),
    ('pd_ileso', {'observer_method': 'euler', 'observer_substeps': 2}),
    ('smc_ineso', {'adaptation_form': 'literal', 'anti_windup': False}),
    ('smc_ineso', {'k4_form': 'consistent', 'deadzone_smoothing': 0.05}),
]


@numba.njit
def _control_step(k, o, dz, x_d, y, h, h3, x_d1, x_d2, z2, z3, z4, z5, e_int, u, sat_side, d,
                  f, bias):
    return laws.control_step(k, o, dz, x_d, y, h, h3, x_d1, x_d2, z2, z3, z4, z5, e_int, u,
                             sat_side, d, f, bias)


@numba.njit
def _plant_step(p, current, early, split, dt, th, w, pl, stroke, stroke_rate, load0, load_rate,
                q, d_r0, d_r_rate, k_p, c_valve, inv_j, inv_eps, lag):
    return plant_step(p, current, early, split, dt, th, w, pl, stroke, stroke_rate, load0,
                      load_rate, q, d_r0, d_r_rate, k_p, c_valve, inv_j, inv_eps, lag)


@numba.njit
def _delayed_commands(history, k, current, m, initial):
    return delayed_commands(history, k, current, m, initial)


def _same(a, b):
    """Equal, value for value and type for type (NaN equals NaN)."""
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b and bool(a) == bool(b)


def _states(c, rng, count):
    """Seeded random control states of ``c``: typical magnitudes, then extreme ones."""
    sm = c.setpoint_max
    f_lo, f_hi = (c.f_adapt.f_min, c.f_adapt.f_max) if hasattr(c, 'f_adapt') else (1.0, 1.0)
    for index in range(count):
        scale = 10.0 ** rng.uniform(-3, 3) if index >= count // 2 else 1.0
        x_d = float(rng.uniform(-0.2, 1.2) * sm)
        y = float(x_d + rng.normal() * 0.05 * sm * scale)
        y = min(max(y, -c.measurement_max), c.measurement_max)
        yield (x_d, y, 0.002, 0.002 ** 3,
               float(x_d + rng.normal() * 0.1 * sm), float(rng.normal() * 100.0 * scale),
               float(y + rng.normal() * 0.01 * sm * scale), float(rng.normal() * 50.0 * scale),
               float(rng.normal() * 1e4 * scale ** 3), float(rng.normal() * 1e5 * scale),
               float(rng.normal() * 0.1 * scale), float(rng.uniform(c.u_min, c.u_max)),
               int(rng.integers(-1, 2)), float(rng.normal() * 1e3 * scale),
               float(rng.uniform(f_lo, f_hi)), float(rng.normal() * 10.0 * scale))
    for huge in (1e150, 1e300, math.inf):            # the failing steps
        yield (0.5 * sm, 0.1 * sm, 0.002, 0.002 ** 3, 0.0, 0.0, huge, 0.0, huge, 0.0, 0.0,
               0.0, 0, 0.0, f_hi, 0.0)


@pytest.mark.parametrize('name, params', VARIANTS,
                         ids=['%s%s' % (n, ''.join('-%s=%s' % kv for kv in p.items()))
                              for n, p in VARIANTS])
def test_the_compiled_control_step_is_the_python_control_step(name, params):
    c = make_controller(name, params)
    law = c._law.as_tuple()
    o = c.observer.constants.as_tuple()
    d = c.dz
    dz = compiled_loop._DeadZone(d.delta_l, d.delta_r, d.i_max, d.smoothing)
    rng = np.random.default_rng(2026)
    statuses = []
    for state in _states(c, rng, 400):
        x_d, y, h, h3, *rest = state
        try:
            expected = laws.control_step(c._law, c.observer.constants, c.dz, x_d, y, h, h3,
                                         *rest)
        except ArithmeticError:          # Python raised: the compiled step must fail too
            expected = None
        got = _control_step(law, o, dz, x_d, y, h, h3, *rest)
        if expected is None:
            assert got[-1] != OK, state
            statuses.append('raised')
            continue
        assert _same(tuple(got), expected), (state, got, expected)
        statuses.append(expected[-1])
    assert statuses.count(OK) >= 200             # most steps are valid ones
    assert len(set(statuses)) >= 2               # and some are not


def _plant_step_args(rng, p, plant, split):
    i_lo, i_hi = 1.5 * p.i_min, 1.5 * p.i_max
    return (float(rng.uniform(i_lo, i_hi)), float(rng.uniform(i_lo, i_hi)), split, 0.002,
            float(rng.normal() * 0.5), float(rng.normal() * 30.0),
            float(rng.uniform(-1.0, 1.0) * p.P_s), float(rng.uniform(p.i_min, p.i_max)),
            float(rng.normal() * 200.0), float(rng.uniform(0.0, 400.0)),
            float(rng.normal() * 100.0), float(rng.normal() * 1e-5),
            float(rng.normal() * 5.0 + p.Delta_r), float(rng.normal() * 10.0),
            plant._k_p * float(rng.uniform(0.8, 1.2)), plant._c_valve, plant._inv_j,
            plant._inv_eps, plant._lag)


@pytest.mark.parametrize('split, valve', [
    (0.0, {}), (0.0007, {}), (0.0, {'valve_time_constant': 0.004}),
    (0.0013, {'valve_time_constant': 0.004}),
    (0.0013, {'valve_natural_frequency': 377.0, 'valve_damping': 0.3}),
    (0.0, {'valve_natural_frequency': 377.0, 'valve_damping': 1.0}),
    (0.0009, {'valve_natural_frequency': 377.0, 'valve_damping': 3.0})],
    ids=['static', 'delay-rest', 'spool-lag', 'both', 'second-order-under',
         'second-order-critical', 'second-order-over'])
def test_the_compiled_plant_step_is_the_python_plant_step(split, valve):
    p = load_params().replace(**valve)
    plant = HydraulicPlant(p)
    pp = compiled_loop._plant(plant)
    rng = np.random.default_rng(7)
    for _ in range(300):
        args = _plant_step_args(rng, p, plant, split)
        applied, x_v, constants, th, w, pl, stroke, rate = plant_step(p, *args)
        got = _plant_step(pp, *args)
        assert (got[0], got[1], got[3], got[4], got[5], got[6], got[7]) == (
            applied, x_v, th, w, pl, stroke, rate), args
        assert _same(tuple(got[2]), tuple(constants))


def test_the_compiled_delay_line_is_the_python_delay_line():
    rng = np.random.default_rng(11)
    for m in (0, 1, 3):
        ring = [0.0] * (m + 2)
        compiled_ring = np.zeros(m + 2)
        for k in range(20):
            current = float(rng.uniform(-1.0, 1.0))
            expected = delayed_commands(ring, k, current, m, 0.25)
            got = _delayed_commands(compiled_ring, k, current, m, 0.25)
            assert tuple(got) == expected
            assert compiled_ring.tolist() == ring
