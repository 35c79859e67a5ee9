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

"""Tests of roofbolter_plant.hydraulics (Eq. 1-6): valve, orifice, plant, parameters."""

import math

import numpy as np
import pytest
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.hydraulics import dead_zone
from roofbolter_plant.hydraulics import default_params_path
from roofbolter_plant.hydraulics import gain_bounds
from roofbolter_plant.hydraulics import gain_f
from roofbolter_plant.hydraulics import HydraulicParams
from roofbolter_plant.hydraulics import HydraulicPlant
from roofbolter_plant.hydraulics import load_flow
from roofbolter_plant.hydraulics import load_params
from roofbolter_plant.hydraulics import rotation_dynamics
from roofbolter_plant.hydraulics import saturate_current
from roofbolter_plant.hydraulics import spool_position
from roofbolter_plant.hydraulics import steady_state


# Round numbers so every expected value below can be worked out by hand.
#   full opening: k_v (i_max - delta_r) = 1.25e-3 * 0.8 = 1e-3 = x_vmax
#   C_d W / sqrt(rho) x_v: 0.5 * 0.01 * 1e-3 = 5e-6 m^2 at full opening
#   w_h = sqrt(4 * 1e9 * 1e-10 / (1e-3 * 0.01)) = 200 rad/s
SIMPLE = {
    'D_m': 1e-5, 'C_tm': 1e-12, 'V_r': 1e-3, 'beta': 1e9, 'J_t': 0.01, 'B_t': 0.1, 'G_t': 0.0,
    'C_d': 0.5, 'W': 0.01, 'rho': 1000.0, 'P_s': 1e7, 'k_v': 1.25e-3, 'x_vmax': 1e-3,
    'i_max': 1.0, 'delta_l': -0.1, 'delta_r': 0.2, 'substeps': 10, 'speed_max': 100.0,
    'f_nominal': 1e6, 'f_min': 5e5, 'f_max': 2e6,
}


@pytest.fixture
def simple():
    return load_params(SIMPLE)


# --- valve: dead zone and saturation (Eq. 5-6) -------------------------------------------

def test_spool_is_exactly_zero_on_and_inside_the_dead_zone(simple):
    for i in (simple.delta_l, -0.05, 0.0, 0.1, simple.delta_r):
        assert spool_position(i, simple) == 0.0


def test_spool_is_linear_just_outside_the_dead_zone(simple):
    assert spool_position(0.5, simple) == pytest.approx(1.25e-3 * 0.3, rel=1e-12)
    assert spool_position(-0.5, simple) == pytest.approx(-1.25e-3 * 0.4, rel=1e-12)


def test_spool_reaches_x_vmax_exactly_at_i_max_and_stays(simple):
    assert spool_position(1.0, simple) == pytest.approx(1e-3, rel=1e-12)
    assert spool_position(5.0, simple) == simple.x_vmax
    assert spool_position(math.nextafter(1.0, 2.0), simple) == pytest.approx(1e-3, rel=1e-12)


def test_spool_saturates_at_minus_x_vmax_on_the_negative_side(simple):
    # k_v (i - delta_l) = -x_vmax at i = -0.9 A; beyond that it is held.
    assert spool_position(-0.9, simple) == pytest.approx(-1e-3, rel=1e-12)
    assert spool_position(-0.95, simple) == -simple.x_vmax
    assert spool_position(-1.0, simple) == -simple.x_vmax
    assert spool_position(-50.0, simple) == -simple.x_vmax


def test_dead_zone_function_of_eq6(simple):
    assert dead_zone(-0.5, simple) == -0.1
    assert dead_zone(-0.1, simple) == -0.1
    assert dead_zone(0.05, simple) == 0.05
    assert dead_zone(0.2, simple) == 0.2
    assert dead_zone(0.7, simple) == 0.2


def test_current_saturation_edges(simple):
    assert saturate_current(1.0, simple) == 1.0
    assert saturate_current(1.5, simple) == 1.0
    assert saturate_current(-1.0, simple) == -1.0
    assert saturate_current(-7.0, simple) == -1.0
    assert saturate_current(0.3, simple) == 0.3


# --- orifice flow (Eq. 3) and gain f (Eq. 11) ----------------------------------------------

def test_orifice_flow_forward_spool_positive_pressure(simple):
    # 5e-6 * sqrt((1e7 - 6.4e6) / 1000) = 5e-6 * 60 = 3e-4 m^3/s
    assert load_flow(1e-3, 6.4e6, simple) == pytest.approx(3e-4, rel=1e-12)


def test_orifice_flow_forward_spool_negative_pressure(simple):
    # 5e-6 * sqrt((1e7 + 2.1e6) / 1000) = 5e-6 * 110
    assert load_flow(1e-3, -2.1e6, simple) == pytest.approx(5.5e-4, rel=1e-12)


def test_orifice_flow_reverse_spool_negative_pressure(simple):
    assert load_flow(-1e-3, -6.4e6, simple) == pytest.approx(-3e-4, rel=1e-12)


def test_orifice_flow_reverse_spool_positive_pressure(simple):
    assert load_flow(-1e-3, 2.1e6, simple) == pytest.approx(-5.5e-4, rel=1e-12)


