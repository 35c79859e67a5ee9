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

"""Tests of roofbolter_plant.scenario: parsing, lookups, loads, stepping helpers."""

import copy
import math

from hypothesis import given
from hypothesis import HealthCheck
from hypothesis import settings
from hypothesis import strategies as st
import numpy as np
import pytest
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.hydraulics import HydraulicPlant
from roofbolter_plant.hydraulics import steady_state
from roofbolter_plant.scenario import available_scenarios
from roofbolter_plant.scenario import make_plant
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.scenario import simulate_step
from roofbolter_plant.session import PlantSession
import yaml


# Two strata, feed 0.5 m/s: boundaries at t = 1.0 / 0.5 = 2 s and 2 + 2.0 / 0.5 = 6 s.
# Load: T = 10 + 10 f + 1e-6 p -> A: 10 + 10 + 10 = 30 N m, B: 10 + 30 + 20 = 60 N m.
GOOD = {
    'name': 'two',
    'period': 0.002,
    'duration': 8.0,
    'seed': 3,
    'noise_std': 0.1,
    'feed_rate': 0.5,
    'load_model': {'base_torque': 10.0, 'strength_coefficient': 10.0,
                   'pressure_coefficient': 1e-6, 'time_constant': 0.1},
    'strata': [
        {'name': 'a', 'thickness': 1.0, 'pressure': 10e6, 'strength': 1.0, 'setpoint': 60.0},
        {'name': 'b', 'thickness': 2.0, 'pressure': 20e6, 'strength': 3.0, 'setpoint': 50.0},
    ],
    'events': [{'name': 'jam', 'start': 3.0, 'duration': 0.5, 'torque': 30.0},
               {'name': 'void', 'start': 5.0, 'duration': 0.2, 'torque': -100.0,
                'flow': 1e-5}],
}


def good(**changes):
    data = copy.deepcopy(GOOD)
    data.update(changes)
    return data


@pytest.fixture
def two():
    return Scenario.from_dict(good())


# --- packaged files --------------------------------------------------------------------------

@pytest.mark.parametrize('name', ['default', 'realistic', 'step', 'paper'])
def test_packaged_scenarios_load(name):
    scenario = Scenario.load(name)
    assert scenario.name == name
    assert scenario.period == 0.002
    assert scenario.total_steps == round(scenario.duration / scenario.period)
    for stratum in scenario.strata:
        assert 0.0 < stratum.setpoint <= scenario.params.speed_max


def test_available_scenarios_lists_the_packaged_files():
    assert {'default', 'realistic', 'step', 'paper'} <= set(available_scenarios())


def test_default_scenario_follows_table_1_from_the_coal_upward():
    scenario = Scenario.load('default')
    assert [s.name for s in scenario.strata] == [
        'coal', 'sandy mudstone', 'medium sandstone', 'fine sandstone', 'sandy mudstone']
    assert [s.thickness for s in scenario.strata] == [1.40, 2.96, 0.55, 1.10, 3.67]
    assert [s.strength for s in scenario.strata] == [3.0, 4.0, 8.0, 12.0, 5.0]
    assert scenario.strata[3].pressure == 114.9e6
    assert scenario.total_thickness == pytest.approx(9.68, rel=1e-12)
    assert scenario.duration == 20.0 and scenario.total_steps == 10000
    assert scenario.drilling_time == pytest.approx(20.0, rel=1e-9)
    assert [e.name for e in scenario.events] == ['jam', 'void']


def test_default_scenario_is_drillable_with_margin():
    # Each stratum: steady load pressure below 85 % of P_s and the fully open valve faster
    # than the setpoint; harder rock gets a lower setpoint, all within 485-645 rpm.
    scenario = Scenario.load('default')
    p = scenario.params
    for j, stratum in enumerate(scenario.strata):
        load = scenario.stratum_torque(j)
        p_l = (p.B_t * stratum.setpoint + load) / p.D_m
        assert p_l < 0.85 * p.P_s
        omega_full, _ = steady_state(p.i_max, p, load_torque=load)
        assert omega_full > 1.1 * stratum.setpoint
        assert 485.0 <= stratum.setpoint * 60.0 / (2.0 * math.pi) <= 645.0
    order = sorted(scenario.strata, key=lambda s: s.strength)
    assert [s.setpoint for s in order] == sorted((s.setpoint for s in order), reverse=True)


