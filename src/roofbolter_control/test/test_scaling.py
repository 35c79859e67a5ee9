"""Presets and the scaling rule (presets.py): paper values, and exactness of the rule."""

import math

import pytest

from roofbolter_control.factory import make_controller
from roofbolter_control.presets import hydraulic_params
from roofbolter_control.presets import paper_params
from roofbolter_control.presets import preset_departures
from roofbolter_control.presets import scaled_gains
from roofbolter_control.presets import scales_from_plant
from roofbolter_control.registry import CONTROLLERS
from roofbolter_control.sliding import exponential_power_reaching
from roofbolter_control.sliding import power_reaching


def test_paper_preset_holds_the_papers_numbers():
    p = paper_params()
    expected = {'h': 0.002, 'h0': 0.01, 'alpha1': -0.75, 'alpha2': 0.5, 'tau1': 0.5,
                'tau2': 0.5, 'a': 0.5, 'b': 1.0 / 3.0, 'w01': 6.0, 'r': 1.0, 'k': 1.0,
                'k1': 1.0, 'k2': 2.0, 'k4': 0.8, 'beta01': 100.0, 'beta02': 600.0,
                'beta03': 1000.0, 'neso_alpha1': 1.0, 'neso_alpha2': 0.75, 'neso_alpha3': 0.5,
                'k5': 1.0, 'tau21': 0.5, 'tau22': 0.5, 'a21': 0.6, 'b21': 0.8, 'k21': 1.0,
                'k31': 6.0, 'k32': 8.0, 'kp': 10.0, 'sigma': 1.0, 'speed_scale': 1.0,
                'f_nominal': 1.0}
    for key, value in expected.items():
        assert p[key] == pytest.approx(value), key
    # printed wherever stable: "k_i = 112" read as kd, Eq. 16's observer input f_hat u
    assert p['kd'] == 112.0
    assert p['k4_form'] == 'paper'
    assert p['ineso_error_scale'] == 1.0
    # departures, each listed by name in presets.yaml: k3 = 3 k1 (Theorem 1), the INESO
    # bound lambda_max = 10 (noise), Eq. 44's Lyapunov sign, ...
    assert p['k3'] == 3.0
    assert (p['lambda_max'], p['ineso_bandwidth_max']) == (10.0, None)
    assert p['adaptation_form'] == 'normalized'
    names = [n for n, _ in preset_departures('paper')]
    for key in ('k3', 'lambda_max', 'literal_td', 'adaptation_form',
                'literal_reaching', 'observer_method', 'anti_windup', 'gaps'):
        assert key in names, key
    for key, value in expected.items():
        assert key not in names, key


def test_hydraulic_rule_takes_its_scales_from_the_plant(plant_params):
    p = plant_params
    sc = scales_from_plant(p)
    w_h = math.sqrt(4 * p.beta * p.D_m ** 2 / (p.V_r * p.J_t))
    assert sc['w_h'] == pytest.approx(w_h)
    assert sc['sigma'] == pytest.approx(0.5 * w_h)          # 135 1/s
    assert sc['speed_scale'] == pytest.approx(0.1 * p.speed_max)  # 7.33 rad/s
    assert (sc['f_nominal'], sc['f_min'], sc['f_max']) == (p.f_nominal, p.f_min, p.f_max)
    assert sc['u_max'] == pytest.approx(min(p.i_max - p.delta_r, p.x_vmax / p.k_v))
    assert sc['u_min'] == pytest.approx(max(p.i_min - p.delta_l, -p.x_vmax / p.k_v))
    hyd = hydraulic_params(plant=p)
    paper = paper_params()
    changed = {k for k in paper if paper[k] != hyd[k]}
    # one rule: only the scales and the plant-given limits differ from the paper preset
    assert changed <= {'sigma', 'speed_scale', 'f_nominal', 'f_min', 'f_max', 'u_min',
                       'u_max', 'i_max', 'delta_l_hat', 'delta_r_hat', 'setpoint_max',
                       'ineso_error_scale', 'kd', 'k4_form', 'lambda_max'}
    # the rule's overrides, each listed among the hydraulic preset's departures
    assert (hyd['kd'], hyd['k4_form'], hyd['lambda_max'], hyd['ineso_bandwidth_max']) == \
        (pytest.approx(2.0 * math.sqrt(10.0)), 'consistent', None, None)
    names = [n for n, _ in preset_departures('hydraulic')]
    for key in ('kd', 'k4_form', 'lambda_max', 'ineso_error_scale', 'scaling', 'k3'):
        assert key in names, key
    # the INESO breakpoint is 0.1 rad/s (hydraulic_rule), in units of S
    assert hyd['ineso_error_scale'] * sc['speed_scale'] == pytest.approx(0.1)
    g = scaled_gains(hyd)
    assert g['td_r'] == pytest.approx(sc['speed_scale'] * sc['sigma'] ** 2)
    assert g['e4_rate'] == pytest.approx(sc['sigma'] ** 3)


