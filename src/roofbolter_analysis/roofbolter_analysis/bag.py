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

"""rosbag2 bags (MCAP storage, metadata version 9) written and read without rosbag2.

A bag is a directory holding `metadata.yaml` and one `<dir name>_0.mcap`, laid out as rosbag2
on ROS 2 Jazzy writes it, so `ros2 bag info/play`, Foxglove, `mcap` and `rosbags` open it:

* MCAP profile 'ros2'; one Schema per type, encoding 'ros2msg', data = the full concatenated
  definition (`msgdefs.message_definition`); one Channel per topic, message encoding 'cdr',
  metadata `offered_qos_profiles` (YAML text, v9 string enums) and `topic_type_hash`
  (RIHS01_...); a Metadata record 'rosbag2' with `serialized_metadata`; summary with
  statistics, chunk and metadata indexes.
* metadata.yaml: `rosbag2_bagfile_information` version 9, storage_identifier mcap, every
  topic with `offered_qos_profiles` as a YAML list and `type_description_hash`, per-topic and
  total message counts, `files`, `custom_data`, `ros_distro`.

Messages are stored in arrival order.  Each message has a log time (the bag timestamp, ns) and
a publish time (ns, the recorder puts the wall-clock receive time there) and a per-topic
sequence number starting at 1.

Reading (`bag_info`, `read_raw`, `read_bag`) checks the bag and raises `BagError` naming what
is missing or inconsistent: no metadata.yaml, a file it lists is missing, a .mcap without its
summary (cut by a hard kill: `recover_bag` / the `recover` command rebuild it), counts, topics
or types in metadata.yaml that disagree with the .mcap, a foreign file (not MCAP, not profile
'ros2', not CDR).  Messages are decoded with rosbags from the definitions stored in the bag
itself, so reading needs no sourced ROS workspace.
"""

import contextlib
from dataclasses import dataclass
from dataclasses import field
import os
from pathlib import Path

import yaml

from . import mcap_io
from . import msgdefs

METADATA_FILE = 'metadata.yaml'
RESERVE_FILE = '.reserve'
"""Space a recording keeps free for its summary (see `BagWriter`); not part of the bag."""
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
_INFINITE_NS = 9223372036854775807
_TOP = 'rosbag2_bagfile_information'


class BagError(Exception):
    """A bag that cannot be written or read: the message names what is missing or wrong."""


def _os_text(exc):
    return f'{exc.filename}: {exc.strerror}' if exc.filename and exc.strerror else str(exc)


# -- QoS ----------------------------------------------------------------------------------
def _duration_dict(value):
    if isinstance(value, dict):
        return {'sec': int(value.get('sec', 0)), 'nsec': int(value.get('nsec', 0))}
    ns = getattr(value, 'nanoseconds', value)
    ns = int(ns if ns is not None else 0)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def _policy_name(value):
    if isinstance(value, str):
        return value.lower()
    name = getattr(value, 'name', None)
    if name is not None:
        return name.lower()
    return str(value)


def qos_to_dict(profile):
    """Return a QoS profile as the dict rosbag2 v9 writes (string enums, {sec, nsec} times).

    :param profile: an rclpy `QoSProfile` (duck-typed, rclpy is not imported) or a dict in
        the same form (missing keys take rosbag2's defaults).
    """
    if isinstance(profile, dict):
        get = profile.get
    else:
        def get(key, default=None):
            return getattr(profile, key, default)
    return {
        'history': _policy_name(get('history', 'keep_last')),
        'depth': int(get('depth', 0) or 0),
        'reliability': _policy_name(get('reliability', 'reliable')),
        'durability': _policy_name(get('durability', 'volatile')),
        'deadline': _duration_dict(get('deadline', {'sec': 0, 'nsec': 0})),
        'lifespan': _duration_dict(get('lifespan', {'sec': 0, 'nsec': 0})),
        'liveliness': _policy_name(get('liveliness', 'automatic')),
        'liveliness_lease_duration': _duration_dict(
            get('liveliness_lease_duration', {'sec': 0, 'nsec': 0})),
        'avoid_ros_namespace_conventions': bool(get('avoid_ros_namespace_conventions', False)),
    }


def normalize_qos_profiles(qos_profiles):
    """Turn '', None, a rosbag2 YAML string or a list of profiles into a list of dicts."""
    if not qos_profiles:
        return []
    if isinstance(qos_profiles, str):
        try:
            loaded = yaml.safe_load(qos_profiles)
        except yaml.YAMLError as exc:
            raise BagError(f'offered_qos_profiles is not YAML: {exc}') from None
        if not loaded:
            return []
        if not isinstance(loaded, list):
            raise BagError('offered_qos_profiles must be a YAML list of profiles')
        qos_profiles = loaded
    if isinstance(qos_profiles, dict) or hasattr(qos_profiles, 'reliability'):
        qos_profiles = [qos_profiles]
    return [qos_to_dict(p) for p in qos_profiles]


