"""Loss-of-control monitor and the INESO design limit (roofbolter_control.health), no ROS."""

import math

import pytest

from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.factory import make_controller
from roofbolter_control.health import ERROR
from roofbolter_control.health import HealthBounds
from roofbolter_control.health import ineso_k1_limit
from roofbolter_control.health import ineso_min_bandwidth
from roofbolter_control.health import LossOfControlMonitor
from roofbolter_control.health import MIN_BANDWIDTH_RATIO
from roofbolter_control.health import OK
from roofbolter_control.health import WARN
from roofbolter_control.params_ros import ros_range
from roofbolter_control.stepper import Stepper

H = 0.002
H_NS = 2_000_000
SPEED_MAX = 73.3
BOUNDS = HealthBounds(speed=100.0, acceleration=1e4, disturbance=1e6, gain=20.0,
                      error_band=5.0, saturation_time=0.5, window=1.0, hold=1.0)


def steps(mon, n, **kw):
    return [mon.update(H, **kw) for _ in range(n)]


def test_bounds_are_derived_from_the_design_plant_ranges():
    p = make_controller('smc_ineso').params
    b = HealthBounds.from_params(p, gain=7.0)
    u = max(p['u_max'], -p['u_min'])
    assert b.speed == 10.0 * p['setpoint_max']
    assert b.acceleration == 10.0 * p['setpoint_max'] * p['sigma']
    assert b.disturbance == 10.0 * p['f_max'] * u
    assert (b.gain, b.error_band) == (7.0, p['speed_scale'])


def test_healthy_steps_are_ok_and_count_nothing():
    mon = LossOfControlMonitor(BOUNDS)
    out = steps(mon, 1000, error=1.0, saturated=False, x2_hat=50.0, x3_hat=9999.0,
                x4_hat=-9.9e5, gain=20.0)
    assert all(v.level == OK and not v.lost for v in out)
    assert mon.lost_control == 0 and mon.saturation_share == 0.0


@pytest.mark.parametrize('field, value', [
    ('x2_hat', 100.0001), ('x3_hat', -1.0001e4), ('x4_hat', 1.01e6), ('gain', 20.001),
    ('x3_hat', math.nan), ('x4_hat', math.inf), ('gain', math.nan), ('error', math.nan)])
def test_an_observer_state_or_gain_beyond_its_bound_or_not_finite_is_a_loss_of_control(
        field, value):
    mon = LossOfControlMonitor(BOUNDS)
    kw = {'error': 0.0, 'saturated': False, 'x2_hat': 0.0, 'x3_hat': 0.0, 'x4_hat': 0.0,
          'gain': 1.0}
    assert mon.update(H, **kw).level == OK
    kw[field] = value
    v = mon.update(H, **kw)
    assert v.lost and v.level == ERROR and mon.lost_control == 1
    assert {'error': '|e|', 'gain': 'gain'}.get(field, field) in v.reason
    assert mon.observer_health != 'ok' or field == 'error'
    # ERROR holds for `hold` s (500 steps of 2 ms), then back to OK (the count stays)
    kw[field] = 0.0
    after = steps(mon, 600, **kw)
    assert [v.level for v in after[:498]] == [ERROR] * 498
    assert [v.level for v in after[501:]] == [OK] * 99
    assert mon.lost_control == 1 and mon.observer_health == 'ok'


def test_the_bounds_themselves_are_inside():
    mon = LossOfControlMonitor(BOUNDS)
    v = mon.update(H, error=1e9, saturated=False, x2_hat=-100.0, x3_hat=1e4, x4_hat=-1e6,
                   gain=20.0)
    assert not v.lost and mon.lost_control == 0


def test_sustained_saturation_with_a_growing_large_error_is_a_loss_of_control():
    mon = LossOfControlMonitor(BOUNDS)
    # 0.5 s = 250 steps saturated while |e| grows from 6 rad/s: lost at the 250th
    out = [mon.update(H, error=6.0 + 0.01 * k, saturated=True) for k in range(300)]
    lost = [k for k, v in enumerate(out) if v.lost]
    assert lost == [249]
    assert 'saturated' in out[249].reason and mon.lost_control == 1


@pytest.mark.parametrize('errors', [
    [20.0 - 0.01 * k for k in range(400)],        # saturated but the error shrinks
    [4.0 + 0.001 * k for k in range(400)],        # grows, but stays inside the band (5 rad/s)
])
def test_saturation_that_is_not_losing_the_reference_is_no_loss_of_control(errors):
    mon = LossOfControlMonitor(BOUNDS)
    out = [mon.update(H, error=e, saturated=True) for e in errors]
    assert not any(v.lost for v in out) and mon.lost_control == 0
    assert out[-1].level == WARN and 'saturated' in out[-1].reason   # saturated 100 % of 0.8 s


def test_a_break_in_the_saturation_restarts_its_timer():
    mon = LossOfControlMonitor(BOUNDS)
    out = []
    for k in range(1000):
        out.append(mon.update(H, error=6.0 + 0.01 * k, saturated=k % 200 != 199))
    assert mon.lost_control == 0 and not any(v.lost for v in out)


