"""Control core against the plant package: the checks that need both.

Moved out of the control tests, which run without the plant package.
"""

import math

import numpy as np
import pytest

from roofbolter_control.deadzone import DeadZoneCompensator
from roofbolter_control.nominal import NominalPlant
from roofbolter_plant import hydraulics


def test_compensation_inverts_the_plant_packages_spool_model():
    # Eq. 7-9 against Eq. 5-6: with exact estimates the spool sees k_v u
    p = hydraulics.load_params()
    comp = DeadZoneCompensator(p.delta_l, p.delta_r, p.i_max)
    for u in (-0.85, -0.3, -0.01, 0.01, 0.3, 0.85):
        assert hydraulics.spool_position(comp.current(u), p) == pytest.approx(p.k_v * u)
    for k in range(-88, 89):
        u = k / 100.0  # A, where neither i_max nor x_vmax clips: |u| <= x_vmax / k_v = 0.88
        x_v = hydraulics.spool_position(comp.current(u), p)
        assert x_v == pytest.approx(p.k_v * u, abs=1e-15)


def test_the_default_nominal_plant_is_the_plant_file_and_its_w_h_is_the_plants():
    p = hydraulics.load_params()
    nominal = NominalPlant.default()
    assert nominal == NominalPlant.from_mapping(p)
    # the w_h the control core designs with is the plant's own free oscillation
    assert nominal.natural_frequency == pytest.approx(_oscillation_frequency(p), rel=1e-3)
    assert (nominal.f_nominal, nominal.speed_max, nominal.i_min) == (p.f_nominal, p.speed_max,
                                                                     p.i_min)


def _oscillation_frequency(p, dt=0.0005, steps=800):
    """Angular frequency (rad/s) of the plant's free speed oscillation at a closed valve."""
    plant = hydraulics.HydraulicPlant(p.replace(B_t=0.0, C_tm=0.0), x0=(0.0, 0.0, 1e5))
    t, w = [0.0], [plant.speed]
    for k in range(steps):
        plant.step(0.0, dt)            # 0 A: inside the dead zone, spool centred
        t.append((k + 1) * dt)
        w.append(plant.speed)
    t, w = np.array(t), np.array(w)
    i = np.nonzero((w[:-1] > 0.0) & (w[1:] <= 0.0))[0]          # downward zero crossings
    crossings = t[i] + w[i] / (w[i] - w[i + 1]) * dt
    return 2.0 * math.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])


@pytest.mark.parametrize('name', ['smc_ineso', 'smc_ineso_neso', 'adrc', 'pd_ileso'])
def test_each_observer_estimates_the_x4_of_its_own_model_not_the_plants_gamma(name):
    # Fig. 10 like with like (issue 15 item 5): x4_hat estimates jerk - observer_input (the
    # input term it was fed: k4 f_hat u for the SMC family, b0 u for ADRC and PD-ILESO).
    # Against that its RMS error is under 1/4 of its error against the plant's gamma
    # (jerk - f x_v / k_v; measured 1.4e4 vs 1.0e6 rad/s^3 for SMC-INESO, 5.0e4 vs 2.3e5
    # for PD-ILESO), through a load step and a setpoint step.
    from roofbolter_control.factory import make_controller
    from roofbolter_control.laws import observer_input
    p = hydraulics.load_params()
    c = make_controller(name, plant=p)
    plant = hydraulics.HydraulicPlant(p)
    h = 0.002
    own, other = [], []
    for k in range(2000):
        jerk, gamma = plant.jerk, plant.total_disturbance
        fed = observer_input(c._law, c._f, c.u)           # the previous step's f_hat and u
        current = c.update(60.0 if k < 1000 else 50.0, plant.speed, h)
        comp = c.components
        assert comp['observer_input'] == fed
        if k * h >= 0.5:
            own.append(comp['x4_hat'] - (jerk - comp['observer_input']))
            other.append(comp['x4_hat'] - gamma)
        plant.step(current, h, load_torque=60.0 + 20.0 * (k >= 700))
    rms_own = math.sqrt(np.mean(np.square(own)))
    rms_other = math.sqrt(np.mean(np.square(other)))
    assert rms_own < 0.25 * rms_other, (rms_own, rms_other)


def test_a_controller_without_an_extended_state_reports_no_observer_input():
    from roofbolter_control.factory import make_controller
    c = make_controller('asmc', plant=hydraulics.load_params())
    c.update(10.0, 0.0, 0.002)
    assert math.isnan(c.components['observer_input'])
