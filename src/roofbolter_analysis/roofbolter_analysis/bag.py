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

"""rosbag2 bags (MCAP storage, metadata version 9): open, describe and read them.

A bag is a directory holding `metadata.yaml` and one .mcap, laid out as rosbag2 on Jazzy
writes it, so `ros2 bag`, Foxglove, `mcap` and `rosbags` open it; reading checks the bag,
names what is missing, and decodes with the definitions stored in it (no ROS workspace).

Details: docs/modules.md, ``roofbolter_analysis.bag``.
"""

from dataclasses import dataclass
from dataclasses import field
import os
from pathlib import Path
from typing import Any
from typing import Dict
from typing import Iterable
from typing import Iterator
from typing import List
from typing import Optional
from typing import Set
from typing import Union

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.stream_reader import CRCValidationError

from . import metadata as meta
from .metadata import BagError  # noqa: F401  (public API)
from .metadata import METADATA_FILE  # noqa: F401
from .metadata import METADATA_VERSION  # noqa: F401
from .metadata import normalize_qos_profiles  # noqa: F401
from .metadata import qos_to_dict  # noqa: F401
from .metadata import qos_yaml as _qos_yaml  # noqa: F401
from .metadata import RESERVE_FILE  # noqa: F401
from .metadata import ROS_DISTRO  # noqa: F401

_MAGIC = b'\x89MCAP0\r\n'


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
    def duration_ns(self) -> int:
        """The span from the first to the last message (ns)."""
        return self.end_ns - self.start_ns

    def topics_of_type(self, msgtype: str) -> List[str]:
        """Return the topic names carrying `msgtype` ('pkg/msg/Type')."""
        return [t.name for t in self.topics.values() if t.msgtype == msgtype]

    def to_text(self) -> str:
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
    """One checked .mcap of a bag: open file, mcap reader, summary, channel id -> TopicInfo."""

    def __init__(self, path: Path, stream: Any, reader: SeekingReader, summary: Any,
                 metadata: dict) -> None:
        self.path = path
        self.stream = stream
        self.reader = reader
        self.summary = summary
        self.statistics = summary.statistics
        self.metadata = metadata
        self.topics: dict = {}

    def close(self) -> None:
        self.stream.close()


def _damaged(path: Path, exc: Exception) -> BagError:
    if isinstance(exc, CRCValidationError):
        return BagError(f'{path} is damaged: chunk CRC mismatch ({exc})')
    return BagError(f'{path} is damaged: {type(exc).__name__} {exc}')


def _open_mcap(path: Path, bag_hint: Path) -> _File:
    try:
        stream = open(path, 'rb')
    except OSError as exc:
        raise BagError(f'cannot open {path}: {exc}') from None
    try:
        size = os.fstat(stream.fileno()).st_size
        magic = stream.read(len(_MAGIC))
        if not magic:
            raise BagError(f'{path} is empty: not an MCAP file')
        if magic != _MAGIC:
            raise BagError(f'{path} is not an MCAP file (its first bytes are not the MCAP '
                           'magic)')
        stream.seek(max(0, size - len(_MAGIC)))
        summary = None
        problem = 'no MCAP magic at its end'
        if size > 2 * len(_MAGIC) and stream.read(len(_MAGIC)) == _MAGIC:
            stream.seek(0)
            reader = SeekingReader(stream, validate_crcs=True, record_size_limit=size)
            try:
                summary = reader.get_summary()
                problem = 'the footer says there is none'
            except (McapError, ValueError, OverflowError, MemoryError) as exc:
                problem = f'{type(exc).__name__} {exc}'
        if summary is None:
            raise BagError(f'{path} lacks its summary ({problem}): the recording was cut, '
                           f'e.g. by a hard kill; run `recover {bag_hint}` to rebuild it')
        try:
            header = reader.get_header()
            records = {m.name: m.metadata for m in reader.iter_metadata()}
        except (McapError, ValueError) as exc:
            raise _damaged(path, exc) from None
        if header.profile != 'ros2':
            raise BagError(f'{path} has MCAP profile {header.profile!r}, not ros2: not a '
                           'ROS 2 bag')
        if summary.statistics is None:
            raise BagError(f'{path} has no Statistics record in its summary: message counts '
                           'are missing')
        f = _File(path, stream, reader, summary, records)
        f.topics = _channel_topics(f)
        return f
    except BaseException:
        stream.close()
        raise


def _channel_topics(file: _File) -> dict:
    summary = file.summary
    topics = {}
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        if schema is None:
            raise BagError(f'{file.path}: topic {channel.topic} refers to schema '
                           f'{channel.schema_id}, which is missing')
        if channel.message_encoding != 'cdr':
            raise BagError(f'{file.path}: topic {channel.topic} is encoded as '
                           f'{channel.message_encoding!r}, not cdr')
        try:
            profiles = meta.normalize_qos_profiles(
                channel.metadata.get('offered_qos_profiles', ''))
        except BagError:
            profiles = []
        count = file.statistics.channel_message_counts.get(cid, 0)
        topics[cid] = TopicInfo(channel.topic, schema.name, count, channel.message_encoding,
                                profiles, channel.metadata.get('topic_type_hash', ''))
    return topics


