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

"""Recovery of a bag cut by a hard kill or a full disk: a thin wrapper over `mcap`'s reader.

`scan` reads a .mcap record by record with `mcap.stream_reader.StreamReader` (chunks CRC
checked by `mcap.stream_reader.breakup_chunk`) and stops at the first incomplete or damaged
record; `seal` cuts the file there and appends DataEnd, the summary (schemas, channels,
statistics, chunk and metadata indexes, summary offsets) and the footer, all serialized by
`mcap.records`, in place.

Details: docs/modules.md, ``roofbolter_analysis.bag_repair``.
"""

from dataclasses import dataclass
from dataclasses import field
import io
import json
import mmap
import os
from pathlib import Path
import shutil
import struct
from typing import Optional
from typing import Union
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Attachment
from mcap.records import Channel
from mcap.records import Chunk
from mcap.records import ChunkIndex
from mcap.records import DataEnd
from mcap.records import Footer
from mcap.records import Header
from mcap.records import Message
from mcap.records import MessageIndex
from mcap.records import Metadata
from mcap.records import MetadataIndex
from mcap.records import Schema
from mcap.records import Statistics
from mcap.records import SummaryOffset
from mcap.stream_reader import breakup_chunk
from mcap.stream_reader import StreamReader

from . import bag as bagmod
from . import metadata as meta
from .metadata import BagError

MAGIC = b'\x89MCAP0\r\n'
INCOMPLETE_KEY = 'recorder_incomplete'
"""custom_data key marking a bag that lost data (the `loss` module's INCOMPLETE_KEY)."""
LOST_KEY = 'recovery_lost'
"""custom_data key: what `recover_bag` had to skip (text)."""


@dataclass
class Scan:
    """What `scan` found in a .mcap: the complete part (times in ns, sizes in bytes)."""

    path: Path
    size: int = 0
    header: Optional[Header] = None
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    chunk_indexes: list = field(default_factory=list)
    metadata: list = field(default_factory=list)        # (offset, length, Metadata)
    counts: dict = field(default_factory=dict)          # channel id -> messages
    total: int = 0
    start: int = 0
    end: int = 0
    good_end: int = 0
    error: Optional[str] = None
    holes: list = field(default_factory=list)           # (begin, end, reason) skipped
    damaged_chunks: int = 0
    reached_end: bool = False                           # DataEnd or Footer found
    restored: list = field(default_factory=list)        # Schema/Channel from the summary
    lost_channels: dict = field(default_factory=dict)   # channel id -> messages dropped

    @property
    def lost_bytes(self) -> int:
        """Bytes of the data section that were skipped or cut (damage, a cut record)."""
        skipped = sum(end - begin for begin, end, _ in self.holes)
        tail = 0 if self.reached_end else max(0, self.size - self.good_end)
        return skipped + tail

    def _add_messages(self, messages: list) -> None:
        for m in messages:
            self.counts[m.channel_id] = self.counts.get(m.channel_id, 0) + 1
            self.start = m.log_time if self.total == 0 else min(self.start, m.log_time)
            self.end = max(self.end, m.log_time)
            self.total += 1


def scan(path: Union[str, Path]) -> Scan:
    """Read a .mcap record by record, skipping damaged chunks.

    A record that cannot be read (a CRC mismatch, a framing error, a length beyond the
    file) starts a hole: the scan resynchronises on the next Chunk record whose CRC (or,
    without a CRC, whose records) check out, and goes on from there; a file that ends inside
    a record ends the scan.  Messages of a channel whose Channel record was lost are
    restored from the file's summary when that is readable, else counted as lost.

    Parameters
    ----------
    path : str or Path
        The .mcap file.

    Returns
    -------
    Scan
        Schemas, channels, chunk indexes, metadata and message counts of the intact part;
        `holes` the skipped byte ranges, `good_end` where the last intact record ends
        (bytes); `error` says why the scan stopped early or what it skipped.

    Raises
    ------
    BagError
        The file is empty, not MCAP, or has no complete Header record.
    """
    path = Path(path)
    result = Scan(path=path, size=path.stat().st_size)
    with open(path, 'rb') as f:
        magic = f.read(len(MAGIC))
        if not magic:
            raise BagError(f'{path} is empty: not an MCAP file')
        if magic != MAGIC:
            raise BagError(f'{path} is not an MCAP file (its first bytes are not the MCAP '
                           'magic)')
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            summary = _summary_definitions(f)
            _scan_records(f, data, result, summary)
    if result.header is None:
        raise BagError(f'{path} is cut inside its MCAP Header record: nothing to recover')
    return result


