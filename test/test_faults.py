"""Faults of a real run: a full disk, a damaged bag, and what each command says about it.

The bag is the default scenario's (10001 steps) recorded by a real `run_scenario`; the
damaged copies are checked against an independent reader: the `mcap` library reading each
chunk of the intact original's chunk index from the damaged file on its own (CRC checked).
"""

import io
import json
import os
from pathlib import Path
import random
import shutil
import subprocess
import sys

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel
from mcap.records import Message
from mcap.stream_reader import StreamReader
import pytest
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import launcher
from roofbolter_analysis import loss as lossmod
from roofbolter_study.runconfig import RunConfig

STEP_TOPICS = ('/roofbolter/measured_speed', '/roofbolter/valve_command',
               '/roofbolter/plant_truth', '/roofbolter/controller_state', '/clock')
N = 10000


def _command(module, *args, timeout=300):
    return subprocess.run([sys.executable, '-m', module, *args], capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture(scope='module')
def real_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('real') / 'run'
    result = launcher.run(RunConfig(scenario='default'), out=str(out), quiet=True, plots=False)
    assert result['completed'], result['problems']
    return Path(result['bag'])


def _chunks(bagdir):
    """(ChunkIndex list, channel id -> topic) of an intact bag's summary."""
    with open(bagdir / 'bag_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    return summary.chunk_indexes, {c.id: c.topic for c in summary.channels.values()}


def _independent_counts(data, chunk_indexes, topics):
    """Messages per topic in the chunks of `data` (bytes) that the mcap library reads intact.

    Each chunk of the original's index is read from `data` at its offset by its own
    `StreamReader` with CRC validation; a chunk that raises is damaged and counts nothing.
    A message counts for its topic when its channel's record survived (in an intact chunk,
    or in the damaged file's summary when that still reads); else it is one without a
    channel.  Returns (counts per topic, messages without a channel).
    """
    counts = dict.fromkeys(topics.values(), 0)
    known = set()
    try:
        known.update(make_reader(io.BytesIO(data)).get_summary().channels)
    except Exception:
        pass                           # no readable summary: only the chunks' records
    by_channel = {}
    for ci in chunk_indexes:
        piece = io.BytesIO(data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length])
        found = []
        try:
            for r in StreamReader(piece, skip_magic=True, validate_crcs=True).records:
                if isinstance(r, Message):
                    found.append(r)
                elif isinstance(r, Channel):
                    known.add(r.id)
        except EndOfFile:              # after the chunk: the piece holds nothing else
            if piece.tell() != ci.chunk_length:
                continue
        except Exception:
            continue
        for m in found:
            by_channel[m.channel_id] = by_channel.get(m.channel_id, 0) + 1
    unknown = 0
    for cid, n in by_channel.items():
        if cid in known:
            counts[topics[cid]] += n
        else:
            unknown += n
    return counts, unknown


def _damaged_copy(real_bag, dest, positions, cut=None):
    shutil.copytree(real_bag, dest)
    path = dest / 'bag_0.mcap'
    data = bytearray(path.read_bytes())
    rng = random.Random(17)
    for pos in positions:
        data[pos] ^= rng.randrange(1, 256)
    if cut is not None:
        del data[cut:]
    path.write_bytes(bytes(data))
    return bytes(data)


def _chunk_middle(ci):
    return ci.chunk_start_offset + ci.chunk_length // 2


def _recover_and_check(bagdir, data, chunk_indexes, topics):
    proc = _command('roofbolter_analysis.recover', str(bagdir))
    expected, unknown = _independent_counts(data, chunk_indexes, topics)
    info = bagmod.bag_info(bagdir)
    got = {name: t.message_count for name, t in info.topics.items()}
    for topic, count in expected.items():
        assert got.get(topic, 0) == count, (topic, got, expected, proc.stdout)
    if unknown:
        assert f'{unknown} messages without a channel' in proc.stdout, proc.stdout
    else:
        assert 'without a channel' not in proc.stdout, proc.stdout
    return proc, info, expected


@pytest.mark.parametrize('where', ['start', 'middle', 'end', 'several'])
def test_recover_keeps_every_intact_chunk_of_a_damaged_real_bag(real_bag, tmp_path, where):
    chunk_indexes, topics = _chunks(real_bag)
    assert len(chunk_indexes) >= 5, 'the default bag should have several chunks'
    pick = {'start': [0], 'middle': [len(chunk_indexes) // 2], 'end': [-1],
            'several': [1, 3, len(chunk_indexes) - 2]}[where]
    damaged = [chunk_indexes[i] for i in pick]
    data = _damaged_copy(real_bag, tmp_path / 'bag', [_chunk_middle(ci) for ci in damaged])
    proc, info, expected = _recover_and_check(tmp_path / 'bag', data, chunk_indexes, topics)
    assert proc.returncode == 3, (proc.stdout, proc.stderr)
    assert 'Traceback' not in proc.stderr
    assert f'{len(damaged)} damaged record(s) skipped' in proc.stdout
    assert sum(expected.values()) < sum(
        t.message_count for t in bagmod.bag_info(real_bag).topics.values())
    # the loss account names the missing steps per topic, as ranges, and they are exact
    account = lossmod.bag_loss(info.custom_data)
    assert account['final'] == N and account['incomplete']
    original = bagmod.bag_info(real_bag).topics
    gaps = False
    for topic in STEP_TOPICS[:-1]:
        steps = {msg.step for _, _, _, msg in bagmod.read_bag(tmp_path / 'bag', [topic])}
        want = [k for k in range(N + 1) if k not in steps]
        ranges = account['ranges'].get(topic, [])
        assert [k for a, b in ranges for k in range(a, b + 1)] == want, topic
        assert account['missing'][topic] == len(want)
        assert len(want) == original[topic].message_count - expected[topic]
        if want:
            assert f'{topic}: {len(want)} [steps ' in proc.stdout
            gaps = True
    # scoring refuses it, or scores it with --allow-gaps and prints the gaps
    score = _command('roofbolter_analysis.scoring', str(tmp_path / 'bag'))
    assert score.returncode == 2 and 'INCOMPLETE' in score.stderr
    score = _command('roofbolter_analysis.scoring', '--allow-gaps', str(tmp_path / 'bag'))
    assert score.returncode == 0 and 'INCOMPLETE' in score.stdout
    assert ('steps missing: ' if gaps else 'recover skipped data: ') in score.stderr
    assert gaps or where == 'start'
    # the rebuilt bag is a clean MCAP: a second recover finds nothing to rebuild
    again = _command('roofbolter_analysis.recover', str(tmp_path / 'bag'))
    assert again.returncode == 3 and 'nothing to rebuild' in again.stdout


def test_recover_of_random_damage_and_a_truncated_tail(real_bag, tmp_path):
    chunk_indexes, topics = _chunks(real_bag)
    size = (real_bag / 'bag_0.mcap').stat().st_size
    last = chunk_indexes[-1]
    cut = _chunk_middle(last)                         # inside the last chunk
    rng = random.Random(5)
    positions = sorted(rng.randrange(chunk_indexes[0].chunk_start_offset, cut)
                       for _ in range(200))
    data = _damaged_copy(real_bag, tmp_path / 'bag', positions, cut=cut)
    assert len(data) < size
    (tmp_path / 'bag' / 'metadata.yaml').unlink()     # as after a hard kill
    proc, info, expected = _recover_and_check(tmp_path / 'bag', data, chunk_indexes, topics)
    assert proc.returncode == 3 and 'INCOMPLETE' in proc.stdout, proc.stdout
    assert 'Traceback' not in proc.stderr


def test_recover_of_an_undamaged_real_bag_is_rc_0(real_bag, tmp_path):
    shutil.copytree(real_bag, tmp_path / 'bag')
    proc = _command('roofbolter_analysis.recover', str(tmp_path / 'bag'))
    assert proc.returncode == 0, proc.stdout
    assert f'no step missing up to step {N}' in proc.stdout


def _mount_tmpfs(path, size):
    path.mkdir()
    proc = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=%s' % size, 'tmpfs', str(path)],
                          capture_output=True, text=True)
    return proc.returncode == 0


def test_after_a_full_disk_the_account_is_what_the_bag_holds(tmp_path):
    full = tmp_path / 'full'
    if not _mount_tmpfs(full, '2m'):
        pytest.skip('cannot mount a tmpfs here (needs root)')
    try:
        out = full / 'run'
        proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', '--quiet',
                               '--no-plots', '--out', str(out)], capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 1, proc.stderr
        bag = out / 'bag'
        info = bagmod.bag_info(bag)
        account = lossmod.bag_loss(info.custom_data)
        assert account['incomplete'] and 'No space left' in account['write_error']
        final = account['final']
        assert final is not None and final > 0
        for topic in STEP_TOPICS:
            steps = set()
            for _, _, _, msg in bagmod.read_bag(bag, [topic]):
                steps.add(msg.step if hasattr(msg, 'step') else
                          round((msg.clock.sec * 10**9 + msg.clock.nanosec) / 2e6))
            top = final if topic in ('/roofbolter/measured_speed', '/roofbolter/plant_truth',
                                     '/clock') else final - 1
            want = [k for k in range(top + 1) if k not in steps]
            assert info.topics[topic].message_count == len(steps)
            assert account['missing'][topic] == len(want) > 0, topic
            ranges = account['ranges'][topic]
            assert [k for a, b in ranges for k in range(a, b + 1)] == want, topic
        score = _command('roofbolter_analysis.scoring', str(bag))
        assert score.returncode == 2 and 'INCOMPLETE' in score.stderr, score.stderr
        assert 'No space left on device' in score.stderr
        score = _command('roofbolter_analysis.scoring', '--allow-gaps', str(bag))
        assert score.returncode == 0 and '(INCOMPLETE: ' in score.stdout
        rec = _command('roofbolter_analysis.recover', str(bag))
        assert rec.returncode == 3 and 'INCOMPLETE' in rec.stdout, rec.stdout
        assert 'no step missing' not in rec.stdout
    finally:
        subprocess.run(['umount', '-l', str(full)], capture_output=True)
    assert not os.path.ismount(full)


