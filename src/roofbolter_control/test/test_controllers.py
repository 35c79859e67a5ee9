"""Controller API.

Registry, validation, dt handling, input rejection, components, limits, bumpless set_params.
"""

import math
import os
import re

from eq11 import TripleIntegrator
from hypothesis import given
from hypothesis import settings
from hypothesis import strategies as hst
import pytest

from roofbolter_control.base import COMPONENT_KEYS
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.errors import UnknownControllerError
from roofbolter_control.factory import make_controller
from roofbolter_control.params import param_rule
from roofbolter_control.registry import controller_class
from roofbolter_control.registry import CONTROLLERS

MSG = os.path.join(os.path.dirname(__file__), '..', '..', 'roofbolter_msgs', 'msg',
                   'ControllerState.msg')
NAMES = list(CONTROLLERS)


def paper(name, **kw):
    return make_controller(name, kw or None, preset='paper')


def test_registry_has_the_nine_controllers():
    assert NAMES == ['smc_ineso', 'smc_ineso_lss', 'smc_ineso_prl', 'smc_ineso_leso',
                     'smc_ineso_neso', 'smc_ineso_no_al', 'asmc', 'adrc', 'pd_ileso']


def test_unknown_name_lists_the_valid_names():
    with pytest.raises(UnknownControllerError) as info:
        make_controller('pid', preset='paper')
    text = str(info.value)
    assert "'pid'" in text
    for name in NAMES:
        assert name in text


@pytest.mark.parametrize('name, params, message', [
    ('smc_ineso', {'k4': 1.2}, 'k4 must be in (0, 1), got 1.2'),
    ('smc_ineso', {'w01': 0.9}, 'w01 must be > 1, got 0.9'),
    ('smc_ineso', {'a': 1.0}, 'a must be in (0, 1), got 1.0'),
    ('smc_ineso', {'b': 0.0}, 'b must be in (0, 1), got 0.0'),
    ('smc_ineso', {'phi': 1.5}, 'phi must be in (0, 1), got 1.5'),
    ('smc_ineso', {'tau1': -0.5}, 'tau1 must be > 0, got -0.5'),
    ('smc_ineso', {'tau2': 0.0}, 'tau2 must be > 0, got 0.0'),
    ('adrc', {'r': 0.0}, 'r must be > 0, got 0.0'),
    ('adrc', {'h0': 0.001}, 'h0 must be > h (Eq. 13), got h0 = 0.001, h = 0.002'),
    ('asmc', {'a21': 2.0}, 'a21 must be in (0, 1), got 2.0'),
    ('smc_ineso', {'k4': math.nan}, 'k4 must be in (0, 1), got nan'),
    ('smc_ineso', {'k4': 'big'}, "k4 must be a number, got 'big'"),
    ('smc_ineso', {'observer_method': 'rk4'}, 'observer_method must be one of'),
])
def test_invalid_parameters_name_the_parameter_and_the_rule(name, params, message):
    with pytest.raises(ControllerParameterError) as info:
        make_controller(name, params, preset='paper')
    assert message in str(info.value)
    assert isinstance(info.value, ValueError)


def test_unknown_parameter_is_rejected_with_the_valid_ones():
    with pytest.raises(ControllerParameterError) as info:
        make_controller('adrc', {'kp': 3.0}, preset='paper')  # kp belongs to pd_ileso
    assert "'kp'" in str(info.value) and 'k31' in str(info.value)


def test_set_params_rejects_bad_values_and_keeps_the_old_ones():
    c = paper('smc_ineso')
    with pytest.raises(ControllerParameterError):
        c.set_params(k4=0.5, w01=0.5)
    assert c.params['k4'] == 0.8 and c.params['w01'] == 6.0


@pytest.mark.parametrize('name', NAMES)
def test_negative_dt_raises_and_zero_dt_returns_the_last_current(name):
    c = paper(name)
    first = c.update(1.0, 0.0, 0.002)
    with pytest.raises(ValueError):
        c.update(1.0, 0.0, -0.002)
    with pytest.raises(ValueError):
        c.update(1.0, 0.0, math.nan)
    before = c.components
    assert c.update(5.0, 3.0, 0.0) == first
    assert c.components == before


