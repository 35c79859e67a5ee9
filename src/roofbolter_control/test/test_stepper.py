"""Step logic of the controller node (roofbolter_control.stepper), without ROS."""

import math

from hypothesis import given
from hypothesis import settings
from hypothesis import strategies as st_
import pytest

from roofbolter_control.factory import make_controller
from roofbolter_control.registry import CONTROLLERS
from roofbolter_control.stepper import RESYNC
from roofbolter_control.stepper import Stepper

H = 0.002
H_NS = 2_000_000
SPEED_MAX = 73.3
OUTCOMES = ('updates', 'rejected', 'diverged', 'repeats', 'stale', 'jumps', 'refused')


def core(name='smc_ineso', **params):
    return make_controller(name, params or None, preset='hydraulic')


class Log:
    """Collects what the stepper logs."""

    def __init__(self):
        self.lines = []

    def __call__(self, level, text):
        self.lines.append((level, text))

    def count(self, text, level='warn'):
        return sum(text in t for lv, t in self.lines if lv == level)


def stepper(name='smc_ineso', **params):
    log = Log()
    return Stepper(core(name, **params), SPEED_MAX, log=log), log


def run(st, seq, epoch=7):
    """Feed (step, speed) pairs with lockstep stamps; return the answers."""
    return [st.measurement(epoch, k, k * H_NS, y) for k, y in seq]


def assert_counted(st):
    c = st.counters
    assert c['measurements'] == sum(c[k] for k in OUTCOMES), c


def test_a_lockstep_sequence_runs_the_core_with_dt_h_and_the_setpoint_from_its_step():
    st, _ = stepper()
    st.setpoint(0, 40.0)
    st.setpoint(3, 50.0)                       # from step 3 on
    ref = core()
    speeds = [0.0, 1.0, 2.0, 3.0, 4.0]
    got = [a.current for a in run(st, enumerate(speeds))]
    want = [ref.update(40.0 if k < 3 else 50.0, y, H) for k, y in enumerate(speeds)]
    assert got == want
    assert st.controller.components['x_d'] == 50.0
    assert st.counters['updates'] == 5
    assert_counted(st)


def test_a_repeated_step_gets_the_same_current_without_a_second_update():
    st, _ = stepper()
    st.setpoint(0, 40.0)
    first = run(st, [(0, 0.0), (1, 1.0)])
    again = st.measurement(7, 1, H_NS, 1.0)
    assert again.kind == 'repeat' and again.current == first[1].current
    ref = core()
    ref.update(40.0, 0.0, H)
    ref.update(40.0, 1.0, H)
    assert st.measurement(7, 2, 2 * H_NS, 2.0).current == ref.update(40.0, 2.0, H)
    assert st.counters['repeats'] == 1 and st.counters['updates'] == 3
    assert_counted(st)


def test_a_late_setpoint_is_counted_and_applies_at_the_next_step():
    st, log = stepper()
    run(st, [(0, 0.0), (1, 0.0), (2, 0.0)])
    st.setpoint(2, 30.0)                       # step 2 is answered already
    run(st, [(3, 0.0)])
    assert st.controller.components['x_d'] == 30.0
    assert st.counters['late_setpoints'] == 1
    assert log.count('arrived after step 2') == 1


def test_setpoints_outside_the_range_are_clamped_and_warned_once_per_episode():
    st, log = stepper()
    st.setpoint(0, 1e4)
    st.setpoint(0, -5.0)
    assert st.x_d == 0.0
    st.setpoint(0, math.nan)                   # ignored
    assert st.x_d == 0.0
    st.setpoint(0, 20.0)                       # normal input: the episode ends
    st.setpoint(0, 1e4)
    assert st.x_d == SPEED_MAX
    assert st.counters['clamped_setpoints'] == 3 and st.counters['rejected_setpoints'] == 1
    assert log.count('clamped') == 2


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e6,
                                 10 * SPEED_MAX * 1.0001])
def test_a_non_finite_or_implausible_measurement_is_held_and_the_next_dt_spans_it(bad):
    st, log = stepper()
    st.setpoint(0, 40.0)
    a = run(st, [(0, 0.0), (1, 1.0), (2, bad), (3, 3.0)])
    assert a[2].kind == 'held' and a[2].current == a[1].current
    ref = core()
    ref.update(40.0, 0.0, H)
    ref.update(40.0, 1.0, H)
    assert a[3].current == ref.update(40.0, 3.0, 2 * H)   # dt since the last update
    assert st.counters['rejected'] == 1
    assert log.count('last command held') == 1
    assert log.count('resumed', 'info') == 1
    assert_counted(st)


