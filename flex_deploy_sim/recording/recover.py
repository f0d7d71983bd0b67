"""Rewrite a recording that was never closed (or is damaged) into a valid, indexed MCAP.

A recorder killed with SIGKILL leaves a file without summary or footer: the streaming
readers (``summary``, :func:`~flex_deploy_sim.recording.recorder.read_messages`) read its
complete chunks, the indexed ones (``mcap``'s ``make_reader``, rosbag2, rosbags) cannot
open it. :func:`recover` does what ``mcap recover`` and ``ros2 bag reindex`` do: it reads
every complete record of the input through :class:`~flex_deploy_sim.recording.scan.McapScan`
(stopping at the first incomplete or corrupt one: a cut, a chunk whose CRC does not match)
and writes them to a new file in the layout the recorder writes:

- the same header (profile and library), schemas, channels (with their metadata: QoS and
  type hash), messages (log and publish times, sequence numbers), attachments and metadata
  records (``scenario``, ``parameters``, ``package``);
- chunks of ``DEFAULT_CHUNK_SIZE`` bytes with the input's compression (of its first chunk);
- the ``rosbag2`` metadata record regenerated from the recovered messages (their counts per
  topic, start time and duration), then the summary (statistics, chunk and metadata
  indexes) and the footer.

The output is written to ``OUT.part`` and renamed to ``OUT`` once complete, so a failed
recovery leaves no half-written OUT. ``OUT`` may also be a bag directory (a path without
the ``.mcap`` suffix): then the file is ``OUT/<name>_0.mcap`` with a ``metadata.yaml``.
"""

import os
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.recording import recorder
from flex_deploy_sim.recording import scan as scan_mod

_COMPRESSION = {'': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}


class Recovery:
    """What :func:`recover` read and wrote.

    Attributes:
        source: the input file; ``output``: the file written.
        status: the input's scan status (``'valid'``, ``'truncated'``, ``'corrupt'``).
        problem: where and why the input's readable part ends (None if valid).
        message_count, topic_counts, start_ns, end_ns: of the messages written.
    """

    def __init__(self, source, output, scan):
        self.source = source
        self.output = output
        self.status = scan.status
        self.problem = scan.problem
        self.message_count = scan.message_count
        self.topic_counts = dict(scan.topic_counts)
        self.start_ns = scan.start_ns
        self.end_ns = scan.end_ns

    def text(self):
        """Return a one-line account of the recovery (for stdout)."""
        span = ('' if self.start_ns is None else
                f', t = {self.start_ns * 1e-9:g} s to {self.end_ns * 1e-9:g} s')
        return (f'recovered {self.message_count} messages on {len(self.topic_counts)} topics'
                f'{span} from {self.source} into {self.output}')


def _input_file(path):
    """Return the .mcap file of ``path``: the file, or the one .mcap file of a bag folder."""
    path = Path(path)
    if not path.is_dir():
        return path
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise RecordingError(f'{path}: a bag folder must hold exactly one .mcap file to '
                             f'recover, it holds {len(files)}')
    return files[0]


def _output_file(source, output, overwrite):
    """Return ``(file, bag folder or None)`` to write; refuse the input or an existing one."""
    file_path, is_dir = recorder._recording_file(output)
    if file_path.resolve() == source.resolve() or (
            file_path.exists() and os.path.samefile(file_path, source)):
        raise RecordingError(f'cannot recover {source} into itself: name another output '
                             'file')
    if file_path.exists() and not overwrite:
        raise RecordingError(f'{file_path} exists and is kept (choose another output, or '
                             '--overwrite to replace it)')
    return file_path, (file_path.parent if is_dir else None)


def _copy(scan, writer, topics):
    """Write the records of ``scan`` (a fresh McapScan) to ``writer``; fill ``topics``."""
    schema_ids = {0: 0}
    channel_ids = {}
    for record in scan.records():
        if isinstance(record, Header):
            writer.start(profile=record.profile, library=record.library)
        elif isinstance(record, Schema):
            schema_ids[record.id] = writer.register_schema(record.name, record.encoding,
                                                           record.data)
        elif isinstance(record, Channel):
            channel_ids[record.id] = writer.register_channel(
                record.topic, record.message_encoding, schema_ids[record.schema_id],
                dict(record.metadata))
            schema = scan.schemas.get(record.schema_id)
            topics[record.topic] = (schema.name if schema is not None else '',
                                    record.metadata.get('offered_qos_profiles', ''),
                                    record.metadata.get('topic_type_hash', ''))
        elif isinstance(record, Message):
            writer.add_message(channel_ids[record.channel_id], record.log_time, record.data,
                               record.publish_time, record.sequence)
        elif isinstance(record, Metadata):
            if record.name != 'rosbag2':        # regenerated from what was recovered
                writer.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            writer.add_attachment(record.create_time, record.log_time, record.name,
                                  record.media_type, record.data)


def recover(source, output, overwrite=False):
    """Rewrite the readable part of ``source`` into the valid, indexed MCAP ``output``.

    :param source: the .mcap file (or a bag folder holding one) to read.
    :param output: the file to write (or a bag folder, see the module docstring).
    :param overwrite: replace an existing ``output``.
    :returns: a :class:`Recovery`.
    :raises RecordingError: ``output`` is ``source`` or exists (without ``overwrite``);
        ``source`` cannot be read, is not MCAP, or holds no header; ``output`` cannot be
        written (naming it and the OS's reason). No output is left then.
    """
    source = _input_file(source)
    first = scan_mod.scan(source)             # the compression, and whether there is a header
    if first.header is None:
        raise RecordingError(f'{source}: nothing to recover: {first.problem}')
    file_path, bag_dir = _output_file(source, output, overwrite)
    part = file_path.with_name(file_path.name + '.part')
    done = False
    try:
        file_path.parent.mkdir(parents=True, exist_ok=True)
        with open(part, 'wb') as stream:
            writer = Writer(stream, chunk_size=recorder.DEFAULT_CHUNK_SIZE,
                            compression=_COMPRESSION[first.compression])
            topics = {}
            scan = scan_mod.McapScan(source)
            _copy(scan, writer, topics)
            counts = {topic: scan.topic_counts.get(topic, 0) for topic in topics}
            metadata = recorder._bag_metadata(file_path.name, topics, counts, scan.start_ns,
                                              scan.end_ns)
            writer.add_metadata('rosbag2',
                                {'serialized_metadata': recorder._dump_yaml(metadata)})
            writer.finish()
        if bag_dir is not None:
            (bag_dir / 'metadata.yaml').write_text(
                recorder._dump_yaml({'rosbag2_bagfile_information': metadata}),
                encoding='utf-8')
        os.replace(part, file_path)
        done = True
    except OSError as exc:
        raise RecordingError(f'cannot write {file_path}: {exc.strerror or exc}') from None
    finally:
        if not done:
            try:
                part.unlink()
            except OSError:
                pass
    return Recovery(source, file_path, scan)


__all__ = ['recover', 'Recovery']