# --- bad files ----------------------------------------------------------------------------

def write(tmp_path, data, name='scenario.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def test_good_file_loads(tmp_path):
    scenario = Scenario.from_yaml(write(tmp_path, good()))
    assert scenario.source.endswith('scenario.yaml')
    assert len(scenario.strata) == 2


def test_missing_field_is_named(tmp_path):
    data = good()
    del data['period']
    with pytest.raises(ScenarioError, match='^period: missing required key') as info:
        Scenario.from_yaml(write(tmp_path, data))
    assert info.value.field == 'period'
    assert 'scenario.yaml' in str(info.value)


def test_negative_thickness_is_named(tmp_path):
    data = good()
    data['strata'].append({'name': 'c', 'thickness': -1.0, 'pressure': 1e6, 'strength': 1.0,
                           'setpoint': 50.0})
    with pytest.raises(ScenarioError) as info:
        Scenario.from_yaml(write(tmp_path, data))
    assert info.value.reason == 'strata[2].thickness: must be > 0 m, got -1.0'
    assert info.value.field == 'strata[2].thickness'


def test_wrong_type_is_named(tmp_path):
    data = good()
    data['strata'][1]['pressure'] = 'high'
    with pytest.raises(ScenarioError, match=r'^strata\[1\]\.pressure: must be a number'):
        Scenario.from_yaml(write(tmp_path, data))


def test_unknown_key_is_rejected(tmp_path):
    with pytest.raises(ScenarioError, match="^feedrate: unknown key 'feedrate'"):
        Scenario.from_yaml(write(tmp_path, good(feedrate=1.0)))
    data = good()
    data['strata'][0]['colour'] = 'black'
    with pytest.raises(ScenarioError, match=r'^strata\[0\]\.colour: unknown key'):
        Scenario.from_yaml(write(tmp_path, data))


def test_malformed_yaml_is_a_scenario_error(tmp_path):
    path = write(tmp_path, 'period: 0.002\nstrata: [ {name: a\n')
    with pytest.raises(ScenarioError, match='malformed YAML at line'):
        Scenario.from_yaml(path)


def test_duplicate_key_is_rejected(tmp_path):
    path = write(tmp_path, 'period: 0.002\nperiod: 0.001\n')
    with pytest.raises(ScenarioError, match='duplicate key'):
        Scenario.from_yaml(path)


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match='cannot read file'):
        Scenario.from_yaml(tmp_path / 'nope.yaml')


@pytest.mark.parametrize('change, field', [
    ({'period': 0.0}, 'period'),
    ({'duration': 1.0001}, 'duration'),
    ({'seed': -1}, 'seed'),
    ({'seed': 1.5}, 'seed'),
    ({'noise_std': -0.1}, 'noise_std'),
    ({'feed_rate': 0}, 'feed_rate'),
    ({'strata': []}, 'strata'),
    ({'events': [{'name': 'jam', 'start': 9.0, 'duration': 0.3}]}, 'events[0].start'),
    ({'events': [{'name': 'jam', 'start': 1.0, 'duration': -0.3}]}, 'events[0].duration'),
    ({'events': [{'name': '', 'start': 1.0, 'duration': 0.3}]}, 'events[0].name'),
    ({'load_model': {'base_torque': 1.0, 'strength_coefficient': 1.0,
                     'pressure_coefficient': 0.0, 'time_constant': 0.0}},
     'load_model.time_constant'),
    ({'initial': {'speed': 'fast'}}, 'initial.speed'),
    ({'initial': {'load_pressure': 'balanced'}}, 'initial.load_pressure'),
    ({'setpoint_schedule': [{'time': 0.5, 'setpoint': 10.0}]}, 'setpoint_schedule[0].time'),
    ({'setpoint_schedule': [{'time': 0.0, 'setpoint': 10.0}, {'time': 0.0, 'setpoint': 20.0}]},
     'setpoint_schedule[1].time'),
    ({'disturbances': {'flow': {'type': 'sine', 'amplitude': 1e-5}}},
     'disturbances.flow.frequency'),
    ({'drift': {'beta': 0.0}}, 'drift.beta'),
    ({'hydraulics': 'no_such_file'}, 'hydraulics'),
    ({'hydraulics_overrides': {'beta': -1.0}}, 'hydraulics_overrides.beta'),
    ({'hydraulics_overrides': {'bta': 1.0}}, 'hydraulics_overrides.bta'),
    ({'duration': 1e300}, 'duration'),
    ({'duration': math.inf}, 'duration'),
    ({'duration': 2.002e6}, 'duration'),
    ({'period': 1e-300}, 'period'),
    ({'period': 2.0}, 'period'),
    ({'seed': 2**64}, 'seed'),
    ({'feed_rate': 10**400}, 'feed_rate'),
    ({'hydraulics_overrides': {'beta': 1e300}}, 'hydraulics_overrides.beta'),
    ({'events': [{'name': 'jam', 'start': 1.0, 'duration': 1e300}]}, 'events[0].duration'),
    ({'disturbances': {'flow': {'type': 'ramp', 'start': 0.0, 'slope': 1e300}}},
     'disturbances.flow.slope'),
    ({'load_model': {'base_torque': 1.0, 'strength_coefficient': 1.0,
                     'pressure_coefficient': 0.0, 'time_constant': 1e-300}},
     'load_model.time_constant'),
])
def test_bad_values_name_the_field(change, field):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(good(**change))
    assert info.value.field == field
    assert str(info.value).startswith(field)


