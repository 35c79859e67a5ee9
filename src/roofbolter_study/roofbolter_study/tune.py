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

"""
Equal-budget tuning: every controller tuned by the same optimizer, budget and objective.

    tune SPEC.yaml --out DIR [--controllers a,b] [--evaluations 120] [--train 4] [--test 8]
                   [--seed N] [--box 4] [--engine auto|scalar|fast] [--start TUNED.yaml]
                   [--workers N | --scheduler tcp://HOST:PORT]

Every controller gets the same optimizer, number of evaluations and objective on the same
training runs, and is scored on held-out runs, so a comparison of tuned gains is fair.

Details: docs/modules.md, ``roofbolter_study.tune``.
"""

import argparse
import dataclasses
import functools
import json
import math
import os
import sys
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from roofbolter_control.errors import ControllerError
from roofbolter_control.factory import make_controller
from roofbolter_control.presets import preset_params
from roofbolter_control.registry import CONTROLLER_NAMES
from roofbolter_control.registry import CONTROLLERS
from roofbolter_study.scalar_loop import DIVERGENCE_FACTOR
from roofbolter_study.scalar_loop import nominal_scenario
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import RunError
from roofbolter_study.spec import load_spec
from roofbolter_study.spec import make_runs
from roofbolter_study.spec import Spec
from roofbolter_study.spec import SpecError
import yaml

_SMC = ('sigma', 'tau1', 'tau2', 'k', 'k4')
_LESO = ('beta01', 'beta02', 'beta03')

_INESO = ('w01', 'ineso_error_scale')   # the error scale E was picked by hand: searched too

_GAINS = (                                          # in the registry's order:
    _SMC + _INESO,                                  # SMC-INESO
    _SMC + ('k5',) + _INESO,                        # -LSS
    ('sigma', 'tau1', 'k', 'k4') + _INESO,          # -PRL: power law, no tau2
    _SMC + _LESO,                                   # -LESO
    _SMC + _LESO,                                   # -NESO
    ('sigma', 'tau1', 'tau2', 'k4') + _INESO,       # /AL: no adaptation, no k
    ('sigma', 'tau21', 'tau22', 'k21') + _LESO,     # ASMC
    ('sigma', 'k31', 'k32') + _LESO,                # ADRC
    ('sigma', 'kp', 'kd', 'w0_ileso'),              # PD-ILESO
)
assert len(_GAINS) == len(CONTROLLER_NAMES)
TUNED_GAINS = dict(zip(CONTROLLER_NAMES, _GAINS))
"""Gains each controller is tuned over (names of its parameters; see the module doc)."""


def _in_unit_interval(name: str) -> bool:
    """Return True for a gain whose core rule is 0 < g < 1 (searched on the logit scale)."""
    from roofbolter_control.params import param_rule

    rule = param_rule(name)
    return rule is not None and tuple(rule[:4]) == (0.0, 1.0, True, True)


W_CLIP = 10.0
"""Weight of the clipped fraction in the cost of a run (dimensionless)."""

DEFAULT_EVALUATIONS = 120
DEFAULT_BOX = 4.0


class TuneError(ValueError):
    """A tuning request is invalid; one-line message."""


class _BudgetSpent(Exception):
    """Raised inside the objective when the evaluation budget is used up."""


# ---------------------------------------------------------------------------------------------
# objective

def cost_bound(scenario: str) -> float:
    """
    Cost of a diverged run or a refused candidate on ``scenario`` (rad s).

    Twice the largest cost a finished run can have: ``2 (1 + W_CLIP) L T^2 / 2`` with ``L =
    DIVERGENCE_FACTOR speed_max`` (rad/s) the bound on |e| and T the duration (s).

    Parameters
    ----------
    scenario : str
        A scenario name or YAML path (its nominal plant and duration).

    Returns
    -------
    float
        The cost bound (rad s).
    """
    scen = nominal_scenario(scenario)
    limit = DIVERGENCE_FACTOR * scen.params.speed_max
    duration = scen.total_steps * scen.period
    return (1.0 + W_CLIP) * limit * duration * duration


