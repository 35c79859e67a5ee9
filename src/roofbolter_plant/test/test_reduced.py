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

"""Tests of roofbolter_plant.reduced (Eq. 11) and its profiles."""

import math

import pytest
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.reduced import make_profile
from roofbolter_plant.reduced import ReducedParams
from roofbolter_plant.reduced import ReducedPlant


def test_constant_input_integrates_exactly():
    # c = f u + gamma = 2 * 3 - 1 = 5, x0 = (1, 2, 3), dt = 0.5:
    # x3 = 3 + 5 * 0.5 = 5.5
    # x2 = 2 + 3 * 0.5 + 5 * 0.25 / 2 = 4.125
    # x1 = 1 + 2 * 0.5 + 3 * 0.25 / 2 + 5 * 0.125 / 6 = 2.375 + 0.625 / 6
    plant = ReducedPlant(f=2.0, gamma=-1.0, x0=(1.0, 2.0, 3.0))
    plant.step(3.0, 0.5)
    assert plant.acceleration == 5.5
    assert plant.speed == 4.125
    assert plant.angle == pytest.approx(2.375 + 0.625 / 6.0, rel=1e-15)
    assert plant.time == 0.5
    assert plant.jerk == 5.0
    assert plant.gain_f == 2.0 and plant.total_disturbance == -1.0


def test_callable_path_agrees_with_the_exact_constant_path():
    exact = ReducedPlant(f=2.0, gamma=-1.0, x0=(1.0, 2.0, 3.0))
    rk4 = ReducedPlant(f=lambda t: 2.0, gamma=lambda t: -1.0, x0=(1.0, 2.0, 3.0))
    for _ in range(4):
        exact.step(3.0, 0.125)
        rk4.step(3.0, 0.125)
    assert rk4.state == pytest.approx(exact.state, rel=1e-13)


def test_ramp_gain_matches_the_polynomial_solution():
    # f(t) = t, u = 1, gamma = 0 from rest: x3 = t^2 / 2, x2 = t^3 / 6, x1 = t^4 / 24.
    plant = ReducedPlant(f=lambda t: t, gamma=0.0, substeps=4)
    for _ in range(10):
        plant.step(1.0, 0.1)
    assert plant.acceleration == pytest.approx(0.5, rel=1e-12)
    assert plant.speed == pytest.approx(1.0 / 6.0, rel=1e-12)
    assert plant.angle == pytest.approx(1.0 / 24.0, rel=1e-6)


def test_reduced_plant_rejects_bad_steps():
    plant = ReducedPlant()
    with pytest.raises(ValueError):
        plant.step(1.0, -0.1)
    with pytest.raises(ValueError):
        plant.step(float('nan'), 0.1)
    plant.step(1.0, 0.0)
    assert plant.state == (0.0, 0.0, 0.0)


def test_reset_returns_to_the_initial_state():
    plant = ReducedPlant(f=1.0, x0=(0.0, 1.0, 0.0))
    plant.step(2.0, 1.0)
    plant.reset()
    assert plant.state == (0.0, 1.0, 0.0) and plant.time == 0.0


def test_profiles_evaluate_as_documented():
    assert make_profile(3.5)(10.0) == 3.5
    assert make_profile({'type': 'constant', 'value': -2})(0.0) == -2.0
    step = make_profile({'type': 'step', 'time': 1.0, 'before': 2.0, 'after': 5.0})
    assert (step(0.999), step(1.0), step(7.0)) == (2.0, 5.0, 5.0)
    sine = make_profile({'type': 'sine', 'amplitude': 2.0, 'frequency': 0.25, 'offset': 1.0})
    assert sine(0.0) == 1.0 and sine(1.0) == pytest.approx(3.0, rel=1e-15)
    ramp = make_profile({'type': 'ramp', 'start': 1.0, 'slope': 2.0, 'initial': 1.0,
                         'end': 3.0})
    assert (ramp(0.0), ramp(2.0), ramp(3.0), ramp(9.0)) == (1.0, 3.0, 5.0, 5.0)
    pulse = make_profile({'type': 'pulse', 'start': 1.0, 'duration': 0.5, 'value': 4.0})
    assert (pulse(0.9), pulse(1.0), pulse(1.49), pulse(1.5)) == (0.0, 4.0, 4.0, 0.0)
    total = make_profile({'type': 'sum', 'terms': [1.0, {'type': 'ramp', 'start': 0.0,
                                                         'slope': 1.0}]})
    assert total(2.0) == 3.0


