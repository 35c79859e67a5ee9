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

"""Low-level MCAP (https://mcap.dev/spec) writer and reader used by the bag module.

Why our own instead of `mcap.writer.Writer` or `rosbags.rosbag2.Writer`:

* A recording must survive a hard kill.  This writer puts Schema and Channel records straight
  into the data section (flushed at once) and writes each Chunk, followed by its MessageIndex
  records, with a single unbuffered `os.write` when the chunk is full *or* older than
  `flush_interval` seconds.  After SIGKILL the file therefore holds every chunk that was closed,
  which `scan()` finds again without the summary.  `rosbags` keeps up to 1 MiB in memory with
  no time limit; `mcap` has no time limit either.
* zstd chunk compression through `backports.zstd` / `compression.zstd` (the `zstandard`
  module `mcap` wants is not in the package set), lz4 through `lz4.frame`.
* One reader for complete files (summary, statistics, CRCs checked) and for cut files
  (tolerant linear scan that stops at the first incomplete record).

The files follow the MCAP spec as written by the rosbag2 MCAP storage plugin: profile 'ros2',
chunked, message indexes, summary with repeated schemas and channels, statistics, chunk
indexes, metadata index and summary offsets.  Chunk CRCs are computed (rosbag2 leaves them 0).
"""

from array import array
import contextlib
import mmap
import os
import struct
import sys
import zlib

MAGIC = b'\x89MCAP0\r\n'

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

COMPRESSIONS = ('', 'lz4', 'zstd')

_OPLEN = struct.Struct('<BQ')
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_MSG_HEAD = struct.Struct('<BQHIQQ')      # opcode, length, channel, sequence, log, publish
_MSG_BODY = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')      # start, end, uncompressed size, uncompressed crc
_CHUNK_INDEX_HEAD = struct.Struct('<QQQQ')
_STATS_HEAD = struct.Struct('<QHIIIIQQ')
_FOOTER = struct.Struct('<QQI')
_FOOTER_RECORD_LEN = 1 + 8 + _FOOTER.size
_HQ = struct.Struct('<HQ')
_QQ = struct.Struct('<QQ')

_LITTLE = sys.byteorder == 'little'


class McapFormatError(Exception):
    """The bytes are not valid MCAP; `offset` is where the problem starts (bytes)."""

    def __init__(self, message, offset=None):
        super().__init__(message if offset is None else f'{message} (at byte {offset})')
        self.offset = offset


class McapTruncatedError(McapFormatError):
    """The file ends inside a record: it was cut while being written."""


def _str(text):
    data = text.encode('utf-8')
    return _U32.pack(len(data)) + data


def _map_str(mapping):
    body = b''.join(_str(k) + _str(v) for k, v in mapping.items())
    return _U32.pack(len(body)) + body


def _record(opcode, body):
    return _OPLEN.pack(opcode, len(body)) + body


def _compressor(name):
    if name == '':
        return lambda data: data
    if name == 'lz4':
        import lz4.frame
        return lz4.frame.compress
    if name == 'zstd':
        return _zstd().compress
    raise ValueError(f'unsupported MCAP chunk compression {name!r}; use one of {COMPRESSIONS}')


def _decompress(name, data, size):
    if name == '':
        return data
    if name == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    if name == 'zstd':
        return _zstd().decompress(data)
    raise McapFormatError(f'chunk compression {name!r} is not supported')


def _zstd():
    try:
        from compression import zstd  # Python >= 3.14
    except ImportError:
        from backports import zstd
    return zstd


def _index_bytes(values):
    if not _LITTLE:
        values = array('Q', values)
        values.byteswap()
    return values.tobytes()