def test_setpoint_above_speed_max_is_rejected():
    data = good()
    data['strata'][0]['setpoint'] = 80.0
    with pytest.raises(ScenarioError, match=r'^strata\[0\]\.setpoint: must be <= 73\.3'):
        Scenario.from_dict(data)


def test_top_level_must_be_a_mapping(tmp_path):
    with pytest.raises(ScenarioError, match='^top level: must be a mapping'):
        Scenario.from_yaml(write(tmp_path, '- 1\n- 2\n'))


def test_hydraulics_is_found_by_name_and_relative_to_the_file(tmp_path):
    assert Scenario.from_dict(good(hydraulics='hydraulics')).hydraulics.endswith(
        'hydraulics.yaml')
    own = tmp_path / 'my_hyd.yaml'
    own.write_text(open(Scenario.load('default').hydraulics).read().replace(
        'beta: 8.0e8', 'beta: 9.0e8'))
    scenario = Scenario.from_yaml(write(tmp_path, good(hydraulics='my_hyd.yaml')))
    assert scenario.params.beta == 9.0e8
    assert scenario.hydraulics == str(own)


def test_hydraulics_overrides_apply():
    assert Scenario.from_dict(good(hydraulics_overrides={'beta': 1.1e9})).params.beta == 1.1e9


# --- lookups at boundaries ------------------------------------------------------------------

def test_stratum_lookup_at_boundaries(two):
    assert two.stratum_at(0.0)[0] == 0
    assert two.stratum_at(1.999)[0] == 0
    assert two.stratum_at(2.0) == (1, two.strata[1])
    assert two.stratum_at(5.999)[0] == 1
    assert two.stratum_at(6.0)[0] == 1          # after the last stratum: stays in it
    assert two.stratum_at(100.0)[0] == 1
    assert two.stratum_at(-1.0)[0] == 0
    assert two.stratum_times() == [(0.0, 2.0), (2.0, 6.0)]


def test_depth_lookup_at_boundaries(two):
    assert two.depth_at(-1.0) == 0.0
    assert two.depth_at(0.0) == 0.0
    assert two.depth_at(1.0) == 0.5
    assert two.depth_at(2.0) == 1.0
    assert two.depth_at(4.0) == 2.0
    assert two.depth_at(6.0) == 3.0
    assert two.depth_at(7.5) == 3.0


def test_setpoint_lookup_at_boundaries(two):
    assert two.setpoint_at(0.0) == 60.0
    assert two.setpoint_at(1.999) == 60.0
    assert two.setpoint_at(2.0) == 50.0
    assert two.setpoint_changes() == [(0.0, 60.0), (2.0, 50.0)]