@pytest.mark.parametrize('name', NAMES)
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_leave_the_state_untouched(name, bad):
    c = paper(name)
    for k in range(20):
        c.update(1.0, 0.01 * k, 0.002)
    last = c.current
    before = c.components
    assert c.update(1.0, bad, 0.002) == last
    assert c.update(bad, 0.2, 0.002) == last
    assert c.rejected_inputs == 2
    after = c.components
    assert after.keys() == before.keys()
    for k in before:
        assert after[k] == before[k] or (math.isnan(after[k]) and math.isnan(before[k])), k
    twin = paper(name)
    for k in range(20):
        twin.update(1.0, 0.01 * k, 0.002)
    assert c.update(1.0, 0.3, 0.002) == twin.update(1.0, 0.3, 0.002)


def message_fields():
    fields = []
    with open(MSG) as f:
        for line in f:
            line = line.split('#')[0].strip()
            m = re.match(r'^(\w+(?:/\w+)?)\s+(\w+)$', line)
            if m:
                fields.append(m.group(2))
    # besides the signals: what the node adds (the step logic's health: health, diverged,
    # lost_control)
    return [x for x in fields if x not in ('header', 'step', 'algorithm', 'compute_time',
                                           'health', 'diverged', 'lost_control')]


@pytest.mark.parametrize('name', NAMES)
def test_components_match_the_controller_state_message_fields(name):
    if not os.path.exists(MSG):
        pytest.skip('roofbolter_msgs not in the tree')
    c = paper(name)
    c.update(1.0, 0.0, 0.002)
    comp = c.components
    assert list(comp) == message_fields() == list(COMPONENT_KEYS)
    assert isinstance(comp['saturated'], bool)


def test_terms_a_controller_lacks_are_nan():
    lacks = {'adrc': ('s', 'e_int', 'e4_hat', 'f_hat'), 'pd_ileso': ('s', 'e4_hat', 'f_hat'),
             'asmc': ('x4_hat', 'e4_hat'), 'smc_ineso_no_al': ('e4_hat',),
             'smc_ineso_lss': ('e_int',)}
    for name, keys in lacks.items():
        c = paper(name)
        c.update(1.0, 0.0, 0.002)
        for k in keys:
            assert math.isnan(c.components[k]), (name, k)
    c = paper('smc_ineso')
    c.update(1.0, 0.0, 0.002)
    assert not any(isinstance(v, float) and math.isnan(v) for v in c.components.values())


def test_setpoint_is_clamped_and_flagged():
    c = paper('adrc', setpoint_max=2.0)
    c.update(5.0, 0.0, 0.002)
    assert c.setpoint_clamped and c.components['x_d'] == 2.0
    c.update(-5.0, 0.0, 0.002)
    assert c.setpoint_clamped and c.components['x_d'] == -2.0
    c.update(1.0, 0.0, 0.002)
    assert not c.setpoint_clamped


@pytest.mark.parametrize('name', NAMES)
def test_output_limits_hold_and_saturation_is_flagged(name, plant_params):
    c = make_controller(name, plant=plant_params)
    p = c.params
    seen = False
    for k in range(300):
        i = c.update(70.0, 0.0, 0.002)  # far from the setpoint: saturates
        comp = c.components
        assert p['u_min'] <= comp['u'] <= p['u_max']
        assert -p['i_max'] <= i <= p['i_max']
        seen = seen or comp['saturated']
    assert seen


def test_reset_returns_to_the_initial_state():
    c = paper('smc_ineso')
    fresh = c.components
    for k in range(50):
        c.update(1.0, 0.01 * k, 0.002)
    c.reset()
    assert c.components == fresh or all(
        c.components[k] == fresh[k] or (math.isnan(c.components[k]) and math.isnan(fresh[k]))
        for k in fresh)