class McapWriter:
    """Write an MCAP file chunk by chunk; see the module docstring for the durability rules.

    :param path: file to create (must not exist).
    :param profile: MCAP profile, 'ros2' for rosbag2.
    :param library: writer identification stored in the Header record.
    :param compression: '' (none), 'lz4' or 'zstd' chunk compression.
    :param chunk_size: close a chunk once its uncompressed records exceed this (bytes).
    :param flush_interval: close a chunk once it is older than this (s, monotonic clock);
        None disables the time limit.
    """

    def __init__(self, path, *, profile='ros2', library='roofbolter_analysis', compression='',
                 chunk_size=768 * 1024, flush_interval=0.5, clock=None):
        import time
        self._clock = clock or time.monotonic
        self._compression = compression or ''
        self._compress = _compressor(self._compression)
        self._chunk_size = int(chunk_size)
        self._flush_interval = flush_interval
        self._path = str(path)
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._offset = 0
        self._closed = False
        self._schemas = {}
        self._channels = {}
        self._chunk_indexes = []
        self._metadata_indexes = []
        self._message_count = 0
        self._channel_counts = {}
        self._start_time = None
        self._end_time = 0
        self._chunk_count = 0
        self._metadata_count = 0
        self._reset_chunk()
        self._write(MAGIC + _record(OP_HEADER, _str(profile) + _str(library)))

    # -- writing ---------------------------------------------------------------------------
    def _write(self, data):
        """Write whole records; on an OS error (disk full) cut the file back and re-raise.

        The file then still ends after its last complete record, so it stays recoverable and
        a summary written later (once there is room) describes exactly what is on disk.
        """
        start = self._offset
        view = memoryview(data)
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
                self._offset += n
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, start)
                os.lseek(self._fd, start, os.SEEK_SET)
            self._offset = start
            raise OSError(exc.errno, exc.strerror, self._path) from None

    def _reset_chunk(self):
        self._parts = []
        self._chunk_len = 0
        self._chunk_msgs = {}
        self._chunk_start = None
        self._chunk_end = 0
        self._chunk_opened = None

    def add_schema(self, name, encoding, data):
        """Register a schema, write it to disk at once and return its id (1-based)."""
        self._check_open()
        schema_id = len(self._schemas) + 1
        data = data.encode('utf-8') if isinstance(data, str) else bytes(data)
        body = _U16.pack(schema_id) + _str(name) + _str(encoding) + _U32.pack(len(data)) + data
        self._schemas[schema_id] = body
        self._write(_record(OP_SCHEMA, body))
        return schema_id

    def add_channel(self, schema_id, topic, message_encoding, metadata):
        """Register a channel, write it to disk at once and return its id (1-based)."""
        self._check_open()
        if schema_id not in self._schemas:
            raise ValueError(f'unknown schema id {schema_id}')
        channel_id = len(self._channels) + 1
        body = (_U16.pack(channel_id) + _U16.pack(schema_id) + _str(topic)
                + _str(message_encoding) + _map_str(metadata))
        self._channels[channel_id] = body
        self._channel_counts[channel_id] = 0
        self._write(_record(OP_CHANNEL, body))
        return channel_id

    def add_message(self, channel_id, log_time, publish_time, data, sequence=0):
        """Append one message (times in ns) to the open chunk; close the chunk when due."""
        if self._closed:
            raise ValueError('MCAP writer is closed')
        offset = self._chunk_len
        head = _MSG_HEAD.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence & 0xFFFFFFFF,
                              log_time, publish_time)
        self._parts.append(head)
        self._parts.append(data)
        self._chunk_len += len(head) + len(data)
        index = self._chunk_msgs.get(channel_id)
        if index is None:
            if channel_id not in self._channels:
                raise ValueError(f'unknown channel id {channel_id}')
            index = self._chunk_msgs[channel_id] = array('Q')
        index.append(log_time)
        index.append(offset)
        self._channel_counts[channel_id] += 1
        self._message_count += 1
        if self._chunk_start is None:
            self._chunk_start = log_time
            self._chunk_opened = self._clock()
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        if self._chunk_len >= self._chunk_size:
            self.flush()
        elif (self._flush_interval is not None
              and self._clock() - self._chunk_opened >= self._flush_interval):
            self.flush()

    def flush_if_due(self):
        """Close the open chunk if it is older than `flush_interval` (call from a timer)."""
        if (self._chunk_opened is not None and self._flush_interval is not None
                and self._clock() - self._chunk_opened >= self._flush_interval):
            self.flush()

    def flush(self):
        """Close the open chunk, if any, and write it with its message indexes to disk."""
        if self._chunk_start is None:
            return
        records = b''.join(self._parts)
        compressed = self._compress(records)
        body = (_CHUNK_HEAD.pack(self._chunk_start, self._chunk_end, len(records),
                                 zlib.crc32(records))
                + _str(self._compression) + _U64.pack(len(compressed)))
        chunk = _OPLEN.pack(OP_CHUNK, len(body) + len(compressed)) + body
        chunk_start = self._offset
        chunk_length = len(chunk) + len(compressed)
        index_offsets = []
        index_records = []
        position = chunk_start + chunk_length
        for channel_id in sorted(self._chunk_msgs):
            entries = _index_bytes(self._chunk_msgs[channel_id])
            rec = _record(OP_MESSAGE_INDEX, _U16.pack(channel_id) + _U32.pack(len(entries))
                          + entries)
            index_offsets.append(_HQ.pack(channel_id, position))
            index_records.append(rec)
            position += len(rec)
        index_blob = b''.join(index_records)
        try:
            self._write(b''.join((chunk, compressed, index_blob)))
        except OSError:
            # the chunk is not on disk: its messages are not in the file, nor in its counts
            for channel_id, entries in self._chunk_msgs.items():
                self._channel_counts[channel_id] -= len(entries) // 2
                self._message_count -= len(entries) // 2
            self._reset_chunk()
            raise
        offsets = b''.join(index_offsets)
        self._chunk_indexes.append(_record(
            OP_CHUNK_INDEX,
            _CHUNK_INDEX_HEAD.pack(self._chunk_start, self._chunk_end, chunk_start, chunk_length)
            + _U32.pack(len(offsets)) + offsets + _U64.pack(len(index_blob))
            + _str(self._compression) + _QQ.pack(len(compressed), len(records))))
        self._chunk_count += 1
        if self._start_time is None or self._chunk_start < self._start_time:
            self._start_time = self._chunk_start
        self._end_time = max(self._end_time, self._chunk_end)
        self._reset_chunk()

    def add_metadata(self, name, mapping):
        """Write a Metadata record (outside chunks) and remember it for the metadata index."""
        self._check_open()
        self.flush()
        rec = _record(OP_METADATA, _str(name) + _map_str(mapping))
        offset = self._offset
        self._write(rec)
        self._metadata_count += 1
        self._metadata_indexes.append(
            _record(OP_METADATA_INDEX, _QQ.pack(offset, len(rec)) + _str(name)))

    def close(self):
        """Flush, write DataEnd, the summary section and the footer; idempotent."""
        if self._closed:
            return
        self.flush()
        self._write(_record(OP_DATA_END, _U32.pack(0)))
        summary_start = self._offset
        groups = []
        parts = []
        position = summary_start

        def group(opcode, records):
            nonlocal position
            if not records:
                return
            blob = b''.join(records)
            groups.append((opcode, position, len(blob)))
            parts.append(blob)
            position += len(blob)

        group(OP_SCHEMA, [_record(OP_SCHEMA, b) for b in self._schemas.values()])
        group(OP_CHANNEL, [_record(OP_CHANNEL, b) for b in self._channels.values()])
        counts = b''.join(_HQ.pack(cid, n) for cid, n in sorted(self._channel_counts.items()))
        stats = (_STATS_HEAD.pack(self._message_count, len(self._schemas), len(self._channels),
                                  0, self._metadata_count, self._chunk_count,
                                  self._start_time or 0, self._end_time)
                 + _U32.pack(len(counts)) + counts)
        group(OP_STATISTICS, [_record(OP_STATISTICS, stats)])
        group(OP_CHUNK_INDEX, self._chunk_indexes)
        group(OP_METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = position
        offsets = [_record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, start, length))
                   for op, start, length in groups]
        summary = b''.join(parts + offsets)
        footer_head = (_OPLEN.pack(OP_FOOTER, _FOOTER.size)
                       + _QQ.pack(summary_start, summary_offset_start))
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(summary + footer_head + _U32.pack(crc) + MAGIC)
        os.close(self._fd)
        self._closed = True

    def abort(self):
        """Close the file descriptor without a summary (the file stays recoverable)."""
        if not self._closed:
            os.close(self._fd)
            self._closed = True

    def _check_open(self):
        if self._closed:
            raise ValueError('MCAP writer is closed')

    @property
    def closed(self):
        return self._closed

    @property
    def message_count(self):
        """Messages added so far."""
        return self._message_count

    @property
    def start_time(self):
        """Smallest log time of the flushed chunks (ns), 0 when none."""
        return self._start_time or 0

    @property
    def end_time(self):
        """Largest log time of the flushed chunks (ns), 0 when none."""
        return self._end_time

    @property
    def channel_counts(self):
        """Messages added so far: dict channel id -> count."""
        return dict(self._channel_counts)


