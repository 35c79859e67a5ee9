"""The sign of Eq. 44 in closed loop: the reduced model and the hydraulic default scenario."""

import math

import numpy as np
import pytest

from rbc_closed_loop import run_hydraulic
from roofbolter_control.factory import make_controller
from roofbolter_plant.reduced import ReducedPlant
from roofbolter_study.batch import indices
from roofbolter_study.reduced_loop import run_closed_loop


@pytest.fixture(scope='module')
def default_scenario():
    """Return the packaged scenario ``default``."""
    from roofbolter_plant.scenario import Scenario
    return Scenario.load('default')


def test_literal_eq_44_drifts_away_from_the_true_gain_on_the_reduced_model():
    ends = {}
    for form in ('normalized', 'literal'):
        # k4_form 'paper' (observer fed f_hat u): the set-up the printed Eq. 44 belongs to; with
        # the consistent default s stays near 0 and f_hat hardly moves (1.0002 after 100 s)
        c = make_controller('smc_ineso', {'adaptation_form': form, 'k4_form': 'paper'},
                            preset='paper')
        plant = ReducedPlant(f=1.2, gamma=-2.0)
        r = run_closed_loop(c, plant, lambda t: 3.0 + 2.0 * math.sin(0.5 * t), 50000, 0.002)
        ends[form] = r['f_hat']
    lit = ends['literal']
    # measured: literal 1 -> 0.86 after 100 s, still falling; true f = 1.2
    assert lit[-1] < 0.9
    assert lit[-1] < lit[25000] < lit[5000]
    default = ends['normalized']
    assert np.all((default > 0.99) & (default < 1.05))


def test_literal_eq_44_wrecks_the_hydraulic_loop_while_the_default_does_not(default_scenario):
    results = {form: run_hydraulic('smc_ineso', default_scenario, {'adaptation_form': form},
                                   steps=5000)
               for form in ('normalized', 'literal')}
    lit, dft = results['literal'], results['normalized']
    p = default_scenario.params
    # measured over 10 s: literal f_hat hits both projection bounds, MEAE 8.9 rad/s;
    # default f_hat stays within 7.02e6..7.26e6, MEAE 0.085 rad/s
    assert np.nanmin(lit['f_hat']) == pytest.approx(p.f_min)
    assert np.nanmax(lit['f_hat']) == pytest.approx(p.f_max)
    assert 0.9 * p.f_nominal < np.min(dft['f_hat']) <= np.max(dft['f_hat']) < 1.2 * p.f_nominal
    assert indices(lit)['MEAE'] > 10.0 * indices(dft)['MEAE']
