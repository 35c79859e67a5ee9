# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Equal-budget tuning: a detuned controller improves; tuned gains load where they must."""

import dataclasses
import json

from roofbolter_control.factory import make_controller
from roofbolter_control.registry import CONTROLLERS
from roofbolter_study import tune
from roofbolter_study.scalar_loop import nominal_scenario
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import run_one
from roofbolter_study.spec import load_spec
from roofbolter_study.spec import make_runs
from roofbolter_study.study import read_rows
from roofbolter_study.study import run_batch
import yaml

DETUNED = {'k31': 0.6}          # ADRC's k31 ten times below the preset's 6


def _scalar(runs):
    return run_batch(runs, 'scalar')


def _tune(evaluations=16, seed=3):
    train = [Run('adrc', 'step', 0, 1)]
    return tune.tune_controller('adrc', train, _scalar, evaluations, seed, 4.0, DETUNED)


def test_a_small_tune_improves_a_deliberately_detuned_controller():
    r = _tune()
    assert r['evaluations'] == 16 and r['runs'] == 16 and r['rejected'] == 0
    # the first evaluation is the detuned start, costed exactly as the objective says
    start = run_one(Run('adrc', 'step', 0, 1, gains=tuple(DETUNED.items())))
    assert r['history'][0] == r['train_start'] == start['ITAE'] * (1 + 10 * start['clipped'])
    assert all(b <= a for a, b in zip(r['history'], r['history'][1:]))
    assert r['train_tuned'] < 0.5 * r['train_start']
    # on a held-out run (another plant and seed) the tuned gains are better too
    held = Run('adrc', 'step', 5, 77, factors=(('inertia', 1.3), ('valve_gain', 0.9)))
    before = tune.evaluate_gains([held], r['start'], _scalar)
    after = tune.evaluate_gains([held], r['gains'], _scalar)
    assert tune.objective(after) < tune.objective(before)


def test_tuning_is_deterministic_for_a_seed():
    a = _tune(evaluations=8)
    b = _tune(evaluations=8)
    assert a['gains'] == b['gains'] and a['history'] == b['history']


def test_the_budget_is_exact_and_the_same_for_every_controller():
    calls = []

    def fake(runs):
        calls.append(len(runs))
        return [{'scenario': r.scenario, 'diverged': False, 'ITAE': 1.0 + 0.001 * len(calls),
                 'clipped': 0.0} for r in runs]

    # every candidate of a batch costs the same: the population converges at once and the
    # optimizer restarts until the budget is spent
    train = [Run('pd_ileso', 'step', 0, 1), Run('pd_ileso', 'step', 1, 2)]
    for evaluations in (5, 13, 40):
        calls.clear()
        r = tune.tune_controller('pd_ileso', train, fake, evaluations, 0)
        assert r['evaluations'] == evaluations
        assert (r['restarts'] >= 1) == (evaluations > 5)    # 5: the first population alone
        assert r['runs'] == sum(calls) == 2 * evaluations


def test_every_gain_of_the_search_box_is_accepted_by_the_core():
    plant = nominal_scenario('step').params
    for name in CONTROLLERS:
        params = tune.start_params(name, [Run(name, 'step', 0, 1)])
        space = tune.gain_space(name, params)
        d = len(space)
        corners = [[-1.0] * d, [1.0] * d]
        for i in range(d):
            for z in (-1.0, 1.0):
                corners.append([z if j == i else 0.0 for j in range(d)])
        for z in corners:
            gains = tune.gains_at(space, z, tune.DEFAULT_BOX)
            make_controller(name, params=gains, plant=plant)     # raises if a rule breaks


def test_a_refused_candidate_costs_the_bound_and_is_counted():
    # w01 must be > 1: around a start of 1.1 the box reaches 1.1 / 4
    r = tune.tune_controller('smc_ineso', [Run('smc_ineso', 'step', 0, 1)], _scalar, 6, 0,
                             4.0, {'w01': 1.1})
    assert r['rejected'] > 0
    assert r['runs'] == r['evaluations'] - r['rejected']


def _spec(tmp_path, controllers):
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump({
        'seed': 5, 'runs': 3, 'controllers': list(controllers), 'scenarios': ['step'],
        'plant': {'inertia': {'dist': 'uniform', 'low': 0.9, 'high': 1.1}}}))
    return str(path)


