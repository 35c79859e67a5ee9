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

"""`BagWriter`: a rosbag2 bag (metadata.yaml + one .mcap) written with `mcap`'s Writer.

The .mcap is what the rosbag2 MCAP storage plugin of Jazzy writes: profile 'ros2', one Schema
per type (encoding 'ros2msg', the full concatenated definition), one Channel per topic
(message encoding 'cdr', metadata `offered_qos_profiles` and `topic_type_hash`), chunked
(default 768 KiB, none/lz4/zstd), message indexes, a Metadata record 'rosbag2' with the
serialized metadata, and a summary with statistics, chunk and metadata indexes.

Details: docs/modules.md, ``roofbolter_analysis.writer``.
"""

import contextlib
import os
from pathlib import Path
import time
from typing import Any
from typing import cast
from typing import IO
from typing import List
from typing import Literal
from typing import Optional
from typing import Union

from mcap.data_stream import RecordBuilder
from mcap.records import Channel
from mcap.records import Schema
from mcap.writer import CompressionType
from mcap.writer import IndexType
from mcap.writer import Writer

from . import metadata as meta
from . import msgdefs
from .metadata import BagError

COMPRESSIONS = {'': CompressionType.NONE, 'lz4': CompressionType.LZ4,
                'zstd': CompressionType.ZSTD}


def _os_text(exc: OSError) -> str:
    return f'{exc.filename}: {exc.strerror}' if exc.filename and exc.strerror else str(exc)


def _version() -> str:
    try:
        from importlib.metadata import version
        return version('roofbolter_analysis')
    except Exception:  # not installed as a distribution (e.g. run from the source tree)
        return '0.1.0'


class _Sink:
    """An unbuffered file for `mcap.writer.Writer`: every write goes to the OS at once."""

    def __init__(self, path: Path):
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.pos = 0

    def write(self, data: Any) -> int:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.fd, view)
            except OSError as exc:    # name the file (os.write does not)
                raise OSError(exc.errno, exc.strerror, str(self.path)) from None
            self.pos += n
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        pass

    def cut(self, size: int) -> None:
        """Cut the file back to `size` bytes (the end of the last complete chunk)."""
        with contextlib.suppress(OSError):
            os.ftruncate(self.fd, size)
        self.pos = size

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class TopicHandle:
    """
    What `BagWriter.add_topic` returns; pass it to `BagWriter.write`.

    Parameters
    ----------
    name, msgtype : str
        The topic and its type.
    channel_id : int
        The MCAP channel.
    type_hash : str
        The type's RIHS01 hash.
    qos_profiles : list
        The offered QoS profiles (metadata.yaml form).
    serialization_format : str
        ``cdr``.
    definition : str
        The message definition.
    """

    __slots__ = ('name', 'msgtype', 'channel_id', 'count', 'type_hash', 'qos_profiles',
                 'serialization_format', 'definition')

    def __init__(self, name: str, msgtype: str, channel_id: int, type_hash: str,
                 qos_profiles: list, serialization_format: str, definition: str) -> None:
        self.name = name
        self.msgtype = msgtype
        self.channel_id = channel_id
        self.count = 0
        self.type_hash = type_hash
        self.qos_profiles = qos_profiles
        self.serialization_format = serialization_format
        self.definition = definition

    def __repr__(self) -> str:
        return f'TopicHandle({self.name!r}, {self.msgtype!r}, count={self.count})'


