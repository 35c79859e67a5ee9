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

"""Tests of roofbolter_plant.session on the reduced model (the paper scenario)."""

import math

import numpy as np
import pytest
from roofbolter_plant.reduced import ReducedPlant
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession


def test_a_session_of_the_paper_scenario_steps_the_reduced_plant():
    scn = Scenario.load('paper').replace(duration=0.1)
    session = PlantSession(scn)
    assert isinstance(session.plant, ReducedPlant)
    assert session.setpoint == 5.0 and session.measured == 0.0
    reference = ReducedPlant(f=scn.reduced_gain_at, gamma=scn.reduced_disturbance_at)
    statuses = set()
    for k in range(session.total_steps):
        statuses.add(session.apply(2.0))
        reference.step(2.0, 0.002, start=k * 0.002)
    assert session.finished and statuses == {'ok'}
    assert session.plant.state == reference.state
    assert session.measured == reference.speed          # noise 0: y = x2


def test_the_truth_of_a_reduced_session_has_eq_11_and_nan_for_what_it_lacks():
    session = PlantSession(Scenario.load('paper').replace(duration=0.1))
    for _ in range(10):
        session.apply(1.5)
    truth = session.truth()
    assert truth['step'] == 10 and truth['time'] == pytest.approx(0.02, rel=1e-15)
    assert math.isnan(truth['load_pressure']) and math.isnan(truth['spool_position'])
    assert truth['total_disturbance'] == pytest.approx(
        truth['jerk'] - truth['gain_f'] * truth['current'], abs=1e-12)
    assert truth['stratum'] == 'coal' and truth['setpoint'] == 5.0
    assert truth['load_torque'] > 0.0


def test_a_reduced_session_saturates_and_rejects_commands_like_the_hydraulic_one():
    session = PlantSession(Scenario.load('paper').replace(duration=0.1))
    assert session.apply(25.0) == 'saturated' and session.plant.current == 20.0
    assert session.apply(float('nan')) == 'rejected' and session.plant.current == 0.0
    assert session.apply(-30.0) == 'saturated' and session.plant.current == -20.0
    assert session.last_status == 'saturated'
    assert session.apply(3.0) == 'ok' and session.plant.current == 3.0


def test_noise_set_by_replace_is_seeded():
    scn = Scenario.load('paper').replace(duration=0.1, noise_std=0.005, seed=11)
    a, b = PlantSession(scn), PlantSession(scn)
    ya, yb = [], []
    for _ in range(20):
        ya.append(a.measured - a.plant.speed)
        yb.append(b.measured - b.plant.speed)
        a.apply(1.0)
        b.apply(1.0)
    assert ya == yb
    expected = 0.005 * np.random.default_rng(11).standard_normal(20)
    assert np.allclose(ya, expected, rtol=0, atol=1e-15)