def run_cost(row: dict) -> float:
    """
    Cost of one result row (rad s): ITAE (1 + W_CLIP clipped), or the bound if diverged.

    Parameters
    ----------
    row : dict
        A result row (``diverged``, ``ITAE`` in rad s, ``clipped`` a fraction, ``scenario``).

    Returns
    -------
    float
        The run's cost (rad s).
    """
    if row['diverged'] or not math.isfinite(row['ITAE']):
        return cost_bound(row['scenario'])
    return float(row['ITAE']) * (1.0 + W_CLIP * float(row['clipped']))


def objective(rows: Sequence[dict]) -> float:
    """
    Return the tuning objective J: the mean :func:`run_cost` of ``rows`` (rad s).

    Parameters
    ----------
    rows : sequence of dict
        Result rows (at least one).

    Returns
    -------
    float
        J (rad s).

    Raises
    ------
    TuneError
        ``rows`` is empty.
    """
    if not rows:
        raise TuneError('objective: no rows')
    return float(np.mean([run_cost(r) for r in rows]))


# ---------------------------------------------------------------------------------------------
# search space

@dataclasses.dataclass(frozen=True)
class Gain:
    """One searched gain: ``name``, start value ``center``, ``scale`` 'log' or 'logit'."""

    name: str
    center: float
    scale: str

    def value(self, z: float, box: float) -> float:
        """
        Return the gain at normalised coordinate ``z`` in [-1, 1] for box factor ``box``.

        Parameters
        ----------
        z : float
            Normalised coordinate, -1 .. 1 (0: the start value).
        box : float
            Box factor F (> 1).

        Returns
        -------
        float
            The gain value, in the gain's unit (PARAMETERS.md).
        """
        step = float(z) * math.log(box)
        if self.scale == 'log':
            return self.center * math.exp(step)
        x = math.log(self.center / (1.0 - self.center)) + step
        return 1.0 / (1.0 + math.exp(-x))


def gain_space(controller: str, start: dict) -> Tuple[Gain, ...]:
    """
    Return the :class:`Gain` tuple of ``controller`` around ``start`` (its parameters).

    Parameters
    ----------
    controller : str
        A name of :data:`TUNED_GAINS`.
    start : dict
        Parameter name -> start value (each tuned gain present).

    Returns
    -------
    tuple of Gain
        One per tuned gain, in :data:`TUNED_GAINS` order.
    """
    space = []
    for name in TUNED_GAINS[controller]:
        center = float(start[name])
        space.append(Gain(name, center, 'logit' if _in_unit_interval(name) else 'log'))
    return tuple(space)


def gains_at(space: Sequence[Gain], z: Sequence[float], box: float) -> dict:
    """
    ``{gain: value}`` at normalised point ``z`` (one coordinate per gain).

    Parameters
    ----------
    space : sequence of Gain
        The searched gains.
    z : sequence of float
        One coordinate in [-1, 1] per gain (e.g. a numpy array).
    box : float
        Box factor F (> 1).

    Returns
    -------
    dict
        Gain name -> value.
    """
    return {g.name: g.value(zi, box) for g, zi in zip(space, z)}


def start_params(controller: str, runs: Sequence[Run], start: Optional[dict] = None) -> dict:
    """
    Return the full parameter dict the search is centred on.

    The preset on the nominal plant of the first run's scenario, the runs' gains (the spec's)
    and ``start`` (overrides) applied; checked by the controller core.

    Parameters
    ----------
    controller : str
        Controller name.
    runs : sequence of Run
        The training runs (the first one's scenario, preset and gains are used).
    start : dict or None
        Parameter overrides.

    Returns
    -------
    dict
        Parameter name -> value (PARAMETERS.md units).

    Raises
    ------
    TuneError
        The controller core refuses the parameters.
    """
    first = runs[0]
    plant = nominal_scenario(first.scenario).params
    params = preset_params(controller, first.preset, plant)
    params.update(dict(first.gains))
    params.update(start or {})
    try:
        make_controller(controller, params=params, preset=first.preset, plant=plant)
    except (ControllerError, ValueError, ArithmeticError) as err:
        raise TuneError('start gains of %s: %s' % (controller, err)) from None
    return params