def _summary_definitions(f: io.BufferedReader) -> tuple:
    """Return (schemas, channels) of the file's summary, or empty ones when unreadable."""
    from mcap.reader import SeekingReader
    try:
        f.seek(0)
        summary = SeekingReader(f, validate_crcs=True).get_summary()
    except Exception:  # no summary, or a damaged one: nothing to restore from
        summary = None
    f.seek(len(MAGIC))
    if summary is None:
        return {}, {}
    return dict(summary.schemas), dict(summary.channels)


_CHUNK_MIN = 8 + 8 + 8 + 4 + 4 + 8
"""The smallest Chunk record content (bytes): times, sizes, CRC, empty compression, data."""


def _chunk_at(data: mmap.mmap, pos: int, size: int) -> Optional[tuple]:
    """Return (Chunk, inner records, end) when an intact Chunk record starts at `pos`."""
    if pos + 9 + _CHUNK_MIN > size or data[pos] != Opcode.CHUNK:
        return None
    length = int.from_bytes(data[pos + 1:pos + 9], 'little')
    if length < _CHUNK_MIN or pos + 9 + length > size:
        return None
    from mcap.data_stream import ReadDataStream
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(data[pos + 9:pos + 9 + length])))
        if chunk.compression not in ('', 'zstd', 'lz4'):
            return None
        inner = breakup_chunk(chunk, validate_crc=True)
    except Exception:  # not a chunk here (or a damaged one)
        return None
    if chunk.uncompressed_crc == 0 and not inner:
        return None
    return chunk, inner, pos + 9 + length


def _resync(data: mmap.mmap, start: int, size: int) -> Optional[tuple]:
    """Find the next intact Chunk record at or after `start`; return (pos, found) or None."""
    pos = start
    opcode = bytes([Opcode.CHUNK])
    while True:
        pos = data.find(opcode, pos, size)
        if pos < 0:
            return None
        found = _chunk_at(data, pos, size)
        if found is not None:
            return pos, found
        pos += 1