class BagWriter:
    """Write a rosbag2 bag: a directory with metadata.yaml (version 9) and one .mcap.

    Parameters
    ----------
    path : str or Path
        Bag directory to create; an existing non-empty directory or a file there is refused
        (an existing empty directory is used).
    compression : {None, 'none', 'lz4', 'zstd'}
        MCAP chunk compression (rosbag2's storage-level compression; metadata.yaml then says
        compression_mode '').
    chunk_size : int
        Uncompressed chunk size limit (bytes), rosbag2's default 768 KiB.
    flush_interval : float or None
        A chunk older than this is written to disk (s); this bounds what a hard kill can
        lose.  None: only full chunks are written.
    reserve : int
        Bytes kept free for the summary and metadata.yaml (a file `RESERVE_FILE` in the bag
        directory, removed at `close`): when the disk fills up, `close` still writes the
        summary of what is on disk.  0: none.

    Raises
    ------
    BagError
        The directory cannot be created or is taken, or an unknown compression.
    """

    def __init__(self, path: Union[str, Path], compression: Optional[str] = None, *,
                 chunk_size: int = 768 * 1024, flush_interval: Optional[float] = 0.5,
                 reserve: int = 0) -> None:
        self.path = Path(path)
        if self.path.exists():
            if not self.path.is_dir():
                raise BagError(f'cannot create bag {self.path}: a file of that name exists')
            if any(self.path.iterdir()):
                raise BagError(f'cannot create bag {self.path}: the directory exists and is '
                               'not empty (choose a new bag path)')
        compression = (compression or '').lower()
        if compression == 'none':
            compression = ''
        if compression not in COMPRESSIONS:
            raise BagError(f'unknown compression {compression!r}: use None, lz4 or zstd')
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f'cannot create bag directory {self.path}: {exc}') from None
        self.file_name = f'{self.path.name}_0.mcap'
        self.flush_interval = flush_interval
        try:
            self._sink = _Sink(self.path / self.file_name)
        except OSError as exc:
            raise BagError(f'cannot create {self.path / self.file_name}: {exc}') from None
        # no attachment index: mcap 1.6 writes a SummaryOffset for the empty attachment
        # group, which `pymcap-cli doctor` reports as an error (SUMMARY_OFFSET_WITHOUT_GROUP)
        self._mcap = Writer(cast(IO[bytes], self._sink), chunk_size=chunk_size,
                            compression=COMPRESSIONS[compression],
                            index_types=IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA)
        self._schemas: dict = {}
        self._topics: dict = {}
        self._custom_data: dict = {}
        self._closed = False
        self._failed = False
        self._durable = 0          # end of the last complete record on disk (bytes)
        self._pending = 0          # messages in the open chunk
        self._since = 0.0          # monotonic time of the open chunk's first message (s)
        self._start: Optional[int] = None
        self._end = 0
        self._last = 0
        self._total = 0
        self._reserve = None
        # Schema/Channel records only in the open chunk builder
        self._unwritten: List[Union[Schema, Channel]] = []
        try:
            self._mcap.start(profile='ros2',
                             library=f'roofbolter_analysis {_version()}; mcap Writer')
            self._durable = self._sink.pos
            if reserve:
                self._reserve = self.path / meta.RESERVE_FILE
                with open(self._reserve, 'wb') as f:
                    f.write(bytes(int(reserve)))
        except OSError as exc:
            self._sink.close()
            raise BagError(f'cannot create bag {self.path}: {_os_text(exc)}') from None

    def add_topic(self, topic: str, msgtype: str, qos_profiles: Any = '', *,
                  msgdef: Optional[str] = None, type_hash: Optional[str] = None,
                  serialization_format: str = 'cdr') -> TopicHandle:
        """Add a topic (an MCAP channel) and return its handle.

        Parameters
        ----------
        topic : str
            Full topic name, e.g. '/roofbolter/plant_truth'.
        msgtype : str
            'pkg/msg/Type', e.g. 'roofbolter_msgs/msg/PlantTruth'.
        qos_profiles : str, list or None
            The publishers' offered QoS: '' / None, a list of rclpy QoSProfile or dicts, or
            rosbag2's YAML text.
        msgdef : str, optional
            Full ros2msg definition; default: from the installed .msg files.
        type_hash : str, optional
            RIHS01 hash; default: from the installed JSON (or computed).
        serialization_format : str
            'cdr'.

        Returns
        -------
        TopicHandle
            The handle of the topic (the existing one when it was added before).

        Raises
        ------
        BagError
            The bag is closed, the topic is in the bag with another type, or the type's
            definition is not installed.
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
            schema_id = self._mcap.register_schema(msgtype, encoding, definition.encode())
            self._unwritten.append(Schema(id=schema_id, name=msgtype, encoding=encoding,
                                          data=definition.encode()))
            schema = self._schemas[msgtype] = (schema_id, definition, digest)
        schema_id, definition, digest = schema
        if type_hash and type_hash != digest:
            digest = type_hash
        profiles = meta.normalize_qos_profiles(qos_profiles)
        channel_meta = {'offered_qos_profiles': meta.qos_yaml(profiles),
                        'topic_type_hash': digest}
        channel_id = self._mcap.register_channel(topic, serialization_format, schema_id,
                                                 channel_meta)
        self._unwritten.append(Channel(id=channel_id, schema_id=schema_id, topic=topic,
                                       message_encoding=serialization_format,
                                       metadata=channel_meta))
        handle = TopicHandle(topic, msgtype, channel_id, digest, profiles,
                             serialization_format, definition)
        self._topics[topic] = handle
        return handle

    def write(self, handle: TopicHandle, timestamp_ns: int, cdr_bytes: bytes,
              publish_time_ns: Optional[int] = None, sequence: int = 0) -> None:
        """Write one serialized message.

        Parameters
        ----------
        handle : TopicHandle
            From `add_topic`.
        timestamp_ns : int
            Log time (ns): the receive time on the recorder's clock.  Log times must not
            decrease over the file (chunks must not overlap in time).
        cdr_bytes : bytes
            The CDR-serialized message.
        publish_time_ns : int, optional
            The publisher's send time (ns); default `timestamp_ns`.
        sequence : int
            MCAP sequence number; rosbag2 (Jazzy) writes 0.

        Raises
        ------
        ValueError
            A negative log time, or one smaller than the last written.
        OSError
            Writing the chunk failed (e.g. disk full); the file is cut back to its last
            complete chunk and takes no more messages.
        """
        if timestamp_ns < 0:
            raise ValueError(f'negative timestamp {timestamp_ns} ns on {handle.name}')
        if timestamp_ns < self._last:
            raise ValueError(f'log time {timestamp_ns} ns on {handle.name} is before the last '
                             f'one written ({self._last} ns)')
        if self._failed:
            raise OSError(f'{self.path / self.file_name} takes no more messages after a '
                          'write error')
        self._last = timestamp_ns
        sink = self._sink
        before = sink.pos
        try:
            self._mcap.add_message(handle.channel_id, timestamp_ns, cdr_bytes,
                                   timestamp_ns if publish_time_ns is None else publish_time_ns,
                                   sequence)
        except OSError:
            self._fail()
            raise
        handle.count += 1
        self._total += 1
        if self._start is None:
            self._start = timestamp_ns
        self._end = timestamp_ns
        if sink.pos != before:               # the chunk was full and is on disk now
            self._durable = sink.pos
            self._pending = 0
            self._unwritten = []
            return
        if self._pending == 0:
            self._since = time.monotonic()
        self._pending += 1
        if self.flush_interval is not None and \
                time.monotonic() - self._since >= self.flush_interval:
            self.flush()

    def _fail(self) -> None:
        """After a failed write: cut the file back to its last complete record."""
        self._failed = True
        self._sink.cut(self._durable)

    def flush(self) -> None:
        """Write the open chunk to disk now (`mcap.writer.Writer.flush`).

        Raises
        ------
        OSError
            The write failed (see `write`).
        """
        if self._closed or self._failed or not self._pending:
            return
        try:
            self._mcap.flush()
        except OSError:
            self._fail()
            raise
        self._durable = self._sink.pos
        self._pending = 0
        self._unwritten = []

    def flush_if_due(self) -> None:
        """Write the open chunk if it is older than `flush_interval` (for an idle timer)."""
        if self._pending and self.flush_interval is not None and \
                time.monotonic() - self._since >= self.flush_interval:
            self.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string key/value in metadata.yaml's custom_data.

        Parameters
        ----------
        key, value : str
            The entry.

        Raises
        ------
        TypeError
            Key or value is not a str.
        """
        if not isinstance(key, str) or not isinstance(value, str):
            raise TypeError('custom_data keys and values must be str')
        self._custom_data[key] = value

    @property
    def message_counts(self) -> dict:
        """Messages written so far: dict topic -> count."""
        return {name: t.count for name, t in self._topics.items()}

    @property
    def topics(self) -> dict:
        """The topic handles, by topic name."""
        return dict(self._topics)

    @property
    def closed(self) -> bool:
        """Whether `close` or `abort` ran."""
        return self._closed

    def _topic_dicts(self, counts: Optional[dict] = None) -> list:
        return [{'name': t.name, 'type': t.msgtype,
                 'serialization_format': t.serialization_format,
                 'offered_qos_profiles': t.qos_profiles, 'type_description_hash': t.type_hash,
                 'message_count': t.count if counts is None else counts.get(t.channel_id, 0)}
                for t in self._topics.values()]

    def close(self) -> Path:
        """Write the MCAP summary, the 'rosbag2' metadata record and metadata.yaml.

        Idempotent.  After a write error, the summary of what is on disk is written in
        place (the message counts are then those of the file).

        Returns
        -------
        Path
            The path of metadata.yaml.

        Raises
        ------
        OSError
            The summary or metadata.yaml could not be written (the .mcap is then left
            without a summary: `recover` rebuilds it).
        """
        if self._closed:
            return self.path / meta.METADATA_FILE
        self.release_reserve()
        if self._failed:
            return self._close_failed()
        self.flush()
        self._write_definitions()
        inner = meta.metadata_dict(
            [(self.file_name, self._start or 0, self._end, self._total)],
            self._topic_dicts(), self._custom_data)
        try:
            self._mcap.add_metadata('rosbag2', {'serialized_metadata': meta.dump_yaml(inner)})
            self._mcap.finish()
        except OSError:
            self._fail()
            raise
        self._sink.close()
        self._closed = True
        return meta.write_metadata_file(self.path, inner)

    def _write_definitions(self) -> None:
        """Put the schemas and channels no chunk carried into the data section.

        `mcap.writer.Writer` puts Schema and Channel records into the open chunk, and drops a
        chunk without messages: a topic that got no message would be in the summary only,
        which `pymcap-cli doctor` reports as an error (SUMMARY_CHANNEL_MISSING_IN_DATA).
        They are written here with `mcap.records`, outside any chunk, as the spec allows.
        """
        if not self._unwritten:
            return
        records = RecordBuilder()
        for record in self._unwritten:
            record.write(records)
        try:
            self._sink.write(records.end())
        except OSError:
            self._fail()
            raise
        self._durable = self._sink.pos
        self._unwritten = []

    def _close_failed(self) -> Path:
        from . import bag_repair
        self._sink.close()
        self._closed = True
        path = self.path / self.file_name
        scan = bag_repair.scan(path)
        counts = scan.counts
        for t in self._topics.values():
            t.count = counts.get(t.channel_id, 0)
        inner = meta.metadata_dict([(self.file_name, scan.start, scan.end, scan.total)],
                                   self._topic_dicts(counts), self._custom_data)
        bag_repair.seal(path, scan, {'serialized_metadata': meta.dump_yaml(inner)})
        return meta.write_metadata_file(self.path, inner)

    def release_reserve(self) -> None:
        """Free the reserved space (see `reserve`), e.g. after a write failed: disk full."""
        if self._reserve is not None:
            with contextlib.suppress(OSError):
                self._reserve.unlink()
            self._reserve = None

    def abort(self) -> None:
        """Close the .mcap without its summary (it stays recoverable with `recover_bag`)."""
        if not self._closed:
            self._sink.close()
            self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f'bag {self.path} is closed')

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: Any) -> Literal[False]:
        self.close()
        return False