# -- reading -------------------------------------------------------------------------------
def _read_str(buf, pos, end):
    if pos + 4 > end:
        raise McapFormatError('string length runs past its record', pos)
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > end:
        raise McapFormatError('string runs past its record', pos)
    return bytes(buf[pos:pos + n]).decode('utf-8', errors='replace'), pos + n


def _read_map_str(buf, pos, end):
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    stop = pos + n
    if stop > end:
        raise McapFormatError('map runs past its record', pos)
    result = {}
    while pos < stop:
        key, pos = _read_str(buf, pos, stop)
        value, pos = _read_str(buf, pos, stop)
        result[key] = value
    return result, stop


class Schema:
    """A Schema record: id, name, encoding, data (str)."""

    __slots__ = ('id', 'name', 'encoding', 'data')

    def __init__(self, schema_id, name, encoding, data):
        self.id = schema_id
        self.name = name
        self.encoding = encoding
        self.data = data

    @classmethod
    def parse(cls, buf, pos, end):
        (schema_id,) = _U16.unpack_from(buf, pos)
        name, pos = _read_str(buf, pos + 2, end)
        encoding, pos = _read_str(buf, pos, end)
        data, pos = _read_str(buf, pos, end)
        return cls(schema_id, name, encoding, data)


class Channel:
    """A Channel record: id, schema_id, topic, message_encoding, metadata (dict)."""

    __slots__ = ('id', 'schema_id', 'topic', 'message_encoding', 'metadata')

    def __init__(self, channel_id, schema_id, topic, message_encoding, metadata):
        self.id = channel_id
        self.schema_id = schema_id
        self.topic = topic
        self.message_encoding = message_encoding
        self.metadata = metadata

    @classmethod
    def parse(cls, buf, pos, end):
        channel_id, schema_id = struct.unpack_from('<HH', buf, pos)
        topic, pos = _read_str(buf, pos + 4, end)
        encoding, pos = _read_str(buf, pos, end)
        metadata, pos = _read_map_str(buf, pos, end)
        return cls(channel_id, schema_id, topic, encoding, metadata)