def _scan_records(f: io.BufferedReader, data: mmap.mmap, result: Scan,
                  summary: tuple) -> None:
    size = result.size
    pending: Optional[list] = None   # [chunk index, channels to index, messages]
    end = f.tell()
    resumed: Optional[tuple] = None  # a chunk found by _resync: (chunk, inner, end)
    records = StreamReader(f, skip_magic=True, emit_chunks=True,
                           record_size_limit=max(size, 1)).records
    while True:
        begin = end
        if resumed is not None:
            record, inner, end = resumed
            resumed = None
        else:
            inner = None
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception as exc:    # cut or damaged: EndOfFile, struct, length errors
                if _is_eof(exc) and not _chunk_follows(data, begin, size):
                    if begin < size:
                        result.error = f'the file ends inside a record at byte {begin}'
                    break
                reason = f'damaged record at byte {begin}: {exc}'
                record = None
            else:
                end = f.tell()
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except Exception as exc:  # CRC mismatch, unknown compression, cut
                        reason = f'damaged chunk at byte {begin}: {exc}'
                        record = None
            if record is None:
                if pending is not None:
                    _commit(result, pending, summary)
                    pending = None
                found = _resync(data, begin + 1, size)
                stop = found[0] if found is not None else size
                result.holes.append((begin, stop, reason))
                result.damaged_chunks += 1
                if found is None:
                    break
                end = stop
                resumed = found[1]
                f.seek(found[1][2])
                records = StreamReader(f, skip_magic=True, emit_chunks=True,
                                       record_size_limit=max(size, 1)).records
                continue
        if isinstance(record, MessageIndex) and pending is not None:
            pending[0].message_index_offsets[record.channel_id] = begin
            pending[0].message_index_length = end - pending[0].chunk_start_offset \
                - pending[0].chunk_length
            pending[1].discard(record.channel_id)
            result.good_end = end
            if not pending[1]:
                _commit(result, pending, summary)
                pending = None
            continue
        if pending is not None:
            _commit(result, pending, summary)
            pending = None
        if isinstance(record, Header):
            result.header = record
            result.good_end = end
        elif isinstance(record, (Schema, Channel)):
            _add_definition(result, record)
            result.good_end = end
        elif isinstance(record, Chunk):
            messages = []
            for r in inner or ():
                if isinstance(r, (Schema, Channel)):
                    _add_definition(result, r)
                elif isinstance(r, Message):
                    messages.append(r)
            index = ChunkIndex(
                message_start_time=min((m.log_time for m in messages), default=0),
                message_end_time=max((m.log_time for m in messages), default=0),
                chunk_start_offset=begin, chunk_length=end - begin,
                message_index_offsets={}, message_index_length=0,
                compression=record.compression, compressed_size=len(record.data),
                uncompressed_size=record.uncompressed_size)
            pending = [index, {m.channel_id for m in messages}, messages]
            result.good_end = end
        elif isinstance(record, Metadata):
            result.metadata.append((begin, end - begin, record))
            result.good_end = end
        elif isinstance(record, Attachment):
            result.good_end = end
        elif isinstance(record, (DataEnd, Footer)):
            result.reached_end = True
            break                   # the rest is the summary (or what is left of it)
    if pending is not None:
        _commit(result, pending, summary)
    if result.holes:
        what = '; '.join(reason for _, _, reason in result.holes[:3])
        more = len(result.holes) - 3
        result.error = (f'skipped {len(result.holes)} damaged record(s) '
                        f'({sum(e - b for b, e, _ in result.holes)} bytes): {what}'
                        + (f'; and {more} more' if more > 0 else '')
                        + (f'; {result.error}' if result.error else ''))


def _chunk_follows(data: mmap.mmap, begin: int, size: int) -> bool:
    """Tell whether an intact chunk comes after a record that seems to run past the end."""
    return _resync(data, begin + 1, size) is not None


def _is_eof(exc: Exception) -> bool:
    from mcap.exceptions import EndOfFile
    return isinstance(exc, (EndOfFile, struct.error))


def _add_definition(result: Scan, record: Union[Schema, Channel]) -> None:
    target = result.schemas if isinstance(record, Schema) else result.channels
    target.setdefault(record.id, record)


def _commit(result: Scan, pending: list, summary: tuple = ({}, {})) -> None:
    index, channels, messages = pending
    schemas, known = summary
    kept = []
    for m in messages:
        cid = m.channel_id
        if cid not in result.channels and cid in known:
            channel = known[cid]
            schema = schemas.get(channel.schema_id)
            if schema is not None and channel.schema_id not in result.schemas:
                result.schemas[channel.schema_id] = schema
                result.restored.append(schema)
            result.channels[cid] = channel
            result.restored.append(channel)
        if cid in result.channels:
            kept.append(m)
        else:
            result.lost_channels[cid] = result.lost_channels.get(cid, 0) + 1
    result.chunk_indexes.append(index)
    result._add_messages(kept)


