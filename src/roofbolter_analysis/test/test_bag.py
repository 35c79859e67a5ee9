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

"""Bag writing and reading, compatibility with the mcap and rosbags readers, bad bags."""

import os
from pathlib import Path
import zlib

import pytest
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import bag_repair
from roofbolter_analysis import msgdefs
from roofbolter_analysis import topics as tp
from roofbolter_analysis import writer as writermod
import synth
import yaml

RELIABLE_1000 = {'history': 'keep_last', 'depth': 1000, 'reliability': 'reliable',
                 'durability': 'volatile'}
LATCHED_1 = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
             'durability': 'transient_local'}


def small_bag(path, steps=50, compression=None, chunk_size=768 * 1024):
    s = synth.store(tp.CONTROLLER_STATE_TYPE, tp.PLANT_TRUTH_TYPE)
    w = writermod.BagWriter(path, compression, chunk_size=chunk_size)
    hs = w.add_topic(tp.CONTROLLER_STATE, tp.CONTROLLER_STATE_TYPE, [RELIABLE_1000])
    ht = w.add_topic(tp.PLANT_TRUTH, tp.PLANT_TRUTH_TYPE, [RELIABLE_1000])
    sent = {tp.CONTROLLER_STATE: [], tp.PLANT_TRUTH: []}
    for k in range(steps):
        ns = k * 1_000_000
        a = synth.controller_state(s, k, ns, x_d1=0.5 * k, u=-0.25 * k)
        b = synth.plant_truth(s, k, ns, speed=0.5 * k - 0.1)
        w.write(hs, ns, a)
        w.write(ht, ns, b)
        sent[tp.CONTROLLER_STATE].append(a)
        sent[tp.PLANT_TRUTH].append(b)
    w.set_custom_data('scenario', 'unit-test')
    w.close()
    return sent


def test_roundtrip_and_metadata(tmp_path):
    path = tmp_path / 'run'
    sent = small_bag(path)
    files = sorted(p.name for p in path.iterdir())
    assert files == ['metadata.yaml', 'run_0.mcap']
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == 100
    assert meta['relative_file_paths'] == ['run_0.mcap']
    assert meta['files'][0]['message_count'] == 100
    assert meta['duration']['nanoseconds'] == 49_000_000
    assert meta['custom_data'] == {'scenario': 'unit-test'}
    assert meta['ros_distro']
    for key in ('compression_format', 'compression_mode', 'starting_time'):
        assert key in meta
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    cs = topics[tp.CONTROLLER_STATE]
    assert cs['message_count'] == 50
    tm = cs['topic_metadata']
    assert tm['type'] == tp.CONTROLLER_STATE_TYPE
    assert tm['serialization_format'] == 'cdr'
    assert tm['type_description_hash'] == msgdefs.installed_type_hash(tp.CONTROLLER_STATE_TYPE)
    assert tm['type_description_hash'].startswith('RIHS01_')
    qos = tm['offered_qos_profiles']
    assert isinstance(qos, list) and qos[0]['reliability'] == 'reliable'
    assert qos[0]['depth'] == 1000 and qos[0]['deadline'] == {'sec': 0, 'nsec': 0}

    got = {tp.CONTROLLER_STATE: [], tp.PLANT_TRUTH: []}
    for m in bagmod.read_raw(path):
        got[m.topic].append(m.data)
    assert got == sent
    decoded = [(topic, msg.step) for topic, _, _, msg in bagmod.read_bag(path,
                                                                         [tp.PLANT_TRUTH])]
    assert decoded == [(tp.PLANT_TRUTH, k) for k in range(50)]
    info = bagmod.bag_info(path)
    assert info.message_count == 100 and info.duration_ns == 49_000_000
    assert 'Count: 50' in info.to_text()


def test_mcap_library_reads_it(tmp_path):
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    path = tmp_path / 'run'
    small_bag(path, steps=2000, chunk_size=20000)
    mcap_file = path / 'run_0.mcap'
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 4000
        assert len(summary.chunk_indexes) > 10
        schemas = {s.name: s for s in summary.schemas.values()}
        schema = schemas[tp.CONTROLLER_STATE_TYPE]
        assert schema.encoding == 'ros2msg'
        text = schema.data.decode()
        assert text == msgdefs.message_definition(tp.CONTROLLER_STATE_TYPE)
        assert '=' * 80 + '\nMSG: std_msgs/Header\n' in text
        assert '=' * 80 + '\nMSG: builtin_interfaces/Time\n' in text
        channels = {c.topic: c for c in summary.channels.values()}
        channel = channels[tp.CONTROLLER_STATE]
        assert channel.message_encoding == 'cdr'
        assert channel.metadata['topic_type_hash'] == msgdefs.installed_type_hash(
            tp.CONTROLLER_STATE_TYPE)
        assert yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]['depth'] == 1000
        names = [m.name for m in reader.iter_metadata()]
        assert names == ['rosbag2']
        serialized = next(reader.iter_metadata()).metadata['serialized_metadata']
        assert yaml.safe_load(serialized)['message_count'] == 4000
        log_times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        assert len(log_times) == 4000 and log_times == sorted(log_times)
    with open(mcap_file, 'rb') as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    assert type(records[-1]).__name__ == 'Footer'


