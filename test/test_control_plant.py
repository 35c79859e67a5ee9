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
