"""``recover``: a recording cut anywhere becomes a valid, indexed MCAP of its readable part.

The recovered files are read back by independent readers: mcap's indexed reader (through
the summary the recovery wrote) and rosbags (``rosbags.rosbag2.Reader`` on the file and
``AnyReader`` with the Jazzy typestore). Each holds exactly the messages of the chunks that
were complete before the cut, with the input's schemas, channel metadata and user metadata,
and a ``rosbag2`` metadata record counting them.
"""

import io
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk, StreamReader
import pytest
from recording_samples import JOINTS, METADATA, N_SAMPLES, record_run, TYPES
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.recording.recover import recover
from flex_deploy_sim.recording.scan import scan
from flex_deploy_sim.studies import cli

FRACTIONS = [0.02, 0.1, 0.37, 0.5, 0.81, 0.999]


@pytest.fixture(scope='module')
def whole(tmp_path_factory):
    """Return ``(path, bytes, written)`` of a finished recording (zstd chunks of 2 KiB)."""
    path = tmp_path_factory.mktemp('recover') / 'run.mcap'
    written = record_run(path, compression='zstd')
    return path, path.read_bytes(), written


def _complete_before(data, cut):
    """Return ``(log ns, bytes)`` of the messages in chunks that end at or before ``cut``.

    Found from the whole file's chunk index (its summary), not by the code under test.
    """
    stream = io.BytesIO(data)
    summary = make_reader(stream).get_summary()
    out = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if index.chunk_start_offset + index.chunk_length > cut:
            break
        stream.seek(index.chunk_start_offset)
        chunk = next(StreamReader(stream, skip_magic=True, emit_chunks=True).records)
        assert isinstance(chunk, Chunk)
        out += [(r.log_time, r.data) for r in breakup_chunk(chunk, validate_crc=True)
                if type(r).__name__ == 'Message']
    return out


@pytest.mark.parametrize('fraction', FRACTIONS)
def test_a_cut_file_recovers_to_exactly_its_complete_chunks(whole, tmp_path, fraction):
    path, data, _ = whole
    cut = int(len(data) * fraction)
    damaged = tmp_path / 'killed.mcap'
    damaged.write_bytes(data[:cut])
    expected = _complete_before(data, cut)
    assert expected or fraction < 0.05
    out = tmp_path / 'recovered.mcap'
    result = recover(damaged, out)
    assert result.status == 'truncated' and result.message_count == len(expected)
    assert scan(out).status == 'valid'
    # mcap's indexed reader, through the summary written by the recovery.
    with open(out, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(expected)
        got = [(m.log_time, m.data) for _, _, m in reader.iter_messages(log_time_order=False)]
        assert reader.get_header().profile == 'ros2'
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        channels = {c.topic: c for c in summary.channels.values()}
    assert got == expected
    assert metadata['scenario'] == METADATA['scenario']
    bag = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
    assert bag['message_count'] == len(expected)
    if expected:
        assert bag['duration']['nanoseconds'] == expected[-1][0] - expected[0][0]
    with open(path, 'rb') as stream:
        original = {c.topic: c for c in make_reader(stream).get_summary().channels.values()}
    for topic, channel in channels.items():
        assert channel.metadata == original[topic].metadata
        assert summary.schemas[channel.schema_id].name == TYPES[topic]
    # rosbags, on the file as a bag.
    with Reader(out) as bag_reader:
        assert bag_reader.message_count == len(expected)
        rosbags_got = [(t, bytes(raw)) for _, t, raw in bag_reader.messages()]
    assert sorted(rosbags_got) == sorted(expected)


def test_anyreader_decodes_the_recovered_joint_states(whole, tmp_path):
    path, data, written = whole
    damaged = tmp_path / 'killed.mcap'
    damaged.write_bytes(data[:len(data) // 2])
    out = tmp_path / 'bag'
    result = recover(damaged, out)          # a bag folder: <bag>/bag_0.mcap, metadata.yaml
    assert result.output == out / 'bag_0.mcap' and (out / 'metadata.yaml').is_file()
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([out], default_typestore=typestore) as reader:
        connections = [c for c in reader.connections if c.topic == JOINTS]
        positions = [list(reader.deserialize(raw, conn.msgtype).position)
                     for conn, _, raw in reader.messages(connections=connections)]
    kept = {t for t, _ in _complete_before(data, len(data) // 2)}
    n = len(positions)
    assert 0 < n < N_SAMPLES
    assert n == sum(1 for topic, t, _ in written if topic == JOINTS and t in kept)
    assert positions == [[0.01 * i, -0.02 * i] for i in range(n)]


def test_recover_refuses_its_input_and_an_existing_output(whole, tmp_path, capsys):
    _, data, _ = whole
    damaged = tmp_path / 'killed.mcap'
    damaged.write_bytes(data[:len(data) // 3])
    with pytest.raises(RecordingError, match='into itself'):
        recover(damaged, damaged)
    out = tmp_path / 'out.mcap'
    out.write_bytes(b'keep me')
    assert cli.main(['recover', str(damaged), str(out)]) == 1
    assert 'exists and is kept' in capsys.readouterr().err
    assert out.read_bytes() == b'keep me'
    assert cli.main(['recover', str(damaged), str(out), '--overwrite']) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith('recovered ') and 'warning: ' in captured.err
    assert scan(out).status == 'valid'
    assert not Path(str(out) + '.part').exists()


def test_nothing_to_recover_from_an_empty_file(tmp_path, capsys):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    assert cli.main(['recover', str(empty), str(tmp_path / 'out.mcap')]) == 1
    assert 'nothing to recover' in capsys.readouterr().err
    assert not (tmp_path / 'out.mcap').exists()
