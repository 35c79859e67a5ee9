"""Sliding surfaces (Eq. 29, 49) and reaching laws (Eq. 30-36)."""

import math

import pytest

from roofbolter_control.sliding import asmc_reaching
from roofbolter_control.sliding import exponential_power_reaching
from roofbolter_control.sliding import integral_surface
from roofbolter_control.sliding import isokinetic_reaching
from roofbolter_control.sliding import linear_surface
from roofbolter_control.sliding import power_reaching
from roofbolter_control.sliding import reaching_time_bound
from roofbolter_control.sliding import sat

TAU1, TAU2, A, B, PHI = 0.5, 0.5, 0.5, 1.0 / 3.0, 0.5


def test_surfaces_by_hand():
    assert integral_surface(1.0, 2.0, 3.0) == 6.0              # Eq. 29, sigma = 1
    assert integral_surface(1.0, 2.0, 3.0, sigma=2.0) == 1.0 + 4.0 + 1.5
    assert linear_surface(1.0, 3.0, k5=2.0) == 5.0             # Eq. 49
    assert linear_surface(1.0, 3.0, k5=2.0, sigma=3.0) == 3.0


def test_sat_and_simple_laws_by_hand():
    assert sat(0.25, 0.5) == 0.5 and sat(-2.0, 0.5) == -1.0 and sat(0.7, 0.5) == 1.0
    assert isokinetic_reaching(-3.0, 0.5) == -0.5 and isokinetic_reaching(0.0, 0.5) == 0.0
    assert power_reaching(4.0, 0.5, 0.5) == 1.0 and power_reaching(-4.0, 0.5, 0.5) == -1.0
    # Eq. 32: 0.5 e^(4^0.5) sgn + 0.5 4^(1/3)
    assert exponential_power_reaching(4.0, TAU1, TAU2, A, B, PHI) == pytest.approx(
        0.5 * math.exp(2.0) + 0.5 * 4.0 ** (1.0 / 3.0))
    # inside the boundary layer: 0.5 e^(0.25^0.5) (0.25/0.5) + 0.5 0.25^(1/3)
    assert exponential_power_reaching(0.25, TAU1, TAU2, A, B, PHI) == pytest.approx(
        0.5 * math.exp(0.5) * 0.5 + 0.5 * 0.25 ** (1.0 / 3.0))
    assert exponential_power_reaching(-0.25, TAU1, TAU2, A, B, PHI) == pytest.approx(
        -exponential_power_reaching(0.25, TAU1, TAU2, A, B, PHI))


def reaching_time(s0, dt=1e-4):
    """Time for s' = -R(s) to reach s = 0 from s0 (RK2, stops at the sign change)."""
    s, t = s0, 0.0
    while t < 100.0:
        k1 = -exponential_power_reaching(s, TAU1, TAU2, A, B, PHI)
        mid = s + 0.5 * dt * k1
        if mid * s <= 0.0:
            return t
        k2 = -exponential_power_reaching(mid, TAU1, TAU2, A, B, PHI)
        new = s + dt * k2
        t += dt
        if new * s <= 0.0 or abs(new) < 1e-12:
            return t
        s = new
    return math.inf


@pytest.mark.parametrize('s0', [0.05, -0.3, 1.0, -3.0, 10.0, 100.0])
def test_reaching_time_obeys_the_theorem_2_bound(s0):
    bound = reaching_time_bound(TAU1, TAU2, A, B, PHI)
    # Eq. 36 by hand: 2 0.5 / (0.5 2^(1.25 * 0.5)) + 2 / (0.5 2^(2/3) (2/3)) = 5.077
    assert bound == pytest.approx(2 * PHI / (TAU1 * 2 ** 0.625)
                                  + 2 / (TAU2 * 2 ** (2 / 3) * (2 / 3)))
    t = reaching_time(s0)
    assert t <= bound
    assert t > 0.0


def test_exponent_bound_prevents_overflow_and_the_literal_form_overflows():
    big = 1e6  # |s|^0.5 = 1000 > 709
    assert math.isfinite(exponential_power_reaching(big, TAU1, TAU2, A, B, PHI))
    with pytest.raises(OverflowError):
        exponential_power_reaching(big, TAU1, TAU2, A, B, PHI, exponent_max=None)
    # below the bound (|s|^a <= 20) the two agree
    assert exponential_power_reaching(300.0, TAU1, TAU2, A, B, PHI) == \
        exponential_power_reaching(300.0, TAU1, TAU2, A, B, PHI, exponent_max=None)


def test_asmc_reaching_is_continuous_at_one_and_vanishes_at_zero():
    args = (0.5, 0.5, 0.6, 0.8, PHI)
    assert asmc_reaching(0.0, *args) == 0.0
    # ~ tau22 |s|^(1 - b21) = 0.5 |s|^0.2 near 0
    assert asmc_reaching(1e-30, *args) == pytest.approx(0.5e-6, rel=0.01)
    assert asmc_reaching(1.0 - 1e-9, *args) == pytest.approx(asmc_reaching(1.0 + 1e-9, *args),
                                                             rel=1e-6)
    assert asmc_reaching(-2.0, *args) == -asmc_reaching(2.0, *args)


@pytest.mark.parametrize('name', ['smc_ineso', 'smc_ineso_lss', 'smc_ineso_prl', 'smc_ineso_leso',
                                  'smc_ineso_neso', 'smc_ineso_no_al', 'asmc'])
def test_the_controllers_compute_s_with_these_functions(name, monkeypatch):
    # what runs is what is tested here: every s of a run is the surface function's value
    # (the control step of roofbolter_control.laws calls them)
    from roofbolter_control import laws
    from roofbolter_control.factory import make_controller

    calls = []
    for fn in ('integral_surface', 'linear_surface'):
        real = getattr(laws, fn)
        monkeypatch.setattr(laws, fn, lambda *a, _r=real, _n=fn: calls.append(_n) or _r(*a))
    c = make_controller(name, preset='paper')
    linear = name == 'smc_ineso_lss'
    for k in range(200):
        c.update(2.0, 0.01 * k, 0.002)
        expected = (linear_surface(c.e, c.e_dot, c.k5, c.sigma) if linear
                    else integral_surface(c.e, c.e_int, c.e_dot, c.sigma))
        assert c.components['s'] == expected
    assert set(calls) == {'linear_surface' if linear else 'integral_surface'}
    assert len(calls) >= 200
