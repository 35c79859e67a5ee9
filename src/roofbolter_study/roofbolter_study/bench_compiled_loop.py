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

"""`bench_compiled_loop`: runs/s of the fast engine and of the scalar loop, measured in one run.

    python -m roofbolter_study.bench_compiled_loop [--scenario default] [--runs N]
        [--scalar-runs M] [--workers W] [--controllers a,b]

Prints figures and asserts nothing.  Per controller, the same sampled runs (every plant
factor uniform in [0.8, 1.25], seeds from ``numpy.random.SeedSequence(2026)``) go through
``scalar_loop.run_one`` (the first M) and ``compiled_loop.run_many`` (all N), in this process,
one core;
the table gives s/run, runs/s, the speed-up and whether the M common rows are equal
(wall_time aside).  The compile time of the first engine call is reported apart.  With
``--workers W`` (default 2) the engine's N x controllers runs are then split over W
processes and timed from start to end: the start-up (process spawn, imports, compile) and
the running time of the busiest process are printed, and from them the time 9 x 1000 runs
of the scenario would take on this machine (start-up + 9000 / measured runs/s).
"""

import argparse
import concurrent.futures
import multiprocessing
import time
from typing import Any
from typing import Callable
from typing import List
from typing import Optional
from typing import Sequence
from typing import Tuple

import numpy as np
from roofbolter_study.scalar_loop import nominal_scenario
from roofbolter_study.scalar_loop import PLANT_FACTORS
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import RunError


def sample_runs(controller: str, scenario: str, count: int, seed: int = 2026) -> List[Run]:
    """
    ``count`` runs of ``controller``: plant factors uniform in [0.8, 1.25], spawned seeds.

    On a reduced-model scenario (``paper``: Eq. 11 has no hydraulic parameters) only the rock
    torque is sampled; every run uses the preset the scenario names.

    Parameters
    ----------
    controller : str
        The controller's registry name.
    scenario : str
        The scenario's name.
    count : int
        The number of runs (indices 0 .. count - 1).
    seed : int, optional
        The entropy of the ``numpy.random.SeedSequence`` the runs' seeds are spawned from.

    Returns
    -------
    list of Run
        The runs, in index order.
    """
    nominal = nominal_scenario(scenario)
    reduced = getattr(nominal, 'model', 'hydraulic') == 'reduced'
    names = ('rock_torque',) if reduced else PLANT_FACTORS
    preset = getattr(nominal, 'preset', 'hydraulic')
    seq = np.random.SeedSequence(seed)
    runs = []
    for index, child in enumerate(seq.spawn(count)):
        rng = np.random.default_rng(child)
        factors = tuple((name, float(rng.uniform(0.8, 1.25))) for name in names)
        runs.append(Run(controller, scenario, index, int(child.generate_state(1)[0]),
                        factors=factors, preset=preset))
    return runs


def _same(a: dict, b: dict) -> bool:
    return all(a[k] == b[k] for k in a if k != 'wall_time')


def _timed(fn: Callable, *args: Any) -> Tuple[Any, float, float]:
    start = time.perf_counter()
    cpu = time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - start, time.process_time() - cpu