def test_per_stratum_feed_rate_changes_the_boundaries():
    data = good()
    data['strata'][1]['feed_rate'] = 0.25
    scenario = Scenario.from_dict(data)
    assert scenario.stratum_times() == [(0.0, 2.0), (2.0, 10.0)]
    assert scenario.depth_at(6.0) == 2.0


def test_setpoint_schedule_overrides_the_strata():
    scenario = Scenario.from_dict(good(setpoint_schedule=[
        {'time': 0.0, 'setpoint': 0.0}, {'time': 0.1, 'setpoint': 55.0},
        {'time': 0.2, 'setpoint': 55.0}]))
    assert scenario.setpoint_at(0.0999) == 0.0
    assert scenario.setpoint_at(0.1) == 55.0
    assert scenario.setpoint_changes() == [(0.0, 0.0), (0.1, 55.0)]


def test_lookups_reject_nan(two):
    with pytest.raises(ValueError):
        two.stratum_at(float('nan'))
    with pytest.raises(ValueError):
        two.load_torque_at(float('nan'))


# --- loads and events -----------------------------------------------------------------------

def test_load_torque_is_a_first_order_lag_of_the_stratum_torque(two):
    assert two.stratum_torque(0) == pytest.approx(30.0, rel=1e-12)
    assert two.stratum_torque(1) == pytest.approx(60.0, rel=1e-12)
    assert two.load_torque_at(0.0) == pytest.approx(30.0, rel=1e-12)   # no initial transient
    assert two.load_torque_at(2.0) == pytest.approx(30.0, rel=1e-12)
    # one time constant after the boundary: 60 - 30 e^-1
    assert two.load_torque_at(2.1) == pytest.approx(60.0 - 30.0 * math.exp(-1.0), rel=1e-12)
    assert two.load_torque_rate_at(2.0) == pytest.approx(300.0, rel=1e-12)
    assert two.load_torque_rate_at(1.0) == 0.0


def test_load_torque_is_continuous_across_breakpoints(two):
    for t in (2.0, 3.0, 3.5, 5.0, 5.2):
        assert two.load_torque_at(t - 1e-9) == pytest.approx(two.load_torque_at(t), abs=1e-5)


def test_jam_adds_torque_and_void_floors_it_at_zero(two):
    assert two.target_load_torque_at(3.0) == pytest.approx(90.0, rel=1e-12)
    assert two.target_load_torque_at(3.5) == pytest.approx(60.0, rel=1e-12)
    assert two.target_load_torque_at(5.1) == 0.0
    assert two.load_torque_at(5.2) < two.load_torque_at(5.0)


def test_active_event_at_its_edges(two):
    assert two.active_event(2.999) == ''
    assert two.active_event(3.0) == 'jam'
    assert two.active_event(3.499) == 'jam'
    assert two.active_event(3.5) == ''
    assert two.active_event(5.1) == 'void'


def test_event_flow_adds_to_the_flow_disturbance(two):
    assert two.disturbances_at(5.1) == (1e-5, 0.0)
    assert two.disturbances_at(4.0) == (0.0, 0.0)


def test_disturbance_profiles_and_drift():
    scenario = Scenario.from_dict(good(
        disturbances={'flow': 2e-5, 'torque': {'type': 'sine', 'amplitude': 4.0,
                                               'frequency': 1.0}},
        drift={'beta': {'type': 'ramp', 'start': 0.0, 'slope': -0.01, 'initial': 1.0}}))
    flow, torque = scenario.disturbances_at(0.25)
    assert flow == 2e-5 and torque == pytest.approx(4.0, rel=1e-12)
    assert scenario.beta_scale_at(5.0) == pytest.approx(0.95, rel=1e-12)


def test_initial_equilibrium_pressure_balances_the_load():
    scenario = Scenario.from_dict(good(initial={'speed': 40.0,
                                                'load_pressure': 'equilibrium'}))
    p = scenario.params
    theta, omega, p_l = scenario.initial_state()
    assert (theta, omega) == (0.0, 40.0)
    assert p_l * p.D_m == pytest.approx(p.B_t * 40.0 + 30.0 * math.tanh(40.0 / 2.0), rel=1e-12)
    plant = make_plant(scenario)
    plant.step(0.0, 0.0, load_torque=30.0)
    assert plant.acceleration == pytest.approx(0.0, abs=1e-9)