def test_message_indexes_point_at_their_messages(tmp_path):
    """Check every MessageIndex entry against the chunk it follows (mcap's own parser)."""
    import struct
    from mcap.records import Chunk
    from mcap.records import MessageIndex
    from mcap.stream_reader import StreamReader
    path = tmp_path / 'run'
    small_bag(path, steps=500, chunk_size=6000)
    chunk = None
    checked = 0
    with open(path / 'run_0.mcap', 'rb') as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                chunk = record.data
                assert record.uncompressed_crc == zlib.crc32(chunk)
            elif isinstance(record, MessageIndex):
                for log_time, offset in record.records:
                    opcode, _length, channel, _seq, stamp = struct.unpack_from(
                        '<BQHIQ', chunk, offset)
                    assert (opcode, channel, stamp) == (0x05, record.channel_id, log_time)
                    checked += 1
    assert checked == 1000


@pytest.mark.parametrize('compression', [None, 'lz4', 'zstd'])
def test_rosbags_reader_reads_it(tmp_path, compression):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    path = tmp_path / 'run'
    small_bag(path, steps=300, compression=compression, chunk_size=5000)
    with Reader(path) as r:
        assert r.message_count == 600
        conns = {c.topic: c for c in r.connections}
        c = conns[tp.PLANT_TRUTH]
        assert c.msgtype == tp.PLANT_TRUTH_TYPE
        assert c.digest == msgdefs.installed_type_hash(tp.PLANT_TRUTH_TYPE)
        assert c.msgcount == 300
        assert c.ext.offered_qos_profiles[0].depth == 1000
    with AnyReader([path]) as r:
        steps = [r.deserialize(raw, c.msgtype).step for c, _, raw in r.messages()
                 if c.topic == tp.PLANT_TRUTH]
    assert steps == list(range(300))
    assert [m.data for m in bagmod.read_raw(path, [tp.PLANT_TRUTH])][0]


def test_lz4_bag_reads_with_mcap_library(tmp_path):
    from mcap.reader import make_reader
    path = tmp_path / 'run'
    small_bag(path, steps=200, compression='lz4', chunk_size=4000)
    with open(path / 'run_0.mcap', 'rb') as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == 400


def test_refuses_existing_non_empty_dir(tmp_path):
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'something').write_text('x')
    with pytest.raises(bagmod.BagError, match='not empty'):
        writermod.BagWriter(tmp_path / 'old')
    (tmp_path / 'empty').mkdir()
    writermod.BagWriter(tmp_path / 'empty').close()
    (tmp_path / 'afile').write_text('x')
    with pytest.raises(bagmod.BagError, match='file'):
        writermod.BagWriter(tmp_path / 'afile')


def test_close_is_idempotent_and_counts(tmp_path):
    w = writermod.BagWriter(tmp_path / 'b')
    h = w.add_topic('/x', 'std_msgs/msg/String', '')
    assert w.add_topic('/x', 'std_msgs/msg/String') is h
    with pytest.raises(bagmod.BagError, match='already'):
        w.add_topic('/x', 'std_msgs/msg/Bool')
    w.write(h, 5, b'\x00\x01\x00\x00\x02\x00\x00\x00a\x00')
    assert w.message_counts == {'/x': 1}
    first = w.close()
    assert w.close() == first
    assert bagmod.bag_info(tmp_path / 'b').topics['/x'].message_count == 1
    assert list(bagmod.read_bag(tmp_path / 'b'))[0][3].data == 'a'