def _qos_yaml(profiles):
    if not profiles:
        return '[]'
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).rstrip('\n')


# -- metadata.yaml ------------------------------------------------------------------------
def _metadata_dict(files, topics, custom_data=None, compression_format='',
                   compression_mode=''):
    """Build the inner metadata mapping; files: [(name, start, end, count)], topics: dicts."""
    starts = [f[1] for f in files if f[3]]
    ends = [f[2] for f in files if f[3]]
    start = min(starts) if starts else 0
    end = max(ends) if ends else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f[3] for f in files),
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t['name'],
                    'type': t['type'],
                    'serialization_format': t.get('serialization_format', 'cdr'),
                    'offered_qos_profiles': t.get('offered_qos_profiles', []),
                    'type_description_hash': t.get('type_description_hash', ''),
                },
                'message_count': t['message_count'],
            }
            for t in topics
        ],
        'compression_format': compression_format,
        'compression_mode': compression_mode,
        'relative_file_paths': [f[0] for f in files],
        'files': [
            {
                'path': name,
                'starting_time': {'nanoseconds_since_epoch': fstart if count else 0},
                'duration': {'nanoseconds': (fend - fstart) if count else 0},
                'message_count': count,
            }
            for name, fstart, fend, count in files
        ],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': os.environ.get('ROS_DISTRO') or ROS_DISTRO,
    }


def _dump_yaml(data):
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=1000)


def _write_metadata_file(bagdir, inner):
    path = Path(bagdir, METADATA_FILE)
    tmp = path.with_name(METADATA_FILE + '.tmp')
    tmp.write_text(_dump_yaml({_TOP: inner}), encoding='utf-8')
    os.replace(tmp, path)
    return path


# -- writing ------------------------------------------------------------------------------
class TopicHandle:
    """What `BagWriter.add_topic` returns; pass it to `BagWriter.write`."""

    __slots__ = ('name', 'msgtype', 'channel_id', 'count', 'type_hash', 'qos_profiles',
                 'serialization_format', 'definition')

    def __init__(self, name, msgtype, channel_id, type_hash, qos_profiles,
                 serialization_format, definition):
        self.name = name
        self.msgtype = msgtype
        self.channel_id = channel_id
        self.count = 0
        self.type_hash = type_hash
        self.qos_profiles = qos_profiles
        self.serialization_format = serialization_format
        self.definition = definition

    def __repr__(self):
        return f'TopicHandle({self.name!r}, {self.msgtype!r}, count={self.count})'