# --- noise and stepping ---------------------------------------------------------------------

def test_noise_is_seeded_and_reproducible(two):
    a = [two.measure(10.0, rng) for rng in [two.noise_rng()] for _ in range(5)]
    b = [two.measure(10.0, rng) for rng in [two.noise_rng()] for _ in range(5)]
    assert a == b
    expected = 10.0 + 0.1 * np.random.default_rng(3).standard_normal(5)
    assert np.allclose(a, expected, rtol=0.0, atol=1e-15)


def test_simulate_step_ramps_the_load_between_the_step_ends(two):
    plant = make_plant(two)
    k = 1000                                        # t = 2.0 s, the stratum boundary
    inputs = simulate_step(plant, two, k, 0.8)
    assert inputs.t_start == pytest.approx(2.0, rel=1e-12)
    assert inputs.load_torque == pytest.approx(two.load_torque_at(2.0), rel=1e-12)
    assert inputs.load_torque_end == pytest.approx(two.load_torque_at(2.002), rel=1e-12)
    assert inputs.load_torque_rate == pytest.approx(
        (inputs.load_torque_end - inputs.load_torque) / 0.002, rel=1e-12)
    assert plant.load_torque == pytest.approx(inputs.load_torque_end, rel=1e-12)
    assert plant.time == pytest.approx(0.002, rel=1e-12)


def _run_pi(scenario):
    """Run ``scenario`` with a simple PI on the measured speed through PlantSession.run."""
    session = PlantSession(scenario)
    state = {'integral': 0.0}
    out = {'step': [], 'speed': [], 'load_torque': [], 'current': []}

    def answer(s):
        error = s.setpoint - s.measured
        state['integral'] += error * scenario.period
        return 0.12 + 0.005 * error + 0.6 * state['integral'] if s.setpoint > 0 else 0.0

    def observe(s, current):
        out['step'].append(s.k)
        out['speed'].append(s.plant.speed)
        out['load_torque'].append(scenario.load_torque_at(s.time))
        out['current'].append(current)
        return False

    assert session.run(answer, observe) is True
    return {k: np.array(v) for k, v in out.items()}, session


def test_the_session_loop_is_deterministic_and_tracks_with_a_simple_pi():
    scenario = Scenario.load('step')
    first, session = _run_pi(scenario)
    second, _ = _run_pi(scenario)
    assert np.array_equal(first['speed'], second['speed'])
    # steps 0..N answered and observed, 0..N-1 integrated (as the lockstep graph runs them)
    assert first['step'].tolist() == list(range(scenario.total_steps + 1))
    assert session.k == scenario.total_steps == 1000 and session.finished
    assert first['speed'][-1] == pytest.approx(55.0, abs=0.5)
    assert np.all(np.abs(first['load_torque'] - 60.33) < 1e-9)    # constant load
    assert first['speed'][:50].max() == 0.0                        # at rest before the step


def test_the_session_loop_stops_when_answer_or_observe_says_so():
    scenario = Scenario.load('step')
    session = PlantSession(scenario)
    assert session.run(lambda s: None if s.k == 7 else 0.5) is False
    assert session.k == 7                   # step 7 was not answered, nothing integrated it
    session.reset()
    seen = []
    assert session.run(lambda s: 0.5, lambda s, c: seen.append(s.k) or s.k == 3) is False
    assert seen == [0, 1, 2, 3] and session.k == 3


def test_make_plant_starts_at_the_initial_state(two):
    plant = make_plant(two)
    assert isinstance(plant, HydraulicPlant)
    assert plant.state == two.initial_state()


# --- fuzzing: any file loads or is a ScenarioError --------------------------------------------

_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(-10**500, 10**500),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e-300, 1e300,
                                                                    0.002, 1.0, 5e-324]),
    st.text(max_size=8))
_values = st.recursive(_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)


def _paths(data, prefix=()):
    """All key paths of a nested dict/list structure."""
    yield prefix
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            yield from _paths(value, prefix + (index,))


_GOOD_PATHS = list(_paths(GOOD))[1:]
_GOOD_KEYS = sorted({k for p in _GOOD_PATHS for k in p if isinstance(k, str)})


