"""Adaptation laws (Eq. 43-44): projection, anti-windup, and the sign of Eq. 44."""

import math

import numpy as np
import pytest

from rbc_closed_loop import run_hydraulic
from roofbolter_control.adaptation import ErrorAdaptation
from roofbolter_control.adaptation import GainAdaptation
from roofbolter_control.controllers import make_controller
from roofbolter_control.simulate import performance_indices
from roofbolter_control.simulate import run_closed_loop


def test_projection_keeps_f_hat_within_its_bounds():
    rng = np.random.default_rng(3)
    for literal in (False, True):
        g = GainAdaptation(50.0, 0.5, 2.0, 1.0, literal=literal)
        for u, s in rng.normal(0.0, 10.0, (2000, 2)):
            f = g.update(u, s, 0.01)
            assert 0.5 <= f <= 2.0
        assert g.f_hat in (0.5, 2.0) or 0.5 < g.f_hat < 2.0


def test_signs_by_hand():
    # default: f_hat' = -gamma u s; literal: +gamma u s; Eq. 43: e4_hat' = k s
    assert GainAdaptation(1.0, 0.1, 10.0, 1.0).update(2.0, 0.5, 0.1) == pytest.approx(0.9)
    assert GainAdaptation(1.0, 0.1, 10.0, 1.0, literal=True).update(2.0, 0.5, 0.1) == \
        pytest.approx(1.1)
    # normalised: rate / (1 + (n u)^2) = 1 / (1 + 4) -> 1 - 0.1 * 0.2
    assert GainAdaptation(1.0, 0.1, 10.0, 1.0, normalization=1.0).update(2.0, 0.5, 0.1) == \
        pytest.approx(0.98)
    assert ErrorAdaptation(2.0).update(0.5, 0.1) == pytest.approx(0.1)


def test_anti_windup_stops_only_the_direction_that_deepens_saturation():
    e4 = ErrorAdaptation(1.0)
    assert e4.update(1.0, 0.1, saturation=1) == 0.0     # would raise u further: frozen
    assert e4.update(-1.0, 0.1, saturation=1) == -0.1   # lowers u: allowed
    g = GainAdaptation(1.0, 0.1, 10.0, 1.0)
    assert g.update(1.0, 1.0, 0.1, saturation=1) == 1.0   # decrease of f_hat enlarges |u|
    assert g.update(-1.0, 1.0, 0.1, saturation=1) == pytest.approx(1.1)


def test_literal_eq_44_drifts_away_from_the_true_gain_on_the_reduced_model():
    reduced = pytest.importorskip('roofbolter_plant.reduced')
    ends = {}
    for form in ('normalized', 'literal'):
        # k4_form 'paper' (observer fed f_hat u): the set-up the printed Eq. 44 belongs to; with
        # the consistent default s stays near 0 and f_hat hardly moves (1.0002 after 100 s)
        c = make_controller('smc_ineso', {'adaptation_form': form, 'k4_form': 'paper'},
                            preset='paper')
        plant = reduced.ReducedPlant(f=1.2, gamma=-2.0)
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
    assert performance_indices(lit)['MEAE'] > 10.0 * performance_indices(dft)['MEAE']