class BagWriter:
    """Write a rosbag2 bag: a directory with metadata.yaml (version 9) and one .mcap.

    :param path: bag directory to create; an existing non-empty directory or a file there is
        refused with `BagError` (an existing empty directory is used).
    :param compression: None, 'lz4' or 'zstd' MCAP chunk compression (rosbag2's
        storage-level compression; metadata.yaml then says compression_mode '').
    :param chunk_size: uncompressed chunk size limit (bytes), rosbag2's default 768 KiB.
    :param flush_interval: a chunk older than this is written to disk (s); this bounds what a
        hard kill can lose.  None: only full chunks are written.
    :param reserve: bytes kept free for the summary and metadata.yaml (a file
        `RESERVE_FILE` in the bag directory, removed at `close`): when the disk fills up,
        `close` still writes the summary of what is on disk.  0: none.
    """

    def __init__(self, path, compression=None, *, chunk_size=768 * 1024, flush_interval=0.5,
                 reserve=0):
        self.path = Path(path)
        if self.path.exists():
            if not self.path.is_dir():
                raise BagError(f'cannot create bag {self.path}: a file of that name exists')
            if any(self.path.iterdir()):
                raise BagError(f'cannot create bag {self.path}: the directory exists and is '
                               'not empty (choose a new bag path)')
        compression = (compression or '').lower()
        if compression in ('none',):
            compression = ''
        if compression not in mcap_io.COMPRESSIONS:
            raise BagError(f'unknown compression {compression!r}: use None, lz4 or zstd')
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f'cannot create bag directory {self.path}: {exc}') from None
        self.file_name = f'{self.path.name}_0.mcap'
        try:
            self._mcap = mcap_io.McapWriter(
                self.path / self.file_name, profile='ros2',
                library=f'roofbolter_analysis {_version()}; rosbag2 mcap layout',
                compression=compression, chunk_size=chunk_size, flush_interval=flush_interval)
        except OSError as exc:
            raise BagError(f'cannot create {self.path / self.file_name}: {exc}') from None
        self._schemas = {}
        self._topics = {}
        self._custom_data = {}
        self._closed = False
        self._reserve = None
        if reserve:
            self._reserve = self.path / RESERVE_FILE
            try:
                with open(self._reserve, 'wb') as f:
                    f.write(bytes(int(reserve)))
            except OSError as exc:
                self._mcap.abort()
                raise BagError(f'cannot create bag {self.path}: {_os_text(exc)}') from None

    def add_topic(self, topic, msgtype, qos_profiles='', *, msgdef=None, type_hash=None,
                  serialization_format='cdr'):
        """Add a topic (an MCAP channel) and return its handle.

        :param topic: topic name, e.g. '/roofbolter/plant_truth'.
        :param msgtype: 'pkg/msg/Type', e.g. 'roofbolter_msgs/msg/PlantTruth'.
        :param qos_profiles: the publishers' offered QoS: '' / None, a list of rclpy
            QoSProfile or dicts, or rosbag2's YAML text.
        :param msgdef: full ros2msg definition; default: from the installed .msg files.
        :param type_hash: RIHS01 hash; default: from the installed JSON (or computed).
        """
        self._check_open()
        msgtype = msgdefs.full_name(msgtype) if '/' in msgtype else msgtype
        existing = self._topics.get(topic)
        if existing is not None:
            if existing.msgtype != msgtype:
                raise BagError(f'topic {topic} is already in the bag as {existing.msgtype}, '
                               f'not {msgtype}')
            return existing
        schema = self._schemas.get(msgtype)
        if schema is None:
            try:
                definition = msgdef if msgdef is not None else msgdefs.message_definition(
                    msgtype)
                digest = type_hash or msgdefs.type_hash(msgtype, definition)
            except msgdefs.DefinitionNotFound as exc:
                raise BagError(str(exc)) from None
            encoding = 'ros2idl' if definition.startswith(msgdefs.SEPARATOR + '\nIDL: ') \
                else 'ros2msg'
            schema_id = self._mcap.add_schema(msgtype, encoding, definition)
            schema = self._schemas[msgtype] = (schema_id, definition, digest)
        schema_id, definition, digest = schema
        if type_hash and type_hash != digest:
            digest = type_hash
        profiles = normalize_qos_profiles(qos_profiles)
        channel_id = self._mcap.add_channel(schema_id, topic, serialization_format, {
            'offered_qos_profiles': _qos_yaml(profiles),
            'topic_type_hash': digest,
        })
        handle = TopicHandle(topic, msgtype, channel_id, digest, profiles,
                             serialization_format, definition)
        self._topics[topic] = handle
        return handle

    def write(self, handle, timestamp_ns, cdr_bytes, publish_time_ns=None):
        """Write one serialized message.

        :param handle: from `add_topic`.
        :param timestamp_ns: bag (log) time of the message (ns, >= 0).
        :param cdr_bytes: the CDR-serialized message (bytes-like).
        :param publish_time_ns: MCAP publish time (ns); default `timestamp_ns`.
        """
        if timestamp_ns < 0:
            raise ValueError(f'negative timestamp {timestamp_ns} ns on {handle.name}')
        handle.count += 1
        try:
            self._mcap.add_message(handle.channel_id, timestamp_ns,
                                   timestamp_ns if publish_time_ns is None else publish_time_ns,
                                   cdr_bytes, handle.count)
        except OSError:
            self._sync_counts()
            raise

    def _sync_counts(self):
        """After a failed chunk write (disk full): count only what the file holds."""
        counts = self._mcap.channel_counts
        for t in self._topics.values():
            t.count = counts.get(t.channel_id, 0)

    def flush(self):
        """Write the open chunk to disk now."""
        if not self._closed:
            try:
                self._mcap.flush()
            except OSError:
                self._sync_counts()
                raise

    def flush_if_due(self):
        """Write the open chunk if it is older than `flush_interval` (for an idle timer)."""
        if not self._closed:
            try:
                self._mcap.flush_if_due()
            except OSError:
                self._sync_counts()
                raise

    def set_custom_data(self, key, value):
        """Store a string key/value in metadata.yaml's custom_data."""
        if not isinstance(key, str) or not isinstance(value, str):
            raise TypeError('custom_data keys and values must be str')
        self._custom_data[key] = value

    @property
    def message_counts(self):
        """Messages written so far: dict topic -> count."""
        return {name: t.count for name, t in self._topics.items()}

    @property
    def topics(self):
        """The topic handles, by topic name."""
        return dict(self._topics)

    @property
    def closed(self):
        return self._closed

    def close(self):
        """Write the MCAP summary, the 'rosbag2' metadata record and metadata.yaml.

        Idempotent.  Returns the path of metadata.yaml.
        """
        if self._closed:
            return self.path / METADATA_FILE
        self.release_reserve()
        self.flush()
        inner = _metadata_dict(
            [(self.file_name, self._mcap.start_time, self._mcap.end_time,
              self._mcap.message_count)],
            [{'name': t.name, 'type': t.msgtype, 'serialization_format': t.serialization_format,
              'offered_qos_profiles': t.qos_profiles, 'type_description_hash': t.type_hash,
              'message_count': t.count} for t in self._topics.values()],
            self._custom_data)
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': _dump_yaml(inner)})
        self._mcap.close()
        self._closed = True
        return _write_metadata_file(self.path, inner)

    def release_reserve(self):
        """Free the reserved space (see `reserve`), e.g. after a write failed: disk full."""
        if self._reserve is not None:
            with contextlib.suppress(OSError):
                self._reserve.unlink()
            self._reserve = None

    def abort(self):
        """Close the .mcap without its summary (it stays recoverable with `recover_bag`)."""
        if not self._closed:
            self._mcap.abort()
            self._closed = True

    def _check_open(self):
        if self._closed:
            raise BagError(f'bag {self.path} is closed')

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _version():
    try:
        from importlib.metadata import version
        return version('roofbolter_analysis')
    except Exception:  # not installed as a distribution (e.g. run from the source tree)
        return '0.1.0'