def open_files(paths: list, bagdir: Path) -> list:
    """Open and check .mcap files; return their `_File` objects (close with `close_files`).

    Parameters
    ----------
    paths : list
        The .mcap files, in order.
    bagdir : pathlib.Path
        The bag directory (in the messages).

    Raises
    ------
    BagError
        A file is not MCAP, not profile ros2, lacks its summary or has no statistics.
    """
    files = []
    try:
        for p in paths:
            files.append(_open_mcap(Path(p), bagdir))
    except BaseException:
        close_files(files)
        raise
    return files


def close_files(files: list) -> None:
    """Close what `open_files` opened."""
    for f in files:
        f.close()


def open_bag(path: Union[str, Path]) -> tuple:
    """Open and check a bag (directory, or a single .mcap file); return (BagInfo, files).

    Prefer `bag_info`, `read_raw` and `read_bag`; the files must be closed by the caller
    (`close_files(files)`).

    Raises
    ------
    BagError
        See the module docstring.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path} does not exist')
    inner = None
    if path.is_file():
        bagdir = path.parent
        mcap_paths = [path]
        hint = path
    else:
        bagdir = hint = path
        if (path / meta.METADATA_FILE).exists():
            inner = meta.load_metadata(path)
            mcap_paths = [path / str(p) for p in inner['relative_file_paths']]
            for p in mcap_paths:
                if not p.is_file():
                    raise BagError(f'{path / meta.METADATA_FILE} lists {p.name}, which is '
                                   f'missing from {path}')
        else:
            found = sorted(path.glob('*.mcap'))
            if found:
                raise BagError(f'{path} has no {meta.METADATA_FILE} (the recording was cut?); '
                               f'run `recover {path}` to rebuild it, or open {found[0]} '
                               'directly')
            raise BagError(f'{path} is not a bag: no {meta.METADATA_FILE} and no .mcap file')
    files = open_files(mcap_paths, hint)
    try:
        info = _merge_info(path, bagdir, files, inner)
    except BaseException:
        close_files(files)
        raise
    return info, files


def _merge_info(path, bagdir, files, inner):
    topics: Dict[str, Any] = {}
    start = None
    end = 0
    total = 0
    custom: Dict[str, str] = {}
    distro = ''
    for f in files:
        st = f.statistics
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
        distro = distro or meta.distro_from(f.metadata.get('rosbag2', {}))
    if inner is not None:
        where = bagdir / meta.METADATA_FILE
        listed = {}
        for entry in inner['topics_with_message_count']:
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
        if int(inner['message_count']) != total:
            raise BagError(f'{where} says the bag has {inner["message_count"]} messages; the '
                           f'.mcap holds {total}')
        custom = inner.get('custom_data') or {}
        distro = inner.get('ros_distro') or distro
    return BagInfo(path=bagdir if path.is_dir() else path, files=[f.path for f in files],
                   message_count=total, start_ns=start or 0, end_ns=end, topics=topics,
                   custom_data=dict(custom) if isinstance(custom, dict) else {},
                   ros_distro=distro or '', has_metadata_file=inner is not None)


def bag_info(path: Union[str, Path]) -> BagInfo:
    """Check a bag and return its `BagInfo` (topics, counts, times in ns).

    Parameters
    ----------
    path : str or Path
        Bag directory (or a single .mcap file).

    Returns
    -------
    BagInfo
        What the bag holds.

    Raises
    ------
    BagError
        See the module docstring.
    """
    info, files = open_bag(path)
    close_files(files)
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


def _messages(path: Union[str, Path], topics: Optional[Iterable[str]]) -> Iterator[tuple]:
    """Yield (file, TopicInfo, schema, mcap Message) in file order, the files checked."""
    info, files = open_bag(path)
    try:
        wanted = _select(info, topics)
        for f in files:
            names = {t.name: t for t in f.topics.values()
                     if wanted is None or t.name in wanted}
            if not names:
                continue
            by_id = {cid: t for cid, t in f.topics.items() if t.name in names}
            try:
                for schema, channel, message in f.reader.iter_messages(
                        topics=list(names), log_time_order=False):
                    yield f, by_id[channel.id], schema, message
            except (McapError, CRCValidationError, ValueError, KeyError) as exc:
                raise _damaged(f.path, exc) from None
    finally:
        close_files(files)


def read_raw(path: Union[str, Path],
             topics: Optional[Iterable[str]] = None) -> Iterator[RawMessage]:
    """Yield the serialized messages of a bag in file order (= log-time order).

    Parameters
    ----------
    path : str or Path
        Bag directory (or a single .mcap file).
    topics : iterable of str, optional
        Topic names to read (None: all); naming a topic the bag lacks is an error.

    Yields
    ------
    RawMessage
        topic, type, log and publish time (ns), sequence, CDR bytes.

    Raises
    ------
    BagError
        A bad or damaged bag, or an unknown topic.
    """
    for _, t, _, m in _messages(path, topics):
        yield RawMessage(t.name, t.msgtype, m.log_time, m.publish_time, m.sequence, m.data)


class Decoder:
    """Deserialise CDR messages with rosbags from the definitions stored in a bag."""

    def __init__(self) -> None:
        from rosbags.typesys import get_typestore
        from rosbags.typesys import Stores
        self._store = get_typestore(Stores.EMPTY)
        self.ready: Set[str] = set()

    def add(self, msgtype: str, encoding: str, definition: str) -> None:
        """
        Register the type ``msgtype`` from its stored ``definition`` (``encoding``).

        Parameters
        ----------
        msgtype : str
            The type name, e.g. ``roofbolter_msgs/msg/SpeedMeasurement``.
        encoding : str
            The definition's encoding (``ros2msg``).
        definition : str
            The stored message definition.
        """
        if msgtype in self.ready:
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
        self.ready.add(msgtype)

    def decode(self, data: bytes, msgtype: str) -> Any:
        """
        Return the message ``msgtype`` deserialised from the CDR bytes ``data``.

        Parameters
        ----------
        data : bytes
            The CDR-serialised message.
        msgtype : str
            Its type name (registered by :meth:`add`).
        """
        return self._store.deserialize_cdr(data, msgtype)


def read_bag(path: Union[str, Path], topics: Optional[Iterable[str]] = None) -> Iterator[tuple]:
    """Yield (topic, msgtype, log_time_ns, msg_object) for the messages of a bag.

    Messages come in log-time order (= file order).  `msg_object` is a rosbags dataclass with
    the message's fields (e.g. `msg.x_d1`, `msg.header.stamp.sec`), decoded from the
    definition stored in the bag.  The bag is checked as `bag_info` does, then read with
    rosbags' reader: measured with `bench_scoring --steps 20000` (100000 messages), its raw
    scan runs at 113k msg/s, mcap's at 66k, `read_raw` (mcap's reader, which also gives
    publish time and sequence) at 42k.

    Parameters
    ----------
    path : str or Path
        Bag directory (or a single .mcap file).
    topics : iterable of str, optional
        Topic names to read (None: all).

    Yields
    ------
    tuple
        (topic, msgtype, log time in ns, decoded message).

    Raises
    ------
    BagError
        Malformed, truncated or foreign bag, or a message that does not decode.
    """
    info, files = open_bag(path)           # the checks; the summaries only
    close_files(files)
    wanted = _select(info, topics)
    if not info.has_metadata_file:         # a single .mcap: mcap's reader
        yield from _read_bag_mcap(path, topics)
        return
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.rosbag2 import Reader
    decoder = Decoder()
    try:
        with Reader(info.path) as reader:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            for c in conns:
                encoding = {MessageDefinitionFormat.MSG: 'ros2msg',
                            MessageDefinitionFormat.IDL: 'ros2idl'}.get(c.msgdef.format, '')
                decoder.add(c.msgtype, encoding, c.msgdef.data)
            if not conns:
                return
            for c, log_time, data in reader.messages(connections=conns):
                try:
                    obj = decoder.decode(data, c.msgtype)
                except Exception as exc:  # rosbags raises assorted errors on bad CDR
                    raise BagError(f'{info.path}: a message on {c.topic} at log time '
                                   f'{log_time} ns does not decode as {c.msgtype}: '
                                   f'{exc}') from None
                yield c.topic, c.msgtype, log_time, obj
    except BagError:
        raise
    except Exception as exc:  # rosbags' ReaderError and what a damaged file raises
        raise BagError(f'{info.path} is damaged: {type(exc).__name__} {exc}') from None


def _read_bag_mcap(path: Union[str, Path], topics: Optional[Iterable[str]]) -> Iterator[tuple]:
    decoder = Decoder()
    for f, t, schema, m in _messages(path, topics):
        if t.msgtype not in decoder.ready:
            decoder.add(t.msgtype, schema.encoding, schema.data.decode())
        try:
            obj = decoder.decode(m.data, t.msgtype)
        except Exception as exc:  # rosbags raises assorted errors on bad CDR
            raise BagError(f'{f.path}: a message on {t.name} at log time {m.log_time} ns '
                           f'does not decode as {t.msgtype}: {exc}') from None
        yield t.name, t.msgtype, m.log_time, obj