def test_orifice_flow_is_zero_for_closed_spool(simple):
    assert load_flow(0.0, 3e6, simple) == 0.0


def test_orifice_flow_sqrt_never_sees_a_negative_argument(simple):
    assert load_flow(1e-3, simple.P_s, simple) == 0.0
    assert load_flow(1e-3, 2.0 * simple.P_s, simple) == 0.0
    assert load_flow(-1e-3, -3.0 * simple.P_s, simple) == 0.0


def test_gain_f_hand_computed(simple):
    # 4 beta D_m k_v / (V_r J_t) = 4e9 * 1e-5 * 1.25e-3 / 1e-5 = 5e6; times C_d W
    # sqrt(dP / rho) = 0.5 * 0.01 * 60 = 0.3 -> 1.5e6 (rad/s^3)/A
    assert gain_f(1e-3, 6.4e6, simple) == pytest.approx(1.5e6, rel=1e-12)
    assert gain_f(-1e-3, -6.4e6, simple) == pytest.approx(1.5e6, rel=1e-12)
    # closed spool: sgn(0) = 0 -> sqrt(P_s / rho) = 100 -> 5e6 * 0.5 * 0.01 * 100
    assert gain_f(0.0, 6.4e6, simple) == pytest.approx(2.5e6, rel=1e-12)
    assert gain_f(1e-3, 1.5 * simple.P_s, simple) == 0.0


def test_gain_f_times_dead_zone_free_current_is_the_flow_term(simple):
    for x_v, p_l in ((1e-3, 3e6), (4e-4, -2e6), (-7e-4, 5e6)):
        u = x_v / simple.k_v
        flow_term = 4.0 * simple.beta * simple.D_m / (simple.V_r * simple.J_t) * \
            load_flow(x_v, p_l, simple)
        assert gain_f(x_v, p_l, simple) * u == pytest.approx(flow_term, rel=1e-12)


# --- the plant -----------------------------------------------------------------------------

