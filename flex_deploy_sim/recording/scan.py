"""Check an MCAP file record by record: valid, truncated, corrupt or empty, and where.

:class:`McapScan` reads a file from its start, one record at a time, by the framing of the
MCAP specification (an opcode byte, a little-endian uint64 length, the content), and checks
what can be checked without trusting any index:

- the magic at the start (and, after the footer, at the end);
- that every record is complete (its length within the file), of a known opcode, where the
  specification allows it (the header first, the data section, ``DataEnd``, the summary
  section, the footer), and parses in full;
- each chunk: its compression, its uncompressed size, the CRC-32 of its uncompressed
  records, and the records inside it (framing, parsing, a known channel for each message);
- the message indexes after a chunk against the messages the chunk holds;
- the data section CRC of ``DataEnd`` (when the writer computed one), the summary CRC of the
  footer, and the statistics' message count against the messages found;
- attachment CRCs.

It stops at the first problem. ``status`` is then ``'truncated'`` (the file ends inside a
record, or before its footer: what a killed recorder leaves; every complete record before
the cut is good), ``'corrupt'`` (a record that cannot be what the file claims: ``problem``
names it and ``problem_offset`` is its byte offset), or ``'empty'`` (zero bytes, or the
magic alone). A file that passes every check is ``'valid'``.

:meth:`McapScan.records` yields the records of the data section (the header, schemas,
channels, messages taken out of their chunks, metadata, attachments) in file order, a
chunk's records only once the whole chunk passed its checks; the counts (``message_count``,
``topic_counts``, ``start_ns``, ``end_ns``) cover the messages yielded. The recorder's
readers, ``summary`` and ``recover`` all read through it.
"""

import io
import os
import stat
import struct
import zlib

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError, UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd,
                          Footer, Header, Message, MessageIndex, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)
from mcap.stream_reader import get_chunk_data_stream

from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.resources import file_kind

MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))
#: Status values of a scan.
VALID, TRUNCATED, CORRUPT, EMPTY = 'valid', 'truncated', 'corrupt', 'empty'
#: Longest record accepted (mcap's reader refuses longer ones too): a longer length is a
#: corrupt length field, not a record cut short.
MAX_RECORD_LENGTH = 4 * 2 ** 30
_HEAD = struct.Struct('<BQ')
_CLASSES = {
    Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel, Opcode.MESSAGE: Message, Opcode.CHUNK: Chunk,
    Opcode.MESSAGE_INDEX: MessageIndex, Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.ATTACHMENT: Attachment, Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.STATISTICS: Statistics, Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex, Opcode.SUMMARY_OFFSET: SummaryOffset,
    Opcode.DATA_END: DataEnd,
}
_DATA_SECTION = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK,
                 Opcode.MESSAGE_INDEX, Opcode.ATTACHMENT, Opcode.METADATA}
_IN_CHUNK = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE}
_SUMMARY_SECTION = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.CHUNK_INDEX,
                    Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX, Opcode.STATISTICS,
                    Opcode.SUMMARY_OFFSET}


class _Stop(Exception):
    """The scan ends here: ``status`` and ``problem`` say why."""

    def __init__(self, status, problem, offset):
        super().__init__(problem)
        self.status = status
        self.problem = problem
        self.offset = offset


def _name(opcode):
    """Return the record name of ``opcode`` (``'Chunk'``), or its hex value if unknown."""
    cls = _CLASSES.get(opcode)
    return cls.__name__ if cls is not None else f'0x{opcode:02x}'


def _parse(opcode, content, where):
    """Return the record of ``opcode`` parsed from ``content``; raise _Stop if it does not."""
    stream = ReadDataStream(io.BytesIO(content))
    try:
        if opcode == Opcode.MESSAGE:
            record = Message.read(stream, len(content))
        else:
            record = _CLASSES[opcode].read(stream)
    except (EndOfFile, McapError, struct.error, UnicodeDecodeError, ValueError,
            OverflowError, MemoryError) as exc:
        raise _Stop(CORRUPT, f'malformed {_name(opcode)} record at {where} '
                    f'({type(exc).__name__})', None) from None
    if stream.count > len(content):
        raise _Stop(CORRUPT, f'malformed {_name(opcode)} record at {where} (its fields '
                    f'run past its length {len(content)})', None)
    return record


