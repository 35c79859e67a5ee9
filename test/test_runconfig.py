"""RunConfig: one typed value per run; its node parameters are what the launcher passed before.

``data/runconfig_node_args.json`` holds the plant's and controller's command lines that the
launcher of main (before RunConfig) built for five sets of arguments (``<PLANT>`` stands for
the plant package's source directory).
"""

import json
import os

import pytest
from roofbolter_analysis import launcher
from roofbolter_control.errors import UnknownControllerError
from roofbolter_plant.errors import ParameterError
from roofbolter_plant.errors import ScenarioError
from roofbolter_plant.scenario import Scenario
from roofbolter_study.runconfig import PresetMismatchError
from roofbolter_study.runconfig import RunConfig

HERE = os.path.dirname(os.path.abspath(__file__))
PLANT = os.path.dirname(os.path.dirname(Scenario.load('step').source))


def _params(args):
    """Return {name: value} of the ``-p name:=value`` of ``args``; no name twice."""
    assert args[0] == '--ros-args'
    out = {}
    for flag, item in zip(args[1::2], args[2::2]):
        assert flag == '-p'
        name, _, value = item.partition(':=')
        assert name not in out, name
        out[name] = value
    return out


def _cases():
    with open(os.path.join(HERE, 'data', 'runconfig_node_args.json'), encoding='utf-8') as f:
        return json.load(f)


@pytest.mark.parametrize('ref', _cases(), ids=lambda c: '%s-%s' % (c['case']['scenario'],
                                                                   c['case']['controller']))
def test_the_node_parameters_equal_what_the_launcher_passed_before(ref):
    case = ref['case']
    design = case.get('design_config')
    config = RunConfig(
        controller=case['controller'], scenario=case['scenario'], preset=case.get('preset'),
        gains=case.get('params') or {}, seed=case.get('seed'),
        mode='realtime' if case['realtime'] else 'lockstep', noise_std=case.get('noise_std'),
        duration=case.get('duration'), input_delay=case.get('input_delay'),
        valve_time_constant=case.get('valve_time_constant'),
        design_config=None if design is None else design.replace('<PLANT>', PLANT),
        force=case.get('force', False))
    policy = {'args': case['policy_args'], 'max_missing': case['max_missing']}
    plant, ctrl = launcher.node_args(config.resolve(), live=case['live'], policy=policy)

    def fix(args):
        return [a.replace('<PLANT>', PLANT) for a in args]
    assert _params(plant) == _params(fix(ref['plant_args']))
    assert _params(ctrl) == _params(fix(ref['controller_args']))
    assert config.resolve().gains == ref['gains']


def test_a_run_config_is_frozen_and_typed():
    config = RunConfig(scenario='step', gains={'k1': '1e-3', 'n': '3'}, seed=4)
    assert config.gains == (('k1', 0.001), ('n', 3))
    assert config.mode == 'lockstep' and not config.realtime
    with pytest.raises(AttributeError):
        config.seed = 5  # type: ignore[misc]
    assert config.replace(mode='realtime').realtime
    assert hash(config) == hash(RunConfig(scenario='step', gains=(('k1', 1e-3), ('n', 3)),
                                          seed=4))


@pytest.mark.parametrize('kwargs, error, text', [
    ({'controller': 'pid'}, UnknownControllerError, "unknown controller 'pid'; valid: "),
    ({'mode': 'fast'}, ParameterError, 'mode: must be one of lockstep, realtime'),
    ({'preset': 'x'}, ParameterError, "preset: must be 'hydraulic' or 'paper'"),
    ({'seed': 1.5}, ParameterError, 'seed: must be an integer'),
    ({'noise_std': 'a'}, ParameterError, 'noise_std: must be a number'),
    ({'gains': 3}, ParameterError, 'gains: must be (name, value) pairs'),
])
def test_bad_fields_raise_the_specific_error_with_one_line(kwargs, error, text):
    with pytest.raises(error) as info:
        RunConfig(**kwargs)
    assert str(info.value).startswith(text) and '\n' not in str(info.value)


@pytest.mark.parametrize('kwargs, error, text', [
    ({'scenario': 'nope'}, ScenarioError, ''),
    ({'scenario': 'step', 'gains': {'h': 0.001}}, ParameterError, '--set h=0.001: '),
    ({'scenario': 'step', 'preset': 'paper'}, PresetMismatchError, "scenario 'step': "),
    ({'scenario': 'paper', 'preset': 'hydraulic', 'force': True}, PresetMismatchError, ''),
    ({'scenario': 'step', 'noise_std': -1.0}, ScenarioError, 'noise_std'),
])
def test_resolve_checks_the_run_against_its_scenario(kwargs, error, text):
    with pytest.raises(error) as info:
        RunConfig(**kwargs).resolve()
    assert str(info.value).startswith(text)


def test_resolve_applies_the_overrides_and_h():
    r = RunConfig(scenario='step', duration=1.0, input_delay=0.004,
                  valve_time_constant=0.01, preset='paper', force=True).resolve()
    assert r.scenario.duration == 1.0 and r.scenario.input_delay == 0.004
    assert r.scenario.params.valve_time_constant == 0.01
    assert r.preset == 'paper' and r.gains == {'h': r.scenario.period}
    assert RunConfig(scenario='paper').resolve().preset == 'paper'
