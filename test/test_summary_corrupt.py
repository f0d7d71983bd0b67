"""``summary`` on damaged recordings: what it found on stderr, the counts on stdout.

A valid file exits 0 and prints nothing on stderr; a file cut at 10 % or 50 % of its length
exits 3 with a warning saying how many messages were recovered and up to which time (the
counts on stdout are exactly the messages before the cut); 50 flipped bytes, a zero-byte
file and a file holding only the MCAP magic exit 1 with an error on stderr, the corrupt one
naming the byte offset.
"""

import re

import pytest
from recording_samples import DT_NS, flipped, N_SAMPLES, record_run

from flex_deploy_sim.recording import recorder
from flex_deploy_sim.recording.scan import MAGIC, scan
from flex_deploy_sim.studies import cli


@pytest.fixture(scope='module')
def whole(tmp_path_factory):
    """Return ``(path, bytes)`` of a finished recording of N_SAMPLES samples."""
    path = tmp_path_factory.mktemp('summary') / 'run.mcap'
    record_run(path)
    return path, path.read_bytes()


def _summary(path, capsys):
    """Run ``summary path``; return ``(exit code, stdout, stderr)``."""
    code = cli.main(['summary', str(path)])
    out, err = capsys.readouterr()
    return code, out, err


def _counted(out):
    """Return the total message count ``summary`` printed, or 0 for 'no messages'."""
    match = re.search(r'(\d+) messages on \d+ topics', out)
    return int(match.group(1)) if match else 0


def test_a_valid_file_exits_0_with_counts_and_no_warning(whole, capsys):
    path, _ = whole
    code, out, err = _summary(path, capsys)
    assert (code, err) == (0, '')
    assert _counted(out) == 3 * N_SAMPLES
    assert f'sim time 0 s to {(N_SAMPLES - 1) * DT_NS * 1e-9:g} s' in out
    assert scan(path).status == 'valid'


@pytest.mark.parametrize('fraction', [0.1, 0.5])
def test_a_cut_file_is_reported_truncated_with_what_was_recovered(whole, tmp_path, capsys,
                                                                  fraction):
    _, data = whole
    path = tmp_path / 'cut.mcap'
    path.write_bytes(data[:int(len(data) * fraction)])
    readable = list(recorder.read_messages(path))      # the complete chunks before the cut
    assert 0 < len(readable) < 3 * N_SAMPLES
    code, out, err = _summary(path, capsys)
    assert code == cli.SUMMARY_TRUNCATED == 3
    assert _counted(out) == len(readable)
    last_s = max(t for _, _, t, _, _ in readable) * 1e-9
    assert err.startswith(f'warning: {path}: truncated')
    assert f'{len(readable)} messages recovered' in err
    assert f't = {last_s:g} s' in err
    assert 'error' not in out and 'warning' not in out


def test_flipped_bytes_are_corrupt_at_an_offset(whole, tmp_path, capsys):
    _, data = whole
    path = tmp_path / 'flipped.mcap'
    path.write_bytes(flipped(data, 50, seed=7))
    code, out, err = _summary(path, capsys)
    assert code == 1
    assert err.startswith(f'error: {path}: corrupt: ')
    offset = scan(path).problem_offset
    assert offset is not None and 8 <= offset < len(data)
    assert f'byte {offset}' in err
    assert 'error' not in out


def test_a_crc_mismatch_in_the_last_chunk_is_found(whole, tmp_path, capsys):
    """One byte of a message's data changed: only the chunk's CRC can tell."""
    _, data = whole
    records = list(recorder.read_messages(whole[0]))
    target = records[-1][3]
    at = data.rindex(target) + len(target) - 9      # inside the last message's data
    damaged = bytearray(data)
    damaged[at] ^= 0x40
    path = tmp_path / 'crc.mcap'
    path.write_bytes(bytes(damaged))
    code, _, err = _summary(path, capsys)
    assert code == 1 and 'CRC mismatch' in err


@pytest.mark.parametrize('content, what', [(b'', 'empty (0 bytes)'),
                                           (MAGIC, 'only 8 bytes of the MCAP magic'),
                                           (b'PK\x03\x04 not mcap', 'not an MCAP file')])
def test_empty_magic_only_and_foreign_files_are_errors(tmp_path, capsys, content, what):
    path = tmp_path / 'x.mcap'
    path.write_bytes(content)
    code, out, err = _summary(path, capsys)
    assert code == 1
    assert err.startswith(f'error: {path}: ') and what in err
    assert 'no messages' in out


def test_a_missing_file_is_an_error_on_stderr(tmp_path, capsys):
    code, out, err = _summary(tmp_path / 'missing.mcap', capsys)
    assert (code, out) == (1, '')
    assert 'No such file or directory' in err and 'missing.mcap' in err


def test_a_fifo_or_a_device_is_named_and_never_opened(tmp_path, capsys):
    """A FIFO (open would wait for a writer) and /dev/zero (endless): named, exit 1, at once."""
    import os
    fifo = tmp_path / 'fifo.mcap'
    os.mkfifo(fifo)
    for path, what in ((fifo, 'a FIFO (named pipe)'), ('/dev/zero', 'a character device')):
        code, out, err = _summary(path, capsys)
        assert (code, out) == (1, '')
        assert f'cannot read recording {path}: it is {what}, not a regular file' in err
