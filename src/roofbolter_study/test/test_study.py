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

"""study.py: rows through Dask equal the scalar loop, any worker count, cache, CLI errors."""

import json
import math
from pathlib import Path

import pytest
from roofbolter_study.scalar_loop import ROW_KEYS
from roofbolter_study.scalar_loop import run_one
from roofbolter_study.spec import load_spec
from roofbolter_study.spec import make_runs
from roofbolter_study.study import fast_engine_available
from roofbolter_study.study import main
from roofbolter_study.study import read_rows
from roofbolter_study.study import run_study
from roofbolter_study.study import write_rows
import yaml

SMOKE = Path(__file__).resolve().parents[3] / 'studies' / 'smoke.yaml'


def without_wall_time(rows):
    return [{k: v for k, v in row.items() if k != 'wall_time'} for row in rows]


def csv_without_wall_time(path):
    lines = Path(path).read_text().splitlines()
    assert lines[0].split(',')[-1] == 'wall_time'
    return [line.rsplit(',', 1)[0] for line in lines]


@pytest.fixture(scope='module')
def reference():
    """Return the smoke study's rows from the scalar loop in this process."""
    return without_wall_time(run_one(run) for run in make_runs(load_spec(SMOKE)))


@pytest.fixture(scope='module')
def one_worker(tmp_path_factory):
    out = tmp_path_factory.mktemp('one')
    return out, run_study(SMOKE, out, workers=1, engine='scalar')


def test_rows_through_dask_equal_the_scalar_loop(one_worker, reference):
    out, summary = one_worker
    assert summary['total'] == summary['executed'] == 8 and summary['reused'] == 0
    assert without_wall_time(summary['rows']) == reference


def test_one_and_two_workers_give_bit_identical_rows(one_worker, tmp_path):
    out1, first = one_worker
    second = run_study(SMOKE, tmp_path, workers=2, engine='scalar')
    assert second['executed'] == 8
    assert without_wall_time(second['rows']) == without_wall_time(first['rows'])
    assert csv_without_wall_time(tmp_path / 'runs.csv') == \
        csv_without_wall_time(out1 / 'runs.csv')


def test_runs_csv_and_json_hold_every_row_exactly(one_worker):
    out, summary = one_worker
    assert read_rows(out) == summary['rows']
    header = (out / 'runs.csv').read_text().splitlines()[0]
    assert header == ','.join(ROW_KEYS)
    assert json.loads((out / 'runs.json').read_text()) == summary['rows']
    meta = json.loads((out / 'study.json').read_text())
    assert meta['total'] == 8 and meta['engine'] == 'scalar'


def test_a_second_run_executes_nothing(one_worker, tmp_path):
    out = tmp_path / 'again'
    first = run_study(SMOKE, out, workers=1, engine='scalar')
    before = (out / 'runs.csv').read_bytes()
    again = run_study(SMOKE, out, workers=1, engine='scalar')
    assert again['executed'] == 0 and again['reused'] == 8
    assert again['rows'] == first['rows']
    assert (out / 'runs.csv').read_bytes() == before


def test_a_changed_spec_runs_only_what_changed(tmp_path):
    out = tmp_path / 'out'
    run_study(SMOKE, out, workers=1, engine='scalar')
    data = yaml.safe_load(SMOKE.read_text())
    data['runs'] = 5                                  # one more index
    data['controllers'] = ['smc_ineso', 'adrc']       # pd_ileso -> adrc
    changed = tmp_path / 'changed.yaml'
    changed.write_text(yaml.safe_dump(data))
    summary = run_study(changed, out, workers=1, engine='scalar')
    # smc_ineso 0-3 reused; smc_ineso 4 and adrc 0-4 new
    assert (summary['executed'], summary['reused']) == (6, 4)
    reference = without_wall_time(run_one(r) for r in make_runs(load_spec(changed)))
    assert without_wall_time(summary['rows']) == reference


def test_a_runs_override_is_exactly_the_first_runs_of_the_full_study(one_worker, tmp_path):
    _, full = one_worker
    sample = run_study(SMOKE, tmp_path, workers=1, engine='scalar', runs=2)
    assert sample['total'] == 4
    assert without_wall_time(sample['rows']) == \
        without_wall_time(r for r in full['rows'] if r['index'] < 2)


def test_a_diverged_row_is_written_as_inf_in_csv_and_null_in_json(tmp_path):
    row = dict.fromkeys(ROW_KEYS, 0)
    row.update(controller='adrc', scenario='step', MAAE=math.inf, diverged=True,
               wall_time=0.5, noise_std=0.1)
    write_rows([row], tmp_path)
    assert ',inf,' in (tmp_path / 'runs.csv').read_text()
    assert json.loads((tmp_path / 'runs.json').read_text())[0]['MAAE'] is None
    back = read_rows(tmp_path)[0]
    assert back['MAAE'] == math.inf and back['diverged'] is True


