"""Shared fixtures of the roofbolter_study tests: the plant's parameters, its default scenario."""

import pytest


@pytest.fixture(scope='session')
def plant_params():
    """Return the plant package's default hydraulic parameters (config/hydraulics.yaml)."""
    from roofbolter_plant.hydraulics import load_params
    return load_params()


@pytest.fixture(scope='session')
def default_scenario():
    """Return the packaged scenario ``default``."""
    from roofbolter_plant.scenario import Scenario
    return Scenario.load('default')