def test_steady_speed_matches_the_analytic_steady_state(simple):
    # Q(p) = D_m w + C_tm p with D_m p = B_t w + T, i = 0.8 A (x_v = 7.5e-4 m), T = 20 N m.
    # a sqrt(P_s - p) = k p - m with a = C_d W x_v / sqrt(rho), k = D_m^2 / B_t + C_tm,
    # m = D_m T / B_t; squared: k^2 p^2 - (2 k m - a^2) p + m^2 - a^2 P_s = 0.
    p = simple
    x_v = 1.25e-3 * (0.8 - 0.2)
    a = p.C_d * p.W * x_v / math.sqrt(p.rho)
    k = p.D_m ** 2 / p.B_t + p.C_tm
    m = p.D_m * 20.0 / p.B_t
    qa, qb, qc = k * k, -(2.0 * k * m - a * a), m * m - a * a * p.P_s
    p_expected = (-qb + math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
    if k * p_expected - m < 0.0:
        p_expected = (-qb - math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
    w_expected = (p.D_m * p_expected - 20.0) / p.B_t

    plant = HydraulicPlant(p)
    for _ in range(3000):                      # 6 s, many times the slowest time constant
        plant.step(0.8, 0.002, load_torque=20.0)
    assert plant.speed == pytest.approx(w_expected, rel=1e-9)
    assert plant.load_pressure == pytest.approx(p_expected, rel=1e-9)
    w_solver, p_solver = steady_state(0.8, p, load_torque=20.0)
    assert w_solver == pytest.approx(w_expected, rel=1e-9)
    assert p_solver == pytest.approx(p_expected, rel=1e-9)
    assert plant.acceleration == pytest.approx(0.0, abs=1e-6)


def test_steady_speed_with_the_default_parameters_and_resistive_load():
    p = load_params()
    plant = HydraulicPlant(p)
    for _ in range(2000):
        plant.step(0.8, 0.002, load_torque=60.3)
    omega, p_l = steady_state(0.8, p, load_torque=60.3)
    assert plant.speed == pytest.approx(omega, rel=1e-9)
    assert plant.load_pressure == pytest.approx(p_l, rel=1e-9)


def test_resistive_load_does_not_turn_a_closed_drill_backwards():
    p = load_params()
    plant = HydraulicPlant(p)
    for _ in range(500):
        plant.step(0.0, 0.002, load_torque=200.0)
    assert abs(plant.speed) < 1e-6


def test_drill_stalls_when_the_load_exceeds_the_stall_torque():
    p = load_params()
    plant = HydraulicPlant(p, x0=(0.0, 50.0, 5e6))
    for _ in range(2000):
        plant.step(1.0, 0.002, load_torque=1.2 * p.D_m * p.P_s)
    # The smooth resistive load T tanh(omega / eps) balances D_m p_L (p_L just below P_s) at
    # a creep speed of about eps atanh(1 / 1.2) = 2.4 rad/s: the price of a smooth sign.
    assert p.P_s * 0.99 < plant.load_pressure <= p.P_s
    assert plant.speed == pytest.approx(p.load_speed_epsilon * math.atanh(1.0 / 1.2), abs=0.05)
    omega, p_l = steady_state(1.0, p, load_torque=1.2 * p.D_m * p.P_s)
    assert plant.speed == pytest.approx(omega, rel=1e-6)
    assert plant.load_pressure == pytest.approx(p_l, rel=1e-9)


def test_pressure_stays_within_relief_bounds_under_extreme_inputs(simple):
    plant = HydraulicPlant(simple)
    rng = np.random.default_rng(1234)
    for _ in range(2000):
        plant.step(float(rng.choice([-1e6, 1e6])), 0.002,
                   load_torque=float(rng.uniform(-1e5, 1e5)),
                   flow_disturbance=float(rng.uniform(-1.0, 1.0)),
                   torque_disturbance=float(rng.uniform(-1e4, 1e4)))
        assert -simple.P_s <= plant.load_pressure <= simple.P_s
        assert math.isfinite(plant.speed) and math.isfinite(plant.jerk)
        assert plant.current in (-1.0, 1.0)
        assert plant.saturated


def test_negative_dt_raises(simple):
    plant = HydraulicPlant(simple)
    with pytest.raises(ValueError, match='dt'):
        plant.step(0.5, -0.002)


@pytest.mark.parametrize('kwargs', [
    {'current': float('nan'), 'dt': 0.002},
    {'current': float('inf'), 'dt': 0.002},
    {'current': 0.5, 'dt': float('nan')},
    {'current': 0.5, 'dt': 0.002, 'load_torque': float('nan')},
    {'current': 0.5, 'dt': 0.002, 'flow_disturbance': float('-inf')},
    {'current': 0.5, 'dt': 0.002, 'torque_disturbance': float('nan')},
    {'current': 0.5, 'dt': 0.002, 'load_torque_rate': float('inf')},
    {'current': 0.5, 'dt': 0.002, 'beta_scale': 0.0},
])
def test_non_finite_inputs_raise_and_leave_the_state_alone(simple, kwargs):
    plant = HydraulicPlant(simple, x0=(1.0, 2.0, 3e6))
    with pytest.raises(ValueError):
        plant.step(**kwargs)
    assert plant.state == (1.0, 2.0, 3e6)
    assert plant.time == 0.0


def test_zero_dt_applies_the_current_without_moving(simple):
    plant = HydraulicPlant(simple, x0=(0.0, 10.0, 1e6))
    plant.step(1.0, 0.0)
    assert plant.time == 0.0
    assert plant.state == (0.0, 10.0, 1e6)
    assert plant.current == 1.0
    assert plant.spool_position == pytest.approx(1e-3, rel=1e-12)


def test_time_and_step_count_advance(simple):
    plant = HydraulicPlant(simple)
    for _ in range(5):
        plant.step(0.5, 0.002)
    assert plant.time == pytest.approx(0.01, rel=1e-12)
    assert plant.steps == 5
    plant.reset()
    assert plant.time == 0.0 and plant.state == (0.0, 0.0, 0.0) and plant.steps == 0


def test_reported_current_is_the_saturated_one(simple):
    plant = HydraulicPlant(simple)
    plant.step(3.0, 0.002)
    assert plant.current == 1.0 and plant.saturated
    plant.step(0.5, 0.002)
    assert plant.current == 0.5 and not plant.saturated


def _acceleration_after(plant_params, x0, dt, **inputs):
    plant = HydraulicPlant(plant_params, x0=x0)
    plant.step(inputs.pop('current'), dt, **inputs)
    return plant


def test_jerk_is_the_time_derivative_of_the_acceleration():
    params = load_params(dict(SIMPLE, G_t=50.0, load_speed_epsilon=3.0, substeps=50))
    x0 = (0.3, 2.0, 4e6)
    inputs = {'current': 0.6, 'load_torque': 20.0, 'load_torque_rate': 300.0,
              'torque_disturbance': 1.0, 'torque_disturbance_rate': -40.0,
              'flow_disturbance': 1e-5}
    base = _acceleration_after(params, x0, 1e-4, **dict(inputs))
    eps = 1e-7
    later = HydraulicPlant(params, x0=base.state)
    later_inputs = dict(inputs)
    later_inputs['load_torque'] += inputs['load_torque_rate'] * 1e-4
    later_inputs['torque_disturbance'] += inputs['torque_disturbance_rate'] * 1e-4
    later.step(later_inputs.pop('current'), eps, **later_inputs)
    finite_difference = (later.acceleration - base.acceleration) / eps
    assert base.jerk == pytest.approx(finite_difference, rel=1e-4)


def test_total_disturbance_matches_the_papers_gamma():
    # gamma of Eq. 11 without the dead-zone term (u is the dead-zone-free current).
    p = load_params(dict(SIMPLE, G_t=40.0, C_tm=3e-12))
    load, load_rate, d_r, d_r_rate, q = 25.0, 150.0, 2.0, -10.0, 2e-5
    plant = HydraulicPlant(p, x0=(0.7, 30.0, 4e6))
    plant.step(0.7, 0.0, load_torque=load, load_torque_rate=load_rate, torque_disturbance=d_r,
               torque_disturbance_rate=d_r_rate, flow_disturbance=q)
    x1, x2, x3 = plant.angle, plant.speed, plant.acceleration
    vj = p.V_r * p.J_t
    gamma = (-4 * p.beta * p.C_tm * p.G_t / vj * x1
             - (4 * p.beta * p.D_m ** 2 + 4 * p.beta * p.C_tm * p.B_t + p.V_r * p.G_t) / vj * x2
             - (4 * p.beta * p.C_tm * p.J_t + p.V_r * p.B_t) / vj * x3
             - (4 * p.beta * p.C_tm * (load + d_r) + p.V_r * (load_rate + d_r_rate)
                - 4 * p.beta * p.D_m * q) / vj)
    assert plant.total_disturbance == pytest.approx(gamma, rel=1e-9)
    assert plant.jerk == pytest.approx(
        plant.gain_f * plant.spool_position / p.k_v + plant.total_disturbance, rel=1e-12)


def test_rotation_dynamics_agrees_with_the_plant(simple):
    plant = HydraulicPlant(simple, x0=(0.5, 12.0, 2e6))
    plant.step(0.7, 0.0, load_torque=15.0, flow_disturbance=1e-5, torque_disturbance=1.5)
    rhs = rotation_dynamics(0.0, [0.5, 12.0, 2e6], 0.7,
                            {'hydraulics': simple, 'T_t': 15.0, 'q': 1e-5, 'Delta_r': 1.5})
    assert isinstance(rhs, np.ndarray) and rhs.shape == (3,)
    assert rhs[0] == 12.0
    assert rhs[1] == pytest.approx(plant.acceleration, rel=1e-12)
    assert rhs[2] == pytest.approx(plant.load_pressure_rate, rel=1e-12)
    assert np.allclose(rotation_dynamics(0.0, [0, 0, 0], [0.0], simple), 0.0)


def test_the_rk4_right_hand_side_is_rotation_dynamics(simple, monkeypatch):
    # the constants the plant's RK4 evaluates (plant_step's, captured) against
    # rotation_dynamics: exactly
    from roofbolter_plant import equations
    from roofbolter_plant import hydraulics
    built = []
    real = hydraulics.plant_step

    def spy(*args):
        built.append(real(*args))
        return built[-1]
    monkeypatch.setattr(hydraulics, 'plant_step', spy)
    p = simple.replace(load_speed_epsilon=0.5)
    plant = HydraulicPlant(p, x0=(0.5, 12.0, 2e6))
    for current in (0.7, -0.6, 0.0):
        plant.step(current, 0.002, load_torque=15.0, flow_disturbance=1e-5,
                   torque_disturbance=1.5, beta_scale=0.9)
        constants = built[-1][2]
        for x in ((0.5, 12.0, 2e6), (-1.0, -3.0, -5e6), (2.0, 40.0, p.P_s)):
            rhs = rotation_dynamics(0.0, x, current,
                                    {'hydraulics': p, 'T_t': 15.0, 'q': 1e-5, 'Delta_r': 1.5,
                                     'beta_scale': 0.9})
            assert rhs.tolist() == [x[1], *equations.rates(*x, 0.0, constants)]
    assert len(built) == 3


def test_one_plant_step_is_classic_rk4_of_rotation_dynamics(simple):
    # substeps = 1, constant inputs: HydraulicPlant.step is x + h/6 (k1 + 2 k2 + 2 k3 + k4) of
    # rotation_dynamics, bit for bit
    p = simple.replace(substeps=1, load_speed_epsilon=0.5)
    args = {'hydraulics': p, 'T_t': 20.0, 'q': 2e-5, 'Delta_r': -1.0, 'beta_scale': 1.1}
    x = np.array([0.3, 25.0, 3e6])
    h = 0.002
    plant = HydraulicPlant(p, x0=tuple(x))
    plant.step(0.8, h, load_torque=20.0, flow_disturbance=2e-5, torque_disturbance=-1.0,
               beta_scale=1.1)

    def f(y):
        return rotation_dynamics(0.0, y, 0.8, args)
    k1 = f(x)
    k2 = f([x[i] + 0.5 * h * k1[i] for i in range(3)])
    k3 = f([x[i] + 0.5 * h * k2[i] for i in range(3)])
    k4 = f([x[i] + h * k3[i] for i in range(3)])
    expected = [x[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) for i in range(3)]
    expected[2] = min(max(expected[2], -p.P_s), p.P_s)
    assert list(plant.state) == expected


def test_rk4_converges_with_more_substeps(simple):
    coarse = HydraulicPlant(simple)
    fine = HydraulicPlant(simple.replace(substeps=200))
    for _ in range(200):
        coarse.step(0.9, 0.002, load_torque=30.0)
        fine.step(0.9, 0.002, load_torque=30.0)
    assert coarse.speed == pytest.approx(fine.speed, rel=1e-6)
    assert coarse.load_pressure == pytest.approx(fine.load_pressure, rel=1e-5)


def test_same_inputs_give_bit_identical_runs(simple):
    runs = []
    for _ in range(2):
        plant = HydraulicPlant(simple)
        rng = np.random.default_rng(7)
        for _ in range(300):
            plant.step(float(rng.uniform(-1, 1)), 0.002, load_torque=float(rng.uniform(0, 40)))
        runs.append(plant.state)
    assert runs[0] == runs[1]


# --- parameters ----------------------------------------------------------------------------

def _oscillation_frequency(p, dt=0.0005, steps=800):
    """Angular frequency (rad/s) of the plant's free speed oscillation at a closed valve."""
    plant = HydraulicPlant(p.replace(B_t=0.0, C_tm=0.0), x0=(0.0, 0.0, 1e5))
    t, w = [0.0], [plant.speed]
    for k in range(steps):
        plant.step(0.0, dt)            # 0 A: inside the dead zone, spool centred
        t.append((k + 1) * dt)
        w.append(plant.speed)
    t, w = np.array(t), np.array(w)
    i = np.nonzero((w[:-1] > 0.0) & (w[1:] <= 0.0))[0]          # downward zero crossings
    crossings = t[i] + w[i] / (w[i] - w[i + 1]) * dt
    return 2.0 * math.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])