def compact(path: Union[str, Path], found: Scan) -> None:
    """Rewrite a .mcap without the holes `scan` skipped; update `found`'s offsets.

    The intact records keep their order; the file is written next to it and renamed over
    it (a damaged file needs room for a second copy, a cut one does not: no holes, nothing
    is done).

    Parameters
    ----------
    path : str or pathlib.Path
        The .mcap file.
    found : Scan
        Its scan, updated in place.

    Raises
    ------
    OSError
        The copy cannot be written.
    """
    if not found.holes:
        return
    path = Path(path)
    holes = sorted((b, min(e, found.good_end)) for b, e, _ in found.holes if b < found.good_end)

    def moved(offset: int) -> int:
        return offset - sum(e - b for b, e in holes if e <= offset)

    tmp = path.with_name(path.name + '.compact')
    with open(path, 'rb') as src, open(tmp, 'wb') as dst:
        pos = 0
        for begin, end in holes + [(found.good_end, found.good_end)]:
            src.seek(pos)
            left = begin - pos
            while left > 0:
                block = src.read(min(left, 1 << 20))
                if not block:
                    break
                dst.write(block)
                left -= len(block)
            pos = max(pos, end)
        dst.flush()
        os.fsync(dst.fileno())
    os.replace(tmp, path)
    for index in found.chunk_indexes:
        index.chunk_start_offset = moved(index.chunk_start_offset)
        index.message_index_offsets = {cid: moved(o)
                                       for cid, o in index.message_index_offsets.items()}
    found.metadata = [(moved(o), n, m) for o, n, m in found.metadata]
    found.good_end = moved(found.good_end)
    found.size = found.good_end
    found.holes = []


def seal(path: Union[str, Path], found: Scan, rosbag2: Optional[dict] = None) -> None:
    """Cut a .mcap after its complete part and append a summary and footer, in place.

    Parameters
    ----------
    path : str or Path
        The .mcap file `found` describes.
    found : Scan
        From `scan(path)`.
    rosbag2 : dict, optional
        A 'rosbag2' Metadata record to add (serialized_metadata); an old one is dropped.

    Raises
    ------
    OSError
        The file cannot be written (e.g. no room for the summary).
    """
    kept = [(o, n, m) for o, n, m in found.metadata if not (rosbag2 and m.name == 'rosbag2')]
    with open(path, 'r+b') as f:
        if rosbag2 is not None and len(kept) != len(found.metadata):
            # an old rosbag2 record sits at the end of the data section: cut it away
            found.good_end = min(o for o, _, m in found.metadata if m.name == 'rosbag2')
            kept = [(o, n, m) for o, n, m in kept if o < found.good_end]
        base = found.good_end
        data = RecordBuilder()
        indexes = [MetadataIndex(offset=o, length=n, name=m.name) for o, n, m in kept]
        for record in found.restored:     # definitions only the summary still had
            record.write(data)
        if rosbag2 is not None:
            begin = data.count
            Metadata(name='rosbag2', metadata=rosbag2).write(data)
            indexes.append(MetadataIndex(offset=base + begin, length=data.count - begin,
                                         name='rosbag2'))
        DataEnd(data_section_crc=0).write(data)
        summary_start = base + data.count
        summary = RecordBuilder()
        offsets = []
        stats = Statistics(
            attachment_count=0, channel_count=len(found.channels),
            channel_message_counts=dict(found.counts), chunk_count=len(found.chunk_indexes),
            message_count=found.total, message_end_time=found.end,
            message_start_time=found.start, metadata_count=len(indexes),
            schema_count=len(found.schemas))
        for opcode, group in ((Opcode.SCHEMA, list(found.schemas.values())),
                              (Opcode.CHANNEL, list(found.channels.values())),
                              (Opcode.STATISTICS, [stats]),
                              (Opcode.CHUNK_INDEX, found.chunk_indexes),
                              (Opcode.METADATA_INDEX, indexes)):
            if not group:
                continue
            begin = summary.count
            for record in group:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode,
                                         group_start=summary_start + begin,
                                         group_length=summary.count - begin))
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        body = summary.end()
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start, offset_start),
                         zlib.crc32(body))
        tail = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offset_start,
               summary_crc=crc).write(tail)
        f.seek(base)
        f.truncate()
        f.write(data.end() + body + tail.end() + MAGIC)
        f.flush()
        os.fsync(f.fileno())


