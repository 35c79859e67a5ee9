"""The one parameter table (params.py): rules, descriptions, ROS descriptors, PARAMETERS.md."""

import math
import os

import pytest

from roofbolter_control import params_doc
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.params import check_value
from roofbolter_control.params import describe
from roofbolter_control.params import param_rule
from roofbolter_control.params import PARAMETERS
from roofbolter_control.params_ros import AUTO
from roofbolter_control.params_ros import core_value
from roofbolter_control.params_ros import DBL_MAX
from roofbolter_control.params_ros import param_descriptor
from roofbolter_control.params_ros import ros_range
from roofbolter_control.params_ros import ros_value
from roofbolter_control.presets import paper_params
from roofbolter_control.registry import CONTROLLERS

PARAMETERS_MD = os.path.join(os.path.dirname(__file__), '..', 'PARAMETERS.md')


def _declared():
    """Every parameter the node declares, with the ROS value it declares it with."""
    values = {}
    for name, cls in CONTROLLERS.items():
        for pname, value in paper_params(name).items():
            values[pname] = ros_value(pname, value)
    return values


def test_every_parameter_a_controller_takes_is_in_the_table_and_nothing_else():
    taken = {p for cls in CONTROLLERS.values() for p in cls.param_names()}
    assert taken == set(PARAMETERS)


@pytest.mark.parametrize('name', sorted(PARAMETERS))
def test_the_declared_descriptor_is_the_cores_rule_with_unit_and_equation(name):
    value = _declared()[name]
    d = param_descriptor(name, value)
    p = PARAMETERS[name]
    assert d.read_only == (name == 'h')
    assert 'Unit: ' in d.description and 'Paper: %s.' % p.equation in d.description
    assert p.rule in d.description
    assert describe(name).split('. ', 1)[1] in d.description
    if not p.numeric:
        assert not d.floating_point_range and not d.integer_range
        return
    lo, hi, lo_open, hi_open, _ = param_rule(name)
    r = (d.integer_range or d.floating_point_range)
    assert len(r) == 1
    r = r[0]
    if p.kind == 'int':
        assert isinstance(value, int) and not d.floating_point_range
        assert (r.from_value, r.to_value, r.step) == (lo, hi, 1)
        return
    assert r.step == 0.0
    # the declared closed interval holds exactly the doubles of the core's interval
    want_lo = AUTO if p.automatic else (
        -DBL_MAX if math.isinf(lo) else math.nextafter(lo, math.inf) if lo_open else lo)
    want_hi = DBL_MAX if math.isinf(hi) else math.nextafter(hi, -math.inf) if hi_open else hi
    assert (r.from_value, r.to_value) == (want_lo, want_hi) == ros_range(name)
    for v in (r.from_value, r.to_value):
        if not (p.automatic and v == AUTO):
            assert check_value(name, v) == v          # the declared ends are valid in the core
    for v in (math.nextafter(r.from_value, -math.inf), math.nextafter(r.to_value, math.inf)):
        if math.isfinite(v) and not (p.automatic and v < AUTO):
            with pytest.raises(ControllerParameterError, match=name):
                check_value(name, v)                  # the next double outside is not


def test_the_automatic_bounds_are_0_in_ros_and_none_in_the_core():
    for name in ('lambda_max', 'ineso_bandwidth_max'):
        assert ros_value(name, None) == AUTO == 0.0
        assert core_value(name, 0.0) is None
        assert check_value(name, None) is None
        assert core_value(name, 2.0) == 2.0
    substeps = ros_value('observer_substeps', 3.0)
    assert substeps == 3 and isinstance(substeps, int)


def test_options_are_not_gains_and_have_no_range():
    for name in ('observer_method', 'literal_td', 'anti_windup', 'adaptation_form', 'k4_form',
                 'literal_ineso', 'literal_reaching'):
        p = PARAMETERS[name]
        assert p.kind in ('bool', 'choice') and p.unit == '-'
        assert 'Unit: none (option)' in describe(name)
        assert param_rule(name) is None
    with pytest.raises(ControllerParameterError, match='observer_method must be one of'):
        check_value('observer_method', 'rk4')
    with pytest.raises(ControllerParameterError, match='anti_windup must be true or false'):
        check_value('anti_windup', 1)


def test_check_value_states_the_rule():
    assert check_value('k4', 0.5) == 0.5
    assert check_value('observer_substeps', 4.0) == 4
    with pytest.raises(ControllerParameterError, match=r'^k4 must be in \(0, 1\), got 1.0$'):
        check_value('k4', 1)
    with pytest.raises(ControllerParameterError, match='must be an integer'):
        check_value('observer_substeps', 2.5)
    with pytest.raises(ControllerParameterError, match='unknown parameter'):
        describe('no_such_gain')


def test_parameters_md_is_the_text_generated_from_the_table():
    with open(PARAMETERS_MD, encoding='utf-8') as f:
        assert f.read() == params_doc.markdown()
    assert params_doc.main(['--check', PARAMETERS_MD]) == 0


def test_params_doc_check_fails_on_a_stale_file(tmp_path, capsys):
    stale = tmp_path / 'PARAMETERS.md'
    stale.write_text(params_doc.markdown().replace('| `k4` |', '| `k4x` |'))
    assert params_doc.main(['--check', str(stale)]) == 1
    assert 'differs' in capsys.readouterr().err
    assert params_doc.main(['--check', str(tmp_path / 'missing.md')]) == 2