def test_qos_conversion_from_rclpy_like_objects():
    class Policy:

        def __init__(self, name):
            self.name = name

    class Dur:

        def __init__(self, ns):
            self.nanoseconds = ns

    class Profile:
        history = Policy('KEEP_LAST')
        depth = 7
        reliability = Policy('BEST_EFFORT')
        durability = Policy('TRANSIENT_LOCAL')
        deadline = Dur(9223372036854775807)
        lifespan = Dur(1_500_000_000)
        liveliness = Policy('AUTOMATIC')
        liveliness_lease_duration = Dur(0)
        avoid_ros_namespace_conventions = False

    d = bagmod.qos_to_dict(Profile())
    assert d['history'] == 'keep_last' and d['depth'] == 7
    assert d['reliability'] == 'best_effort' and d['durability'] == 'transient_local'
    assert d['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert d['lifespan'] == {'sec': 1, 'nsec': 500_000_000}
    assert bagmod.normalize_qos_profiles('') == []
    assert bagmod.normalize_qos_profiles(bagmod._qos_yaml([d])) == [d]


# -- bad bags ----------------------------------------------------------------------------
def _rewrite_metadata(path, change):
    f = path / 'metadata.yaml'
    data = yaml.safe_load(f.read_text())
    change(data['rosbag2_bagfile_information'])
    f.write_text(yaml.safe_dump(data, sort_keys=False))


def _count_lie(m):
    m['topics_with_message_count'][0]['message_count'] += 7


def _type_lie(m):
    m['topics_with_message_count'][0]['topic_metadata']['type'] = 'std_msgs/msg/String'


def _extra_topic(m):
    m['topics_with_message_count'].append({'topic_metadata': {
        'name': '/ghost', 'type': 'std_msgs/msg/String', 'serialization_format': 'cdr',
        'offered_qos_profiles': [], 'type_description_hash': ''}, 'message_count': 3})


def _total_lie(m):
    m['message_count'] = 1


def _missing_file(m):
    m['relative_file_paths'] = ['elsewhere_0.mcap']


def _sqlite(m):
    m['storage_identifier'] = 'sqlite3'


def _hash_lie(m):
    m['topics_with_message_count'][0]['topic_metadata']['type_description_hash'] = \
        'RIHS01_' + '0' * 64


@pytest.mark.parametrize('change, expected', [
    (_count_lie, 'says /roofbolter/controller_state has 57 messages; the .mcap holds 50'),
    (_type_lie, 'says /roofbolter/controller_state is std_msgs/msg/String'),
    (_extra_topic, 'lists topic /ghost'),
    (_total_lie, 'says the bag has 1 messages'),
    (_missing_file, 'lists elsewhere_0.mcap, which is missing'),
    (_sqlite, "storage 'sqlite3'"),
    (_hash_lie, 'type hash'),
])
def test_lying_metadata(tmp_path, change, expected):
    path = tmp_path / 'run'
    small_bag(path)
    _rewrite_metadata(path, change)
    with pytest.raises(bagmod.BagError) as err:
        bagmod.bag_info(path)
    assert expected in str(err.value)
    with pytest.raises(bagmod.BagError):
        list(bagmod.read_bag(path))


def test_random_bytes(tmp_path):
    path = tmp_path / 'run'
    small_bag(path)
    (path / 'run_0.mcap').write_bytes(os.urandom(5000))
    with pytest.raises(bagmod.BagError, match='not an MCAP file'):
        bagmod.bag_info(path)
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'')
    with pytest.raises(bagmod.BagError, match='empty'):
        bagmod.bag_info(junk)