def _chunk(runs: Sequence[Run]) -> Tuple[float, float]:
    from roofbolter_study import compiled_loop
    _, wall, cpu = _timed(compiled_loop.run_many, runs)
    return wall, cpu


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the benchmark and print its figures (``python -m roofbolter_study.bench_compiled_loop``).

    Parameters
    ----------
    argv : sequence of str, optional
        The command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status, 0.
    """
    from roofbolter_control.registry import CONTROLLERS
    from roofbolter_study import compiled_loop
    from roofbolter_study.scalar_loop import run_one

    parser = argparse.ArgumentParser(prog='bench_compiled_loop',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='default')
    parser.add_argument('--runs', type=int, default=10, help='engine runs per controller')
    parser.add_argument('--scalar-runs', type=int, default=1,
                        help='scalar runs per controller (the first of the engine runs)')
    parser.add_argument('--workers', type=int, default=2,
                        help='processes for the multi-core figure (0: skip it)')
    parser.add_argument('--controllers', default=','.join(CONTROLLERS))
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.controllers.split(',') if n.strip()]
    if args.runs < 1 or not 0 <= args.scalar_runs <= args.runs or args.workers < 0:
        parser.error('need --runs >= 1, 0 <= --scalar-runs <= --runs, --workers >= 0')
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown or not names:
        parser.error('--controllers: unknown %s; valid: %s'
                     % (', '.join(unknown) or 'none given', ', '.join(CONTROLLERS)))
    try:
        nominal_scenario(args.scenario)
    except RunError as err:
        parser.error(str(err))
    batches = {name: sample_runs(name, args.scenario, args.runs) for name in names}

    _, compile_s, _ = _timed(compiled_loop.run_many, [Run(names[0], 'step', 0, 0)])
    print('engine: numba compile + first step-scenario run: %.1f s (once per process)'
          % compile_s)
    print('scenario %r, one core, %d engine and %d scalar runs per controller '
          '(plant factors uniform in [0.8, 1.25])'
          % (args.scenario, args.runs, args.scalar_runs))
    print('| controller | scalar s/run | engine ms/run | engine runs/s | speed-up '
          '| rows equal |')
    print('| --- | ---: | ---: | ---: | ---: | --- |')
    total_scalar = total_engine = cpu_scalar = cpu_engine = 0.0
    count_scalar = count_engine = 0
    fallbacks = sum(compiled_loop.FALLBACKS.values())
    for name in names:
        runs = batches[name]
        fast, t_fast, c_fast = _timed(compiled_loop.run_many, runs)
        slow, t_slow, c_slow = _timed(lambda rs: [run_one(r) for r in rs],
                                      runs[:args.scalar_runs])
        total_engine += t_fast
        cpu_engine += c_fast
        count_engine += len(runs)
        total_scalar += t_slow
        cpu_scalar += c_slow
        count_scalar += len(slow)
        per_fast = t_fast / len(runs)
        if slow:
            per_slow = t_slow / len(slow)
            equal = 'yes' if all(_same(a, b) for a, b in zip(fast, slow)) else 'NO'
            print('| %s | %.3f | %.1f | %.1f | %.1f x | %s |'
                  % (name, per_slow, 1e3 * per_fast, 1.0 / per_fast, per_slow / per_fast,
                     equal))
        else:
            print('| %s | - | %.1f | %.1f | - | - |' % (name, 1e3 * per_fast, 1.0 / per_fast))
    per_fast = total_engine / count_engine
    cpu_fast = cpu_engine / count_engine
    print('all, wall time: engine %.1f runs/s per core' % (1.0 / per_fast), end='')
    if count_scalar:
        per_slow = total_scalar / count_scalar
        print(', scalar %.2f runs/s per core: speed-up %.1f x' % (1.0 / per_slow,
                                                                  per_slow / per_fast))
    else:
        print()
    print('all, CPU time (what a shared machine does not inflate): engine %.1f ms/run'
          % (1e3 * cpu_fast), end='')
    if count_scalar:
        cpu_slow = cpu_scalar / count_scalar
        print(', scalar %.0f ms/run: speed-up %.1f x' % (1e3 * cpu_slow, cpu_slow / cpu_fast))
    else:
        print()
    print('9 x 1000 runs on 2 idle cores at that CPU cost: %.0f s' % (9000 * cpu_fast / 2))
    print('runs handed back to run_one: %d' % (sum(compiled_loop.FALLBACKS.values()) - fallbacks))

    if args.workers:
        every = [run for name in names for run in batches[name]]
        chunks = [every[i::args.workers] for i in range(args.workers)]
        context = multiprocessing.get_context('spawn')
        start = time.perf_counter()
        with concurrent.futures.ProcessPoolExecutor(args.workers, mp_context=context) as pool:
            timings = list(pool.map(_chunk, chunks))
        wall = time.perf_counter() - start
        busy = [t for t, _ in timings]
        startup = wall - max(busy)
        steady = len(every) / max(busy)
        print('%d processes: %d runs in %.1f s wall = %.1f s start-up (processes, imports, '
              'compile) + %.1f s running (busiest process): %.1f runs/s running'
              % (args.workers, len(every), wall, startup, max(busy), steady))
        print('9 x 1000 runs of %r at that rate: %.1f s + 9000 / %.1f s = %.0f s (%.1f min); '
              'CPU %.1f ms/run in the processes'
              % (args.scenario, startup, steady, startup + 9000 / steady,
                 (startup + 9000 / steady) / 60.0,
                 1e3 * sum(c for _, c in timings) / len(every)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