def test_profile_drives_the_reduced_plant():
    plant = ReducedPlant(f=make_profile({'type': 'step', 'time': 0.5, 'before': 1.0,
                                         'after': 2.0}), gamma=0.0)
    plant.step(1.0, 0.5)
    assert plant.gain_f == 2.0


@pytest.mark.parametrize('spec, field', [
    ({'type': 'wave'}, 'profile.type'),
    ({'type': 'sine', 'amplitude': 1.0}, 'profile.frequency'),
    ({'type': 'sine', 'amplitude': 1.0, 'frequency': -1.0}, 'profile.frequency'),
    ({'type': 'sine', 'amplitude': 'big', 'frequency': 1.0}, 'profile.amplitude'),
    ({'type': 'step', 'time': 1.0, 'before': 0, 'after': 1, 'extra': 2}, 'profile.extra'),
    ({'type': 'sum', 'terms': [1.0, {'type': 'pulse', 'start': 0, 'duration': 0,
                                     'value': 1}]}, 'profile.terms[1].duration'),
    ('fast', 'profile'),
])
def test_bad_profiles_name_the_field(spec, field):
    with pytest.raises(ParameterError) as info:
        make_profile(spec)
    assert info.value.field == field
    assert str(info.value).startswith(field)


def test_profile_errors_can_be_scenario_errors():
    with pytest.raises(ScenarioError, match=r'^disturbances\.flow\.type'):
        make_profile({'type': 'nope'}, 'disturbances.flow', ScenarioError)


def test_profile_sine_uses_hertz():
    sine = make_profile({'type': 'sine', 'amplitude': 1.0, 'frequency': 2.0})
    assert sine(0.125) == pytest.approx(math.sin(math.pi / 2.0), rel=1e-15)


def test_step_from_a_given_start_time_evaluates_the_profiles_there():
    # gamma steps from 0 to 1 at t = 1 s: a step started at 1 s sees 1 from its start
    plant = ReducedPlant(f=1.0, gamma=lambda t: 1.0 if t >= 1.0 else 0.0)
    plant.step(0.0, 0.5, start=1.0)
    assert plant.time == 1.5
    assert plant.acceleration == pytest.approx(0.5, rel=1e-15)
    with pytest.raises(ValueError):
        plant.step(0.0, 0.1, start=float('nan'))


def test_reduced_plant_reports_what_eq_11_does_not_model_as_nan():
    plant = ReducedPlant(f=2.0, gamma=-1.0, load_torque=lambda t: 60.0 + t)
    plant.step(0.5, 0.25)
    assert math.isnan(plant.load_pressure) and math.isnan(plant.spool_position)
    assert plant.load_torque == 60.25
    assert math.isnan(ReducedPlant().load_torque)


GOOD_REDUCED = {'gain': 1.2, 'stall_torque': 386.7, 'disturbance_per_torque': 0.0332,
                'disturbance_offset': 0.0, 'f_nominal': 1.0, 'i_max': 20.0,
                'speed_max': 100.0}


def test_reduced_params_validate_and_default_a_symmetric_input_range():
    p = ReducedParams.from_dict(dict(GOOD_REDUCED))
    assert (p.i_min, p.i_max, p.substeps) == (-20.0, 20.0, 1)
    assert p.as_dict()['stall_torque'] == 386.7
    assert ReducedParams.from_dict(dict(GOOD_REDUCED, stall_torque=None)).stall_torque is None
    assert ReducedParams.from_dict(dict(GOOD_REDUCED, i_min=-5.0)).i_min == -5.0


@pytest.mark.parametrize('change, field', [
    ({'gain': 0.0}, 'reduced.gain'),
    ({'gain': 'high'}, 'reduced.gain'),
    ({'stall_torque': -1.0}, 'reduced.stall_torque'),
    ({'i_max': float('nan')}, 'reduced.i_max'),
    ({'i_min': 1.0}, 'reduced.i_min'),
    ({'speed_max': 0.0}, 'reduced.speed_max'),
    ({'substeps': 0}, 'reduced.substeps'),
    ({'extra': 1.0}, 'reduced.extra'),
])
def test_bad_reduced_params_name_the_field(change, field):
    with pytest.raises(ParameterError) as info:
        ReducedParams.from_dict(dict(GOOD_REDUCED, **change))
    assert info.value.field == field
    assert str(info.value).startswith(field)