def test_missing_ranges_are_exact_for_random_ledgers():
    rng = random.Random(3)
    for _ in range(300):
        ledger = lossmod.StepLedger()
        got = set()
        n = rng.randint(0, 200)
        for _ in range(rng.randint(0, 300)):
            k = rng.randint(0, n + 20)
            ledger.add(k)
            got.add(k)
        final = rng.randint(-1, n + 30)
        ranges = ledger.missing_ranges(final, limit=10**9)
        want = [k for k in range(final + 1) if k not in got]
        assert [k for a, b in ranges for k in range(a, b + 1)] == want
        assert all(a[1] + 1 < b[0] for a, b in zip(ranges, ranges[1:]))
        assert sum(b - a + 1 for a, b in ranges) == ledger.missing(final)
    ledger = lossmod.StepLedger()
    for k in range(0, 1000, 2):
        ledger.add(k)
    assert ledger.missing_ranges(999, limit=3) == [[1, 1], [3, 3], [5, 999]]
    assert json.loads(json.dumps(ledger.missing_ranges(10))) == [[1, 1], [3, 3], [5, 5],
                                                                 [7, 7], [9, 9]]


COMMANDS = {
    'recorder': 'roofbolter_analysis.recorder_node', 'replay': 'roofbolter_analysis.replay_node',
    'score': 'roofbolter_analysis.scoring', 'recover': 'roofbolter_analysis.recover',
    'run_scenario': 'roofbolter_analysis.launcher', 'compare': 'roofbolter_analysis.compare',
    'live_view': 'roofbolter_analysis.live_view', 'bench_graph': 'roofbolter_analysis.bench_graph',
    'controller_node': 'roofbolter_control.controller_node',
    'plant_node': 'roofbolter_plant.plant_node', 'batch': 'roofbolter_study.batch',
}