def test_truncated_and_missing_metadata(tmp_path):
    path = tmp_path / 'run'
    small_bag(path, steps=400, chunk_size=3000)
    data = (path / 'run_0.mcap').read_bytes()
    (path / 'run_0.mcap').write_bytes(data[:len(data) // 2])
    with pytest.raises(bagmod.BagError, match=r'lacks its summary.*recover'):
        bagmod.bag_info(path)
    (path / 'metadata.yaml').unlink()
    with pytest.raises(bagmod.BagError, match=r'no metadata.yaml.*recover'):
        bagmod.bag_info(path)
    with pytest.raises(bagmod.BagError, match='not a bag'):
        bagmod.bag_info(tmp_path)
    with pytest.raises(bagmod.BagError, match='does not exist'):
        bagmod.bag_info(tmp_path / 'nope')
    (tmp_path / 'bad').mkdir()
    (tmp_path / 'bad' / 'metadata.yaml').write_text('{{{: not yaml')
    with pytest.raises(bagmod.BagError, match='not valid YAML'):
        bagmod.bag_info(tmp_path / 'bad')
    (tmp_path / 'bad' / 'metadata.yaml').write_text('just: text\n')
    with pytest.raises(bagmod.BagError, match='rosbag2_bagfile_information'):
        bagmod.bag_info(tmp_path / 'bad')


def _foreign(path, profile, message=True):
    from mcap.writer import Writer
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile=profile, library='other')
        sid = w.register_schema('thing', 'jsonschema', b'{}')
        cid = w.register_channel('/json', 'json', sid)
        if message:
            w.add_message(cid, 1, b'{}', 1)
        w.finish()


def test_foreign_mcap(tmp_path):
    f = tmp_path / 'foreign.mcap'
    _foreign(f, '')
    with pytest.raises(bagmod.BagError, match="profile ''"):
        bagmod.bag_info(f)
    f2 = tmp_path / 'json.mcap'
    _foreign(f2, 'ros2', message=False)
    with pytest.raises(bagmod.BagError, match="encoded as 'json'"):
        bagmod.bag_info(f2)


def test_corrupt_chunk_is_named(tmp_path):
    path = tmp_path / 'run'
    small_bag(path, steps=400, chunk_size=3000)
    f = path / 'run_0.mcap'
    data = bytearray(f.read_bytes())
    from mcap.reader import make_reader
    with open(f, 'rb') as stream:
        offset = make_reader(stream).get_summary().chunk_indexes[2].chunk_start_offset
    data[offset + 80] ^= 0xFF  # inside the records of the third chunk
    f.write_bytes(bytes(data))
    with pytest.raises(bagmod.BagError, match='CRC mismatch'):
        list(bagmod.read_raw(path))


# -- recovery ------------------------------------------------------------------------------
def _expected_prefix(full_file, cut):
    """Messages of chunks wholly before `cut`, from the mcap library's chunk index."""
    from mcap.reader import make_reader
    with open(full_file, 'rb') as f:
        summary = make_reader(f).get_summary()
    return sum(ci.message_end_time - ci.message_start_time + 1
               for ci in summary.chunk_indexes
               if ci.chunk_start_offset + ci.chunk_length <= cut)


def test_recover_truncated_files(tmp_path):
    from mcap.reader import make_reader
    src = tmp_path / 'full'
    w = writermod.BagWriter(src, chunk_size=1500)
    ha = w.add_topic('/a', 'std_msgs/msg/String', [RELIABLE_1000])
    hb = w.add_topic('/b', 'std_msgs/msg/String', [LATCHED_1])
    for i in range(600):
        text = f'message {i}'.encode() + b'\x00'
        cdr = b'\x00\x01\x00\x00' + len(text).to_bytes(4, 'little') + text
        w.write(ha if i % 3 else hb, i, cdr)  # log time i: unique and in file order
    w.close()
    full = (src / 'full_0.mcap').read_bytes()
    size = len(full)
    from mcap.stream_reader import StreamReader
    import io
    stream = io.BytesIO(full)
    next(StreamReader(stream).records)       # the Header record
    header_end = stream.tell()
    cuts = sorted({0, 8, 30, 90, 200, size // 7, size // 3, size // 2, size - 100, size - 1}
                  | {size * k // 23 for k in range(1, 23)})
    for cut in cuts:
        bagdir = tmp_path / f'cut_{cut}'
        bagdir.mkdir()
        (bagdir / 'cut_0.mcap').write_bytes(full[:cut])
        if cut < header_end:
            with pytest.raises(bagmod.BagError, match='MCAP|empty|Header'):
                bag_repair.recover_bag(bagdir)
            continue
        report = bag_repair.recover_bag(bagdir)
        expected = _expected_prefix(src / 'full_0.mcap', cut)
        assert report.recovered_messages == expected, cut
        assert 'cut_0.mcap.damaged' in report.backups
        times = [m.log_time for m in bagmod.read_raw(bagdir)]
        assert times == list(range(expected))
        info = bagmod.bag_info(bagdir)
        assert info.topics.get('/a') is None or \
            info.topics['/a'].offered_qos_profiles[0]['depth'] == 1000
        with open(bagdir / 'cut_0.mcap', 'rb') as f:
            assert sum(1 for _ in make_reader(f).iter_messages()) == expected
        assert bag_repair.recover_bag(bagdir).was_complete


def test_recover_complete_bag_and_metadata_only(tmp_path):
    path = tmp_path / 'run'
    small_bag(path)
    before = (path / 'run_0.mcap').read_bytes()
    report = bag_repair.recover_bag(path)
    assert report.was_complete and report.recovered_messages == 100
    assert 'nothing to rebuild' in report.to_text()
    (path / 'metadata.yaml').unlink()
    report = bag_repair.recover_bag(path)
    assert report.metadata_rebuilt and not report.repaired_files
    assert (path / 'run_0.mcap').read_bytes() == before
    assert bagmod.bag_info(path).message_count == 100
    _rewrite_metadata(path, _count_lie)
    assert bag_repair.recover_bag(path).metadata_rebuilt
    assert bagmod.bag_info(path).topics[tp.CONTROLLER_STATE].message_count == 50


def test_recover_without_backup(tmp_path):
    path = tmp_path / 'run'
    small_bag(path, steps=300, chunk_size=2000)
    f = path / 'run_0.mcap'
    f.write_bytes(f.read_bytes()[:-300])
    (path / 'metadata.yaml').unlink()
    report = bag_repair.recover_bag(path, keep_damaged=False)
    assert report.repaired_files == ['run_0.mcap'] and not report.backups
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    assert report.recovered_messages == 600  # the cut hit the summary only
    assert Path(path / 'metadata.yaml').exists()
