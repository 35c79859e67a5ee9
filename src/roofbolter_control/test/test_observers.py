"""Extended state observers (Eq. 14-19, 23) and their discretisation."""

import math

import numpy as np
import pytest

from roofbolter_control.observers import fal
from roofbolter_control.observers import fal_gain
from roofbolter_control.observers import ImprovedLinearESO
from roofbolter_control.observers import ImprovedNESO
from roofbolter_control.observers import ineso_bounds
from roofbolter_control.observers import ineso_gain
from roofbolter_control.observers import ineso_lambda_limit
from roofbolter_control.observers import LinearESO
from roofbolter_control.observers import NonlinearESO
from roofbolter_control.observers import ObserverDivergenceError


def test_fal_is_continuous_at_delta_and_odd():
    delta = 0.1
    for alpha in (1.0, 0.75, 0.5):
        inside = fal(delta, alpha, delta)            # linear branch: delta / delta^(1-a)
        outside = fal(delta * (1 + 1e-12), alpha, delta)
        assert inside == pytest.approx(delta ** alpha)
        assert outside == pytest.approx(inside, rel=1e-9)
        assert fal(-0.3, alpha, delta) == -fal(0.3, alpha, delta)
    assert fal(0.04, 0.5, 0.1) == pytest.approx(0.04 / 0.1 ** 0.5)


def test_fal_gain_is_the_slope_of_eq_19():
    assert fal_gain(0.05, 0.5, 0.1) == pytest.approx(0.1 ** -0.5)
    assert fal_gain(0.4, 0.5, 0.1) == pytest.approx(0.4 ** -0.5)
    assert fal_gain(0.4, 1.0, 0.1) == 1.0


def test_ineso_gain_is_continuous_at_unit_error():
    for k in (1.0, 2.0, 3.0):
        at_one = ineso_gain(1.0, k, -0.75, 0.5)
        assert at_one == pytest.approx(math.exp(k))
        assert ineso_gain(1.0 - 1e-9, k, -0.75, 0.5) == pytest.approx(at_one, rel=1e-6)
        assert ineso_gain(-1.0 - 1e-9, k, -0.75, 0.5) == pytest.approx(at_one, rel=1e-6)


def test_ineso_gain_hand_values_and_bound():
    # |e2| = 0.1 < 1: exp(k 0.1^-0.75) = exp(5.623 k); |e2| = 4: exp(k 4^0.5) = exp(2 k)
    assert ineso_gain(0.1, 1.0, -0.75, 0.5) == pytest.approx(math.exp(0.1 ** -0.75))
    assert ineso_gain(4.0, 1.0, -0.75, 0.5) == pytest.approx(math.exp(2.0))
    assert ineso_gain(1e-6, 1.0, -0.75, 0.5, exponent_max=2.0) == pytest.approx(math.exp(2))


def test_literal_ineso_gain_raises_instead_of_returning_inf():
    with pytest.raises(ObserverDivergenceError):
        ineso_gain(0.0, 1.0, -0.75, 0.5)
    with pytest.raises(ObserverDivergenceError):
        ineso_gain(1e-4, 3.0, -0.75, 0.5)  # exp(3 * 1000) overflows float64


def test_default_lambda_bound_is_the_explicit_euler_limit_or_the_dynamic_range():
    # k = 1, 2, 3, paper units: bandwidth bound 1/h = 500 rad/s -> lambda_max = 500 / 6
    assert ineso_lambda_limit(6.0, 1.0, 2.0, 3.0, 1.0, 0.002) == pytest.approx(1 / 0.012)
    assert ineso_lambda_limit(6.0, 1.0, 2.0, 3.0, 1.0, 0.002, substeps=4) == \
        pytest.approx(4 / 0.012)
    assert ineso_bounds(6.0, 1.0, 2.0, 3.0, 1.0, 0.002) == pytest.approx((6.0, 1 / 0.012, 500.0))
    # hydraulic sigma = 135 1/s: bandwidth bound e * 810 rad/s (above 1/h), lambda_max = e^3,
    # base lowered to e * 810 / e^3 so the gain keeps its range [e, e^3]
    w, lam, wmax = ineso_bounds(6.0, 1.0, 2.0, 3.0, 135.0, 0.002)
    assert wmax == pytest.approx(math.e * 810.0)
    assert lam == pytest.approx(math.exp(3.0))
    assert w == pytest.approx(810.0 / math.e ** 2)
    # explicit bounds are kept; the base obeys the bandwidth bound
    assert ineso_bounds(6.0, 1.0, 2.0, 3.0, 135.0, 0.002, lambda_max=5.0,
                        bandwidth_max=1000.0) == pytest.approx((200.0, 5.0, 1000.0))
    # k3 = 4: the frozen observer is Hurwitz only for lambda < 9: 0.8 of it, given or not
    assert ineso_lambda_limit(6.0, 1.0, 2.0, 4.0, 1.0, 0.002) == pytest.approx(7.2)
    assert ineso_bounds(6.0, 1.0, 2.0, 4.0, 1.0, 0.002, lambda_max=10.0)[1] == pytest.approx(7.2)
    assert ineso_bounds(6.0, 1.0, 2.0, 4.0, 1.0, 0.002, lambda_max=5.0)[1] == 5.0


