"""Dead-zone compensation (Eq. 7-9)."""

import pytest

from roofbolter_control.deadzone import DeadZoneCompensator

D_L, D_R, I_MAX = -0.10, 0.12, 1.0


def test_compensation_adds_the_estimated_boundary_on_each_side():
    # Eq. 7-9: i = u + delta_r_hat (u > 0), u + delta_l_hat (u < 0), so a dead zone with
    # these boundaries passes exactly u (its inverse is checked against the plant's spool
    # model across packages, see test/ at the top level)
    comp = DeadZoneCompensator(D_L, D_R, I_MAX)
    for k in range(1, 89):
        u = k / 100.0
        assert comp.current(u) == u + D_R
        assert comp.current(-u) == -u + D_L
        assert comp.current(u) - D_R == pytest.approx(u, abs=1e-15)


def test_current_is_zero_at_zero_and_limited_to_i_max():
    comp = DeadZoneCompensator(D_L, D_R, I_MAX)
    assert comp.current(0.0) == 0.0
    assert comp.current(0.2) == pytest.approx(0.32)
    assert comp.current(-0.2) == pytest.approx(-0.30)
    assert comp.current(5.0) == I_MAX
    assert comp.current(-5.0) == -I_MAX


def test_smooth_variant_is_continuous_and_exact_outside_its_band():
    comp = DeadZoneCompensator(D_L, D_R, I_MAX, smoothing=0.05)
    assert comp.current(1e-9) == pytest.approx(0.0, abs=1e-6)
    assert comp.current(0.05) == pytest.approx(0.05 + D_R)
    assert comp.current(-0.05) == pytest.approx(-0.05 + D_L)
    assert comp.current(0.3) == pytest.approx(0.3 + D_R)


def test_invalid_dead_zone_is_rejected():
    with pytest.raises(ValueError):
        DeadZoneCompensator(0.1, 0.12, 1.0)
    with pytest.raises(ValueError):
        DeadZoneCompensator(-0.1, 0.12, 0.0)