@pytest.mark.parametrize('name, change', [
    ('smc_ineso', {'k4': 0.6, 'tau1': 0.9, 'w01': 9.0}),
    ('smc_ineso_no_al', {'k4': 0.6, 'tau2': 0.8}),
    ('asmc', {'tau21': 0.9, 'k21': 2.0}),
    ('adrc', {'k31': 9.0, 'k32': 12.0}),
    ('pd_ileso', {'kp': 15.0, 'kd': 8.0}),
])
def test_set_params_is_bumpless(name, change):
    """Check that u does not jump on a gain change.

    The step change of u at the switch is no larger than the twin's (unchanged) step change
    plus 1 % of its level.
    """
    runs = []
    # k4_form 'paper' (preset paper's own): in the consistent form smc_ineso_no_al dithers at
    # period 2 on this loop (mean |du| = 0.028 per step, DEVIATIONS.md 15), which this
    # step-difference criterion cannot tell from a bump; the consistent form's own transfer is
    # tested below
    form = {'k4_form': 'paper'} if 'k4' in controller_class(name).param_names() else {}
    for apply in (False, True):
        c = paper(name, **form)
        plant = TripleIntegrator(f=1.2, gamma=-2.0)
        us = []
        for k in range(3000):
            if apply and k == 2500:
                c.set_params(**change)
            plant.step(c.update(2.0, plant.speed, 0.002), 0.002)
            us.append(c.components['u'])
        runs.append(us)
    twin, changed = runs
    assert changed[2499] == twin[2499]
    jump = abs(changed[2500] - changed[2499])
    assert jump <= abs(twin[2500] - twin[2499]) + 0.01 * abs(twin[2499])
    for key, value in change.items():
        assert c.params[key] == value


def test_k4_change_keeps_the_consistent_observer_prediction():
    # consistent form: the observer is fed k4 f_hat u; a new k4 shifts x4_hat so that the
    # predicted rate k4 f_hat u + x4_hat (rad/s^3) is the same before and after
    c = paper('smc_ineso', k4_form='consistent')
    plant = TripleIntegrator(f=1.2, gamma=-2.0)
    for k in range(400):
        plant.step(c.update(2.0, plant.speed, 0.002), 0.002)
    assert not c.saturated and c.u != 0.0
    before = 0.8 * c.components['f_hat'] * c.u + c.observer.x4_hat
    c.set_params(k4=0.6)
    after = 0.6 * c.components['f_hat'] * c.u + c.observer.x4_hat
    assert after == pytest.approx(before, rel=1e-12)
    assert c.observer.x4_hat != pytest.approx(before - 0.8 * c.components['f_hat'] * c.u)
    assert c.obs_gain == 0.6


def test_k4_form_selects_the_input_the_observer_is_fed():
    # one step from rest with the same inputs: the observers differ exactly by the input
    # gain k4 (consistent) or 1 (paper) times f_hat u of the previous step
    runs = {}
    for form in ('consistent', 'paper'):
        c = paper('smc_ineso', k4_form=form)
        c.update(2.0, 0.0, 0.002)
        u = c.u
        c.update(2.0, 0.0, 0.002)
        runs[form] = (u, c.obs_gain, c.observer.x3_hat)
    assert runs['consistent'][1] == 0.8 and runs['paper'][1] == 1.0
    assert runs['consistent'][0] == runs['paper'][0] != 0.0
    assert runs['consistent'][2] != runs['paper'][2]


def test_set_params_without_bumpless_transfer_would_jump():
    # the reference for the test above: the same gain change applied to a fresh controller
    # state-for-state shows a jump that the transfer removes
    c = paper('adrc')
    for k in range(500):
        c.update(2.0, 1.9, 0.002)
    u_before = c.u_unclipped
    c.set_params(k31=12.0)
    assert c.u_unclipped == pytest.approx(u_before)
    assert c.bias != 0.0


@pytest.mark.parametrize('name', NAMES)
def test_first_measurement_starts_the_reference_and_observer_bumplessly(name):
    c = paper(name)
    c.update(50.0, 50.0, 0.002)
    comp = c.components
    assert comp['x_d1'] == pytest.approx(50.0)
    assert comp['e'] == pytest.approx(0.0, abs=1e-9)
    c.reset(0.0)  # explicit start at 0 rad/s
    c.update(50.0, 50.0, 0.002)
    assert c.components['x_d1'] == pytest.approx(0.0, abs=1e-3)
    with pytest.raises(ValueError):
        c.reset(math.nan)