def _frames(data, start=0):
    """Yield ``(offset, opcode, content)`` of the records packed in ``data`` (a chunk's)."""
    offset = start
    while offset < len(data):
        if offset + _HEAD.size > len(data):
            raise _Stop(CORRUPT, f'a record head cut at byte {offset} of its chunk', offset)
        opcode, length = _HEAD.unpack_from(data, offset)
        end = offset + _HEAD.size + length
        if end > len(data):
            raise _Stop(CORRUPT, f'a {_name(opcode)} record at byte {offset} of its chunk '
                        f'runs {end - len(data)} bytes past the chunk', offset)
        yield offset, opcode, data[offset + _HEAD.size:end]
        offset = end


class McapScan:
    """One pass over an MCAP file (module docstring). Iterate :meth:`records`, then read.

    Attributes (complete once :meth:`records` is exhausted; :meth:`run` does that):
        path: the file; ``size``: its length [bytes].
        status: ``'valid'``, ``'truncated'``, ``'corrupt'`` or ``'empty'``.
        problem: what is wrong and at which byte offset (None when valid).
        problem_offset: the byte offset of the record at fault (None when valid).
        good_end: the offset where the complete, checked records end.
        header: the Header record, or None.
        schemas, channels: ``{id: record}`` seen so far.
        metadata: the Metadata records, in file order.
        compression: the compression of the first chunk (``''`` if none).
        message_count, topic_counts, start_ns, end_ns: of the messages yielded.
        chunk_count: chunks checked; ``has_summary``: the footer was reached.
    """

    def __init__(self, path):
        self.path = path
        self.size = 0
        self.status = None
        self.problem = None
        self.problem_offset = None
        self.good_end = 0
        self.header = None
        self.schemas = {}
        self.channels = {}
        self.metadata = []
        self.compression = ''
        self.message_count = 0
        self.topic_counts = {}
        self.start_ns = None
        self.end_ns = None
        self.chunk_count = 0
        self.has_summary = False
        self._statistics = None
        self._data_crc = 0
        self._chunk_index = {}

    def run(self):
        """Scan the whole file (discarding the records); return ``self``."""
        for _ in self.records():
            pass
        return self

    def records(self):
        """Yield the data section's records in file order (module docstring).

        :raises RecordingError: the file cannot be opened (naming it and the OS's reason).
        """
        try:
            mode = os.stat(self.path).st_mode
            # A FIFO or a device is never opened: it could block or never end.
            stream = open(self.path, 'rb') if stat.S_ISREG(mode) or stat.S_ISDIR(mode) else None
        except OSError as exc:
            err = RecordingError(f'cannot read recording {self.path}: {exc.strerror or exc}')
            err.errno = exc.errno
            raise err from None
        if stream is None:
            raise RecordingError(f'cannot read recording {self.path}: it is {file_kind(mode)}, '
                                 'not a regular file')
        try:
            with stream:
                self.size = os.fstat(stream.fileno()).st_size
                yield from self._scan(stream)
        except _Stop as stop:
            self.status = stop.status
            self.problem = stop.problem
            self.problem_offset = stop.offset
        else:
            self.status = VALID

    # -- the file's framing

    def _read(self, stream, nbytes):
        data = stream.read(nbytes)
        self._data_crc = zlib.crc32(data, self._data_crc)
        return data

    def _scan(self, stream):
        if self.size == 0:
            raise _Stop(EMPTY, 'the file is empty (0 bytes): no MCAP magic, no records', 0)
        magic = self._read(stream, len(MAGIC))
        if magic != MAGIC[:len(magic)]:
            raise _Stop(CORRUPT, 'not an MCAP file: no MCAP magic at byte 0', 0)
        if len(magic) < len(MAGIC) or self.size == len(MAGIC):
            raise _Stop(EMPTY, f'the file holds only {self.size} bytes of the MCAP magic and '
                        'no records (not even a header)', 0)
        self.good_end = offset = len(MAGIC)
        section = 'header'
        while True:
            crc_before = self._data_crc
            head = self._read(stream, _HEAD.size)
            if len(head) < _HEAD.size:
                how = (f'after the record that ends at byte {offset}' if not head else
                       f'inside the record head at byte {offset}')
                raise _Stop(TRUNCATED, self._cut_text(section, how), offset)
            opcode, length = _HEAD.unpack(head)
            name = _name(opcode)
            if opcode not in _CLASSES:
                raise _Stop(CORRUPT, f'unknown record opcode 0x{opcode:02x} at byte {offset}',
                            offset)
            if length > MAX_RECORD_LENGTH:
                raise _Stop(CORRUPT, f'{name} record at byte {offset} claims {length} bytes '
                            f'(more than {MAX_RECORD_LENGTH}): a corrupt length', offset)
            end = offset + _HEAD.size + length
            if end > self.size:
                raise _Stop(TRUNCATED, self._cut_text(
                    section, f'inside the {name} record at byte {offset} '
                    f'({self.size - offset} of its {_HEAD.size + length} bytes)'), offset)
            content = self._read(stream, length)
            where = f'byte {offset}'
            try:
                section = self._check_place(opcode, section, where)
                record = _parse(opcode, content, where)
                if opcode == Opcode.DATA_END:
                    self._check_data_crc(record, crc_before, where)
                    section = 'summary'
                elif opcode == Opcode.FOOTER:
                    self._check_footer(record, offset, stream)
                    self.good_end = self.size
                    return
                elif section == 'summary':
                    self._summary_record(record)
                else:
                    yield from self._data_record(record, content, where)
            except _Stop as stop:
                stop.offset = offset
                raise
            offset = self.good_end = end

    def _cut_text(self, section, how):
        """Return the text of a file cut short ``how`` (where) in ``section``."""
        if section == 'summary':
            return (f'the file ends at byte {self.size}, {how}, in its summary section: every '
                    'message of the data section is readable, its index is not')
        return (f'the file ends at byte {self.size}, {how}, with no summary or footer (a '
                'recording that was not closed)')

    @staticmethod
    def _check_place(opcode, section, where):
        """Return the section a record of ``opcode`` is in; raise _Stop if it is misplaced."""
        name = _name(opcode)
        if section == 'header':
            if opcode != Opcode.HEADER:
                raise _Stop(CORRUPT, f'{name} record at {where} where the Header must be',
                            None)
            return 'opening'
        if section in ('opening', 'data'):
            if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                return section
            if opcode not in _DATA_SECTION:
                raise _Stop(CORRUPT, f'{name} record at {where} in the data section', None)
            return 'data'
        if opcode == Opcode.FOOTER or opcode in _SUMMARY_SECTION:
            return section
        raise _Stop(CORRUPT, f'{name} record at {where} in the summary section', None)

    # -- the data section

    def _data_record(self, record, content, where):
        """Check one data-section record; yield what it holds."""
        if isinstance(record, Header):
            self.header = record
            yield record
        elif isinstance(record, Chunk):
            yield from self._chunk(record, where)
        elif isinstance(record, MessageIndex):
            self._check_index(record, where)
        elif isinstance(record, Attachment):
            stored = struct.unpack('<I', content[-4:])[0]
            if stored and zlib.crc32(content[:-4]) != stored:
                raise _Stop(CORRUPT, f'Attachment {record.name!r} at {where}: CRC mismatch',
                            None)
            yield record
        else:
            self._inner(record, where)
            yield record

    def _inner(self, record, where):
        """Check and count a schema, channel, message or metadata record."""
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            if record.schema_id and record.schema_id not in self.schemas:
                raise _Stop(CORRUPT, f'Channel {record.topic!r} at {where} names schema '
                            f'{record.schema_id}, which no record defined', None)
            self.channels[record.id] = record
        elif isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            if channel is None:
                raise _Stop(CORRUPT, f'Message at {where} on channel {record.channel_id}, '
                            'which no record defined', None)
            self.message_count += 1
            self.topic_counts[channel.topic] = self.topic_counts.get(channel.topic, 0) + 1
            t = record.log_time
            self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
            self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
        elif isinstance(record, Metadata):
            self.metadata.append(record)

    def _chunk(self, chunk, where):
        """Check a chunk (compression, size, CRC, its records); yield them if all are good."""
        text = f'Chunk at {where}'
        if chunk.compression not in ('', 'zstd', 'lz4'):
            raise _Stop(CORRUPT, f'{text}: unknown compression {chunk.compression!r}', None)
        try:
            # mcap's own decompression (zstandard and lz4 are its optional dependencies).
            stream, _ = get_chunk_data_stream(chunk)
            data = stream.read(chunk.uncompressed_size + 1) if chunk.uncompressed_size else b''
        except UnsupportedCompressionError as exc:
            raise _Stop(CORRUPT, f'{text}: cannot decompress it: {exc}', None) from None
        except EndOfFile:
            data = b''
        except Exception as exc:    # zstandard.ZstdError, lz4's RuntimeError
            raise _Stop(CORRUPT, f'{text}: its {chunk.compression} data do not decompress '
                        f'({type(exc).__name__}: {exc})', None) from None
        if len(data) != chunk.uncompressed_size:
            raise _Stop(CORRUPT, f'{text}: {len(data)} bytes of records, its header says '
                        f'{chunk.uncompressed_size}', None)
        crc = zlib.crc32(data)
        if chunk.uncompressed_crc and crc != chunk.uncompressed_crc:
            raise _Stop(CORRUPT, f'{text}: CRC mismatch (stored 0x{chunk.uncompressed_crc:08x}, '
                        f'computed 0x{crc:08x}): its bytes were altered', None)
        records = []
        index = {}
        for inner_offset, opcode, content in _frames(data):
            inner_where = f'byte {inner_offset} of the chunk at {where}'
            if opcode not in _IN_CHUNK:
                raise _Stop(CORRUPT, f'{_name(opcode)} record at {inner_where}', None)
            record = _parse(opcode, content, inner_where)
            records.append(record)
            if isinstance(record, Message):
                index.setdefault(record.channel_id, []).append((record.log_time, inner_offset))
        saved = (dict(self.schemas), dict(self.channels), len(self.metadata),
                 self.message_count, dict(self.topic_counts), self.start_ns, self.end_ns)
        try:
            for record in records:      # all checked before any is yielded
                self._inner(record, f'a record of the chunk at {where}')
        except _Stop:
            (self.schemas, self.channels, n_metadata, self.message_count, self.topic_counts,
             self.start_ns, self.end_ns) = saved
            del self.metadata[n_metadata:]
            raise
        if not self.chunk_count:
            self.compression = chunk.compression
        self.chunk_count += 1
        self._chunk_index = index
        yield from records

    def _check_index(self, record, where):
        """Check a message index against the messages of the chunk before it."""
        expected = self._chunk_index.get(record.channel_id, [])
        if sorted(expected) != sorted(record.records):
            raise _Stop(CORRUPT, f'MessageIndex of channel {record.channel_id} at {where} does '
                        'not match the messages of the chunk before it', None)

    # -- the end of the file

    def _check_data_crc(self, record, crc_before, where):
        if record.data_section_crc and record.data_section_crc != crc_before:
            raise _Stop(CORRUPT, f'DataEnd at {where}: data section CRC mismatch (stored '
                        f'0x{record.data_section_crc:08x}, computed 0x{crc_before:08x})', None)

    def _summary_record(self, record):
        if isinstance(record, Statistics):
            self._statistics = record

    def _check_footer(self, footer, offset, stream):
        """Check the summary CRC, the statistics and the closing magic."""
        where = f'byte {offset}'
        if footer.summary_crc:
            start = footer.summary_start or offset
            stream.seek(start)
            summary = stream.read(offset - start) + _HEAD.pack(Opcode.FOOTER, 20) + struct.pack(
                '<QQ', footer.summary_start, footer.summary_offset_start)
            crc = zlib.crc32(summary)
            if crc != footer.summary_crc:
                raise _Stop(CORRUPT, f'Footer at {where}: summary CRC mismatch (stored '
                            f'0x{footer.summary_crc:08x}, computed 0x{crc:08x}): the summary '
                            'section was altered', None)
            stream.seek(offset + _HEAD.size + 20)
        stats = self._statistics
        if stats is not None and stats.message_count != self.message_count:
            raise _Stop(CORRUPT, f'the statistics count {stats.message_count} messages, the '
                        f'data section holds {self.message_count}', None)
        self.has_summary = True
        magic = stream.read(len(MAGIC) + 1)
        if magic[:len(MAGIC)] != MAGIC[:len(magic)] or len(magic) > len(MAGIC):
            raise _Stop(CORRUPT, f'no MCAP magic after the Footer at {where}', None)
        if len(magic) < len(MAGIC):
            raise _Stop(TRUNCATED, f'the file ends at byte {self.size}, inside the closing '
                        'magic: every record is complete', None)


def scan(path):
    """Return the finished :class:`McapScan` of ``path`` (records discarded)."""
    return McapScan(path).run()


__all__ = ['CORRUPT', 'EMPTY', 'MAGIC', 'McapScan', 'scan', 'TRUNCATED', 'VALID']