@pytest.mark.parametrize('where', ['--help', '--ros-args --help', '--ros-args -p a:=1 -h'])
@pytest.mark.parametrize('name', sorted(COMMANDS))
def test_every_command_prints_its_help_and_exits_0(name, where):
    ros = name.endswith('_node') or name in ('recorder', 'replay', 'live_view')
    if '-p' in where and not ros:
        pytest.skip('not a ROS node: no parameters after --ros-args')
    proc = _command(COMMANDS[name], *where.split(), timeout=120)
    assert proc.returncode == 0, (proc.stdout, proc.stderr)
    assert proc.stdout.startswith('usage: '), proc.stdout
    assert 'Traceback' not in proc.stderr
    if ros:
        assert '--ros-args' in proc.stdout and '-p NAME:=VALUE' in proc.stdout


@pytest.mark.parametrize('name', ['plant_node', 'controller_node', 'recorder', 'replay'])
def test_an_unknown_ros_argument_is_one_line_and_exit_2(name):
    proc = _command(COMMANDS[name], '--ros-args', '--bogus', timeout=120)
    assert proc.returncode == 2
    assert proc.stderr == (f'{name}: error: unknown ROS argument(s) after --ros-args: '
                           f"['--bogus'] (see {name} --help)\n")


def test_the_readme_replay_recipe_feeds_every_measurement_to_a_live_controller(real_bag):
    """`controller_node ... &` then `replay BAG --topics measured_speed active_setpoint ...`."""
    import signal
    ctl = subprocess.Popen([sys.executable, '-m', 'roofbolter_control.controller_node',
                            '--ros-args', '-p', 'algorithm:=adrc'], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        proc = _command('roofbolter_analysis.replay_node', str(real_bag), '--topics',
                        '/roofbolter/measured_speed', '/roofbolter/active_setpoint', '--rate',
                        '1',
                        timeout=600)
        assert proc.returncode == 0, proc.stderr
        # one reader each: the controller follows active_setpoint only
        assert ('replay: subscribers: /roofbolter/active_setpoint: 1, '
                '/roofbolter/measured_speed: 1' in proc.stdout), proc.stdout
        import time
        time.sleep(3.0)   # acknowledged is received, not yet taken: let it take the last
        ctl.send_signal(signal.SIGINT)
        out, err = ctl.communicate(timeout=60)
    finally:
        if ctl.poll() is None:
            ctl.kill()
            ctl.communicate()
    assert ctl.returncode == 0, err
    line = [x for x in err.splitlines() if 'controller_node: counters: ' in x][-1]
    import ast
    counters = ast.literal_eval(line.split('counters: ', 1)[1])
    assert counters['measurements'] == N + 1, counters
    assert counters['updates'] == N + 1, counters


def _start_and_stop(module, *ros_args, ready='ready'):
    """Start a node; return (started, exit status, output): stopped by SIGINT once ready."""
    import graph
    proc = graph.start_node(module, *ros_args)
    try:
        started = graph.wait_for_text(proc, ready, timeout=120)
        code = graph.stop(proc) if proc.poll() is None else proc.returncode
    finally:
        if proc.poll() is None:
            graph.stop(proc, timeout=30)
    return started, code, graph.output(proc)


NODES = {'controller_node': 'roofbolter_control.controller_node',
         'plant_node': 'roofbolter_plant.plant_node'}


@pytest.mark.parametrize('name', sorted(NODES))
def test_an_unknown_parameter_on_the_command_line_is_one_line_and_exit_2(name):
    proc = _command(NODES[name], '--ros-args', '-p', 'zzz_unknown:=1.0', timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    who = '/roofbolter/' + name.split('_')[0]
    assert proc.stderr.endswith(f"{name}: error: unknown parameter 'zzz_unknown': {who} has "
                                'no such parameter\n'), proc.stderr
    assert proc.stderr.count('\n') == 1 and 'Traceback' not in proc.stderr


def test_an_unknown_key_in_the_nodes_params_file_is_an_error_even_10000_deep(tmp_path):
    deep = tmp_path / 'deep.yaml'
    deep.write_text('/**/controller:\n  ros__parameters:\n    tau1: 0.6\n    zzz: '
                    + '{a: ' * 10000 + '1' + '}' * 10000 + '\n')
    proc = _command(NODES['controller_node'], '--ros-args', '--params-file', str(deep),
                    timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "controller_node: error: unknown parameter 'zzz.a.a." in proc.stderr
    assert proc.stderr.count('\n') == 1 and 'Traceback' not in proc.stderr


def test_an_unknown_key_of_a_shared_params_file_is_one_warning(tmp_path):
    shared = tmp_path / 'shared.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    shared_only: 1.0\n'
                      '/**/controller:\n  ros__parameters:\n    tau1: 0.6\n')
    started, code, text = _start_and_stop(NODES['controller_node'], '--params-file',
                                          str(shared))
    assert started and code == 0, text
    assert text.count("ignoring parameter 'shared_only' of a shared parameter file") == 1
    assert 'tau1 = 0.6' in text


@pytest.mark.parametrize('value,shown', [('5e-324', '5e-324'), ('1', '1.0'),
                                         ('2.5E+1', '25.0')])
def test_every_declared_range_end_and_number_spelling_can_be_set(value, shown):
    started, code, text = _start_and_stop(NODES['controller_node'], '-p', f'k2:={value}')
    assert started and code == 0, text
    assert f'set at start: k2 = {shown}' in text, text


def test_the_plant_takes_an_integer_for_a_float_parameter():
    started, code, text = _start_and_stop(NODES['plant_node'], '-p', 'start_delay:=1',
                                          '-p', 'min_subscribers:=5', ready='plant ready')
    assert started and code == 0, text


@pytest.mark.parametrize('value', ['k2=abc', 'zzz_unknown=1', 'k2=.inf', 'k2=nan',
                                   'h=0.004', 'k4=1e-400', 'k2=true'])
def test_run_scenario_refuses_a_bad_start_value_before_any_node_starts(tmp_path, value):
    out = tmp_path / 'run'
    proc = _command('roofbolter_analysis.launcher', '--quiet', '--no-plots', '--scenario',
                    'step', '--out', str(out), '--set', value, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith('run_scenario: error: ') and proc.stderr.count('\n') == 1
    # no node started: no bag, no node log (parameters.yaml may have been begun)
    assert not (out / 'bag').exists() and not list(out.glob('*.log'))


def test_run_scenario_sets_the_declared_lower_bound_of_a_gain(tmp_path):
    out = tmp_path / 'run'
    proc = _command('roofbolter_analysis.launcher', '--quiet', '--no-plots', '--scenario',
                    'step', '--out', str(out), '--set', 'k2=5e-324', timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert 'set at start: k2 = 5e-324' in (out / 'controller.log').read_text()