# -- no input stops the loop; parameters are atomic and follow the one rule table ----------

_EXTREMES = [1e308, -1e308, 1e6, -1e6, 5e-324, -5e-324, 0.0, -0.0, math.nan, math.inf,
             -math.inf, 2 ** 1030]


def _lacks(name):
    c = make_controller(name)
    c.update(1.0, 0.0, 0.002)
    return {k for k, v in c.components.items() if k != 'saturated' and math.isnan(v)}


def _assert_finite(c, lacks):
    for k, v in c.components.items():
        pending = k == 'observer_gain' and c._start_pending     # no gain before the start
        if k != 'saturated' and k not in lacks and not pending:
            assert math.isfinite(v), (k, v)
    assert -c.params['i_max'] <= c.current <= c.params['i_max']


@pytest.mark.parametrize('name', NAMES)
def test_huge_tiny_and_non_finite_inputs_and_dts_never_raise_nor_leave_a_non_finite_state(name):
    c = make_controller(name)
    lacks = _lacks(name)
    for k in range(50):
        c.update(60.0, 0.5 * k, 0.002)
    for y in _EXTREMES:
        for sp in (60.0, y):
            for dt in (0.002, 5e-324, 1e-300, 1.0, 1e300, 0.0):
                c.update(sp, y, dt)
                _assert_finite(c, lacks)
            for dt in (-0.002, -5e-324, math.nan, math.inf, -math.inf):
                with pytest.raises(ValueError):      # the documented rejection of a bad dt
                    c.update(sp, y, dt)
    # and it still controls afterwards
    for k in range(50):
        c.update(60.0, 55.0, 0.002)
    _assert_finite(c, lacks)


@pytest.mark.parametrize('name', NAMES)
def test_a_measurement_of_1e308_is_rejected_and_leaves_the_state_untouched(name):
    c = make_controller(name)
    for k in range(20):
        c.update(60.0, 0.5 * k, 0.002)
    before = c.components
    last = c.current
    assert c.update(60.0, 1e308, 0.002) == last
    assert c.update(60.0, 10.0001 * c.params['setpoint_max'], 0.002) == last
    assert c.rejected_inputs == 2 and c.divergences == 0
    assert str(c.components) == str(before)


def test_the_literal_ineso_failure_resets_the_core_and_holds_the_current_instead_of_raising():
    c = make_controller('smc_ineso', {'literal_ineso': True}, preset='paper')
    assert c.update(1.0, 0.0, 0.002) == 0.0
    assert c.divergences == 1
    assert c.divergence.startswith('ObserverDivergenceError: literal INESO gain')


@pytest.mark.parametrize('name, change, reason', [
    ('smc_ineso', {'k1': 1e6}, 'k1 must be in [1, 100], got 1000000.0'),
    ('smc_ineso', {'sigma': 1e300}, 'sigma rejected: OverflowError'),
    # (with k3 = 100 the Hurwitz cap of observers.ineso_bounds takes lambda_max down to e)
    ('smc_ineso', {'lambda_max': 1e300}, 'lambda_max rejected: OverflowError'),
    ('smc_ineso', {'ineso_bandwidth_max': 1e300}, 'ineso_bandwidth_max rejected: OverflowError'),
    ('smc_ineso', {'ineso_error_scale': 1e-320}, 'ineso_error_scale rejected: they give a '
                                                 'non-finite'),
    ('smc_ineso', {'k4': 0.5, 'w01': 0.5}, 'w01 must be > 1'),
    ('adrc', {'k31': 1e300, 'sigma': 1e10}, 'rejected'),
    ('smc_ineso', {'observer_substeps': 10 ** 9}, 'observer_substeps must be an integer in'),
    ('smc_ineso', {'tau1': 2 ** 1030}, 'tau1 must be finite'),
])
def test_set_params_rejects_with_a_reason_and_changes_nothing(name, change, reason):
    c = make_controller(name)
    for k in range(20):
        c.update(60.0, 0.5 * k, 0.002)
    params = c.params
    state = str(c.components)
    twin = make_controller(name)
    for k in range(20):
        twin.update(60.0, 0.5 * k, 0.002)
    with pytest.raises(ControllerParameterError) as info:
        c.set_params(**change)
    assert reason in str(info.value)
    assert c.params == params and str(c.components) == state
    assert c.update(60.0, 10.0, 0.002) == twin.update(60.0, 10.0, 0.002)