def test_a_bad_spec_exits_2_with_one_line_naming_the_field(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('seed: 1\nruns: many\ncontrollers: [adrc]\nscenarios: [step]\n')
    assert main([str(bad), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('study: error: runs: must be an integer')
    assert err.count('\n') == 1
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('args, start', [
    (['--workers', '0'], 'study: error: --workers: must be an integer >= 1'),
    (['--batch', '0'], 'study: error: --batch: must be an integer >= 1'),
    (['--runs', '0'], 'study: error: --runs: must be an integer >= 1'),
    (['--workers', '2', '--scheduler', 'tcp://127.0.0.1:1'], 'study: error: --workers:'),
])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, args, start):
    assert main([str(SMOKE), '--out', str(tmp_path), '--engine', 'scalar'] + args) == 2
    err = capsys.readouterr().err
    assert err.startswith(start) and err.count('\n') == 1


def test_the_command_prints_a_summary_and_writes_the_files(tmp_path, capsys):
    assert main([str(SMOKE), '--out', str(tmp_path), '--workers', '1', '--engine', 'scalar',
                 '--progress']) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith('study: 8 runs (8 executed, 0 from the cache) on 1 local '
                                   'worker ')
    assert '8/8' in captured.err and 'run' in captured.err     # the progress bar
    assert len(read_rows(tmp_path)) == 8
    assert main([str(SMOKE), '--out', str(tmp_path), '--engine', 'scalar',
                 '--no-progress']) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith('study: 8 runs (0 executed, 8 from the cache)')
    assert captured.err == ''


def test_the_local_cluster_listens_on_loopback_only():
    import os

    import psutil
    from roofbolter_study.study import _Dask

    with _Dask(1, None) as dask:
        assert dask.client.submit(sum, [1, 2]).result() == 3
        me = psutil.Process(os.getpid())
        listening = [c.laddr for p in [me] + me.children(recursive=True)
                     for c in p.net_connections(kind='inet') if c.status == psutil.CONN_LISTEN]
    assert listening and all(addr.ip == '127.0.0.1' for addr in listening), listening


@pytest.mark.skipif(not fast_engine_available(), reason='roofbolter_study.compiled_loop not built')
def test_the_fast_engine_is_bit_identical_with_one_and_two_workers(tmp_path):
    one = run_study(SMOKE, tmp_path / 'one', workers=1, engine='fast')
    two = run_study(SMOKE, tmp_path / 'two', workers=2, engine='fast', batch=3)
    assert one['engine'] == two['engine'] == 'fast'
    assert without_wall_time(one['rows']) == without_wall_time(two['rows'])
    assert csv_without_wall_time(tmp_path / 'one' / 'runs.csv') == \
        csv_without_wall_time(tmp_path / 'two' / 'runs.csv')


def test_a_run_that_raises_on_a_worker_is_reported_and_the_others_are_kept(tmp_path):
    from roofbolter_study.scalar_loop import Run
    from roofbolter_study.study import execute
    from roofbolter_study.study import StudyFailed

    scenario = Path(__file__).resolve().parents[3] / 'src' / 'roofbolter_plant' / \
        'scenarios' / 'step.yaml'
    gone = tmp_path / 'gone.yaml'
    gone.write_text(scenario.read_text())
    runs = [Run('adrc', 'step', 0, 1), Run('adrc', str(gone), 0, 1), Run('asmc', 'step', 0, 1)]
    gone.unlink()                      # the workers cannot load it
    kept = []
    with pytest.raises(StudyFailed) as info:
        execute(runs, 'scalar', 1, workers=1, on_row=lambda run, row: kept.append(run))
    assert str(info.value).startswith('1 run(s) failed; first: run 0 (adrc on %s): RunError: '
                                      'scenario: ' % gone)
    assert sorted(kept, key=runs.index) == [runs[0], runs[2]]


def test_ctrl_c_closes_the_cluster_keeps_the_cache_and_exits_130(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / 'out'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'roofbolter_study.study', str(SMOKE), '--out', str(out),
         '--runs', '30', '--workers', '2', '--engine', 'scalar', '--no-progress'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        cache = out / 'cache.jsonl'
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if cache.exists() and cache.read_text().count('\n') >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None, 'the study ended before the interrupt'
        os.killpg(proc.pid, signal.SIGINT)          # what Ctrl-C does: the whole group
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 130, stderr
        # (a loaded machine may add Dask's 'event loop was unresponsive' warnings before it)
        assert stderr.splitlines()[-1] == \
            'study: interrupted; finished runs are cached in %s' % cache, stderr
        assert 'Traceback' not in stderr, stderr
        assert not (out / 'runs.csv').exists()
        kept = cache.read_text().count('\n')
        assert 2 <= kept < 60
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:           # the workers are gone too
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            pytest.fail('worker processes outlived the study')
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)
