"""Closed loops in process (no ROS).

The nine controllers on the reduced model (``reduced_loop.run_closed_loop``) and on the hydraulic
model with the default scenario (``batch.run_in_process``, the PlantSession loop), and the
tracking of SMC-INESO on the default scenario.
"""

import numpy as np
import pytest

from rbc_closed_loop import run_hydraulic
from roofbolter_control.factory import make_controller
from roofbolter_control.registry import CONTROLLERS
from roofbolter_study.batch import indices
from roofbolter_study.reduced_loop import run_closed_loop


@pytest.fixture(scope='module')
def default_scenario():
    """Return the packaged scenario ``default``."""
    from roofbolter_plant.scenario import Scenario
    return Scenario.load('default')


@pytest.fixture(scope='module')
def plant_params():
    """Return the plant package's default hydraulic parameters (config/hydraulics.yaml)."""
    from roofbolter_plant.hydraulics import load_params
    return load_params()


NAMES = list(CONTROLLERS)


def paper_setpoint(t):
    return 0.0 if t < 0.5 else (5.0 if t < 8.0 else 3.0)


def paper_gamma(t):
    return -2.0 if t < 5.0 else -4.0


@pytest.mark.parametrize('name', NAMES)
def test_controller_tracks_on_the_reduced_model_in_paper_units(name):
    from roofbolter_plant import reduced
    c = make_controller(name, preset='paper')
    plant = reduced.ReducedPlant(f=1.2, gamma=paper_gamma)
    r = run_closed_loop(c, plant, paper_setpoint, 6000, 0.002)
    m = indices(r)
    assert np.all(np.isfinite(r['speed']))
    # measured MEAE 0.031 (smc_ineso) .. 0.136 (asmc), MAAE 0.06 .. 0.49
    assert m['MEAE'] < 0.2
    assert m['MAAE'] < 1.0
    assert abs(r['e'][-1]) < 0.1  # 4 s after the last setpoint step


@pytest.mark.parametrize('name', NAMES)
def test_controller_stays_bounded_on_the_reduced_model_at_hydraulic_scale(name, plant_params):
    """Check boundedness on Eq. 11 with f = 1.2 f_nominal and gamma = -4e6 rad/s^3.

    Preset hydraulic with zero dead-zone estimates (the reduced model has none). Bounded, not
    necessarily good: the SMC variants limit-cycle on a pure double integrator at
    sigma h = 0.27 (DEVIATIONS.md).
    """
    from roofbolter_plant import reduced
    c = make_controller(name, {'delta_l_hat': 0.0, 'delta_r_hat': 0.0}, plant=plant_params)
    plant = reduced.ReducedPlant(f=1.2 * plant_params.f_nominal, gamma=-4.0e6)
    r = run_closed_loop(c, plant, lambda t: 0.0 if t < 0.1 else 60.0, 1500, 0.002)
    assert np.all(np.isfinite(r['speed'])) and np.all(np.isfinite(r['current']))
    assert np.max(np.abs(r['speed'])) < 2.0 * plant_params.speed_max
    assert np.all(np.abs(r['current']) <= plant_params.i_max)


@pytest.mark.parametrize('name', NAMES)
def test_controller_stays_bounded_on_the_hydraulic_model_with_the_default_scenario(
        name, default_scenario):
    r = run_hydraulic(name, default_scenario)
    assert np.all(np.isfinite(r['speed'])) and np.all(np.isfinite(r['current']))
    # measured: max speed 67.9 .. 94.9 rad/s (smc_ineso_prl limit-cycles after the start)
    assert np.max(np.abs(r['speed'])) < 1.5 * default_scenario.params.speed_max
    m = indices(r)
    # measured MEAE 0.12 .. 0.28 rad/s except smc_ineso_prl (9.4)
    assert m['MEAE'] < (15.0 if name == 'smc_ineso_prl' else 0.4)


def test_smc_ineso_tracks_the_default_scenario_on_the_hydraulic_model(default_scenario):
    r = run_hydraulic('smc_ineso', default_scenario)
    m = indices(r)
    # e = x_d1 - x2 with x2 the true speed; measured MEAE 0.147 rad/s, MAAE 8.10 rad/s (at
    # t = 0.07 s, the start-up ramp 0 -> 67 rad/s), 2.73 rad/s after 0.5 s (the jam)
    assert m['MEAE'] < 0.2
    assert m['MAAE'] < 10.0
    after_start = np.abs(r['e'][r['t'] >= 0.5])
    assert after_start.max() < 3.5
    assert not r['saturated'].any() or r['saturated'].mean() < 0.01
    assert np.all(np.isfinite(r['x4_hat']))