# -- reading ------------------------------------------------------------------------------
@dataclass
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    message_count: int
    serialization_format: str = 'cdr'
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''


@dataclass
class BagInfo:
    """What `bag_info` found: times in ns, topics by name."""

    path: Path
    files: list
    message_count: int
    start_ns: int
    end_ns: int
    topics: dict
    custom_data: dict
    ros_distro: str
    has_metadata_file: bool

    @property
    def duration_ns(self):
        return self.end_ns - self.start_ns

    def topics_of_type(self, msgtype):
        """Return the topic names carrying `msgtype` ('pkg/msg/Type')."""
        return [t.name for t in self.topics.values() if t.msgtype == msgtype]

    def to_text(self):
        """Return text like `ros2 bag info` prints."""
        lines = [
            f'Files:             {", ".join(p.name for p in self.files)}',
            f'Bag size:          {sum(p.stat().st_size for p in self.files)} B',
            'Storage id:        mcap',
            f'ROS distro:        {self.ros_distro}',
            f'Duration:          {self.duration_ns / 1e9:.9f}s',
            f'Start:             {self.start_ns / 1e9:.9f}',
            f'End:               {self.end_ns / 1e9:.9f}',
            f'Messages:          {self.message_count}',
            f'Topic information: {len(self.topics)} topics',
        ]
        for t in self.topics.values():
            lines.append(f'  Topic: {t.name} | Type: {t.msgtype} | Count: {t.message_count} | '
                         f'Serialization Format: {t.serialization_format}')
        return '\n'.join(lines)


class _File:
    """One checked .mcap of a bag: reader, channel id -> TopicInfo."""

    def __init__(self, path, reader):
        self.path = path
        self.reader = reader
        self.topics = {}


def _load_metadata(bagdir):
    path = bagdir / METADATA_FILE
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except yaml.YAMLError as exc:
        raise BagError(f'{path} is not valid YAML: {exc}') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(f'cannot read {path}: {exc}') from None
    if not isinstance(data, dict) or not isinstance(data.get(_TOP), dict):
        raise BagError(f'{path} has no {_TOP} mapping: not a rosbag2 metadata file')
    inner = data[_TOP]
    for key in ('version', 'storage_identifier', 'relative_file_paths',
                'topics_with_message_count', 'message_count'):
        if key not in inner:
            raise BagError(f'{path} lacks {_TOP}.{key}')
    if inner['storage_identifier'] != 'mcap':
        raise BagError(f'{bagdir} uses storage {inner["storage_identifier"]!r}; only mcap bags '
                       'are supported')
    if inner.get('compression_mode') not in (None, '', 'none'):
        raise BagError(f'{bagdir} uses rosbag2 {inner["compression_mode"]} compression '
                       f'({inner.get("compression_format")}); only uncompressed or MCAP chunk '
                       'compression is supported (ros2 bag convert can decompress it)')
    if not isinstance(inner['relative_file_paths'], list) or not inner['relative_file_paths']:
        raise BagError(f'{path} lists no storage files in relative_file_paths')
    if not isinstance(inner['topics_with_message_count'], list):
        raise BagError(f'{path}: topics_with_message_count is not a list')
    return inner


def _open_mcap(path, bag_hint):
    try:
        reader = mcap_io.McapReader(path)
    except mcap_io.McapFormatError as exc:
        raise BagError(f'{exc}') from None
    except OSError as exc:
        raise BagError(f'cannot open {path}: {exc}') from None
    if reader.summary_error is not None:
        reader.close()
        raise BagError(f'{path} lacks its summary ({reader.summary_error}): the recording was '
                       f'cut, e.g. by a hard kill; run `recover {bag_hint}` to rebuild it')
    if reader.header_profile != 'ros2':
        reader.close()
        raise BagError(f'{path} has MCAP profile {reader.header_profile!r}, not ros2: not a '
                       'ROS 2 bag')
    if reader.statistics is None:
        reader.close()
        raise BagError(f'{path} has no Statistics record in its summary: message counts '
                       'are missing')
    return reader


