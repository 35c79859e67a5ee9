"""Tests of roofbolter_plant.admission: which commands the plant applies, watchdog, counters."""

import math

from hypothesis import given
from hypothesis import settings
from hypothesis import strategies as st
import pytest
from roofbolter_plant.admission import CommandGate
from roofbolter_plant.admission import Counters
from roofbolter_plant.scenario import Scenario
from roofbolter_plant.session import PlantSession
from roofbolter_plant.session import SAFE_CURRENT

EPOCH = 1_700_000_000_000_000_000
N = 5
QUIET = 20


@pytest.fixture(scope='module')
def scenario():
    return Scenario.load('step')


def gate(scenario, lockstep, n=N, quiet=QUIET):
    return CommandGate(PlantSession(scenario), EPOCH, lockstep, n, quiet)


def run_ticks(g, count):
    """Integrate ``count`` real-time steps; return the currents applied (A)."""
    applied = []
    for _ in range(count):
        current = g.tick()
        g.session.apply(current)
        applied.append(current)
    return applied


def kinds(g):
    return [n.kind for n in g.notices()]


# -- lockstep ----------------------------------------------------------------------------------

def test_lockstep_admits_only_the_current_step_of_the_current_epoch(scenario):
    g = gate(scenario, lockstep=True)
    assert g.receive(EPOCH, 0, 0.5).admitted
    g.session.apply(0.5)
    for epoch, step in ((EPOCH, 0), (EPOCH, 2), (EPOCH, 2**64 - 1), (EPOCH + 1, 1), (0, 1)):
        verdict = g.receive(epoch, step, 0.5)
        assert (verdict.status, verdict.current) == ('stale', SAFE_CURRENT)
    assert g.counters == Counters(stale=5)
    assert g.receive(EPOCH, 1, 0.5).status == 'ok'


def test_lockstep_counts_rejected_and_saturated_messages(scenario):
    g = gate(scenario, lockstep=True)
    p = scenario.params
    verdicts = []
    for current in (math.nan, 5.0, -math.inf, 0.3):
        verdicts.append(g.receive(EPOCH, g.session.k, current))
        g.session.apply(verdicts[-1].current)
        g.stepped()
    assert [(v.status, v.current) for v in verdicts] == [
        ('rejected', SAFE_CURRENT), ('saturated', p.i_max), ('rejected', SAFE_CURRENT),
        ('ok', 0.3)]
    assert g.counters == Counters(rejected=2, saturated=1)


def test_lockstep_warns_once_per_episode_of_stale_commands(scenario):
    g = gate(scenario, lockstep=True, quiet=3)
    for _ in range(10):
        g.receive(EPOCH - 1, 0, 0.5)
    assert kinds(g) == ['stale']
    for _ in range(2):
        g.receive(EPOCH, g.session.k, 0.5)
        g.session.apply(0.5)
        g.stepped()
    g.receive(EPOCH - 1, 0, 0.5)          # 2 quiet steps < 3: the same episode
    assert kinds(g) == []
    for _ in range(3):
        g.receive(EPOCH, g.session.k, 0.5)
        g.session.apply(0.5)
        g.stepped()
    g.receive(EPOCH - 1, 0, 0.5)          # after 3 quiet steps: a new episode
    assert kinds(g) == ['stale']
    assert g.counters.stale == 12


# -- real time: admission --------------------------------------------------------------------

def test_realtime_admits_a_command_answering_one_of_the_last_n_steps(scenario):
    g = gate(scenario, lockstep=False)
    run_ticks(g, 10)                       # k = 10
    assert [g.receive(EPOCH, s, 0.5).status for s in (4, 5, 11, 2**64 - 1)] == ['stale'] * 4
    assert g.receive(EPOCH + 1, 10, 0.5).status == 'stale'
    assert g.counters.stale == 5
    verdict = g.receive(EPOCH, 6, 0.5)    # k - N < 6: admitted, late
    assert (verdict.status, verdict.late) == ('ok', True)
    assert g.receive(EPOCH, 8, 0.6).late
    assert g.receive(EPOCH, 7, 0.7).status == 'stale'   # older than the command held
    assert not g.receive(EPOCH, 10, 0.8).late
    assert g.counters == Counters(late=2, missing=10, stale=6, timeouts=1)
    assert run_ticks(g, 1) == [0.8]


def test_commands_queued_while_the_controller_was_stopped_are_not_applied(scenario):
    # the controller answered up to step 99, then was stopped while the plant ran on to step
    # 600; its queued answers to steps 100..599 arrive at once after SIGCONT
    g = gate(scenario, lockstep=False)
    for k in range(100):
        g.receive(EPOCH, k, 0.5)
        run_ticks(g, 1)
    applied = run_ticks(g, 500)
    assert applied[:N - 1] == [0.5] * (N - 1)
    assert set(applied[N - 1:]) == {SAFE_CURRENT}
    assert g.counters.timeouts == 1
    verdicts = [g.receive(EPOCH, k, 0.9) for k in range(100, 600)]
    assert [v.status for v in verdicts] == ['stale'] * (500 - N + 1) + ['ok'] * (N - 1)
    assert g.counters.stale == 500 - N + 1
    assert g.counters.late == N - 1


