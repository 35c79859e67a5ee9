"""Adaptation laws (Eq. 43-44): projection, anti-windup, the signs.

The closed-loop checks of the sign of Eq. 44 are in roofbolter_study/test/test_adaptation_loop.py.
"""

import numpy as np
import pytest

from roofbolter_control.adaptation import ErrorAdaptation
from roofbolter_control.adaptation import GainAdaptation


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
