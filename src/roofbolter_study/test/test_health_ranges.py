"""The loss-of-control monitor across the declared gain ranges, on the simulated machine.

Each SMC-INESO gain at an end of its declared range (or the nearest double inside an open
end) runs 6 s of the default scenario in process (the node's step logic, the hydraulic plant):
a run that tracks is never flagged, the one that loses the reference (tau1 = 1000: u clipped
99 % of the time) is, and no component of a term the controller has is ever NaN.
"""

import math

import numpy as np
import pytest

from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.factory import make_controller
from roofbolter_control.health import ineso_k1_limit
from roofbolter_plant.scenario import Scenario
from roofbolter_study.batch import indices
from roofbolter_study.batch import run_in_process

TINY = 5e-324                      # the nearest double inside an open end at 0
BELOW_1 = math.nextafter(1.0, 0.0)
DBL_MAX = 1.7976931348623157e308
SIGNALS = ('x_d1', 'y', 'e', 'e_dot', 's', 'x2_hat', 'x3_hat', 'x4_hat', 'e4_hat', 'f_hat',
           'u0')


@pytest.fixture(scope='module')
def scenario():
    return Scenario.load('default').replace(duration=6.0)


def _limit():
    return ineso_k1_limit(make_controller('smc_ineso').params)


TRACKED = [{}, {'k1': 1.0}, {'k1': 'limit'}, {'alpha2': 1e12}, {'alpha2': DBL_MAX},
           {'alpha2': TINY}, {'alpha1': -1e12}, {'alpha1': -TINY}, {'k2': TINY},
           {'k2': 100.0}, {'k3': TINY}, {'k3': 100.0}, {'w01': math.nextafter(1.0, 2.0)},
           {'w01': 1e3}, {'a': TINY}, {'a': BELOW_1}, {'k4': BELOW_1}]


@pytest.mark.parametrize('change', TRACKED, ids=lambda c: ','.join(
    '%s=%s' % kv for kv in c.items()) or 'preset')
def test_a_run_that_tracks_at_an_end_of_a_declared_range_is_never_flagged(scenario, change):
    change = {k: (_limit() * (1 - 1e-9) if v == 'limit' else v) for k, v in change.items()}
    r = run_in_process('smc_ineso', scenario, params=change, signals=SIGNALS)
    c = r['counters']
    assert c['lost_control'] == 0 and c['diverged'] == 0
    assert c['updates'] == c['measurements'] == scenario.total_steps + 1
    assert indices(r)['MEAE'] < 7.33                      # within the speed scale S
    for key in SIGNALS + ('observer_gain', 'u', 'current'):
        assert np.all(np.isfinite(r[key])), key


def test_a_run_that_loses_the_reference_is_caught_and_counted(scenario):
    r = run_in_process('smc_ineso', scenario, params={'tau1': 1e3}, signals=SIGNALS)
    c = r['counters']
    assert c['lost_control'] >= 1 and c['diverged'] == c['lost_control']
    assert 'saturated' in r['divergence']
    for key in SIGNALS + ('observer_gain', 'u', 'current'):
        assert np.all(np.isfinite(r[key])), key


@pytest.mark.parametrize('change, why', [
    ({'observer_method': 'euler'}, 'x3_hat'),                 # explicit observer, w h = 4.4
    ({'observer_method': 'euler', 'observer_substeps': 5}, 'averaged |e|')])
def test_an_explicit_observer_that_loses_the_plant_is_caught(scenario, change, why):
    r = run_in_process('smc_ineso', scenario, params=change, signals=SIGNALS)
    c = r['counters']
    assert c['lost_control'] >= 1 and why in r['divergence']
    for key in SIGNALS + ('observer_gain', 'u', 'current'):
        assert np.all(np.isfinite(r[key])), key


@pytest.mark.parametrize('k1', [5.0, 'above'])
def test_k1_beyond_the_design_limit_never_runs(scenario, k1):
    k1 = _limit() * (1 + 1e-6) if k1 == 'above' else k1
    with pytest.raises(ControllerParameterError, match=r'k1 <= 2\.485'):
        run_in_process('smc_ineso', scenario, params={'k1': k1})