def test_a_large_averaged_error_warns():
    mon = LossOfControlMonitor(BOUNDS)
    out = steps(mon, 1000, error=-6.0, saturated=False)
    assert out[0].level == OK and out[-1].level == WARN and 'tracking error' in out[-1].reason
    assert mon.error == pytest.approx(6.0 * (1.0 - math.exp(-1000 * H)), rel=1e-9)
    assert mon.lost_control == 0


def test_an_error_that_stays_large_for_error_time_is_a_loss_of_control():
    mon = LossOfControlMonitor(BOUNDS)
    out = steps(mon, 2500, error=6.0, saturated=False)
    # the average 6 (1 - exp(-t / 1 s)) passes 5 rad/s at t = ln 6 = 1.792 s (step 895), then
    # 2 s = 1000 steps beyond it
    lost = [k for k, v in enumerate(out) if v.lost]
    assert len(lost) == 1 and 1890 <= lost[0] <= 1900, lost
    assert 'averaged |e|' in out[lost[0]].reason and mon.cause == 'tracking'


def test_a_failed_step_is_an_error_for_hold_seconds_without_a_loss_count():
    mon = LossOfControlMonitor(BOUNDS)
    mon.failed('the controller could not complete a step')
    assert mon.last.level == ERROR and mon.lost_control == 0
    out = steps(mon, 600, error=0.0, saturated=False)
    assert out[0].level == ERROR and out[-1].level == OK


# -- the design limit of k1 (declared range) ---------------------------------------------------

def test_the_k1_limit_is_where_the_ineso_minimum_bandwidth_reaches_half_sigma():
    p = make_controller('smc_ineso').params
    limit = ineso_k1_limit(p)
    need = MIN_BANDWIDTH_RATIO * p['sigma']
    assert limit == pytest.approx(2.485, abs=1e-3)
    assert ineso_min_bandwidth(p, limit) >= need > ineso_min_bandwidth(p, limit + 1e-6)
    # the bandwidth falls with k1 over the whole declared interval [1, 100]
    grid = [1.0 + 0.05 * i for i in range(1981)]
    bw = [ineso_min_bandwidth(p, k) for k in grid]
    assert all(a >= b for a, b in zip(bw, bw[1:]))
    assert ros_range('k1', p) == (1.0, limit)
    assert ros_range('k1') == (1.0, 100.0)


def test_k1_5_is_refused_with_the_bound_in_the_message():
    with pytest.raises(ControllerParameterError, match=r'k1 = 5.0 is beyond the design limit '
                       r'k1 <= 2\.485 .* h = 0\.002 s'):
        make_controller('smc_ineso', {'k1': 5.0})
    c = make_controller('smc_ineso')
    with pytest.raises(ControllerParameterError, match=r'k1 <= 2\.485'):
        c.set_params(k1=5.0)
    assert c.params['k1'] == 1.0
    # a change of another parameter that would put k1 beyond its limit is refused too
    c.set_params(k1=2.4)
    with pytest.raises(ControllerParameterError, match='design limit'):
        c.set_params(w01=4.0)


def test_the_paper_preset_has_no_k1_limit_inside_its_interval():
    p = make_controller('smc_ineso', preset='paper').params
    assert ineso_k1_limit(p) == 100.0
    make_controller('smc_ineso', {'k1': 100.0}, preset='paper')


def test_a_loss_of_control_resets_the_core_holds_the_current_and_is_counted():
    ctrl = make_controller('smc_ineso')
    log = []
    st = Stepper(ctrl, SPEED_MAX, log=lambda level, text: log.append((level, text)))
    st.setpoint(0, 60.0)
    # plausible values each (within 10 x the range), impossible as a sequence: the observer's
    # acceleration estimate leaves its bound 10 setpoint_max sigma
    speeds = [0.0, 1.0, 2.0, 700.0, -700.0, 700.0, 3.0, 4.0]
    answers, before = [], []
    for k, y in enumerate(speeds):
        before.append(ctrl.current)
        answers.append(st.measurement(1, k, k * H_NS, y))
    c = st.counters
    held = [k for k, a in enumerate(answers) if a.kind == 'held']
    assert held and c['lost_control'] == len(held) == c['diverged'] == ctrl.divergences
    assert all(answers[k].current == before[k] for k in held)
    assert c['measurements'] == sum(c[k] for k in ('updates', 'rejected', 'diverged',
                                                   'repeats', 'stale', 'jumps', 'refused'))
    assert answers[-1].kind == 'update'            # it restarted from the next measurement
    errors = [t for lv, t in log if lv == 'error' and 'loss of control' in t]
    # once per episode (an update in between ends one)
    assert 1 <= len(errors) <= len(held) and 'x3_hat' in errors[0] and 'bound' in errors[0]
    assert st.monitor.lost_control == c['lost_control'] and st.monitor.last.level == ERROR