def test_default_parameter_file_loads_and_resolves_the_hydraulic_mode():
    p = load_params(default_params_path())
    # the plant's own hydraulic mode (undamped: B_t = C_tm = 0, valve closed) oscillates at
    # w_h = sqrt(4 beta D_m^2 / (V_r J_t)) = 270.1 rad/s, and RK4 resolves it at 2 ms / 10
    w_h = math.sqrt(4.0 * p.beta * p.D_m ** 2 / (p.V_r * p.J_t))
    assert w_h == pytest.approx(270.1, abs=0.1)
    assert _oscillation_frequency(p) == pytest.approx(w_h, rel=1e-3)
    assert w_h * 0.002 / p.substeps < 0.1
    assert p.delta_l < 0.0 < p.delta_r < p.i_max
    assert p.speed_max == pytest.approx(700 * 2 * math.pi / 60, abs=0.05)
    # Eq. 5 is continuous at i_max
    assert p.k_v * (p.i_max - p.delta_r) == pytest.approx(p.x_vmax, rel=1e-12)


def test_default_gain_numbers_are_consistent():
    p = load_params()
    assert p.f_nominal == pytest.approx(gain_f(1e-3, p.p_nominal, p), rel=1e-3)
    f_low, f_high = gain_bounds(p, 0.0, 0.85 * p.P_s, 0.2)
    assert p.f_min <= f_low and f_high <= p.f_max
    assert p.f_min > 0.99 * f_low and p.f_max < 1.01 * f_high