def test_stale_commands_do_not_feed_the_watchdog(scenario):
    g = gate(scenario, lockstep=False)
    g.receive(EPOCH, 0, 0.5)
    applied = []
    for _ in range(20):
        g.receive(EPOCH, 0, 0.5)            # keeps answering step 0 only
        g.receive(EPOCH - 1, g.session.k, 0.5)   # the right step of another epoch
        applied += run_ticks(g, 1)
    assert applied == [0.5] * N + [SAFE_CURRENT] * (20 - N)
    assert g.valve_closed and g.counters.timeouts == 1


# -- real time: watchdog and episodes ----------------------------------------------------------

def test_valve_stays_closed_until_the_first_command_and_times_out_after_n_steps(scenario):
    g = gate(scenario, lockstep=False)
    assert run_ticks(g, N) == [SAFE_CURRENT] * N
    assert g.counters.timeouts == 0 and kinds(g) == []
    run_ticks(g, 1)
    assert g.counters.timeouts == 1 and kinds(g) == ['timeout']
    run_ticks(g, 50)
    assert g.counters.timeouts == 1 and kinds(g) == []
    assert g.counters.missing == N + 51


def test_repeated_timeouts_in_one_episode_are_counted_and_warned_once(scenario):
    g = gate(scenario, lockstep=False, quiet=QUIET)
    g.receive(EPOCH, 0, 0.5)
    notices = []
    for _ in range(4):                     # answer, then 2 N steps of silence, 4 times
        g.receive(EPOCH, g.session.k, 0.5)
        run_ticks(g, 2 * N)
        notices += g.notices()
    assert g.counters.timeouts == 4
    assert [n.kind for n in notices] == ['timeout']
    for _ in range(QUIET):                 # a quiet second: the episode ends, one summary
        g.receive(EPOCH, g.session.k, 0.5)
        run_ticks(g, 1)
    resumed = g.notices()
    assert [(n.kind, n.count) for n in resumed] == [('resumed', 4)]


def test_a_nan_command_does_not_reopen_the_valve_and_is_counted_once(scenario):
    g = gate(scenario, lockstep=False)
    g.receive(EPOCH, 0, 0.5)
    run_ticks(g, 3 * N)
    assert g.valve_closed
    g.notices()
    assert g.receive(EPOCH, g.session.k, math.nan).status == 'rejected'
    assert run_ticks(g, 3) == [SAFE_CURRENT] * 3
    assert g.valve_closed
    assert [n.kind for n in g.notices()] == ['rejected']
    assert g.counters.rejected == 1
    # NaN answers do not feed the watchdog: the valve is closed by time-out, not reopened
    for _ in range(3 * N):
        g.receive(EPOCH, g.session.k, math.inf)
        run_ticks(g, 1)
    assert g.counters.timeouts == 1 and g.counters.rejected == 1 + 3 * N
    assert g.receive(EPOCH, g.session.k, 0.4).status == 'ok'
    assert run_ticks(g, 1) == [0.4] and not g.valve_closed


def test_a_saturated_command_held_for_several_steps_is_counted_once(scenario):
    g = gate(scenario, lockstep=False)
    g.receive(EPOCH, 0, 7.0)
    assert run_ticks(g, 3) == [scenario.params.i_max] * 3
    assert g.counters == Counters(saturated=1, missing=2)


def test_a_restarted_plant_admits_only_its_own_epoch(scenario):
    old = gate(scenario, lockstep=False)
    old.receive(EPOCH, 0, 0.5)
    run_ticks(old, 700)
    new = CommandGate(PlantSession(scenario), EPOCH + 1, False, N, QUIET)
    assert new.receive(EPOCH, 700, 0.5).status == 'stale'     # the old session's numbering
    assert new.receive(EPOCH + 1, 0, 0.6).status == 'ok'
    assert run_ticks(new, 1) == [0.6]


def test_timeout_periods_must_be_positive(scenario):
    with pytest.raises(ValueError, match='>= 1'):
        gate(scenario, lockstep=False, n=0)
    g = gate(scenario, lockstep=False)
    with pytest.raises(ValueError, match='>= 1'):
        g.set_timeout_periods(0)
    with pytest.raises(RuntimeError, match='real-time'):
        gate(scenario, lockstep=True).tick()


_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
_steps = st.one_of(st.integers(0, 2**64 - 1), st.integers(0, 40))
_events = st.lists(st.one_of(
    st.tuples(st.just('cmd'), st.sampled_from([EPOCH, EPOCH + 1, 0]), _steps, _floats),
    st.tuples(st.just('tick'))), max_size=80)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(_events, st.booleans())
def test_any_command_sequence_keeps_the_plant_finite_and_the_counts_consistent(
        scenario, events, lockstep):
    g = gate(scenario, lockstep=lockstep)
    received = 0
    for event in events:
        if event[0] == 'cmd':
            received += 1
            verdict = g.receive(*event[1:])
            assert math.isfinite(verdict.current)
            if lockstep and verdict.admitted:
                g.session.apply(verdict.current)
                g.stepped()
        elif not lockstep:
            current = g.tick()
            p = scenario.params
            assert p.i_min <= current <= p.i_max
            g.session.apply(current)
        g.notices()
    c = g.counters
    admitted = received - c.stale
    assert c.rejected + c.saturated <= admitted and c.late <= admitted
    plant = g.session.plant
    assert all(math.isfinite(v) for v in (plant.speed, plant.angle, plant.load_pressure,
                                          g.session.measured))