@st.composite
def _mutated_documents(draw):
    """GOOD with a few values replaced, deleted or added; dumped, or mangled as text."""
    data = copy.deepcopy(GOOD)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_GOOD_PATHS))
        parent = data
        try:
            for key in path[:-1]:
                parent = parent[key]
            action = draw(st.sampled_from(['replace', 'delete', 'add']))
            if action == 'replace':
                parent[path[-1]] = draw(_values)
            elif action == 'delete':
                del parent[path[-1]]
            elif isinstance(parent, dict):
                parent[draw(st.sampled_from(_GOOD_KEYS + ['x']))] = draw(_values)
        except (KeyError, IndexError, TypeError):
            pass                        # an earlier mutation changed the shape: keep it
    text = yaml.safe_dump(data, allow_unicode=True)
    mangle = draw(st.sampled_from(['none', 'insert', 'truncate', 'bytes']))
    raw = text.encode('utf-8')
    at = draw(st.integers(0, len(raw)))
    if mangle == 'insert':
        raw = raw[:at] + draw(st.sampled_from(['[', '{', ']', ':', '- ', '&a ', '*a', '!!str ',
                                               '"', '\t', '#', '\n  '])).encode() + raw[at:]
    elif mangle == 'truncate':
        raw = raw[:at]
    elif mangle == 'bytes':
        raw = raw[:at] + draw(st.binary(min_size=1, max_size=4)) + raw[at:]
    return raw


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(_mutated_documents())
def test_any_scenario_file_loads_or_raises_a_scenario_error(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp('fuzz') / 'scenario.yaml'
    path.write_bytes(raw)
    try:
        scenario = Scenario.from_yaml(path)
    except ScenarioError as err:
        assert err.source == str(path) and '\n' not in str(err)
        return
    # what loaded is usable by the plant: its first step and the truth are finite
    session = PlantSession(scenario)
    session.apply(0.5)
    assert all(math.isfinite(v) for k, v in session.truth().items()
               if isinstance(v, float)), session.truth()


# --- the reduced model (Eq. 11): scenarios/paper.yaml ---------------------------------------

# One stratum, T = 10 + 10 * 2 + 1e-6 * 10e6 = 40 N m, no lag at the start, no drift:
# f = 1.5 and gamma = 0.5 - 0.05 * 40 = -1.5 constant.
REDUCED = {
    'name': 'small', 'model': 'reduced', 'period': 0.01, 'duration': 1.0, 'seed': 3,
    'noise_std': 0.0, 'feed_rate': 0.001,
    'reduced': {'gain': 1.5, 'stall_torque': None, 'disturbance_per_torque': 0.05,
                'disturbance_offset': 0.5, 'f_nominal': 1.0, 'i_max': 4.0, 'speed_max': 10.0},
    'load_model': {'base_torque': 10.0, 'strength_coefficient': 10.0,
                   'pressure_coefficient': 1e-6, 'time_constant': 0.1},
    'initial': {'speed': 1.0},
    'strata': [{'name': 'a', 'thickness': 1.0, 'pressure': 10e6, 'strength': 2.0,
                'setpoint': 5.0}],
}


def reduced(**changes):
    data = copy.deepcopy(REDUCED)
    data.update(changes)
    return data


def test_paper_scenario_is_the_reduced_plant_with_the_paper_preset():
    scn = Scenario.load('paper')
    assert (scn.model, scn.preset, scn.hydraulics) == ('reduced', 'paper', '')
    assert (scn.period, scn.duration, scn.noise_std) == (0.002, 20.0, 0.0)
    assert [s.name for s in scn.strata] == ['coal', 'sandy mudstone', 'medium sandstone',
                                            'fine sandstone', 'sandy mudstone']
    assert [s.setpoint for s in scn.strata] == [5.0, 4.867, 4.337, 3.806, 4.735]
    assert [e.name for e in scn.events] == ['jam', 'void']
    assert scn.initial_state() == (0.0, 0.0, 0.0)
    assert scn.params.f_nominal == 1.0 and scn.params.i_max == 20.0


def test_paper_scenario_derives_f_and_gamma_from_the_rock_load():
    scn = Scenario.load('paper')
    # t = 2 s in coal, the 20 ms lag long settled: T = 15 + 30 + 0.7 * 21.9 = 60.33 N m,
    # Delta_r = 5 sin(2 pi 2.5 * 2) + 2 sin(2 pi 7 * 2 + 1) = 2 sin(1) N m, beta = 0.99
    load = 60.33 + 5.0 * math.sin(10.0 * math.pi) + 2.0 * math.sin(28.0 * math.pi + 1.0)
    assert scn.reduced_disturbance_at(2.0) == pytest.approx(-0.0332 * load, rel=1e-12)
    assert scn.reduced_gain_at(2.0) == pytest.approx(
        1.2 * 0.99 * math.sqrt(1.0 - load / 386.7), rel=1e-12)
    # the jam (+90 N m in the medium sandstone) makes the disturbance larger and f smaller
    assert scn.reduced_disturbance_at(9.65) < scn.reduced_disturbance_at(9.35) - 2.5
    assert scn.reduced_gain_at(9.65) < scn.reduced_gain_at(9.35) - 0.15


def test_reduced_plant_of_a_scenario_integrates_eq_11_exactly_for_constant_f_and_gamma():
    scn = Scenario.from_dict(reduced())
    plant = make_plant(scn)
    for k in range(50):
        simulate_step(plant, scn, k, 2.0)
    # x3' = 1.5 * 2 - 1.5 = 1.5 from x2 = 1: x2 = 1 + 1.5 t^2 / 2 at t = 0.5 s
    assert plant.time == 0.5
    assert plant.acceleration == pytest.approx(0.75, rel=1e-13)
    assert plant.speed == pytest.approx(1.0 + 0.75 * 0.25, rel=1e-13)
    assert plant.gain_f == 1.5 and plant.total_disturbance == pytest.approx(-1.5, rel=1e-15)
    assert plant.load_torque == pytest.approx(40.0, rel=1e-15)


def test_reduced_plant_saturates_the_input_to_its_range():
    scn = Scenario.from_dict(reduced())
    plant = make_plant(scn)
    simulate_step(plant, scn, 0, 100.0)
    assert plant.current == 4.0


def test_hydraulic_scenarios_keep_the_hydraulic_model_and_preset(two):
    assert (two.model, two.preset) == ('hydraulic', 'hydraulic')
    assert Scenario.load('default').preset == 'hydraulic'


@pytest.mark.parametrize('change, field', [
    ({'model': 'linear'}, 'model'),
    ({'preset': 'fast'}, 'preset'),
    ({'hydraulics': 'hydraulics.yaml'}, 'hydraulics'),
    ({'hydraulics_overrides': {'beta': 1e9}}, 'hydraulics_overrides'),
    ({'reduced': None}, 'reduced'),
    ({'disturbances': {'flow': 1e-5}}, 'disturbances.flow'),
    ({'events': [{'name': 'gush', 'start': 0.5, 'duration': 0.1, 'flow': 1e-5}]},
     'events[0].flow'),
    ({'initial': {'load_pressure': 0.0}}, 'initial.load_pressure'),
    ({'strata': [{'name': 'a', 'thickness': 1.0, 'pressure': 1e6, 'strength': 1.0,
                  'setpoint': 11.0}]}, 'strata[0].setpoint'),
])
def test_bad_reduced_scenarios_name_the_field(change, field):
    data = reduced(**change)
    if change.get('reduced', 0) is None:
        del data['reduced']
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    assert info.value.field == field
    assert str(info.value).startswith(field)


def test_a_reduced_block_in_a_hydraulic_scenario_is_refused():
    with pytest.raises(ScenarioError, match=r"^reduced: only for model 'reduced'"):
        Scenario.from_dict(good(reduced=REDUCED['reduced']))


def test_replace_changes_noise_duration_and_seed_and_revalidates():
    scn = Scenario.load('paper')
    short = scn.replace(noise_std=0.005, duration=9.5, seed=7)
    assert (short.noise_std, short.duration, short.total_steps, short.seed) == \
        (0.005, 9.5, 4750, 7)
    assert [e.name for e in short.events] == ['jam']      # the void at 16 s is dropped
    assert [e.name for e in scn.events] == ['jam', 'void']  # the original is unchanged
    assert scn.replace(noise_std=None).noise_std == 0.0
    with pytest.raises(ScenarioError, match=r'^noise_std: must be >= 0'):
        scn.replace(noise_std=-1.0)
    with pytest.raises(ScenarioError, match=r'^duration: must be a whole number'):
        scn.replace(duration=1.0001)
    with pytest.raises(ScenarioError, match=r'^period: cannot be replaced'):
        scn.replace(period=0.001)
    assert Scenario.load('default').replace(duration=1.0).params == \
        Scenario.load('default').params


def test_replace_swaps_the_hydraulics_file_of_a_hydraulic_scenario(tmp_path):
    params = yaml.safe_load(open(Scenario.load('default').hydraulics))
    params['J_t'] = 0.06
    path = tmp_path / 'heavy.yaml'
    path.write_text(yaml.safe_dump(params))
    heavy = Scenario.load('default').replace(hydraulics=path)
    assert heavy.hydraulics == str(path) and heavy.params.J_t == 0.06
    assert Scenario.load('default').params.J_t == 0.03
    with pytest.raises(ScenarioError, match=r"^hydraulics: not used by model 'reduced'"):
        Scenario.load('paper').replace(hydraulics=path)


def test_input_delay_and_valve_time_constant_are_off_unless_set():
    for name in available_scenarios():
        scn = Scenario.load(name)
        assert scn.input_delay == 0.0
        if scn.model == 'hydraulic':
            assert scn.params.valve_time_constant == 0.0
            assert make_plant(scn).input_delay == 0.0


def test_the_scenario_key_input_delay_and_replace_reach_the_plant():
    scn = Scenario.from_dict(good(input_delay=0.0031))
    assert scn.input_delay == 0.0031
    plant = make_plant(scn)
    assert plant.input_delay == 0.0031
    changed = Scenario.load('default').replace(input_delay=0.005, valve_time_constant=0.004)
    assert (changed.input_delay, changed.params.valve_time_constant) == (0.005, 0.004)
    assert Scenario.load('default').params.valve_time_constant == 0.0  # the original
    # a session of the delayed scenario applies 0 A until the first command arrives
    session = PlantSession(Scenario.load('default').replace(duration=0.02, input_delay=0.006))
    for _ in range(3):
        session.apply(0.8)
        assert session.plant.current == 0.0
    session.apply(0.8)
    assert session.plant.current == 0.8


@pytest.mark.parametrize('changes, text', [
    ({'input_delay': -0.001}, r'^input_delay: must be >= 0 s, got -0.001'),
    ({'input_delay': math.nan}, r'^input_delay: must be finite'),
    ({'input_delay': 11.0}, r'^input_delay: must be <= 10 s'),
    ({'input_delay': 'soon'}, r'^input_delay: must be a number \(s\)'),
    ({'valve_time_constant': -0.5}, r'^valve_time_constant: must be >= 0 s, got -0.5'),
    ({'valve_time_constant': math.inf}, r'^valve_time_constant: must be finite'),
    ({'valve_time_constant': 10.5}, r'^valve_time_constant: must be <= 10 s'),
])
def test_bad_input_delay_or_valve_time_constant_is_one_scenario_error(changes, text):
    with pytest.raises(ScenarioError, match=text):
        Scenario.load('default').replace(**changes)


def test_the_reduced_model_refuses_an_input_delay_and_a_valve_lag():
    with pytest.raises(ScenarioError, match=r'^input_delay: only for the hydraulic plant'):
        Scenario.from_dict(reduced(input_delay=0.002))
    with pytest.raises(ScenarioError, match=r'^valve_time_constant: only for the hydraulic'):
        Scenario.load('paper').replace(valve_time_constant=0.002)
    assert Scenario.from_dict(reduced(input_delay=0.0)).input_delay == 0.0


def test_an_input_delay_of_more_than_100000_periods_is_refused():
    data = good(period=1e-5, duration=0.01, input_delay=1.5, events=[])
    with pytest.raises(ScenarioError, match=r'^input_delay: at most 100000 periods \(1 s\), '
                                            r'got 1.5 s'):
        Scenario.from_dict(data)
    assert Scenario.from_dict(dict(data, input_delay=1.0)).input_delay == 1.0