def test_error_scale_moves_the_minimum_gain_breakpoint():
    # Eq. 17: lambda01 = exp(k1 |e2 / (E S)|^alpha) is smallest (e) at |e2| = E S
    obs = ImprovedNESO(6.0, speed_scale=7.33, error_scale=0.1 / 7.33, sigma=135.0)
    assert obs.gains(0.1)[3] == pytest.approx(math.e)
    assert obs.gains(0.05)[3] == pytest.approx(math.exp(0.5 ** -0.75))
    assert obs.gains(0.4)[3] == pytest.approx(math.exp(2.0))
    assert obs.gains(1e-6)[3] == pytest.approx(math.exp(3.0))      # capped at lambda_max
    assert obs.gains(100.0)[3] == pytest.approx(math.exp(3.0))
    assert obs.gains(0.1)[0] == pytest.approx(3.0 * obs.w_base * math.e)


def test_literal_ineso_observer_flags_divergence_at_zero_error():
    obs = ImprovedNESO(6.0, literal=True)
    with pytest.raises(ObserverDivergenceError):
        obs.update(0.0, 0.0, 0.002)  # e2 = 0 -> lambda = exp(inf)


def test_eq_23_matrix_is_hurwitz_and_p_solves_the_lyapunov_equation():
    a = np.array([[-3.0, 1.0, 0.0], [-3.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    eig = np.linalg.eigvals(a)
    assert np.all(eig.real < 0.0)
    assert np.allclose(eig, -1.0, atol=1e-4)  # (s + 1)^3
    n = 3
    lhs = np.kron(np.eye(n), a.T) + np.kron(a.T, np.eye(n))
    p = np.linalg.solve(lhs, -np.eye(n).reshape(-1, order='F')).reshape(n, n, order='F')
    assert np.allclose(a.T @ p + p @ a, -np.eye(n), atol=1e-12)
    assert np.allclose(p, p.T)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)


def make_observers():
    return {
        'leso': LinearESO(100.0, 600.0, 1000.0),
        'neso': NonlinearESO(100.0, 600.0, 1000.0),
        'ineso': ImprovedNESO(6.0),
        'ileso': ImprovedLinearESO(6.0),
        'leso_euler': LinearESO(100.0, 600.0, 1000.0, method='euler', substeps=2),
    }


@pytest.mark.parametrize('name', sorted(make_observers()))
def test_observer_converges_on_the_reduced_model_with_a_constant_disturbance(name):
    obs = make_observers()[name]
    # u balances gamma (f u + gamma = 0): the speed stays at 2 rad/s, x4 = gamma = -3
    f, gamma, u, h = 1.0, -3.0, 3.0, 0.002
    x2, x3 = 2.0, 0.0
    for _ in range(10000):  # 20 s
        obs.update(x2, f * u, h)
        c = f * u + gamma
        x2 += x3 * h + c * h * h / 2
        x3 += c * h
    assert obs.x4_hat == pytest.approx(gamma, abs=0.02)
    assert obs.x3_hat == pytest.approx(x3, abs=0.02)
    assert obs.x2_hat == pytest.approx(x2, abs=1e-3)


def test_semi_implicit_step_is_stable_far_past_the_explicit_limit():
    # bandwidth 1e5 rad/s at h = 2 ms (w h = 200): explicit Euler diverges, implicit does not
    w = 1e5
    imp = LinearESO(3 * w, 3 * w * w, w ** 3)
    exp_ = LinearESO(3 * w, 3 * w * w, w ** 3, method='euler')
    for _ in range(50):
        imp.update(1.0, 0.0, 0.002)
    assert imp.x2_hat == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ObserverDivergenceError):
        for _ in range(500):
            exp_.update(1.0, 0.0, 0.002)