# -- bags ---------------------------------------------------------------------------------
@dataclass
class RecoveryReport:
    """What `recover_bag` did (sizes in bytes)."""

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
    damaged_chunks: int = 0
    lost_bytes: int = 0
    holes: list = field(default_factory=list)           # (file, begin, end) skipped
    loss: dict = field(default_factory=dict)            # `loss.bag_loss` of the result

    @property
    def lost(self) -> bool:
        """Whether anything is missing: a skipped or cut record, or steps of the run."""
        return bool(self.damaged_chunks or self.lost_bytes or self.dropped_messages
                    or self.loss.get('total') or self.loss.get('incomplete'))

    @property
    def was_complete(self) -> bool:
        """Whether the bag needed nothing."""
        return not self.repaired_files and not self.metadata_rebuilt

    def to_text(self) -> str:
        """Return the report as text for the recover command."""
        if self.was_complete:
            head = (f'{self.path}: nothing to rebuild, the files are intact '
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
        for name, begin, end in self.holes:
            lines.append(f'  skipped damaged bytes {begin}-{end} of {name} '
                         f'({end - begin} bytes)')
        if self.discarded_bytes:
            lines.append(f'  discarded {self.discarded_bytes} bytes after the last complete '
                         'record')
        if self.dropped_messages:
            lines.append(f'  dropped {self.dropped_messages} messages without a channel')
        for b in self.backups:
            lines.append(f'  damaged original kept as {b}')
        loss = self.loss
        if loss.get('accounted'):
            from . import loss as lossmod
            lines.append('  loss: ' + (lossmod.describe(loss) if loss['total'] else
                                       f'no step missing up to step {loss["final"]}'))
        if self.lost:
            what = []
            if self.damaged_chunks:
                what.append(f'{self.damaged_chunks} damaged record(s) skipped')
            if self.lost_bytes:
                what.append(f'{self.lost_bytes} bytes of data lost')
            if self.dropped_messages:
                what.append(f'{self.dropped_messages} messages without a channel')
            if loss.get('total'):
                what.append(f'{loss["total"]} steps missing')
            if not what:
                what.append('its loss account says data was lost before')
            lines.append('  INCOMPLETE: ' + ', '.join(what))
        return '\n'.join(lines)


def _file_metadata(name: str, found: Scan, custom: Optional[dict] = None) -> dict:
    """Return the 'rosbag2' serialized_metadata of one rebuilt file."""
    topics = []
    for cid, channel in found.channels.items():
        schema = found.schemas.get(channel.schema_id)
        try:
            profiles = meta.normalize_qos_profiles(
                channel.metadata.get('offered_qos_profiles', ''))
        except BagError:
            profiles = []
        topics.append({'name': channel.topic, 'type': schema.name if schema else '',
                       'serialization_format': channel.message_encoding,
                       'offered_qos_profiles': profiles,
                       'type_description_hash': channel.metadata.get('topic_type_hash', ''),
                       'message_count': found.counts.get(cid, 0)})
    return {'serialized_metadata': meta.dump_yaml(meta.metadata_dict(
        [(name, found.start, found.end, found.total)], topics, custom))}


def _rebuild_mcap(src: Path, found: Scan, report: RecoveryReport, keep_damaged: bool) -> None:
    if keep_damaged:
        backup = src.with_name(src.name + '.damaged')
        shutil.copyfile(src, backup)
        report.backups.append(backup.name)
    report.damaged_chunks += found.damaged_chunks
    report.lost_bytes += found.lost_bytes
    report.dropped_messages += sum(found.lost_channels.values())
    report.holes += [(src.name, b, e) for b, e, _ in found.holes]
    size = found.size
    compact(src, found)
    seal(src, found, _file_metadata(src.name, found))
    if found.error:
        report.reasons.append(f'{src.name}: {found.error}')
    report.discarded_bytes += max(0, size - found.good_end)
    report.repaired_files.append(src.name)


def _complete(path: Path, found: Scan) -> bool:
    if found.holes or found.lost_channels or not found.reached_end:
        return False
    try:
        files = bagmod.open_files([path], path.parent)
    except BagError:
        return False
    bagmod.close_files(files)
    return True


def recover_bag(path: Union[str, Path], keep_damaged: bool = True) -> RecoveryReport:
    """Rebuild a bag whose recording was cut (SIGKILL, power loss) and return a report.

    The .mcap of a cut recording lacks its summary and footer, and metadata.yaml is missing
    (or stale).  Every record up to the first incomplete one is kept: schemas, channels and
    all messages of complete chunks (CRC checked); the summary is appended in place (`seal`),
    the damaged original is kept as `<file>.damaged` (unless `keep_damaged` is False), and
    metadata.yaml is rebuilt from the result (custom_data of an existing metadata.yaml is
    kept, the loss account recounted).  A complete bag is left alone; a complete .mcap with
    a missing or wrong metadata.yaml only gets a new metadata.yaml.

    Parameters
    ----------
    path : str or Path
        The bag directory.
    keep_damaged : bool
        Keep a copy of each damaged .mcap as `<file>.damaged`.

    Returns
    -------
    RecoveryReport
        Files rebuilt, messages recovered per topic, bytes discarded.

    Raises
    ------
    BagError
        Not a bag directory, no .mcap, or a .mcap that is not MCAP at all.
    """
    bagdir = Path(path)
    if bagdir.is_file():
        raise BagError(f'{bagdir} is a file; pass the bag directory')
    if not bagdir.is_dir():
        raise BagError(f'{bagdir} does not exist')
    report = RecoveryReport(path=bagdir)
    try:
        (bagdir / meta.RESERVE_FILE).unlink()     # the reserve of a recording cut by a kill
    except OSError:
        pass
    old_meta = None
    meta_problem = None
    if (bagdir / meta.METADATA_FILE).exists():
        try:
            old_meta = meta.load_metadata(bagdir)
        except BagError as exc:
            meta_problem = str(exc)
    if old_meta is not None and all((bagdir / str(p)).is_file()
                                    for p in old_meta['relative_file_paths']):
        names = [str(p) for p in old_meta['relative_file_paths']]
    else:
        names = sorted(p.name for p in bagdir.glob('*.mcap'))
        if old_meta is not None:
            meta_problem = f'{meta.METADATA_FILE} lists files that are missing'
    if not names:
        raise BagError(f'{bagdir} has no .mcap file to recover')
    report.files = names
    for name in names:
        src = bagdir / name
        try:
            found = scan(src)
            if not _complete(src, found):
                _rebuild_mcap(src, found, report, keep_damaged)
        except BagError as exc:
            raise BagError(f'cannot recover {src}: {exc}') from None
    info = None
    try:
        if old_meta is not None and meta_problem is None and not report.repaired_files:
            info = bagmod.bag_info(bagdir)  # raises if metadata.yaml lies
    except BagError as exc:
        meta_problem = str(exc)
    if info is None:
        info = _rebuild_metadata(bagdir, names, old_meta)
        custom = _recount_loss(bagdir, info.custom_data)
        if report.damaged_chunks or report.lost_bytes or report.dropped_messages:
            custom[INCOMPLETE_KEY] = 'true'
            custom[LOST_KEY] = (f'{report.damaged_chunks} damaged records skipped, '
                                f'{report.lost_bytes} bytes lost, '
                                f'{report.dropped_messages} messages without a channel')
        if custom != info.custom_data:
            info = _rebuild_metadata(bagdir, names, {'custom_data': custom})
        report.metadata_rebuilt = True
        if meta_problem:
            report.reasons.append(meta_problem)
        elif old_meta is None:
            report.reasons.append(f'{meta.METADATA_FILE} was missing')
    report.recovered_messages = info.message_count
    report.topic_counts = {t.name: t.message_count for t in info.topics.values()}
    from . import loss as lossmod
    report.loss = lossmod.bag_loss(info.custom_data)
    return report


def _recount_loss(bagdir: Path, custom: dict) -> dict:
    """Return custom_data with the loss account recounted from the messages of the bag.

    A recording cut by a kill never wrote its account; one it did write is kept where it
    counts more (per topic, the larger of the two missing counts; its lost counts), and its
    final step is still expected (the steps after the last one the bag holds are missing).
    """
    from . import loss as lossmod
    old = lossmod.bag_loss(custom)
    tally = lossmod.tally_bag(bagdir)
    tally.assume(old['final'], old['finished'])
    fresh = tally.custom_data(old['lost'], old['write_error'])
    missing = json.loads(fresh[lossmod.MISSING_KEY])
    for topic, count in old['missing'].items():
        missing[topic] = max(count, missing.get(topic, 0))
    fresh[lossmod.MISSING_KEY] = json.dumps(missing)
    merged = dict(custom or {})
    merged.update(fresh)
    merged['recovered'] = 'true'
    return merged


def recount_written(bagdir: Union[str, Path], custom: dict) -> dict:
    """Rewrite a sealed bag's loss account from the messages it holds; return it.

    What the recorder does after a write error: its own account counted the messages it
    received, the bag holds only those of the chunks that reached the disk.  The account of
    `custom` (final step, lost counts, write error) is recounted over the bag's messages
    (`_recount_loss`, without the 'recovered' mark) and stored in metadata.yaml and in the
    .mcap's 'rosbag2' metadata record (`seal`, in place).

    Parameters
    ----------
    bagdir : str or pathlib.Path
        The sealed bag.
    custom : dict
        Its custom_data as the recorder wrote it.

    Raises
    ------
    BagError
        The bag cannot be read.
    OSError
        metadata.yaml or the .mcap cannot be rewritten.
    """
    bagdir = Path(bagdir)
    merged = _recount_loss(bagdir, custom)
    merged.pop('recovered', None)
    old_meta = meta.load_metadata(bagdir)
    names = [str(p) for p in old_meta['relative_file_paths']]
    for name in names:
        path = bagdir / name
        found = scan(path)
        seal(path, found, _file_metadata(name, found, merged))
    _rebuild_metadata(bagdir, names, {'custom_data': merged})
    return merged


def _rebuild_metadata(bagdir: Path, names: list, old_meta: Optional[dict]) -> 'bagmod.BagInfo':
    files = bagmod.open_files([bagdir / n for n in names], bagdir)
    try:
        topics: dict = {}
        files_meta = []
        for f in files:
            for t in f.topics.values():
                known = topics.get(t.name)
                if known is None:
                    topics[t.name] = {'name': t.name, 'type': t.msgtype,
                                      'serialization_format': t.serialization_format,
                                      'offered_qos_profiles': t.offered_qos_profiles,
                                      'type_description_hash': t.type_description_hash,
                                      'message_count': t.message_count}
                else:
                    known['message_count'] += t.message_count
            st = f.statistics
            files_meta.append((f.path.name, st.message_start_time, st.message_end_time,
                               st.message_count))
    finally:
        bagmod.close_files(files)
    custom = (old_meta or {}).get('custom_data') if isinstance(old_meta, dict) else None
    meta.write_metadata_file(bagdir, meta.metadata_dict(
        files_meta, list(topics.values()), custom if isinstance(custom, dict) else None))
    return bagmod.bag_info(bagdir)