class Statistics:
    """The Statistics record of a summary."""

    def __init__(self, buf, pos, end):
        (self.message_count, self.schema_count, self.channel_count, self.attachment_count,
         self.metadata_count, self.chunk_count, self.message_start_time,
         self.message_end_time) = _STATS_HEAD.unpack_from(buf, pos)
        pos += _STATS_HEAD.size
        (n,) = _U32.unpack_from(buf, pos)
        pos += 4
        self.channel_message_counts = {}
        for i in range(n // 10):
            cid, count = _HQ.unpack_from(buf, pos + 10 * i)
            self.channel_message_counts[cid] = count


class Message:
    """One message: channel id, sequence, log_time and publish_time (ns), data (bytes)."""

    __slots__ = ('channel_id', 'sequence', 'log_time', 'publish_time', 'data')

    def __init__(self, channel_id, sequence, log_time, publish_time, data):
        self.channel_id = channel_id
        self.sequence = sequence
        self.log_time = log_time
        self.publish_time = publish_time
        self.data = data


class McapReader:
    """Read an MCAP file; `summary_error` says why there is no usable summary (or None).

    The whole file is memory-mapped.  `header_profile`, `schemas`, `channels`, `statistics`
    and `metadata` come from the summary when it is there; `scan()` walks the data section
    and works on files without one.
    """

    def __init__(self, path):
        self.path = path
        self._file = open(path, 'rb')
        size = os.fstat(self._file.fileno()).st_size
        if size == 0:
            self._file.close()
            raise McapFormatError(f'{path} is empty')
        self._buf = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        self.size = size
        if size < len(MAGIC) or self._buf[:len(MAGIC)] != MAGIC:
            self.close()
            raise McapFormatError(f'{path} is not an MCAP file (no MCAP magic at the start)', 0)
        pos = len(MAGIC)
        if size < pos + 9:
            self.close()
            raise McapTruncatedError(f'{path} ends before its Header record', pos)
        opcode, length = _OPLEN.unpack_from(self._buf, pos)
        if opcode != OP_HEADER:
            self.close()
            raise McapFormatError(f'{path} does not start with an MCAP Header record', pos)
        if pos + 9 + length > size:
            self.close()
            raise McapTruncatedError(f'{path} ends inside its Header record', pos)
        self.header_profile, p = _read_str(self._buf, pos + 9, pos + 9 + length)
        self.header_library, _ = _read_str(self._buf, p, pos + 9 + length)
        self.data_start = pos + 9 + length
        self.schemas = {}
        self.channels = {}
        self.statistics = None
        self.chunk_indexes = []
        self.metadata_offsets = []
        self.summary_start = None
        self.summary_error = None
        try:
            self._read_summary()
        except McapFormatError as exc:
            self.summary_error = str(exc)

    def close(self):
        buf = getattr(self, '_buf', None)
        if buf is not None:
            buf.close()
            self._buf = None
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _read_summary(self):
        buf, size = self._buf, self.size
        if size < self.data_start + _FOOTER_RECORD_LEN + len(MAGIC) or \
                buf[size - len(MAGIC):] != MAGIC:
            raise McapTruncatedError('the file does not end with the MCAP magic: no footer')
        fpos = size - len(MAGIC) - _FOOTER_RECORD_LEN
        opcode, length = _OPLEN.unpack_from(buf, fpos)
        if opcode != OP_FOOTER or length != _FOOTER.size:
            raise McapFormatError('no Footer record before the closing magic', fpos)
        summary_start, summary_offset_start, crc = _FOOTER.unpack_from(buf, fpos + 9)
        if summary_start == 0:
            raise McapFormatError('the footer says the file has no summary section', fpos)
        if not self.data_start <= summary_start <= fpos:
            raise McapFormatError('the footer points outside the file', fpos)
        if crc:
            actual = zlib.crc32(buf[fpos:fpos + 9 + 16], zlib.crc32(buf[summary_start:fpos]))
            if actual != crc:
                raise McapFormatError('summary CRC mismatch', summary_start)
        self.summary_start = summary_start
        end = summary_offset_start if summary_offset_start else fpos
        for opcode, body, stop in self._records(summary_start, end):
            if opcode == OP_SCHEMA:
                schema = Schema.parse(buf, body, stop)
                self.schemas[schema.id] = schema
            elif opcode == OP_CHANNEL:
                channel = Channel.parse(buf, body, stop)
                self.channels[channel.id] = channel
            elif opcode == OP_STATISTICS:
                self.statistics = Statistics(buf, body, stop)
            elif opcode == OP_CHUNK_INDEX:
                start_time, end_time, offset, length = _CHUNK_INDEX_HEAD.unpack_from(buf, body)
                self.chunk_indexes.append((offset, length, start_time, end_time))
            elif opcode == OP_METADATA_INDEX:
                offset, length = _QQ.unpack_from(buf, body)
                name, _ = _read_str(buf, body + 16, stop)
                self.metadata_offsets.append((name, offset, length))

    def _records(self, pos, end, buf=None):
        """Yield (opcode, body start, body end) for records in [pos, end)."""
        buf = self._buf if buf is None else buf
        while pos < end:
            if pos + 9 > end:
                raise McapTruncatedError('record header cut off', pos)
            opcode, length = _OPLEN.unpack_from(buf, pos)
            body = pos + 9
            stop = body + length
            if stop > end:
                raise McapTruncatedError(f'record (opcode 0x{opcode:02x}) cut off', pos)
            yield opcode, body, stop
            pos = stop

    def metadata(self):
        """Return {name: dict} of the Metadata records listed in the summary."""
        result = {}
        for name, offset, _length in self.metadata_offsets:
            for opcode, body, stop in self._records(offset, self.size):
                if opcode != OP_METADATA:
                    raise McapFormatError('metadata index points at another record', offset)
                _, pos = _read_str(self._buf, body, stop)
                result[name], _ = _read_map_str(self._buf, pos, stop)
                break
        return result

    def scan(self, channel_ids=None, tolerant=False, events=None):
        """Walk the data section in file order and yield Message objects.

        :param channel_ids: only yield messages of these channel ids (None: all).
        :param tolerant: on a cut or corrupt record stop quietly instead of raising; the
            reason is stored in `scan_error`, the offset of the last good byte in `scan_end`.
        :param events: optional callable receiving Schema, Channel and ('metadata', name,
            dict) objects met on the way (used by recovery).
        """
        buf = self._buf
        end = self.summary_start or self.size
        self.scan_error = None
        self.scan_end = self.data_start
        pos = self.data_start
        try:
            while pos < end:
                if pos + 9 > end:
                    raise McapTruncatedError('record header cut off', pos)
                opcode, length = _OPLEN.unpack_from(buf, pos)
                body = pos + 9
                stop = body + length
                if stop > end:
                    raise McapTruncatedError(f'record (opcode 0x{opcode:02x}) cut off', pos)
                if opcode == OP_CHUNK:
                    yield from self._scan_chunk(body, stop, channel_ids, events, pos)
                elif opcode == OP_MESSAGE:
                    msg = self._message(buf, body, stop)
                    if channel_ids is None or msg.channel_id in channel_ids:
                        yield msg
                elif opcode == OP_SCHEMA:
                    schema = Schema.parse(buf, body, stop)
                    self.schemas.setdefault(schema.id, schema)
                    if events:
                        events(schema)
                elif opcode == OP_CHANNEL:
                    channel = Channel.parse(buf, body, stop)
                    self.channels.setdefault(channel.id, channel)
                    if events:
                        events(channel)
                elif opcode == OP_METADATA and events:
                    name, p = _read_str(buf, body, stop)
                    events(('metadata', name, _read_map_str(buf, p, stop)[0]))
                elif opcode == OP_DATA_END:
                    self.scan_end = stop
                    return
                elif opcode in (OP_HEADER, OP_FOOTER):
                    raise McapFormatError(f'unexpected record 0x{opcode:02x} in data section',
                                          pos)
                pos = stop
                self.scan_end = pos
        except McapFormatError as exc:
            if not tolerant:
                raise
            self.scan_error = str(exc)
        except (struct.error, UnicodeDecodeError) as exc:
            if not tolerant:
                raise McapFormatError(f'malformed record: {exc}', pos) from None
            self.scan_error = f'malformed record: {exc} (at byte {pos})'

    @staticmethod
    def _message(buf, body, stop):
        channel_id, sequence, log_time, publish_time = _MSG_BODY.unpack_from(buf, body)
        return Message(channel_id, sequence, log_time, publish_time,
                       bytes(buf[body + _MSG_BODY.size:stop]))

    def _scan_chunk(self, body, stop, channel_ids, events, record_pos):
        buf = self._buf
        _start, _end, size, crc = _CHUNK_HEAD.unpack_from(buf, body)
        compression, pos = _read_str(buf, body + _CHUNK_HEAD.size, stop)
        (n,) = _U64.unpack_from(buf, pos)
        pos += 8
        if pos + n > stop:
            raise McapFormatError('chunk data runs past its record', record_pos)
        try:
            records = _decompress(compression, buf[pos:pos + n], size)
        except McapFormatError:
            raise
        except Exception as exc:  # lz4 / zstd raise their own error types
            raise McapFormatError(f'chunk does not decompress: {exc}', record_pos) from None
        if len(records) != size:
            raise McapFormatError('chunk has the wrong uncompressed size', record_pos)
        if crc and zlib.crc32(records) != crc:
            raise McapFormatError('chunk CRC mismatch', record_pos)
        out = []
        for opcode, rbody, rstop in self._records(0, size, records):
            if opcode == OP_MESSAGE:
                channel_id = _U16.unpack_from(records, rbody)[0]
                if channel_ids is None or channel_id in channel_ids:
                    out.append(self._message(records, rbody, rstop))
            elif opcode == OP_SCHEMA:
                schema = Schema.parse(records, rbody, rstop)
                self.schemas.setdefault(schema.id, schema)
                if events:
                    events(schema)
            elif opcode == OP_CHANNEL:
                channel = Channel.parse(records, rbody, rstop)
                self.channels.setdefault(channel.id, channel)
                if events:
                    events(channel)
        # Yield only after the whole chunk checked out, so a tolerant scan keeps whole chunks.
        yield from out