def _with_gains(run: Run, gains: dict) -> Run:
    merged = dict(run.gains)
    merged.update(gains)
    return dataclasses.replace(run, gains=tuple(sorted(merged.items())))


def _accepted(controller: str, run: Run, gains: dict) -> bool:
    plant = nominal_scenario(run.scenario).params
    params = dict(run.gains)
    params.update(gains)
    try:
        make_controller(controller, params=params, preset=run.preset, plant=plant)
    except (ControllerError, ValueError, ArithmeticError):
        return False
    return True


# ---------------------------------------------------------------------------------------------
# the tuner

def _rng_seed(seed: int, controller: str) -> np.random.SeedSequence:
    return np.random.SeedSequence(seed, spawn_key=(list(CONTROLLERS).index(controller),))


def tune_controller(controller: str, train: Sequence[Run],
                    evaluate: Callable[[List[Run]], Sequence[dict]],
                    evaluations: int = DEFAULT_EVALUATIONS, seed: int = 0,
                    box: float = DEFAULT_BOX, start: Optional[dict] = None) -> dict:
    """
    Tune ``controller`` on the training runs ``train`` with exactly ``evaluations`` candidates.

    Parameters
    ----------
    controller : str
        A name of CONTROLLERS.
    train : sequence of Run
        Training runs (of this controller; their gains are the base the candidates override).
    evaluate : callable
        ``evaluate(runs) -> rows`` (rows as ``scalar_loop.run_one`` returns, in the order of runs).
    evaluations : int
        Candidate evaluations (>= 2); each costs ``len(train)`` closed-loop runs.
    seed : int
        Optimizer seed (>= 0).
    box : float
        Box factor F (> 1): each gain searched in [g0 / F, g0 F] (logit scale for (0, 1)).
    start : dict or None
        Start gains overriding the preset (e.g. a detuned or an earlier tuned set).

    Returns
    -------
    dict
        ``controller``, ``gains`` (tuned, {name: value}), ``start`` ({name: value} of the
        searched gains at the start), ``space`` ([name, start, scale]), ``box``,
        ``evaluations`` (used), ``runs`` (closed-loop runs used), ``rejected`` (candidates the
        core refused), ``restarts`` (optimizer rounds that converged early), ``history``
        (best J after each evaluation, rad s), ``train_start`` and
        ``train_tuned`` (J of the start and the tuned gains on the training runs, rad s).

    Raises
    ------
    TuneError
        An unknown controller, a bad budget, box or set of runs, or refused start gains.
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    if controller not in TUNED_GAINS:
        raise TuneError('unknown controller %r; valid: %s' % (controller, ', '.join(CONTROLLERS)))
    if isinstance(evaluations, bool) or not isinstance(evaluations, int) or evaluations < 2:
        raise TuneError('evaluations: must be an integer >= 2, got %r' % (evaluations,))
    if not (isinstance(box, (int, float)) and math.isfinite(box) and box > 1.0):
        raise TuneError('box: must be a number > 1, got %r' % (box,))
    train = list(train)
    if not train or any(r.controller != controller for r in train):
        raise TuneError('train: needs runs of %s' % controller)
    params = start_params(controller, train, start)
    space = gain_space(controller, params)
    dim = len(space)
    state: Dict[str, Any] = {'history': [], 'best': math.inf, 'best_z': None, 'rejected': 0,
                             'runs': 0}

    def costs(columns: np.ndarray) -> List[float]:
        candidates = [gains_at(space, z, box) for z in columns]
        ok = [_accepted(controller, train[0], g) for g in candidates]
        runs = [_with_gains(r, g) for g, good in zip(candidates, ok) if good for r in train]
        rows = evaluate(runs) if runs else []
        state['runs'] += len(runs)
        out: List[float] = []
        position = 0
        for good in ok:
            if good:
                out.append(objective(rows[position:position + len(train)]))
                position += len(train)
            else:
                state['rejected'] += 1
                out.append(max(cost_bound(r.scenario) for r in train))
        return out

    def func(x: np.ndarray) -> np.ndarray:
        columns = np.atleast_2d(np.asarray(x).T)      # (S, d)
        left = evaluations - len(state['history'])
        take = columns[:left]
        values = costs(take)
        for z, value in zip(take, values):
            if value < state['best']:
                state['best'] = value
                state['best_z'] = np.array(z, dtype=float)
            state['history'].append(state['best'])
        if len(take) < len(columns) or len(state['history']) >= evaluations:
            raise _BudgetSpent()
        return np.array(values)

    members = max(5, min(3 * dim, evaluations // 4))
    root = _rng_seed(seed, controller)
    restarts = 0
    while len(state['history']) < evaluations:
        # a converged population (all costs equal, e.g. every candidate diverged) ends a
        # round early: restart from the best point and a new Latin hypercube until spent
        init_seed, de_seed = root.spawn(2)
        init = qmc.LatinHypercube(d=dim, rng=np.random.default_rng(init_seed)).random(members)
        init = 2.0 * init - 1.0
        init[0] = 0.0 if state['best_z'] is None else state['best_z']
        try:
            differential_evolution(func, [(-1.0, 1.0)] * dim, strategy='best1bin',
                                   maxiter=10 * evaluations, init=init, tol=0.0, atol=0.0,
                                   mutation=(0.5, 1.0), recombination=0.7, polish=False,
                                   updating='deferred', vectorized=True,
                                   rng=np.random.default_rng(de_seed))
        except _BudgetSpent:
            break
        restarts += 1
    history = state['history']
    tuned = gains_at(space, state['best_z'], box)
    return {
        'controller': controller,
        'gains': tuned,
        'start': {g.name: g.center for g in space},
        'space': [[g.name, g.center, g.scale] for g in space],
        'box': float(box),
        'evaluations': len(history),
        'runs': state['runs'],
        'rejected': state['rejected'],
        'restarts': restarts,
        'history': history,
        'train_start': history[0],
        'train_tuned': history[-1],
    }


def evaluate_gains(runs: Sequence[Run], gains: dict,
                   evaluate: Callable[[List[Run]], Sequence[dict]]) -> list:
    """
    Rows of ``runs`` with ``gains`` applied (the runs' own gains overridden).

    Parameters
    ----------
    runs : sequence of Run
        The runs.
    gains : dict
        Gain name -> value.
    evaluate : callable
        ``evaluate(runs) -> rows``.

    Returns
    -------
    list of dict
        The rows, in the order of ``runs``.
    """
    return list(evaluate([_with_gains(r, gains) for r in runs]))


# ---------------------------------------------------------------------------------------------
# files

def params_file_text(controller: str, preset: str, gains: dict) -> str:
    """
    Return a ROS 2 parameters file (text) for the controller node with ``gains``.

    ``controller_node --ros-args --params-file FILE`` reads it: the key ``/**/controller``
    matches the node ``controller`` in any namespace (``/roofbolter`` by default, or a rig's).

    Parameters
    ----------
    controller : str
        Controller name (the ``algorithm`` parameter).
    preset : str
        'hydraulic' or 'paper'.
    gains : dict
        Gain name -> value (PARAMETERS.md units), written as doubles.

    Returns
    -------
    str
        The YAML text, with a comment header.
    """
    body = {'/**/controller': {'ros__parameters': dict(
        [('algorithm', controller), ('preset', preset)]
        + [(k, float(v)) for k, v in sorted(gains.items())])}}
    head = ('# Tuned gains of %s (tune: equal-budget differential evolution; see tune.json).\n'
            '#   controller_node --ros-args --params-file THIS_FILE\n' % controller)
    return head + yaml.safe_dump(body, sort_keys=False, default_flow_style=False)


def _finite(value: float) -> bool:
    """Tell whether a number is finite; an int beyond the float range is not."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def load_start(path: str) -> dict:
    """
    Read a ``tuned.yaml`` ({controller: {gain: value}}) for ``--start``.

    Parameters
    ----------
    path : str
        The file.

    Returns
    -------
    dict
        Controller name -> gain name -> value.

    Raises
    ------
    TuneError
        The file cannot be read, is not YAML of that shape, names an unknown controller or a
        value that is not a finite number.
    """
    try:
        with open(path, 'r', encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise TuneError('--start %s: %s' % (path, str(err).splitlines()[0])) from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise TuneError('--start %s: must map controller -> {gain: value}' % path)
    for name, gains in data.items():
        if name not in CONTROLLERS:
            raise TuneError('--start %s: unknown controller %r' % (path, name))
        for key, value in gains.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not _finite(value):
                raise TuneError('--start %s: %s.%s must be a finite number, got %r'
                                % (path, name, key, value))
    return data


def _write(path: str, text: str) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as f:
        f.write(text)
    os.replace(tmp, path)


def _tuned_spec_text(spec: Spec, tuned: Dict[str, dict]) -> str:
    from roofbolter_ros import yamlio as _yamlio

    data = _yamlio.load_yaml(spec.source, SpecError) if spec.source else {}
    data['scenarios'] = list(spec.scenarios)          # absolute paths or packaged names
    gains = {c: dict(g) for c, g in spec.gains}
    for controller, values in tuned.items():
        gains.setdefault(controller, {}).update(values)
    data['gains'] = gains
    data['name'] = '%s-tuned' % spec.name
    return ('# %s with the gains of tune (tuned.yaml beside this file)\n' % spec.name
            + yaml.safe_dump(data, sort_keys=False))


# ---------------------------------------------------------------------------------------------
# command line

def split_runs(spec: Spec, controller: str, train: int,
               test: int) -> Tuple[List[Run], List[Run]]:
    """
    Training runs 0 .. train - 1 and held-out runs train .. train + test - 1 of the spec.

    Parameters
    ----------
    spec : Spec
        The study spec.
    controller : str
        Controller name.
    train : int
        Number of training runs per scenario.
    test : int
        Number of held-out runs per scenario.

    Returns
    -------
    tuple of (list of Run, list of Run)
        The training and the held-out runs.
    """
    sub = dataclasses.replace(spec, controllers=(controller,), runs=train + test)
    runs = make_runs(sub)
    return ([r for r in runs if r.index < train], [r for r in runs if r.index >= train])


def tune_and_hold_out(controller: str, train_runs: Sequence[Run], test_runs: Sequence[Run],
                      evaluate: Callable[[List[Run]], Sequence[dict]], evaluations: int,
                      seed: int, box: float,
                      start: Optional[dict] = None) -> Tuple[dict, list, list]:
    """
    Tune ``controller`` on ``train_runs``, then run the start and the tuned gains held out.

    Parameters
    ----------
    controller : str
        Controller name.
    train_runs, test_runs : sequence of Run
        The training and the held-out runs.
    evaluate : callable
        ``evaluate(runs) -> rows``.
    evaluations : int
        Candidate evaluations (>= 2).
    seed : int
        Optimizer seed (>= 0).
    box : float
        Box factor F (> 1).
    start : dict or None
        Start gains overriding the preset.

    Returns
    -------
    tuple
        ``(result, rows of the start gains, rows of the tuned gains)``; ``result`` is
        :func:`tune_controller`'s with the held-out costs (rad s) and mean MEAE (rad/s) added.

    Raises
    ------
    TuneError
        As :func:`tune_controller`.
    """
    res = tune_controller(controller, train_runs, evaluate, evaluations, seed, box, start)
    before = evaluate_gains(test_runs, res['start'], evaluate)
    after = evaluate_gains(test_runs, res['gains'], evaluate)
    res['heldout_start'] = objective(before)
    res['heldout_tuned'] = objective(after)
    res['heldout_meae_start'] = float(np.mean([r['MEAE'] for r in before]))
    res['heldout_meae_tuned'] = float(np.mean([r['MEAE'] for r in after]))
    res['train_runs'] = len(train_runs)
    res['heldout_runs'] = len(test_runs)
    return res, before, after


def _dask_map(tasks: List[tuple], workers: int, scheduler: Optional[str]) -> list:
    """
    Run ``tune_and_hold_out(*task)`` for every task on Dask; results in task order.

    The cluster is the study's (``study._Dask``: a LocalCluster of ``workers`` processes on
    127.0.0.1, or the scheduler at ``scheduler``), so tune and study run on the same set-up.
    """
    from roofbolter_study.study import _Dask

    with _Dask(workers, scheduler) as dask:
        futures = [dask.client.submit(tune_and_hold_out, *task, pure=False) for task in tasks]
        return dask.client.gather(futures)


def tune_spec(spec: Spec, out: str, controllers: Sequence[str], evaluations: int, train: int,
              test: int, seed: int, box: float,
              evaluate: Callable[[List[Run]], Sequence[dict]],
              start: Optional[dict] = None, workers: int = 1,
              scheduler: Optional[str] = None) -> dict:
    """
    Tune every controller of ``controllers`` on ``spec``; write DIR = ``out``; return results.

    ``workers`` > 1 or a ``scheduler`` address tunes the controllers as parallel Dask tasks
    (a LocalCluster of ``workers`` processes, or the cluster at ``scheduler``); the results
    are the same as in process (each tune depends only on its seed and runs).

    Parameters
    ----------
    spec : Spec
        The study spec (scenarios, distributions, preset).
    out : str
        The output directory (created; see the module docstring).
    controllers : sequence of str
        Controller names.
    evaluations : int
        Candidate evaluations per controller (>= 2).
    train, test : int
        Training and held-out runs per scenario (>= 1).
    seed : int
        Optimizer seed (>= 0).
    box : float
        Box factor F (> 1).
    evaluate : callable
        ``evaluate(runs) -> rows`` (picklable for Dask).
    start : dict or None
        Controller name -> start gains.
    workers : int
        Parallel Dask worker processes (1: in this process).
    scheduler : str or None
        Address of an existing Dask scheduler.

    Returns
    -------
    dict
        Controller name -> :func:`tune_and_hold_out` result.

    Raises
    ------
    TuneError
        A bad option (see :func:`tune_controller`).
    OSError
        An output file cannot be written.
    """
    from roofbolter_study.study import write_rows

    if train < 1 or test < 1:
        raise TuneError('--train and --test: must be >= 1, got %d and %d' % (train, test))
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise TuneError('--workers: must be an integer >= 1, got %r' % (workers,))
    tasks: List[tuple] = []
    for controller in controllers:
        train_runs, test_runs = split_runs(spec, controller, train, test)
        tasks.append((controller, train_runs, test_runs, evaluate, evaluations, seed, box,
                      (start or {}).get(controller)))
    if workers > 1 or scheduler:
        outcomes = _dask_map(tasks, workers, scheduler)
    else:
        outcomes = [tune_and_hold_out(*task) for task in tasks]
    results: Dict[str, dict] = {}
    rows_start: List[dict] = []
    rows_tuned: List[dict] = []
    for controller, (res, before, after) in zip(controllers, outcomes):
        results[controller] = res
        rows_start += before
        rows_tuned += after
    os.makedirs(out, exist_ok=True)
    tuned = {c: dict(sorted(r['gains'].items())) for c, r in results.items()}
    _write(os.path.join(out, 'tuned.yaml'),
           '# Tuned gains ({controller: {gain: value}}): the gains: of a study spec\n'
           + yaml.safe_dump(tuned, sort_keys=False))
    for controller, gains in tuned.items():
        _write(os.path.join(out, 'params', controller + '.yaml'),
               params_file_text(controller, spec.preset, gains))
    _write(os.path.join(out, 'tuned-spec.yaml'), _tuned_spec_text(spec, tuned))
    for name, rows in (('start', rows_start), ('tuned', rows_tuned)):
        folder = os.path.join(out, 'heldout', name)
        os.makedirs(folder, exist_ok=True)
        write_rows(rows, folder)
    meta = {'spec': spec.source, 'seed': seed, 'train': train, 'test': test,
            'evaluations': evaluations, 'box': box, 'w_clip': W_CLIP,
            'objective': 'mean over runs of ITAE (1 + w_clip clipped); diverged: cost_bound',
            'optimizer': 'scipy.optimize.differential_evolution best1bin, deferred, '
                         'vectorized, no polish; exact budget', 'controllers': results}
    _write(os.path.join(out, 'tune.json'), json.dumps(meta, indent=1, allow_nan=False) + '\n')
    return results


def format_table(results: dict) -> str:
    """
    Markdown table of a :func:`tune_spec` result.

    Parameters
    ----------
    results : dict
        :func:`tune_spec` output.

    Returns
    -------
    str
        The table, one row per controller.
    """
    lines = ['| controller | gains | evaluations (runs) | J train start -> tuned (rad s) | '
             'J held-out start -> tuned (rad s) | MEAE held-out start -> tuned (rad/s) |',
             '| --- | ---: | ---: | ---: | ---: | ---: |']
    for c, r in results.items():
        lines.append('| %s | %d | %d (%d) | %.5g -> %.5g | %.5g -> %.5g | %.4g -> %.4g |'
                     % (c, len(r['space']), r['evaluations'], r['runs'], r['train_start'],
                        r['train_tuned'], r['heldout_start'], r['heldout_tuned'],
                        r['heldout_meae_start'], r['heldout_meae_tuned']))
    return '\n'.join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    """
    Entry point of ``tune``; returns the exit status.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0; 2 with one line ``tune: error: ...`` for bad input; 130 when interrupted.
    """
    from roofbolter_study.study import resolve_engine
    from roofbolter_study.study import run_batch
    from roofbolter_study.study import StudyError

    ap = argparse.ArgumentParser(prog='tune', description=__doc__.strip().splitlines()[0])
    ap.add_argument('spec', help='study spec (YAML): scenarios and plant distributions')
    ap.add_argument('--out', required=True, help='output folder (created)')
    ap.add_argument('--controllers', default=None,
                    help="comma-separated names (default: the spec's controllers)")
    ap.add_argument('--evaluations', type=int, default=DEFAULT_EVALUATIONS,
                    help='candidate evaluations per controller (default %(default)s)')
    ap.add_argument('--train', type=int, default=4, help='training runs (default 4)')
    ap.add_argument('--test', type=int, default=8, help='held-out runs (default 8)')
    ap.add_argument('--seed', type=int, default=None, help='optimizer seed (default: spec seed)')
    ap.add_argument('--box', type=float, default=DEFAULT_BOX,
                    help='box factor F > 1 around the start gains (default %(default)s)')
    ap.add_argument('--engine', default='auto', choices=('auto', 'scalar', 'fast'))
    ap.add_argument('--start', default=None, help='tuned.yaml with start gains')
    ap.add_argument('--workers', type=int, default=1,
                    help='tune the controllers in parallel on a Dask LocalCluster of N '
                    'processes (default 1: in this process)')
    ap.add_argument('--scheduler', default=None,
                    help='address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786')
    args = ap.parse_args(argv)
    try:
        spec = load_spec(args.spec)
        controllers = (spec.controllers if args.controllers is None
                       else tuple(c.strip() for c in args.controllers.split(',')))
        for c in controllers:
            if c not in CONTROLLERS:
                raise TuneError('--controllers: unknown %r; valid: %s'
                                % (c, ', '.join(CONTROLLERS)))
        seed = spec.seed if args.seed is None else args.seed
        if seed < 0:
            raise TuneError('--seed: must be >= 0, got %d' % seed)
        engine = resolve_engine(args.engine)
        start = load_start(args.start) if args.start else None

        evaluate = functools.partial(run_batch, engine=engine)      # picklable for Dask
        results = tune_spec(spec, args.out, controllers, args.evaluations, args.train,
                            args.test, seed, args.box, evaluate, start, args.workers,
                            args.scheduler)
    except (SpecError, TuneError, RunError, StudyError) as err:
        print('tune: error: %s' % err, file=sys.stderr)
        return 2
    except OSError as err:
        print('tune: error: %s' % err, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('tune: interrupted; nothing written', file=sys.stderr)
        return 130
    print(format_table(results))
    print('tune: wrote %s' % ', '.join(os.path.join(args.out, n) for n in (
        'tuned.yaml', 'tuned-spec.yaml', 'params/', 'tune.json', 'heldout/')))
    return 0


if __name__ == '__main__':
    sys.exit(main())
