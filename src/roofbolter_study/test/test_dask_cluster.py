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

"""A real Dask cluster on 127.0.0.1: `dask scheduler` + two `dask worker` processes.

The study sent there with --scheduler gives the rows of the local run bit for bit, and it
still completes, with the same rows, when one worker is killed in the middle.
"""

import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from roofbolter_study.spec import load_spec
from roofbolter_study.study import run_study
import yaml

SMOKE = Path(__file__).resolve().parents[3] / 'studies' / 'smoke.yaml'
DASK = str(Path(sys.executable).parent / 'dask')
TIMEOUT = 120.0     # s, generous: the machine may be loaded


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def kill(proc):
    """SIGKILL the process group of ``proc`` (started with a session of its own) and reap it."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=30)


def assert_listens_on_loopback_only(pid):
    import psutil

    for conn in psutil.Process(pid).net_connections(kind='inet'):
        if conn.status == psutil.CONN_LISTEN:
            assert conn.laddr.ip == '127.0.0.1', conn


def rows_without_wall_time(rows):
    return [{k: v for k, v in row.items() if k != 'wall_time'} for row in rows]


@pytest.fixture
def cluster(tmp_path):
    """Start a scheduler and two single-thread workers on 127.0.0.1; kill them all after."""
    from distributed import Client

    port = free_port()
    address = 'tcp://127.0.0.1:%d' % port
    procs = {}
    logs = []

    def start(name, args):
        log = open(tmp_path / (name + '.log'), 'w')
        logs.append(log)
        procs[name] = subprocess.Popen([DASK] + args, stdout=log, stderr=subprocess.STDOUT,
                                       stdin=subprocess.DEVNULL, start_new_session=True)

    try:
        start('scheduler', ['scheduler', '--host', '127.0.0.1', '--port', str(port),
                            '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
                            '--no-show'])
        for name in ('worker-a', 'worker-b'):
            start(name, ['worker', address, '--nthreads', '1', '--nworkers', '1',
                         '--no-nanny', '--no-dashboard', '--dashboard-address',
                         '127.0.0.1:0', '--host', '127.0.0.1',
                         '--name', name, '--memory-limit', '0'])
        client = Client(address, timeout='%ds' % TIMEOUT)
        try:
            client.wait_for_workers(2, timeout=TIMEOUT)
        finally:
            client.close()
        for proc in procs.values():
            assert_listens_on_loopback_only(proc.pid)
        yield address, procs
    finally:
        for proc in procs.values():
            kill(proc)
        for log in logs:
            log.close()


@pytest.fixture(scope='module')
def local_smoke(tmp_path_factory):
    """Return the smoke study's rows from a LocalCluster run."""
    out = tmp_path_factory.mktemp('local')
    return run_study(SMOKE, out, workers=2, engine='scalar')['rows']


def test_the_cluster_gives_the_local_rows_bit_for_bit(cluster, local_smoke, tmp_path):
    address, _ = cluster
    summary = run_study(SMOKE, tmp_path, scheduler=address, engine='scalar')
    assert summary['executed'] == 8
    assert summary['where'].startswith('the cluster at %s (2 workers)' % address)
    assert rows_without_wall_time(summary['rows']) == rows_without_wall_time(local_smoke)


def test_the_study_completes_when_a_worker_dies_mid_study(cluster, tmp_path):
    address, procs = cluster
    data = yaml.safe_load(SMOKE.read_text())
    data['runs'] = 20                                   # 40 runs: a few seconds on 2 workers
    spec_path = tmp_path / 'longer.yaml'
    spec_path.write_text(yaml.safe_dump(data))
    spec = load_spec(spec_path)
    out = tmp_path / 'out'
    result = {}

    def study():
        try:
            result['summary'] = run_study(spec, out, scheduler=address, engine='scalar')
        except Exception as err:  # noqa: B902 - handed to the test thread below
            result['error'] = err

    thread = threading.Thread(target=study, daemon=True)
    thread.start()
    cache = out / 'cache.jsonl'
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        if cache.exists() and cache.read_text().count('\n') >= 4:
            break
        time.sleep(0.02)
    finished_before = cache.read_text().count('\n')
    assert 4 <= finished_before < 40, 'the kill must land in the middle of the study'
    kill(procs['worker-b'])
    thread.join(TIMEOUT)
    assert not thread.is_alive(), 'the study did not finish after a worker died'
    assert 'error' not in result, result.get('error')
    summary = result['summary']
    assert summary['executed'] == 40 and len(summary['rows']) == 40
    # the rows of the survivors equal a fresh local run (cached rows: the same run_one)
    local = run_study(spec, tmp_path / 'local', workers=2, engine='scalar')['rows']
    assert rows_without_wall_time(summary['rows']) == rows_without_wall_time(local)