def test_default_valve_full_opening_passes_about_the_pump_flow():
    p = load_params()
    pump = 117e-3 / 60.0                       # m^3/s
    assert load_flow(p.x_vmax, 8e6, p) == pytest.approx(pump, rel=0.05)


def test_missing_parameter_is_named():
    data = dict(SIMPLE)
    del data['beta']
    with pytest.raises(ParameterError, match='beta: missing') as info:
        load_params(data)
    assert info.value.field == 'beta'


def test_unknown_parameter_is_rejected():
    with pytest.raises(ParameterError, match="unknown key 'betta'"):
        load_params(dict(SIMPLE, betta=1e9))


@pytest.mark.parametrize('field, value, text', [
    ('beta', -1.0, 'beta: must be > 0 Pa, got -1.0'),
    ('beta', 'stiff', 'beta: must be a number'),
    ('substeps', 2.5, 'substeps: must be an integer'),
    ('substeps', 0, 'substeps: must be >= 1'),
    ('delta_l', 0.05, 'delta_l: must be < 0 A'),
    ('delta_r', 1.5, 'delta_r: must be < i_max'),
    ('f_min', 3e6, 'f_min: must be <= f_nominal'),
    ('C_d', 1.5, 'C_d: must be <= 1'),
    ('G_t', float('nan'), 'G_t: must be finite'),
    ('J_t', True, 'J_t: must be a number'),
])
def test_bad_parameter_values_name_the_field(field, value, text):
    with pytest.raises(ParameterError, match=text.replace('(', r'\(').replace(')', r'\)')):
        load_params(dict(SIMPLE, **{field: value}))


def test_parameter_file_errors_name_the_file(tmp_path):
    path = tmp_path / 'hyd.yaml'
    lines = ['%s: %r' % (k, v) for k, v in SIMPLE.items() if k != 'rho'] + ['rho: -5.0']
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(ParameterError, match='rho: must be > 0') as info:
        load_params(path)
    assert str(path) in str(info.value) and info.value.field == 'rho'