def test_tune_writes_gains_the_core_accepts_and_a_params_file_ros_reads(tmp_path, capsys):
    from rclpy.parameter import parameter_dict_from_yaml_file

    out = tmp_path / 'out'
    status = tune.main([_spec(tmp_path, CONTROLLERS), '--out', str(out), '--evaluations', '3',
                        '--train', '1', '--test', '1', '--engine', 'scalar'])
    assert status == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert text.count('\n| ') == len(CONTROLLERS) + 1
    tuned = yaml.safe_load((out / 'tuned.yaml').read_text())
    plant = nominal_scenario('step').params
    assert list(tuned) == list(CONTROLLERS)
    for name, gains in tuned.items():
        assert sorted(gains) == sorted(tune.TUNED_GAINS[name])
        make_controller(name, params=gains, plant=plant)      # the core's rules accept them
        params = parameter_dict_from_yaml_file(str(out / 'params' / (name + '.yaml')))
        assert params['algorithm'].value.string_value == name
        for key, value in gains.items():
            assert params[key].value.double_value == value      # exact, as a ROS double
    # the tuned spec runs the tuned gains; the held-out rows are a study's
    spec = load_spec(str(out / 'tuned-spec.yaml'))
    runs = make_runs(spec)
    assert dict(next(r for r in runs if r.controller == 'adrc').gains) == tuned['adrc']
    for name in ('start', 'tuned'):
        rows = read_rows(str(out / 'heldout' / name))
        assert [r['controller'] for r in rows] == list(CONTROLLERS)
        assert all(r['index'] == 1 for r in rows)                 # run 1: held out


def test_the_controller_node_declares_the_tuned_gains_of_a_params_file(tmp_path):
    import rclpy
    from rclpy.context import Context
    from roofbolter_control.controller_node import ControllerNode

    path = tmp_path / 'adrc.yaml'
    path.write_text(tune.params_file_text('adrc', 'hydraulic', {'k31': 3.25, 'sigma': 150.5}))
    ctx = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=ctx)
    try:
        node = ControllerNode(context=ctx)
        try:
            assert node.algorithm == 'adrc'
            assert node.get_parameter('k31').value == 3.25
            assert node.get_parameter('sigma').value == 150.5
            core = node.controller.params
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert core['k31'] == 3.25 and core['sigma'] == 150.5      # the core runs them


def test_bad_requests_exit_2_with_one_line(tmp_path, capsys):
    spec = _spec(tmp_path, ['adrc'])
    for argv, text in (([spec, '--controllers', 'nope'], "unknown 'nope'"),
                       ([spec, '--evaluations', '1'], 'evaluations: must be an integer >= 2'),
                       ([spec, '--train', '0'], 'must be >= 1'),
                       ([spec, '--box', '1.0'], 'box: must be a number > 1'),
                       ([str(tmp_path / 'none.yaml')], 'no such file')):
        assert tune.main(argv + ['--out', str(tmp_path / 'o'), '--engine', 'scalar']) == 2
        err = capsys.readouterr().err
        assert err.startswith('tune: error: ') and text in err and err.count('\n') == 1, err
    bad = tmp_path / 'start.yaml'
    bad.write_text('adrc: {k31: .nan}\n')
    assert tune.main([spec, '--out', str(tmp_path / 'o'), '--start', str(bad)]) == 2
    assert 'must be a finite number' in capsys.readouterr().err


def test_a_start_gain_beyond_the_float_range_is_one_line_and_exit_2(tmp_path, capsys):
    spec = _spec(tmp_path, ['adrc'])
    huge = tmp_path / 'start.yaml'
    huge.write_text('adrc: {k31: 1%s}\n' % ('0' * 400))     # a YAML int no float holds
    assert tune.main([spec, '--out', str(tmp_path / 'o'), '--start', str(huge)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('tune: error: ') and err.count('\n') == 1, err
    assert 'adrc.k31 must be a finite number' in err
    assert not (tmp_path / 'o').exists()


def test_split_runs_holds_out_other_plants_and_seeds(tmp_path):
    spec = load_spec(_spec(tmp_path, ['adrc']))
    train, test = tune.split_runs(spec, 'adrc', 2, 3)
    assert [r.index for r in train] == [0, 1] and [r.index for r in test] == [2, 3, 4]
    assert not {r.seed for r in train} & {r.seed for r in test}
    assert not {r.factors for r in train} & {r.factors for r in test}
    again = make_runs(dataclasses.replace(spec, runs=5))
    assert train + test == again


def test_tuning_on_dask_workers_gives_the_same_gains_as_in_process(tmp_path):
    spec = _spec(tmp_path, ['adrc', 'pd_ileso'])
    results = []
    for workers in ('1', '2'):
        out = tmp_path / ('w' + workers)
        assert tune.main([spec, '--out', str(out), '--evaluations', '4', '--train', '1',
                          '--test', '1', '--engine', 'scalar', '--workers', workers]) == 0
        doc = json.loads((out / 'tune.json').read_text())
        results.append(((out / 'tuned.yaml').read_text(),
                        {c: r['history'] for c, r in doc['controllers'].items()},
                        [{k: v for k, v in r.items() if k != 'wall_time'}
                         for r in read_rows(str(out / 'heldout' / 'tuned'))]))
    assert results[0] == results[1]