def _channel_topics(file):
    reader = file.reader
    topics = {}
    for cid, channel in reader.channels.items():
        schema = reader.schemas.get(channel.schema_id)
        if schema is None:
            raise BagError(f'{file.path}: topic {channel.topic} refers to schema '
                           f'{channel.schema_id}, which is missing')
        if channel.message_encoding != 'cdr':
            raise BagError(f'{file.path}: topic {channel.topic} is encoded as '
                           f'{channel.message_encoding!r}, not cdr')
        try:
            profiles = normalize_qos_profiles(channel.metadata.get('offered_qos_profiles', ''))
        except BagError:
            profiles = []
        count = reader.statistics.channel_message_counts.get(cid, 0)
        topics[cid] = TopicInfo(channel.topic, schema.name, count, channel.message_encoding,
                                profiles, channel.metadata.get('topic_type_hash', ''))
    return topics


def open_bag(path):
    """Open and check a bag (directory, or a single .mcap file); return (BagInfo, files).

    Prefer `bag_info`, `read_raw` and `read_bag`; the files' readers must be closed by the
    caller (`_close(files)`).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path} does not exist')
    meta = None
    if path.is_file():
        bagdir = path.parent
        mcap_paths = [path]
    else:
        bagdir = path
        if (path / METADATA_FILE).exists():
            meta = _load_metadata(path)
            mcap_paths = [path / str(p) for p in meta['relative_file_paths']]
            for p in mcap_paths:
                if not p.is_file():
                    raise BagError(f'{path / METADATA_FILE} lists {p.name}, which is missing '
                                   f'from {path}')
        else:
            found = sorted(path.glob('*.mcap'))
            if found:
                raise BagError(f'{path} has no {METADATA_FILE} (the recording was cut?); run '
                               f'`recover {path}` to rebuild it, or open {found[0]} directly')
            raise BagError(f'{path} is not a bag: no {METADATA_FILE} and no .mcap file')
    files = []
    try:
        for p in mcap_paths:
            f = _File(p, _open_mcap(p, bagdir if meta is not None or path.is_dir() else p))
            f.topics = _channel_topics(f)
            files.append(f)
        info = _merge_info(path, bagdir, files, meta)
    except BaseException:
        _close(files)
        raise
    return info, files


def _merge_info(path, bagdir, files, meta):
    topics = {}
    start = None
    end = 0
    total = 0
    custom = {}
    distro = ''
    for f in files:
        st = f.reader.statistics
        total += st.message_count
        if st.message_count:
            start = st.message_start_time if start is None else min(start, st.message_start_time)
            end = max(end, st.message_end_time)
        for t in f.topics.values():
            known = topics.get(t.name)
            if known is None:
                topics[t.name] = TopicInfo(t.name, t.msgtype, t.message_count,
                                           t.serialization_format, t.offered_qos_profiles,
                                           t.type_description_hash)
            elif known.msgtype != t.msgtype:
                raise BagError(f'{path}: topic {t.name} is {known.msgtype} in one file and '
                               f'{t.msgtype} in another')
            else:
                known.message_count += t.message_count
        rosbag2 = f.reader.metadata().get('rosbag2', {})
        distro = distro or _distro_from(rosbag2)
    if meta is not None:
        where = bagdir / METADATA_FILE
        listed = {}
        for entry in meta['topics_with_message_count']:
            try:
                tm = entry['topic_metadata']
                listed[tm['name']] = (tm['type'], int(entry['message_count']),
                                      tm.get('type_description_hash', ''))
            except (KeyError, TypeError, ValueError):
                raise BagError(f'{where}: a topics_with_message_count entry lacks '
                               'topic_metadata.name/type or message_count') from None
        for name, (typ, count, digest) in listed.items():
            actual = topics.get(name)
            if actual is None:
                raise BagError(f'{where} lists topic {name} ({typ}), which the .mcap does not '
                               'have')
            if typ != actual.msgtype:
                raise BagError(f'{where} says {name} is {typ}; the .mcap says {actual.msgtype}')
            if count != actual.message_count:
                raise BagError(f'{where} says {name} has {count} messages; the .mcap holds '
                               f'{actual.message_count}')
            if digest and actual.type_description_hash and digest != \
                    actual.type_description_hash:
                raise BagError(f'{where} gives {name} type hash {digest}; the .mcap says '
                               f'{actual.type_description_hash}')
        for name in topics:
            if name not in listed:
                raise BagError(f'{where} does not list topic {name}, which the .mcap has')
        if int(meta['message_count']) != total:
            raise BagError(f'{where} says the bag has {meta["message_count"]} messages; the '
                           f'.mcap holds {total}')
        custom = meta.get('custom_data') or {}
        distro = meta.get('ros_distro') or distro
    return BagInfo(path=bagdir if path.is_dir() else path, files=[f.path for f in files],
                   message_count=total, start_ns=start or 0, end_ns=end, topics=topics,
                   custom_data=dict(custom) if isinstance(custom, dict) else {},
                   ros_distro=distro or '', has_metadata_file=meta is not None)


def _distro_from(record):
    text = record.get('serialized_metadata')
    if not text:
        return record.get('ROS_DISTRO', '')
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return ''
    return (data or {}).get('ros_distro', '') if isinstance(data, dict) else ''


def _close(files):
    for f in files:
        f.reader.close()


def bag_info(path):
    """Check a bag and return its `BagInfo` (topics, counts, times); raises `BagError`."""
    info, files = open_bag(path)
    _close(files)
    return info


@dataclass
class RawMessage:
    """A serialized message from a bag (times in ns)."""

    topic: str
    msgtype: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


def _select(info, topics):
    if topics is None:
        return None
    wanted = set(topics)
    missing = sorted(wanted - set(info.topics))
    if missing:
        raise BagError(f'{info.path} has no topic {", ".join(missing)} (it has '
                       f'{", ".join(sorted(info.topics)) or "no topics"})')
    return wanted


def read_raw(path, topics=None):
    """Yield `RawMessage` objects of a bag in file (recording) order; raises `BagError`.

    :param topics: topic names to read (None: all); naming a topic the bag lacks is an error.
    """
    info, files = open_bag(path)
    try:
        wanted = _select(info, topics)
        for f in files:
            ids = {cid: t for cid, t in f.topics.items() if wanted is None or t.name in wanted}
            if not ids:
                continue
            try:
                for m in f.reader.scan(set(ids)):
                    t = ids[m.channel_id]
                    yield RawMessage(t.name, t.msgtype, m.log_time, m.publish_time, m.sequence,
                                     m.data)
            except mcap_io.McapFormatError as exc:
                raise BagError(f'{f.path} is damaged: {exc}') from None
    finally:
        _close(files)


class Decoder:
    """Deserialise CDR messages with rosbags from the definitions stored in a bag."""

    def __init__(self):
        from rosbags.typesys import get_typestore
        from rosbags.typesys import Stores
        self._store = get_typestore(Stores.EMPTY)
        self._ready = set()

    def add(self, msgtype, encoding, definition):
        if msgtype in self._ready:
            return
        from rosbags.typesys import get_types_from_idl
        from rosbags.typesys import get_types_from_msg
        from rosbags.typesys import TypesysError
        try:
            if encoding == 'ros2msg':
                types = get_types_from_msg(definition, msgtype)
            elif encoding == 'ros2idl':
                types = get_types_from_idl(definition)
            else:
                raise BagError(f'{msgtype} has schema encoding {encoding!r}; cannot decode it')
            self._store.register(types)
        except TypesysError as exc:
            raise BagError(f'the stored definition of {msgtype} does not parse: {exc}') from None
        self._ready.add(msgtype)

    def decode(self, data, msgtype):
        return self._store.deserialize_cdr(data, msgtype)


def read_bag(path, topics=None):
    """Yield (topic, msgtype, timestamp_ns, msg_object) for the messages of a bag.

    Messages come in file (recording) order; timestamp_ns is the bag's log time (ns).
    `msg_object` is a rosbags dataclass with the message's fields (e.g. `msg.x_d1`,
    `msg.header.stamp.sec`), decoded from the definition stored in the bag.

    :param topics: topic names to read (None: all).
    :raises BagError: malformed, truncated or foreign bag, or a message that does not decode.
    """
    info, files = open_bag(path)
    decoder = Decoder()
    try:
        wanted = _select(info, topics)
        for f in files:
            ids = {cid: t for cid, t in f.topics.items() if wanted is None or t.name in wanted}
            for cid, t in ids.items():
                schema = f.reader.schemas[f.reader.channels[cid].schema_id]
                decoder.add(t.msgtype, schema.encoding, schema.data)
            if not ids:
                continue
            try:
                for m in f.reader.scan(set(ids)):
                    t = ids[m.channel_id]
                    try:
                        obj = decoder.decode(m.data, t.msgtype)
                    except Exception as exc:  # rosbags raises assorted errors on bad CDR
                        raise BagError(f'{f.path}: message {m.sequence} on {t.name} does not '
                                       f'decode as {t.msgtype}: {exc}') from None
                    yield t.name, t.msgtype, m.log_time, obj
            except mcap_io.McapFormatError as exc:
                raise BagError(f'{f.path} is damaged: {exc}') from None
    finally:
        _close(files)


# -- recovery -----------------------------------------------------------------------------
@dataclass
class RecoveryReport:
    """What `recover_bag` did."""

    path: Path
    files: list = field(default_factory=list)
    recovered_messages: int = 0
    topic_counts: dict = field(default_factory=dict)
    repaired_files: list = field(default_factory=list)
    backups: list = field(default_factory=list)
    discarded_bytes: int = 0
    dropped_messages: int = 0
    reasons: list = field(default_factory=list)
    metadata_rebuilt: bool = False

    @property
    def was_complete(self):
        return not self.repaired_files and not self.metadata_rebuilt

    def to_text(self):
        """Return the report as text for the recover command."""
        if self.was_complete:
            head = (f'{self.path}: nothing to recover, the bag is complete '
                    f'({self.recovered_messages} messages)')
        else:
            head = (f'{self.path}: recovered {self.recovered_messages} messages '
                    f'({len(self.repaired_files)} file(s) rebuilt, metadata.yaml '
                    f'{"rebuilt" if self.metadata_rebuilt else "kept"})')
        lines = [head]
        for name, count in self.topic_counts.items():
            lines.append(f'  {name}: {count}')
        for reason in self.reasons:
            lines.append(f'  note: {reason}')
        if self.discarded_bytes:
            lines.append(f'  discarded {self.discarded_bytes} bytes after the last complete '
                         'chunk')
        if self.dropped_messages:
            lines.append(f'  dropped {self.dropped_messages} messages without a channel')
        for b in self.backups:
            lines.append(f'  damaged original kept as {b}')
        return '\n'.join(lines)


def _rebuild_mcap(src, report, keep_damaged):
    """Rewrite a cut .mcap from what a tolerant scan finds; return the new reader."""
    try:
        reader = mcap_io.McapReader(src)
    except mcap_io.McapFormatError as exc:
        raise BagError(f'cannot recover {src}: {exc}') from None
    tmp = src.with_name(src.name + '.recovering')
    if tmp.exists():
        tmp.unlink()
    writer = mcap_io.McapWriter(tmp, profile=reader.header_profile or 'ros2',
                                library=reader.header_library or 'roofbolter_analysis',
                                compression='', flush_interval=None)
    schema_map = {}
    channel_map = {}
    pending = {}
    metadata = []

    def event(obj):
        if isinstance(obj, mcap_io.Schema):
            if obj.id not in schema_map:
                schema_map[obj.id] = writer.add_schema(obj.name, obj.encoding, obj.data)
        elif isinstance(obj, mcap_io.Channel):
            if obj.id not in channel_map:
                if obj.schema_id in schema_map or obj.schema_id == 0:
                    channel_map[obj.id] = writer.add_channel(
                        schema_map.get(obj.schema_id, 0), obj.topic, obj.message_encoding,
                        obj.metadata)
                else:
                    pending[obj.id] = obj
        elif isinstance(obj, tuple) and obj[0] == 'metadata':
            metadata.append(obj[1:])

    try:
        dropped = 0
        for msg in reader.scan(tolerant=True, events=event):
            cid = channel_map.get(msg.channel_id)
            if cid is None:
                dropped += 1
                continue
            writer.add_message(cid, msg.log_time, msg.publish_time, msg.data, msg.sequence)
        for name, mapping in metadata:
            if name != 'rosbag2':
                writer.add_metadata(name, mapping)
        writer.flush()
        writer.add_metadata('rosbag2', {'serialized_metadata': _dump_yaml(
            _file_metadata(src.name, writer, reader, channel_map))})
        report.dropped_messages += dropped
        if reader.scan_error:
            report.reasons.append(f'{src.name}: {reader.scan_error}')
        report.discarded_bytes += max(0, reader.size - reader.scan_end)
        writer.flush()
        writer.close()
    except BaseException:
        writer.abort()
        tmp.unlink(missing_ok=True)
        raise
    finally:
        reader.close()
    if keep_damaged:
        backup = src.with_name(src.name + '.damaged')
        os.replace(src, backup)
        report.backups.append(backup.name)
    os.replace(tmp, src)
    report.repaired_files.append(src.name)


def _file_metadata(name, writer, reader, channel_map):
    """Return the 'rosbag2' serialized_metadata of one rebuilt file."""
    topics = []
    for old_id, new_id in channel_map.items():
        channel = reader.channels[old_id]
        schema = reader.schemas.get(channel.schema_id)
        try:
            profiles = normalize_qos_profiles(channel.metadata.get('offered_qos_profiles', ''))
        except BagError:
            profiles = []
        topics.append({'name': channel.topic, 'type': schema.name if schema else '',
                       'serialization_format': channel.message_encoding,
                       'offered_qos_profiles': profiles,
                       'type_description_hash': channel.metadata.get('topic_type_hash', ''),
                       'message_count': writer.channel_counts.get(new_id, 0)})
    return _metadata_dict([(name, writer.start_time, writer.end_time,
                            writer.message_count)], topics)


def recover_bag(path, keep_damaged=True):
    """Rebuild a bag whose recording was cut (SIGKILL, power loss) and return a report.

    The .mcap of a cut recording lacks its summary and footer, and metadata.yaml is missing
    (or stale).  Every record up to the first incomplete one is kept: schemas, channels and
    all messages of complete chunks (CRC checked); the file is rewritten with a summary, the
    damaged original is kept as `<file>.damaged` (unless `keep_damaged` is False), and
    metadata.yaml is rebuilt from the result (custom_data of an existing metadata.yaml is
    kept).  A complete bag is left alone; a complete .mcap with a missing or wrong
    metadata.yaml only gets a new metadata.yaml.
    """
    bagdir = Path(path)
    if bagdir.is_file():
        raise BagError(f'{bagdir} is a file; pass the bag directory')
    if not bagdir.is_dir():
        raise BagError(f'{bagdir} does not exist')
    report = RecoveryReport(path=bagdir)
    with contextlib.suppress(OSError):
        (bagdir / RESERVE_FILE).unlink()     # the reserve of a recording cut by a kill
    old_meta = None
    meta_problem = None
    if (bagdir / METADATA_FILE).exists():
        try:
            old_meta = _load_metadata(bagdir)
        except BagError as exc:
            meta_problem = str(exc)
    if old_meta is not None and all((bagdir / str(p)).is_file()
                                    for p in old_meta['relative_file_paths']):
        names = [str(p) for p in old_meta['relative_file_paths']]
    else:
        names = sorted(p.name for p in bagdir.glob('*.mcap'))
        if old_meta is not None:
            meta_problem = f'{METADATA_FILE} lists files that are missing'
    if not names:
        raise BagError(f'{bagdir} has no .mcap file to recover')
    report.files = names
    for name in names:
        src = bagdir / name
        try:
            reader = mcap_io.McapReader(src)
        except mcap_io.McapFormatError as exc:
            raise BagError(f'cannot recover {src}: {exc}') from None
        complete = reader.summary_error is None and reader.statistics is not None
        reader.close()
        if not complete:
            _rebuild_mcap(src, report, keep_damaged)
    try:
        info = None
        if old_meta is not None and meta_problem is None and not report.repaired_files:
            info = bag_info(bagdir)  # raises if metadata.yaml lies
    except BagError as exc:
        meta_problem = str(exc)
    if info is None:
        info = _rebuild_metadata(bagdir, names, old_meta)
        custom = _recount_loss(bagdir, info.custom_data)
        if custom != info.custom_data:
            info = _rebuild_metadata(bagdir, names, {'custom_data': custom})
        report.metadata_rebuilt = True
        if meta_problem:
            report.reasons.append(meta_problem)
        elif old_meta is None:
            report.reasons.append(f'{METADATA_FILE} was missing')
    report.recovered_messages = info.message_count
    report.topic_counts = {t.name: t.message_count for t in info.topics.values()}
    return report


def _recount_loss(bagdir, custom):
    """Return custom_data with the loss account recounted from the messages of the bag.

    A recording cut by a kill never wrote its account; one it did write is kept where it
    counts more (per topic, the larger of the two missing counts; its lost counts).
    """
    import json
    from . import loss as lossmod
    old = lossmod.bag_loss(custom)
    fresh = lossmod.tally_bag(bagdir).custom_data(old['lost'], old['write_error'])
    missing = json.loads(fresh[lossmod.MISSING_KEY])
    for topic, count in old['missing'].items():
        missing[topic] = max(count, missing.get(topic, 0))
    fresh[lossmod.MISSING_KEY] = json.dumps(missing)
    merged = dict(custom or {})
    merged.update(fresh)
    merged['recovered'] = 'true'
    return merged


def _rebuild_metadata(bagdir, names, old_meta):
    files_meta = []
    topics = {}
    for name in names:
        reader = _open_mcap(bagdir / name, bagdir)
        try:
            f = _File(bagdir / name, reader)
            for t in _channel_topics(f).values():
                known = topics.get(t.name)
                if known is None:
                    topics[t.name] = {'name': t.name, 'type': t.msgtype,
                                      'serialization_format': t.serialization_format,
                                      'offered_qos_profiles': t.offered_qos_profiles,
                                      'type_description_hash': t.type_description_hash,
                                      'message_count': t.message_count}
                else:
                    known['message_count'] += t.message_count
            st = reader.statistics
            files_meta.append((name, st.message_start_time, st.message_end_time,
                               st.message_count))
        finally:
            reader.close()
    custom = (old_meta or {}).get('custom_data') if isinstance(old_meta, dict) else None
    _write_metadata_file(bagdir, _metadata_dict(files_meta, list(topics.values()),
                                                custom if isinstance(custom, dict) else None))
    return bag_info(bagdir)