def scaled_params(name, sigma, S, fn):
    p = paper_params(name)
    U = S * sigma ** 2 / fn  # A per unit of normalised input
    p.update(sigma=sigma, speed_scale=S, f_nominal=fn, f_min=p['f_min'] * fn,
             f_max=p['f_max'] * fn, u_min=p['u_min'] * U, u_max=p['u_max'] * U,
             i_max=p['i_max'] * U, setpoint_max=p['setpoint_max'] * S,
             h=p['h'] / sigma, h0=p['h0'] / sigma)
    if p.get('ineso_bandwidth_max') is not None:
        p['ineso_bandwidth_max'] *= sigma   # 1/s
    return p, U


class Loop:
    """Closed loop x2'' = f u + gamma (exact ZOH), in the units given."""

    def __init__(self, controller, f, gamma, h):
        self.c, self.f, self.gamma, self.h = controller, f, gamma, h
        self.x2 = self.x3 = 0.0

    def step(self, sp):
        i = self.c.update(sp, self.x2, self.h)
        jerk = self.f * i + self.gamma
        self.x2 += self.x3 * self.h + jerk * self.h * self.h / 2
        self.x3 += jerk * self.h
        return i


_FORMS = [(n, 'paper') for n in CONTROLLERS] + [
    (n, 'consistent') for n in CONTROLLERS if n != 'smc_ineso_neso']


@pytest.mark.parametrize('name, form', _FORMS)
def test_rule_is_an_exact_change_of_units_and_reduces_to_the_paper_at_one(name, form):
    """Check the scaling rule for both k4 forms.

    The consistent form (the hydraulic default) is checked at rel 1e-3: it tracks closer, so
    u0 is a difference of nearly equal terms, and in paper units it dithers at period 2 across
    branch points (sat at |s| = phi, the INESO exponent cap) that round-off can switch
    (measured: up to 3.9e-4 relative for some 20 steps, smc_ineso_no_al, 1e-8 elsewhere; a
    unit error would be of order 1). NESO in the consistent form
    is left out: its error hovers at fal's kink |e2| = delta, where round-off switches the
    branch (measured: 1e-2 relative at one step, 2e-7 after).
    """
    sigma, S, fn = 40.0, 3.0, 2.5e5
    has_k4 = 'k4' in CONTROLLERS[name].param_names()
    over = {'k4_form': form} if has_k4 else {}
    rel = 1e-6 if form == 'paper' else 1e-3
    p, U = scaled_params(name, sigma, S, fn)
    p.update(over)
    h = 0.002
    paper = Loop(make_controller(name, over or None, preset='paper'), 1.2, -2.0, h)
    same = Loop(make_controller(name, dict(paper_params(name), **over), preset='paper'), 1.2,
                -2.0, h)
    scaled = Loop(make_controller(name, p, preset='paper'), 1.2 * fn, -2.0 * S * sigma ** 2,
                  h / sigma)
    for k in range(1500):
        sp = 0.0 if k < 50 else 2.0
        i = paper.step(sp)
        # sigma = S = f_nominal = 1 is the paper preset itself: identical
        assert same.step(sp) == i
        # other scales: current x U = S sigma^2 / f_nom, speed x S, time / sigma
        i_s = scaled.step(S * sp)
        assert i_s == pytest.approx(U * i, rel=rel, abs=1e-9 * U)
        c, comp = scaled.c.components, paper.c.components
        assert c['x_d1'] == pytest.approx(S * comp['x_d1'], rel=rel, abs=1e-9)
        assert c['u0'] == pytest.approx(S * sigma ** 2 * comp['u0'], rel=rel, abs=1e-6)
        if not math.isnan(comp['f_hat']):
            assert c['f_hat'] == pytest.approx(fn * comp['f_hat'], rel=rel)
    assert scaled.x2 == pytest.approx(S * paper.x2, rel=1e-6)
    assert paper.x2 == pytest.approx(2.0, abs=0.5)  # and it is on its way (3 s)


def test_smc_ineso_law_is_eq_42_and_45_in_paper_units():
    c = make_controller('smc_ineso', preset='paper')
    prev = None
    y = 0.0
    for k in range(400):
        c.update(3.0, y, 0.002)
        y += 0.002 * (c.components['x_d1'] - y) * 2.0
        comp = c.components
        if prev is not None:
            s = comp['e'] + comp['e_int'] + comp['e_dot']                  # Eq. 29
            assert comp['s'] == pytest.approx(s)
            u0 = (exponential_power_reaching(s, 0.5, 0.5, 0.5, 1 / 3, 0.5)   # Eq. 42
                  + comp['e_dot'] + comp['e'] + comp['x_d1_ddot'] + prev['e4_hat'])
            assert comp['u0'] == pytest.approx(u0)
            u = (u0 - comp['x4_hat']) / (0.8 * prev['f_hat'])                # Eq. 45
            assert comp['u'] == pytest.approx(min(max(u, -20.0), 20.0))
        prev = comp


def test_prl_law_is_eq_51_in_paper_units():
    c = make_controller('smc_ineso_prl', preset='paper')
    c.update(1.0, 0.0, 0.002)
    e4_prev = c.components['e4_hat']
    c.update(1.0, 0.01, 0.002)
    comp = c.components
    s = comp['e'] + comp['e_int'] + comp['e_dot']
    u0 = (power_reaching(s, 0.5, 0.5) + comp['e_dot'] + comp['e'] + comp['x_d1_ddot']
          + e4_prev)
    assert comp['u0'] == pytest.approx(u0)