def test_the_plausibility_bound_is_ten_times_the_speed_range_inclusive():
    st, _ = stepper()
    assert st.controller.measurement_max == 10 * SPEED_MAX
    assert run(st, [(0, 10 * SPEED_MAX)])[0].kind == 'update'
    # each end on its own (from +10 to -10 x the range in one step the observer's
    # acceleration estimate leaves its bound: a loss of control, health.py)
    st, _ = stepper()
    assert run(st, [(0, -10 * SPEED_MAX)])[0].kind == 'update'


def test_a_run_of_bad_measurements_is_one_episode_logged_once():
    st, log = stepper()
    run(st, [(0, 0.0)] + [(k, math.nan) for k in range(1, 6)] + [(6, 1.0), (7, math.inf)])
    assert st.counters['rejected'] == 6
    assert log.count('last command held') == 2          # two episodes


def test_a_new_epoch_resets_the_controller_and_drops_the_old_schedule():
    st, log = stepper()
    st.setpoint(0, 40.0)
    run(st, [(k, 10.0 + k) for k in range(5)], epoch=1)
    st.setpoint(100, 60.0)                     # pending in session 1
    run(st, [(5, 15.0)], epoch=1)
    st.setpoint(2, 30.0)                       # arrives after session 1's last step
    a = run(st, [(0, 5.0), (1, 6.0), (2, 7.0)], epoch=2)
    fresh = core()
    want = [fresh.update(40.0, 5.0, H), fresh.update(40.0, 6.0, H), fresh.update(30.0, 7.0, H)]
    assert [x.current for x in a] == want
    assert st.counters['restarts'] == 1
    assert log.count('epoch 1 -> 2') == 1
    run(st, [(100, 7.0)], epoch=2)             # session 1's setpoint for step 100 is gone
    assert st.controller.components['x_d'] == 30.0


def test_step_zero_after_a_later_step_is_a_new_plant_even_with_the_same_epoch():
    st, _ = stepper()
    st.setpoint(0, 40.0)
    run(st, [(k, 1.0) for k in range(10)])
    a = run(st, [(0, 2.0)])
    assert a[0].kind == 'update' and a[0].current == core().update(40.0, 2.0, H)
    assert st.counters['restarts'] == 1


@pytest.mark.parametrize('corrupt', [
    (2 ** 64 - 1, 3 * H_NS),                   # step far ahead
    (3, (2 ** 31 - 1) * 1_000_000_000),        # stamp sec 2^31-1
    (3, 2 * H_NS),                             # stamp does not advance
    (1000, 3 * H_NS),                          # 998 steps in 2 ms
])
def test_one_corrupted_measurement_is_dropped_and_the_correct_ones_follow(corrupt):
    st, log = stepper()
    st.setpoint(0, 40.0)
    twin, _ = stepper()
    twin.setpoint(0, 40.0)
    run(st, [(0, 0.0), (1, 1.0), (2, 2.0)])
    run(twin, [(0, 0.0), (1, 1.0), (2, 2.0)])
    assert st.measurement(7, corrupt[0], corrupt[1], 99.0) is None
    got = run(st, [(k, float(k)) for k in range(3, 8)])
    want = run(twin, [(k, float(k)) for k in range(3, 8)])
    assert got == want
    assert st.counters['stale'] + st.counters['jumps'] == 1
    assert st.counters['restarts'] == 0
    assert_counted(st)


def test_a_stall_of_the_plant_below_the_gap_limit_is_accepted_with_its_dt():
    st, _ = stepper()
    st.setpoint(0, 40.0)
    run(st, [(0, 0.0)])
    a = st.measurement(7, 1, 500_000_000, 1.0)  # 0.5 s late: a stalled real-time plant
    ref = core()
    ref.update(40.0, 0.0, H)
    assert a.current == ref.update(40.0, 1.0, 0.5)


def test_consecutive_in_order_measurements_out_of_sequence_resync_the_controller():
    st, log = stepper()
    st.setpoint(0, 40.0)
    run(st, [(k, 1.0) for k in range(5000, 5010)])
    # a plant restarted without a new epoch and not at step 0 (e.g. a replay from the middle)
    a = run(st, [(k, 2.0) for k in range(100, 100 + RESYNC)])
    assert [x is None for x in a] == [True] * (RESYNC - 1) + [False]
    assert a[-1].current == core().update(40.0, 2.0, H)
    assert st.counters['stale'] == RESYNC - 1 and st.counters['restarts'] == 1
    assert log.count('consecutive measurements out of sequence') == 1
    assert run(st, [(100 + RESYNC, 2.0)])[0].kind == 'update'
    assert_counted(st)


