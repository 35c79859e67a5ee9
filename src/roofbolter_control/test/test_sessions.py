"""SessionFollower: one plant session followed, the others' inputs held (no ROS)."""

import pytest
from roofbolter_control.sessions import SessionFollower

A, B = 1_000, 2_000            # two plant epochs


def test_the_first_epoch_heard_is_followed_and_a_second_live_one_is_dropped():
    f = SessionFollower(quiet=1.0)
    assert f.measurement(A, 0.0) == (False, [])
    assert f.measurement(B, 0.5) == (True, [])
    assert f.measurement(A, 0.9) == (False, [])
    assert f.measurement(B, 1.8) == (True, [])          # A heard 0.9 s ago: still live
    assert (f.epoch, f.foreign) == (A, 2)


def test_a_second_plants_setpoints_are_held_while_the_followed_one_runs():
    f = SessionFollower()
    f.measurement(A, 0.0)
    assert f.other_input(A, 'A 63.4') is True
    assert f.other_input(B, 'B 67') is False
    assert f.other_input(0, 'user 20') is True           # a request of no session applies
    assert (f.held, f.holding(B)) == (1, 1)


def test_after_quiet_seconds_the_other_epoch_is_followed_with_what_it_published():
    f = SessionFollower(quiet=1.0)
    f.measurement(A, 0.0)
    f.other_input(B, 'B status')
    f.other_input(B, 'B 67')
    assert f.measurement(B, 0.99) == (True, [])
    assert f.measurement(B, 1.0) == (False, ['B status', 'B 67'])
    assert f.holding(B) == 0 and f.epoch == B
    assert f.other_input(A, 'A late') is False           # now the old one is the other


def test_heard_keeps_the_followed_session_live_while_the_caller_held_it():
    f = SessionFollower(quiet=1.0)
    f.measurement(A, 0.0)
    f.heard(5.0)                                       # e.g. a flow-control wait
    assert f.measurement(B, 5.5) == (True, [])
    assert f.measurement(B, 6.0) == (False, [])


def test_before_any_measurement_inputs_apply_and_the_followed_plants_come_back_last():
    f = SessionFollower()
    assert f.other_input(A, 'A 63.4') is True
    assert f.other_input(B, 'B 67') is True              # applied: B's is in force now
    assert f.measurement(A, 0.0) == (False, ['A 63.4'])  # A followed: its own again
    g = SessionFollower()
    g.other_input(B, 'B 67')
    g.other_input(A, 'A 63.4')
    assert g.measurement(A, 0.0) == (False, [])          # A's is the one in force
    assert g.measurement(B, 2.0) == (False, ['B 67'])    # A quiet: B is a restarted plant


def test_held_inputs_are_bounded_per_epoch_and_in_epochs():
    f = SessionFollower(per_epoch=3, epochs=2)
    f.measurement(A, 0.0)
    for k in range(10):
        f.other_input(B, k)
    assert f.holding(B) == 3
    f.other_input(3, 'c')
    f.other_input(4, 'd')                              # B, least recently heard, goes
    assert (f.holding(B), f.holding(3), f.holding(4)) == (0, 1, 1)
    assert f.measurement(B, 9.0) == (False, [])


@pytest.mark.parametrize('kwargs', [{'quiet': 0.0}, {'quiet': float('nan')},
                                    {'per_epoch': 0}, {'epochs': 0}])
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        SessionFollower(**kwargs)
