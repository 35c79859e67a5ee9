"""The run verdict (roofbolter_ros.verdict) and the policy's request checks: pure, no ROS."""

import math

import pytest
from roofbolter_ros import realtime
from roofbolter_ros import verdict


def _facts(**kw):
    base = {'mode': 'realtime', 'steps': 10000, 'period': 0.002}
    base.update(kw)
    return verdict.Facts(**base)


def test_a_missing_share_above_max_missing_is_degraded_and_at_it_is_not():
    assert verdict.judge(_facts(missing=100, max_missing=0.01)).degraded is False
    v = verdict.judge(_facts(missing=101, max_missing=0.01))
    assert v.degraded and v.word == 'DEGRADED'
    assert v.reasons == ['missing commands 1.010 % of steps > max 1.000 %']
    assert v.summary().startswith('DEGRADED (missing commands 1.010 % of steps > max 1.000 %):')


def test_max_missing_0_degrades_a_real_time_run_with_one_missing_step_only():
    assert not verdict.judge(_facts(missing=0, max_missing=0.0)).degraded
    assert verdict.judge(_facts(missing=1, max_missing=0.0)).degraded


def test_a_lockstep_run_is_never_degraded_by_the_real_time_check():
    v = verdict.judge(_facts(mode='lockstep', missing=0, max_missing=0.0))
    assert not v.degraded and v.summary().startswith('OK: missing 0.000 %')
    # no step before the first: no division by zero, not degraded
    assert not verdict.judge(_facts(steps=0, missing=0, max_missing=0.0)).degraded


def test_the_figures_and_the_longest_gap_are_the_counters_per_step_and_in_seconds():
    v = verdict.judge(_facts(missing=250, late=20, stale=5, timeouts=3, longest_run=200))
    d = v.as_dict()
    assert d['missing_share'] == 0.025 and d['late_share'] == 0.002
    assert d['stale_share'] == 0.0005 and d['timeouts'] == 3
    assert math.isclose(d['longest_gap'], 0.4) and d['longest_missing_run'] == 200
    assert 'longest gap 400.0 ms (200 steps)' in v.summary()


def test_another_check_extends_the_verdict():
    def lost_tracking(facts):
        return 'lost tracking' if facts.extra.get('diverged', 0) > 0 else None

    checks = verdict.CHECKS + [lost_tracking]
    assert not verdict.judge(_facts(), checks).degraded
    v = verdict.judge(_facts(mode='lockstep', extra={'diverged': 1}), checks)
    assert v.degraded and v.reasons == ['lost tracking']


@pytest.mark.parametrize('priority', [-1, 100, 1.5, True, '50'])
def test_a_request_outside_0_99_or_not_an_integer_is_refused(priority):
    with pytest.raises(ValueError, match='realtime_priority'):
        realtime.Request(priority)


def test_priority_0_leaves_the_policy_alone():
    before = realtime.current()
    out = realtime.apply(0)
    assert not out.fifo and out.warnings == [] and realtime.current() == before


def test_the_refusal_line_says_why_and_how_to_allow_it():
    line = realtime.refusal_text(50, 1)
    assert line.startswith('real-time policy refused: SCHED_FIFO priority 50: ')
    for words in ('RLIMIT_RTPRIO is', 'ulimit -r 50', 'rtprio 99',
                  '/etc/security/limits.conf', 'CAP_SYS_NICE',
                  'running on with the default policy'):
        assert words in line
    assert '\n' not in line