def test_a_period_mismatch_refuses_every_measurement_until_the_period_matches():
    st, log = stepper()
    st.plant_status(5, 0.001)
    assert st.refusing
    assert run(st, [(0, 0.0), (1, 0.0)], epoch=5) == [None, None]
    assert st.counters['refused'] == 2
    errors = [t for lv, t in log.lines if lv == 'error']
    assert len(errors) == 1 and '0.001 s' in errors[0] and 'h = 0.002 s' in errors[0]
    st.plant_status(5, 0.001)                  # the same status again: no new error
    st.plant_status(5, H * (1 + 1e-12))        # equal within 1e-9 relative
    assert not st.refusing
    assert run(st, [(2, 0.0)], epoch=5)[0].kind == 'update'
    st.plant_status(5, math.nan)
    assert st.refusing
    assert_counted(st)


def test_a_step_the_core_cannot_complete_is_held_counted_and_restarts_the_core():
    st, log = stepper('smc_ineso', literal_ineso=True)     # raises at e2 = 0 in the core
    a = run(st, [(0, 0.0), (1, 1.0)])
    assert [x.kind for x in a] == ['held', 'held'] and a[1].current == 0.0
    assert st.counters['diverged'] == 2
    assert log.count('could not complete step 0') == 1
    assert_counted(st)


# -- property tests: arbitrary message sequences into the step logic and the core ----------

_U64 = 2 ** 64 - 1
_floats = st_.one_of(st_.floats(allow_nan=True, allow_infinity=True),
                     st_.floats(-800.0, 800.0), st_.sampled_from([0.0, 5e-324, -1e-300]))
_steps = st_.one_of(st_.integers(0, 40), st_.sampled_from([0, 1, _U64, 2 ** 63, 10 ** 6]))
_stamps = st_.one_of(st_.integers(0, 40).map(lambda k: k * H_NS),
                     st_.integers(-(2 ** 31) * 10 ** 9, (2 ** 31) * 10 ** 9 + 999_999_999))
_epochs = st_.sampled_from([0, 1, 2, _U64])
_messages = st_.lists(st_.one_of(
    st_.tuples(st_.just('m'), _epochs, _steps, _stamps, _floats),
    st_.tuples(st_.just('s'), _steps, _floats),
    st_.tuples(st_.just('p'), _epochs, st_.sampled_from([H, 0.001, math.nan, H * (1 + 1e-12)]))),
    max_size=60)


def _lacks(name):
    c = core(name)
    c.update(1.0, 0.0, H)
    return {k for k, v in c.components.items() if k != 'saturated' and math.isnan(v)}


_LACKS = {name: _lacks(name) for name in CONTROLLERS}


def _finite_state(ctrl, name):
    """Every term the controller has is finite (observer_gain: once it has run since reset)."""
    for k, v in ctrl.components.items():
        if k == 'saturated' or k in _LACKS[name]:
            continue
        if k == 'observer_gain' and ctrl._start_pending:
            continue
        assert math.isfinite(v), (k, v)


@pytest.mark.parametrize('name', list(CONTROLLERS))
@settings(derandomize=True, max_examples=60, deadline=None)
@given(messages=_messages)
def test_no_message_sequence_raises_or_puts_a_non_finite_value_in_state_or_output(name,
                                                                                  messages):
    st, _ = stepper(name)
    ctrl = st.controller
    i_max = ctrl.params['i_max']
    for msg in messages:
        if msg[0] == 'm':
            answer = st.measurement(*msg[1:])
            if answer is not None:
                assert math.isfinite(answer.current) and -i_max <= answer.current <= i_max
        elif msg[0] == 's':
            st.setpoint(*msg[1:])
        else:
            st.plant_status(*msg[1:])
        _finite_state(ctrl, name)
    assert_counted(st)


def test_the_setpoint_range_is_clamped_by_the_cores_one_clamp(monkeypatch):
    from roofbolter_control import base
    from roofbolter_control import stepper as stepper_mod

    calls = []

    def spy(value, low, high):
        calls.append((value, low, high))
        return base.clamp_setpoint(value, low, high)
    monkeypatch.setattr(stepper_mod, 'clamp_setpoint', spy)
    st = Stepper(make_controller('adrc'), SPEED_MAX)
    st.setpoint(0, 100.0)
    assert st.x_d == SPEED_MAX and calls == [(100.0, 0.0, SPEED_MAX)]
    assert st.counters['clamped_setpoints'] == 1
    assert base.clamp_setpoint(-3.0, -2.0, 2.0) == (-2.0, True)
    assert base.clamp_setpoint(1.5, -2.0, 2.0) == (1.5, False)
