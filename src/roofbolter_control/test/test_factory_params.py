"""controller_params and validate_params: the core's parameters and checks, no core built."""

import pytest
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.factory import controller_params
from roofbolter_control.factory import make_controller
from roofbolter_control.factory import validate_params
from roofbolter_control.registry import CONTROLLERS


@pytest.mark.parametrize('name', sorted(CONTROLLERS))
@pytest.mark.parametrize('preset', ['hydraulic', 'paper'])
def test_controller_params_are_the_built_cores_params(name, preset):
    built = make_controller(name, preset=preset).params
    checked = controller_params(name, preset=preset)
    assert checked == built
    assert {k: type(v) for k, v in checked.items()} == {k: type(v) for k, v in built.items()}


@pytest.mark.parametrize('change', [{'k4': 1.0}, {'k1': 1e12}, {'tau1': -3.0}, {'k4': 0.6}])
def test_validate_params_says_what_set_params_says(change):
    core = make_controller('smc_ineso')
    try:
        core.set_params(**change)
        expected = None
    except ControllerParameterError as exc:
        expected = str(exc)
    core = make_controller('smc_ineso')
    try:
        validate_params('smc_ineso', core.params, change)
        got = None
    except ControllerParameterError as exc:
        got = str(exc)
    assert got == expected


def test_an_unknown_parameter_is_refused_as_make_controller_refuses_it():
    with pytest.raises(ControllerParameterError, match="unknown parameter 'zz' for smc_ineso"):
        controller_params('smc_ineso', params={'zz': 1.0})