_RELATED = ('h', 'h0', 'f_min', 'f_max', 'neso_alpha1', 'neso_alpha2', 'neso_alpha3',
            'k1')     # k1: the design limit (roofbolter_control.health.check_design)
"""Parameters also bound by a relation to another (Controller._check_relations)."""


def test_every_parameter_is_in_the_table_with_its_unit_and_equation():
    from roofbolter_control.params import describe
    from roofbolter_control.params import PARAMETERS

    for name in NAMES:
        for pname, value in make_controller(name).params.items():
            p = PARAMETERS[pname]
            assert p.unit and p.equation and p.meaning, pname
            assert (p.kind in ('bool', 'choice')) == isinstance(value, (bool, str)), pname
            text = describe(pname)
            assert 'Unit: ' in text and 'Paper: %s.' % p.equation in text, pname
            assert ('Eq.' in p.equation or 'Section' in p.equation
                    or 'not in the paper' in p.equation), pname
            if p.kind in ('bool', 'choice'):             # an option, not a gain
                assert 'Unit: none (option)' in text and 'must be' in p.rule, pname


def test_every_numeric_parameter_has_one_interval_rule_that_validation_applies():
    for name in NAMES:
        c = make_controller(name)
        for pname, value in c.params.items():
            if isinstance(value, (bool, str)) or value is None:
                continue
            lo, hi, lo_open, hi_open, text = param_rule(pname)
            for edge, is_open in ((lo, lo_open), (hi, hi_open)):
                if not math.isfinite(edge) or pname in _RELATED:
                    continue
                try:
                    make_controller(name, {pname: edge})
                    accepted = True
                except ControllerParameterError as err:
                    accepted = False
                    assert pname in str(err)
                if pname != 'lambda_max':
                    assert accepted != is_open, (name, pname, edge)


_values = hst.one_of(hst.floats(allow_nan=True, allow_infinity=True), hst.integers(-10, 10 ** 4),
                     hst.sampled_from([True, False, None, 'x', 'euler', 'implicit', 'literal',
                                       '1e-3', 2 ** 1030, 1e-300, 700.0, 1.0]))


@pytest.mark.parametrize('name', NAMES)
@settings(derandomize=True, max_examples=60, deadline=None)
@given(data=hst.data())
def test_arbitrary_parameter_sets_are_applied_atomically_or_rejected(name, data):
    c = make_controller(name)
    names = sorted(c.params)
    change = data.draw(hst.dictionaries(hst.sampled_from(names), _values, max_size=4))
    for k in range(5):
        c.update(60.0, 10.0 * k, 0.002)
    before, state = c.params, str(c.components)
    try:
        c.set_params(**change)
    except ControllerParameterError:
        assert c.params == before and str(c.components) == state
    try:
        fresh = make_controller(name, change)
    except ControllerParameterError:
        fresh = None
    lacks = _lacks(name)
    for ctrl in (c, fresh):
        if ctrl is None:
            continue
        for k in range(20):
            ctrl.update(60.0, 3.0 * k, ctrl.params['h'])
            _assert_finite(ctrl, lacks)


def test_presets_are_read_as_yaml_1_2(tmp_path):
    from roofbolter_control.presets import load_presets
    from roofbolter_control.presets import PresetError

    f = tmp_path / 'presets.yaml'
    f.write_text('paper:\n  common:\n    h: 1e-3\n    h0: 1e-2\nhydraulic_rule: {a: 1}\n')
    data = load_presets(str(f))
    assert data['paper']['common'] == {'h': 0.001, 'h0': 0.01}
    bad = tmp_path / 'bad.yaml'
    bad.write_bytes(b'\xff\xfe garbage')
    with pytest.raises(PresetError) as info:
        load_presets(str(bad))
    assert str(bad) in str(info.value)
