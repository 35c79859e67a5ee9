"""Shared fixtures: the nominal plant of the design, and the plant's default scenario.

The nominal plant needs no plant package. The scenario is for the tests of the in-process
runners (batch, noise_sweep, reduced_loop), which move to roofbolter_study.
"""

import pytest

from roofbolter_control.nominal import NominalPlant


@pytest.fixture(scope='session')
def plant_params():
    return NominalPlant.default()


@pytest.fixture(scope='session')
def default_scenario():
    # only the runners' tests (test_noise_sweep, test_adaptation, test_closed_loop) use it; it
    # moves with them to roofbolter_study
    scenario = pytest.importorskip('roofbolter_plant.scenario')
    return scenario.Scenario.load('default')