def test_malformed_parameter_file_raises_parameter_error(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('beta: [1, 2\nD_m: 3\n')
    with pytest.raises(ParameterError, match='malformed YAML'):
        load_params(path)


@pytest.mark.parametrize('content, text', [
    (b'beta: \xff\n', 'not UTF-8 text'),
    (b'beta: ' + b'[' * 100000 + b']' * 100000 + b'\n', 'nest'),
    (b'beta: 1.0e300\n', r'beta: must be within \+-1e\+12 Pa'),
    (b'beta: 1e400\n', 'beta: must be finite'),
    (b'substeps: ' + b'9' * 5000 + b'\n', 'integer longer than 100 digits'),
])
def test_bad_parameter_files_raise_parameter_error_naming_file_and_field(
        tmp_path, content, text):
    path = tmp_path / 'hyd.yaml'
    others = ''.join('%s: %r\n' % (k, v) for k, v in SIMPLE.items()
                     if k not in ('beta', 'substeps'))
    path.write_bytes(others.encode() + b'substeps: 1\n' * (b'substeps' not in content)
                     + content)
    with pytest.raises(ParameterError, match=text) as info:
        load_params(path)
    assert info.value.source == str(path)


def test_a_huge_parameter_file_is_refused_from_its_size(tmp_path):
    path = tmp_path / 'hyd.yaml'
    with open(path, 'w') as f:
        f.write('beta: 1.0e9\n')
        f.truncate(50 * 2**20)
    with pytest.raises(ParameterError, match='file too large: 52428800 bytes'):
        load_params(path)


def test_exponent_without_dot_is_read_as_a_number(tmp_path):
    path = tmp_path / 'hyd.yaml'
    lines = ['%s: %r' % (k, v) for k, v in SIMPLE.items() if k != 'beta'] + ['beta: 1e9']
    path.write_text('\n'.join(lines) + '\n')
    assert load_params(path).beta == 1e9


def test_overrides_replace_values_and_are_validated():
    p = load_params(None, {'beta': 1.0e9})
    assert p.beta == 1.0e9
    with pytest.raises(ParameterError, match='beta: must be > 0'):
        load_params(None, {'beta': -1.0})
    with pytest.raises(ParameterError, match='unknown key'):
        load_params(None, {'bta': 1.0})


def test_params_are_frozen_and_validated_on_construction():
    p = HydraulicParams(**SIMPLE)
    assert p.i_min == -1.0
    with pytest.raises(Exception):
        p.beta = 2.0
    with pytest.raises(ParameterError, match='x_vmax'):
        HydraulicParams(**dict(SIMPLE, x_vmax=0.0))


# ---------------------------------------------------------------------------------------------
# issue 15: the valve's spool lag (valve_time_constant) and the input delay (input_delay)

H = 0.002


def _currents(seed, count=200, low=-1.2, high=1.2):
    return [float(c) for c in np.random.default_rng(seed).uniform(low, high, count)]


def _drive(plant, currents, load=40.0, rate=300.0):
    states = []
    for k, c in enumerate(currents):
        plant.step(c, H, load_torque=load + rate * k * H, load_torque_rate=rate,
                   torque_disturbance=2.0, torque_disturbance_rate=-5.0)
        states.append(plant.state + (plant.spool_position, plant.jerk))
    return states


def test_with_both_off_the_plant_is_the_plant_of_before_issue_15():
    # the last state of 500 steps of the default plant on seeded random currents, printed
    # (float.hex) by the code of main before the valve lag and the input delay existed
    from roofbolter_plant.scenario import Scenario
    from roofbolter_plant.session import PlantSession
    session = PlantSession(Scenario.load('default').replace(duration=1.0), seed=3)
    rng = np.random.default_rng(5)
    while not session.finished:
        session.apply(float(rng.uniform(-1.2, 1.2)))
    p = session.plant
    assert [p.angle.hex(), p.speed.hex(), p.load_pressure.hex(), p.jerk.hex(),
            p.total_disturbance.hex()] == [
        '-0x1.d4e49a3ae67d9p+1', '-0x1.2d09b89378426p+0', '0x1.9bcffff193f21p+23',
        '-0x1.38c5d45e09dcep+23', '-0x1.39220d5fb657ap+23']


@pytest.mark.parametrize('m, delay', [(1, H), (3, 0.006), (2, 2 * H + 5e-13)])
def test_a_delay_of_whole_periods_is_the_command_sequence_shifted(simple, m, delay):
    currents = _currents(1)
    delayed = HydraulicPlant(simple, input_delay=delay, period=H)
    plain = HydraulicPlant(simple)
    assert _drive(delayed, currents) == _drive(plain, [0.0] * m + currents[:-m])
    assert delayed.current == plain.current == saturate_current(currents[-m - 1], simple)


def test_a_delay_inside_a_step_integrates_the_two_segments_one_after_the_other(simple):
    from roofbolter_plant.equations import plant_constants
    from roofbolter_plant.equations import rk4
    from roofbolter_plant.equations import step_constants
    delay = 0.0026                               # D = h + r: 10 sub-steps -> 3 + 7
    r = delay - H                                # the rest in floating point, 5.999...e-4 s
    currents = _currents(2, 50)
    plant = HydraulicPlant(simple, input_delay=delay, period=H)
    c_valve, inv_j, k_p, inv_eps = plant_constants(simple)
    th = w = pl = 0.0
    for k, c in enumerate(currents):
        plant.step(c, H, load_torque=30.0, load_torque_rate=100.0)
        early = saturate_current(currents[k - 2], simple) if k >= 2 else 0.0
        late = saturate_current(currents[k - 1], simple) if k >= 1 else 0.0
        for current, s0, length, n in ((early, 0.0, r, 3), (late, r, H - r, 7)):
            const = step_constants(simple, spool_position(current, simple), 30.0, 100.0,
                                   0.0, 0.0, 0.0, k_p, c_valve, inv_j, inv_eps, current,
                                   current, 0.0, s0, (0.0, 0.0, 0.0))
            th, w, pl = rk4(th, w, pl, s0, length, n, simple.P_s, const)
        assert plant.state == (th, w, pl), k
    # the switch is inside the step: neither the early nor the late command over the step
    whole = [HydraulicPlant(simple, input_delay=d, period=H) for d in (H, 2 * H)]
    ends = [_drive(p, currents)[-1][:3] for p in whole]
    assert plant.state not in ends


def test_the_spool_stroke_follows_one_minus_exp_on_a_current_step(simple):
    tau = 0.01
    plant = HydraulicPlant(simple.replace(valve_time_constant=tau))
    for k in range(1, 51):
        plant.step(1.0, H)
        expected = 1.0 - math.exp(-k * H / tau)
        assert plant.spool_stroke == pytest.approx(expected, rel=0.0, abs=4e-16 * k)
        assert plant.spool_position == spool_position(plant.spool_stroke, simple)
    # after 50 steps (10 tau... no: 0.1 s = 10 tau) the spool is open within exp(-10)
    assert plant.spool_stroke == pytest.approx(1.0 - math.exp(-10.0), abs=1e-14)


def test_the_lagged_spool_crosses_the_dead_zone_before_any_flow(simple):
    # the overlap (dead zone, delta_r = 0.2 A) acts on the moving spool: no flow until
    # the stroke 1 - exp(-t / tau) passes 0.2 A, at t = -tau ln(0.8) = 2.23 ms for 10 ms
    plant = HydraulicPlant(simple.replace(valve_time_constant=0.01))
    plant.step(1.0, H)
    assert plant.spool_position == 0.0 and plant.speed == 0.0 and plant.load_pressure == 0.0
    plant.step(1.0, H)
    assert plant.spool_position > 0.0 and plant.load_pressure > 0.0


def test_a_tiny_valve_time_constant_tends_to_the_static_valve_as_the_steps_are_refined():
    # tau far below the RK4 sub-step: the first stage of a sub-step still sees the spool
    # where it was (the exact lag at s0), an O(h / substeps) error that halves with twice
    # the sub-steps; tau = 0 is the static valve exactly
    currents = _currents(1, 200, 0.3, 0.9)
    gaps = []
    for n in (10, 20, 40):
        p = load_params().replace(substeps=n)
        static = _drive(HydraulicPlant(p), currents, load=100.0, rate=0.0)[-1][1]
        lagged = [_drive(HydraulicPlant(p.replace(valve_time_constant=tau)), currents,
                         load=100.0, rate=0.0)[-1][1] for tau in (1e-3, 1e-4, 1e-9)]
        gap = [abs(v - static) for v in lagged]
        assert gap[0] > gap[1] > gap[2] > 0.0
        gaps.append(gap[2])
    assert 1.9 < gaps[0] / gaps[1] < 2.1 and 1.9 < gaps[1] / gaps[2] < 2.1
    assert gaps[2] < 0.01                       # rad/s after 200 steps at 40 sub-steps


def test_lag_and_delay_together_are_repeatable_and_differ_from_the_static_plant(simple):
    p = simple.replace(valve_time_constant=0.004)
    currents = _currents(4)
    runs = [_drive(HydraulicPlant(p, input_delay=0.0031, period=H), currents)
            for _ in range(2)]
    assert runs[0] == runs[1]
    assert runs[0] != _drive(HydraulicPlant(simple), currents)
    assert all(math.isfinite(v) for v in runs[0][-1])


@pytest.mark.parametrize('kwargs, text', [
    ({'input_delay': -0.001, 'period': H}, r'input_delay must be a number of seconds in '
                                           r'\[0, 10\], got -0.001'),
    ({'input_delay': math.nan, 'period': H}, 'input_delay must be'),
    ({'input_delay': math.inf, 'period': H}, 'input_delay must be'),
    ({'input_delay': 1e9, 'period': H}, 'input_delay must be'),
    ({'input_delay': '0.1', 'period': H}, 'input_delay must be'),
    ({'input_delay': True, 'period': H}, 'input_delay must be'),
    ({'input_delay': 0.003}, r'input_delay = 0.003 s needs the control period'),
    ({'input_delay': 0.003, 'period': 0.0}, 'period must be a number of seconds > 0'),
    ({'input_delay': 0.003, 'period': math.nan}, 'period must be'),
    ({'input_delay': 0.2, 'period': 1e-6}, r'input_delay = 0.2 s spans more than 100000 '
                                           r'periods of 1e-06 s'),
])
def test_a_bad_input_delay_is_refused(simple, kwargs, text):
    with pytest.raises(ValueError, match=text):
        HydraulicPlant(simple, **kwargs)


@pytest.mark.parametrize('value, text', [
    (-0.01, 'valve_time_constant: must be >= 0 s'), (math.nan, 'valve_time_constant: must be'),
    (math.inf, 'valve_time_constant: must be'), (11.0, 'valve_time_constant: must be <= 10 s'),
    ('0.01', 'valve_time_constant: must be a number')])
def test_a_bad_valve_time_constant_is_refused(value, text):
    with pytest.raises(ParameterError, match=text):
        load_params(None, {'valve_time_constant': value})


def test_a_delayed_plant_refuses_a_step_of_another_length(simple):
    plant = HydraulicPlant(simple, input_delay=0.003, period=H)
    with pytest.raises(ValueError, match=r'dt must be the period 0.002 s \(or 0\), got 0.001'):
        plant.step(0.5, 0.001)
    assert plant.steps == 0
    plant.step(0.5, 0.0)
    plant.step(0.5, H)
    assert plant.steps == 1


def test_the_delay_split_counts_a_rest_within_1e_12_s_as_a_whole_period():
    from roofbolter_plant.equations import delay_split
    assert delay_split(0.006, H) == (3, 0.0)
    assert delay_split(0.006 - 5e-13, H) == (3, 0.0)
    assert delay_split(0.006 + 5e-13, H) == (3, 0.0)
    assert delay_split(0.0, H) == (0, 0.0)
    m, r = delay_split(0.0031, H)
    assert m == 1 and r == pytest.approx(0.0011, abs=1e-15) and 0.0 < r < H
    assert delay_split(0.0019999, H)[0] == 0


@pytest.mark.parametrize('zeta', [0.3, 1.0, 2.0])
def test_the_second_order_spool_follows_its_step_response(simple, zeta):
    # stroke'' + 2 zeta w stroke' + w^2 stroke = w^2 i from rest, i = 1 A held: the textbook
    # step response at every step end (the state carried from step to step)
    w = 300.0
    plant = HydraulicPlant(simple.replace(valve_natural_frequency=w, valve_damping=zeta))
    for k in range(1, 101):
        plant.step(1.0, H)
        t = k * H
        if zeta < 1.0:
            wd = w * math.sqrt(1.0 - zeta ** 2)
            expected = 1.0 - math.exp(-zeta * w * t) * (
                math.cos(wd * t) + zeta / math.sqrt(1.0 - zeta ** 2) * math.sin(wd * t))
            rate = w / math.sqrt(1.0 - zeta ** 2) * math.exp(-zeta * w * t) * math.sin(wd * t)
        elif zeta == 1.0:
            expected = 1.0 - math.exp(-w * t) * (1.0 + w * t)
            rate = w * w * t * math.exp(-w * t)
        else:
            q = w * math.sqrt(zeta ** 2 - 1.0)
            r1, r2 = -zeta * w + q, -zeta * w - q
            expected = 1.0 + (r2 * math.exp(r1 * t) - r1 * math.exp(r2 * t)) / (r1 - r2)
            rate = r1 * r2 * (math.exp(r1 * t) - math.exp(r2 * t)) / (r1 - r2)
        assert plant.spool_stroke == pytest.approx(expected, rel=0.0, abs=1e-13 * k), k
        assert plant.spool_stroke_rate == pytest.approx(rate, rel=1e-11, abs=1e-10), k
        assert plant.spool_position == spool_position(plant.spool_stroke, simple)
    if zeta < 1.0:                  # overshoot of exp(-pi zeta / sqrt(1 - zeta^2)) = 37 %
        assert plant.spool_stroke == pytest.approx(1.0, abs=1e-3)


def test_a_second_order_valve_delays_and_overshoots_the_flow(simple):
    currents = [0.8] * 60
    static = _drive(HydraulicPlant(simple), currents)
    under = _drive(HydraulicPlant(simple.replace(valve_natural_frequency=300.0,
                                                 valve_damping=0.3)), currents)
    assert under[1][2] < static[1][2]                     # less pressure after 2 steps
    strokes = []
    plant = HydraulicPlant(simple.replace(valve_natural_frequency=300.0, valve_damping=0.3))
    for _ in range(20):
        plant.step(0.8, H)
        strokes.append(plant.spool_stroke)
    assert max(strokes) > 0.8 * 1.3                        # the under-damped spool overshoots


@pytest.mark.parametrize('changes, text', [
    ({'valve_natural_frequency': -1.0}, 'valve_natural_frequency: must be >= 0 rad/s'),
    ({'valve_natural_frequency': 2e5}, 'valve_natural_frequency: must be <= 100000 rad/s'),
    ({'valve_natural_frequency': math.nan}, 'valve_natural_frequency: must be finite'),
    ({'valve_damping': 0.0}, 'valve_damping: must be > 0'),
    ({'valve_damping': 101.0}, 'valve_damping: must be <= 100'),
    ({'valve_natural_frequency': 300.0, 'valve_time_constant': 0.004},
     r'valve_natural_frequency: must be 0 when valve_time_constant = 0.004 s > 0'),
])
def test_a_bad_second_order_valve_is_refused(changes, text):
    with pytest.raises(ParameterError, match=text):
        load_params(None, changes)
