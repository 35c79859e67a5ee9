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
Run a Monte Carlo study of the controllers through Dask and write one row per run.

    study SPEC.yaml --out DIR [--workers N] [--scheduler tcp://HOST:PORT] [--runs N]
                    [--engine auto|scalar|fast] [--batch N] [--progress | --no-progress]

Runs go to a Dask cluster in batches, with the compiled loop or the scalar one; finished
runs are cached by key, so a rerun only runs what is missing.

Details: docs/modules.md, ``roofbolter_study.study``.
"""

import argparse
import csv
import dataclasses
import json
import logging
import math
import os
import signal
import sys
import time
from types import FrameType
from typing import Any, Callable, cast, Dict, List, Optional, Sequence, Tuple, Union

from roofbolter_study.cache import RunCache
from roofbolter_study.scalar_loop import code_version
from roofbolter_study.scalar_loop import ROW_KEYS
from roofbolter_study.scalar_loop import Run
from roofbolter_study.scalar_loop import run_one
from roofbolter_study.spec import load_spec
from roofbolter_study.spec import make_runs
from roofbolter_study.spec import Spec
from roofbolter_study.spec import SpecError

#: One result row: :data:`roofbolter_study.scalar_loop.ROW_KEYS` -> value.
Row = Dict[str, Any]

ENGINES = ('auto', 'scalar', 'fast')
DEFAULT_BATCH = {'scalar': 1, 'fast': 16}
"""Runs per Dask task by engine (count)."""


class StudyError(Exception):
    """A study could not run (bad option, unreachable scheduler); one-line message."""


class StudyFailed(Exception):
    """Some runs raised; ``failures`` is a list of (run, message)."""

    def __init__(self, failures: List[Tuple[Run, str]]) -> None:
        """
        Keep the failures; the message names their count and the first one.

        Parameters
        ----------
        failures : list of (Run, str)
            Each failed run and why (one line); at least one.
        """
        run, message = failures[0]
        super().__init__('%d run(s) failed; first: run %d (%s on %s): %s'
                         % (len(failures), run.index, run.controller, run.scenario, message))
        self.failures = failures


def fast_engine_available() -> bool:
    """
    Return True when ``roofbolter_study.compiled_loop.run_many`` can be imported.

    Returns
    -------
    bool
        Whether the fast (numba) engine is there.
    """
    try:
        from roofbolter_study.compiled_loop import run_many  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_engine(engine: str) -> str:
    """
    'auto' -> 'fast' if the fast engine is there, else 'scalar'; checks the others.

    Parameters
    ----------
    engine : str
        'auto', 'scalar' or 'fast'.

    Returns
    -------
    str
        'scalar' or 'fast'.

    Raises
    ------
    StudyError
        An unknown engine, or 'fast' when the fast engine cannot be imported.
    """
    if engine not in ENGINES:
        raise StudyError('--engine: must be one of %s, got %r' % (', '.join(ENGINES), engine))
    if engine == 'auto':
        return 'fast' if fast_engine_available() else 'scalar'
    if engine == 'fast' and not fast_engine_available():
        raise StudyError('--engine fast: roofbolter_study.compiled_loop.run_many is not available')
    return engine


def run_batch(runs: Sequence[Run], engine: str) -> List[Row]:
    """
    Run a batch on a worker: ``compiled_loop.run_many(runs)`` or ``[run_one(r) for r in runs]``.

    Parameters
    ----------
    runs : sequence of Run
        The runs.
    engine : str
        'fast' or 'scalar' (anything but 'fast' runs the scalar loop).

    Returns
    -------
    list of dict
        The rows in the order of ``runs``.

    Raises
    ------
    RuntimeError
        The engine returned another number of rows.
    """
    if engine == 'fast':
        from roofbolter_study.compiled_loop import run_many
        rows = list(run_many(runs))
    else:
        rows = [run_one(run) for run in runs]
    if len(rows) != len(runs):
        raise RuntimeError('engine %s returned %d rows for %d runs'
                           % (engine, len(rows), len(runs)))
    return rows


def _check_row(run: Run, row: Row) -> None:
    if list(row) != list(ROW_KEYS):
        raise RuntimeError('row keys differ from ROW_KEYS: %s' % ', '.join(row))
    if (row['controller'], row['scenario'], row['index']) != \
            (run.controller, run.scenario, run.index):
        raise RuntimeError('row of %s/%s/%d returned for run %s/%s/%d'
                           % (row['controller'], row['scenario'], row['index'],
                              run.controller, run.scenario, run.index))


def default_workers() -> int:
    """
    Return the number of cores this process may use.

    Returns
    -------
    int
        The cores of this process's affinity mask (or of the machine), at least 1.
    """
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _leave_interrupt_to_study() -> bool:
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        return True
    return False


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:          # distributed is pinned in requirements.txt; imported lazily
    WorkerPlugin = object  # type: ignore[misc,assignment]


class _LeaveInterruptToStudy(WorkerPlugin):
    """
    Make a local worker process ignore SIGINT.

    Ctrl-C reaches the whole process group; the study process then closes the cluster in
    order, instead of every worker dying with a KeyboardInterrupt traceback.
    """

    def setup(self, worker: Any) -> None:
        """
        Ignore SIGINT in this worker process (its event loop is the main thread).

        Parameters
        ----------
        worker : distributed.Worker
            The worker (unused).
        """
        _leave_interrupt_to_study()


class _Dask:
    """A Dask client on a new LocalCluster or on an existing scheduler; closed on exit."""

    def __init__(self, workers: int, scheduler: Optional[str]) -> None:
        from distributed import Client

        self.cluster: Any = None
        self.client: Any = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout='15s')
            except (OSError, TimeoutError, ValueError) as err:
                raise StudyError('--scheduler %s: cannot connect: %s' % (scheduler, err))
            self.where = 'the cluster at %s (%d workers)' % (
                scheduler, len(self.client.scheduler_info().get('workers', {})))
        else:
            from distributed import LocalCluster

            # every socket on 127.0.0.1; the scheduler's HTTP server (health, no dashboard)
            # on a free port rather than 8787, which another cluster may hold
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, host='127.0.0.1',
                                        dashboard_address=None,
                                        worker_dashboard_address=None,
                                        scheduler_kwargs={'dashboard_address': '127.0.0.1:0'},
                                        memory_limit=0, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.client.register_plugin(_LeaveInterruptToStudy(), name='roofbolter-sigint')
            self.where = '%d local worker process%s' % (workers, '' if workers == 1 else 'es')

    def __enter__(self) -> '_Dask':
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def execute(runs: Sequence[Run], engine: str, batch: int, workers: Optional[int] = None,
            scheduler: Optional[str] = None,
            on_row: Optional[Callable[[Run, Row], None]] = None,
            progress: bool = False) -> Tuple[List[Optional[Row]], str]:
    """
    Execute ``runs`` through Dask, ``batch`` runs a task; call ``on_row(run, row)`` as they end.

    Parameters
    ----------
    runs : sequence of Run
        The runs to execute.
    engine : str
        'fast' or 'scalar'.
    batch : int
        Runs per Dask task.
    workers : int or None
        Local worker processes (None: :func:`default_workers`); not with ``scheduler``.
    scheduler : str or None
        Address of an existing Dask scheduler (None: a new LocalCluster).
    on_row : callable or None
        Called in this process with each finished run and its row.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    tuple
        (rows in the order of ``runs``, a description of where they ran).

    Raises
    ------
    StudyFailed
        After the others finished, when some task raised.
    StudyError
        The scheduler cannot be reached.
    """
    from distributed import as_completed
    from tqdm import tqdm

    rows: List[Optional[Row]] = [None] * len(runs)
    if not runs:
        return rows, 'no workers (nothing to run)'
    chunks = [list(range(i, min(i + batch, len(runs)))) for i in range(0, len(runs), batch)]
    failures: List[Tuple[Run, str]] = []
    with _Dask(workers or default_workers(), scheduler) as dask:
        futures = {}
        for chunk in chunks:
            future = dask.client.submit(run_batch, [runs[i] for i in chunk], engine,
                                        pure=False)
            futures[future] = chunk
        bar = tqdm(total=len(runs), unit='run', desc='study', disable=not progress,
                   file=sys.stderr, dynamic_ncols=True)
        try:
            for future in as_completed(list(futures)):
                chunk = futures.pop(future)
                try:
                    result = future.result()
                    for i, row in zip(chunk, result):
                        _check_row(runs[i], row)
                except Exception as err:  # noqa: B902 - a task's failure, reported per run
                    failures.extend((runs[i], '%s: %s' % (type(err).__name__, err))
                                    for i in chunk)
                    bar.update(len(chunk))
                    continue
                for i, row in zip(chunk, result):
                    rows[i] = row
                    if on_row is not None:
                        on_row(runs[i], row)
                bar.update(len(chunk))
        finally:
            bar.close()
            for future in futures:
                future.cancel()
        where = dask.where
    if failures:
        raise StudyFailed(failures)
    return rows, where


def run_study(spec: Union[Spec, str, 'os.PathLike[str]'], out: str,
              workers: Optional[int] = None, scheduler: Optional[str] = None,
              engine: str = 'auto', batch: Optional[int] = None, progress: bool = False,
              runs: Optional[int] = None) -> Dict[str, Any]:
    """
    Run ``spec`` (a Spec or a path) and write DIR = ``out``; return a summary dict.

    Parameters
    ----------
    spec : Spec, str or path-like
        The study spec, or its YAML file.
    out : str
        The output directory (created).
    workers : int or None
        Local worker processes (None: the cores); not with ``scheduler``.
    scheduler : str or None
        Address of an existing Dask scheduler.
    engine : str
        'auto', 'scalar' or 'fast'.
    batch : int or None
        Runs per Dask task (None: :data:`DEFAULT_BATCH` of the engine).
    progress : bool
        Show a progress bar on stderr.
    runs : int or None
        Replaces the spec's number of runs per controller and scenario (>= 1).

    Returns
    -------
    dict
        ``rows`` (list of row dicts), ``total``, ``executed``, ``reused``, ``engine``,
        ``where``, ``elapsed`` (s), ``skipped_cache_lines``.

    Raises
    ------
    SpecError
        The spec is invalid.
    StudyError
        A bad option, or the scheduler cannot be reached.
    StudyFailed
        Some runs raised (the others are cached; no output written).
    """
    start = time.perf_counter()
    if not isinstance(spec, Spec):
        spec = load_spec(spec)
    if runs is not None:
        if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
            raise StudyError('--runs: must be an integer >= 1, got %r' % (runs,))
        spec = dataclasses.replace(spec, runs=runs)
    engine = resolve_engine(engine)
    if batch is None:
        batch = DEFAULT_BATCH[engine]
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise StudyError('--batch: must be an integer >= 1, got %r' % (batch,))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise StudyError('--workers: must be an integer >= 1, got %r' % (workers,))
    if workers is not None and scheduler:
        raise StudyError('--workers: the cluster at --scheduler has its own workers; '
                         'give one of the two')
    every: List[Run] = make_runs(spec)
    os.makedirs(out, exist_ok=True)
    cache = RunCache(os.path.join(out, 'cache.jsonl'))
    keys = [run.key() for run in every]
    found: List[Optional[Row]] = [cache.get(key, engine) for key in keys]
    todo = [i for i, row in enumerate(found) if row is None]
    key_of = {id(every[i]): keys[i] for i in todo}

    def store(run: Run, row: Row) -> None:
        cache.put(key_of[id(run)], engine, row)

    done, where = execute([every[i] for i in todo], engine, batch, workers, scheduler,
                          on_row=store, progress=progress)
    for i, row in zip(todo, done):
        found[i] = row
    rows = cast(List[Row], found)     # every slot is filled: execute raised otherwise
    elapsed = time.perf_counter() - start
    summary = {'rows': rows, 'total': len(every), 'executed': len(todo),
               'reused': len(every) - len(todo), 'engine': engine, 'where': where,
               'elapsed': elapsed, 'skipped_cache_lines': cache.skipped}
    write_rows(rows, out)
    meta = {'spec': spec.describe(), 'source': spec.source, 'code_version': code_version(),
            'engine': engine, 'batch': batch, 'where': where, 'total': len(every),
            'executed': len(todo), 'reused': len(every) - len(todo),
            'diverged': sum(bool(r['diverged']) for r in rows), 'elapsed_s': elapsed}
    _atomic_write(os.path.join(out, 'study.json'),
                  json.dumps(meta, indent=1, allow_nan=False) + '\n')
    return summary


# ---------------------------------------------------------------------------------------------
# output

def _atomic_write(path: str, text: str) -> None:
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8', newline='') as f:
        f.write(text)
    os.replace(tmp, path)


def _csv_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_rows(rows: Sequence[Row], out: str) -> None:
    """
    Write ``out/runs.csv`` and ``out/runs.json`` (atomically, each replaced whole).

    Parameters
    ----------
    rows : sequence of dict
        The rows (keys :data:`roofbolter_study.scalar_loop.ROW_KEYS`).
    out : str
        The existing output directory.

    Raises
    ------
    OSError
        A file cannot be written.
    """
    import io

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    writer.writerow(ROW_KEYS)
    for row in rows:
        writer.writerow([_csv_value(row[k]) for k in ROW_KEYS])
    _atomic_write(os.path.join(out, 'runs.csv'), buf.getvalue())
    strict = [{k: (None if isinstance(row[k], float) and not math.isfinite(row[k])
                   else row[k]) for k in ROW_KEYS} for row in rows]
    _atomic_write(os.path.join(out, 'runs.json'),
                  json.dumps(strict, indent=None, allow_nan=False) + '\n')


_INT_KEYS = ('index', 'seed', 'delay_steps')
_STR_KEYS = ('controller', 'scenario')


def read_rows(path: str) -> List[Row]:
    """
    Read a ``runs.csv`` (or the DIR holding it) back into row dicts with their types.

    Parameters
    ----------
    path : str
        The ``runs.csv`` file or the study directory holding it.

    Returns
    -------
    list of dict
        The rows; floats parse back bit for bit (written with repr); ``diverged`` is a bool.

    Raises
    ------
    ValueError
        Naming the line, when the file is not a study's runs.csv.
    OSError
        The file cannot be read.
    """
    if os.path.isdir(path):
        path = os.path.join(path, 'runs.csv')
    with open(path, 'r', encoding='utf-8', newline='') as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header != list(ROW_KEYS):
            raise ValueError('%s: line 1: not a study runs.csv header' % path)
        rows: List[Row] = []
        for number, values in enumerate(reader, start=2):
            if len(values) != len(ROW_KEYS):
                raise ValueError('%s: line %d: %d fields, expected %d'
                                 % (path, number, len(values), len(ROW_KEYS)))
            row: Row = {}
            for key, text in zip(ROW_KEYS, values):
                try:
                    if key in _STR_KEYS:
                        row[key] = text
                    elif key in _INT_KEYS:
                        row[key] = int(text)
                    elif key == 'diverged':
                        if text not in ('true', 'false'):
                            raise ValueError(text)
                        row[key] = text == 'true'
                    else:
                        row[key] = float(text)
                except ValueError:
                    raise ValueError('%s: line %d: %s: bad value %r'
                                     % (path, number, key, text)) from None
            rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------------
# command line

class _Terminated(BaseException):
    """SIGINT or SIGTERM: a BaseException, so no ``except Exception`` swallows it."""


def _on_signal(signum: int, frame: Optional[FrameType]) -> None:
    raise _Terminated()


def main(argv: Optional[List[str]] = None) -> int:
    """
    Entry point of ``study``; returns the exit status.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0; 1 when some run failed; 2 with one line ``study: error: ...`` for a bad spec or
        option; 130 when interrupted.
    """
    parser = argparse.ArgumentParser(prog='study', description=__doc__.strip().splitlines()[0])
    parser.add_argument('spec', help='study spec (YAML), e.g. studies/smoke.yaml')
    parser.add_argument('--out', required=True, help='output folder (created)')
    parser.add_argument('--workers', type=int, default=None,
                        help='local worker processes (default: the cores, %d)'
                        % default_workers())
    parser.add_argument('--scheduler', default=None,
                        help='address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786')
    parser.add_argument('--runs', type=int, default=None,
                        help="runs per controller and scenario instead of the spec's")
    parser.add_argument('--engine', default='auto', choices=ENGINES,
                        help='fast (compiled_loop.run_many), scalar (scalar_loop.run_one) or '
                        'auto (fast when available)')
    parser.add_argument('--batch', type=int, default=None,
                        help='runs per Dask task (default: %s)'
                        % ', '.join('%s %d' % kv for kv in DEFAULT_BATCH.items()))
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--progress', dest='progress', action='store_true', default=None,
                       help='show a progress bar with ETA (default: when stderr is a terminal)')
    group.add_argument('--no-progress', dest='progress', action='store_false')
    args = parser.parse_args(argv)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    # SIGINT (Ctrl-C) and SIGTERM both end the study the same way: the Dask client and
    # cluster are closed in order (the finished runs are in the cache already)
    previous = {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        summary = run_study(args.spec, args.out, workers=args.workers,
                            scheduler=args.scheduler, engine=args.engine, batch=args.batch,
                            progress=progress, runs=args.runs)
    except (SpecError, StudyError) as err:
        print('study: error: %s' % err, file=sys.stderr)
        return 2
    except StudyFailed as err:
        print('study: error: %s; the finished runs are cached in %s, no runs.csv written'
              % (err, os.path.join(args.out, 'cache.jsonl')), file=sys.stderr)
        return 1
    except (KeyboardInterrupt, _Terminated):
        print('study: interrupted; finished runs are cached in %s'
              % os.path.join(args.out, 'cache.jsonl'), file=sys.stderr)
        return 130
    except OSError as err:
        print('study: error: %s' % err, file=sys.stderr)
        return 2
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    rows = summary['rows']
    diverged = sum(bool(r['diverged']) for r in rows)
    print('study: %d runs (%d executed, %d from the cache) on %s, engine %s, in %.1f s; '
          '%d diverged; wrote %s and %s'
          % (summary['total'], summary['executed'], summary['reused'], summary['where'],
             summary['engine'], summary['elapsed'], diverged,
             os.path.join(args.out, 'runs.csv'), os.path.join(args.out, 'runs.json')))
    if summary['skipped_cache_lines']:
        print('study: %d malformed cache line(s) skipped (their runs were run again)'
              % summary['skipped_cache_lines'])
    return 0


if __name__ == '__main__':
    sys.exit(main())
