"""MCAP recording in the layout rosbag2 (Jazzy, ``rosbag2_storage_mcap``) writes.

The recorder takes messages already serialized by the caller (CDR bytes, as
``rclpy.serialization.serialize_message`` returns them) and writes them to one MCAP file, so
that ``ros2 bag info``, ``ros2 bag play`` and Foxglove open it:

- header profile ``ros2``; chunks of an explicit size, uncompressed unless asked;
- one schema per message type, named ``pkg/msg/Type``, encoding ``ros2msg``, whose text is
  built from the installed ``.msg`` files the way rosbag2's ``LocalMessageDefinitionSource``
  builds it (see :func:`schema_text`);
- one channel per topic, message encoding ``cdr``, with the channel metadata
  ``offered_qos_profiles`` (rosbag2's QoS YAML, see :func:`qos_yaml`) and ``topic_type_hash``
  (the ``RIHS01_`` hash from the installed ``.json``, see :func:`type_hash`);
- on close, a metadata record named ``rosbag2`` whose ``serialized_metadata`` is the bag
  information YAML (metadata version 9), then the summary (schemas, channels, statistics,
  chunk and metadata indexes) and the footer.

Every byte the writer produces goes to the OS as soon as a record (a chunk, a metadata record)
is complete, so a file whose process was killed stays readable up to its last complete chunk
(:func:`read_messages` reads such a file). A chunk is closed when it holds ``chunk_size``
bytes of messages or, at the latest, ``flush_period`` seconds of wall time after its first
message (checked on every write; :meth:`McapRecorder.flush_if_due` checks without writing),
so a killed process loses at most the messages of the last ``flush_period``.

Two counts: :attr:`McapRecorder.message_count`, the messages accepted by ``write`` (the last
ones may still be in memory, in the open chunk), and :attr:`McapRecorder.written_count`,
the messages in chunks written completely to the file (what a reader finds after a crash).

A failed write (a full disk) stops the recording, sets :attr:`McapRecorder.error` and never
raises into the caller. The file is then cut back to its last complete chunk and finished
(summary and footer) if the disk takes that much more; otherwise it is left cut there,
unfinished but readable by :func:`read_messages`. Either way its messages are the
``written_count`` first ones.

rclpy is not imported here: the batch command records without a ROS graph.
"""

import errno
import fcntl
import functools
import json
import os
from pathlib import Path
import re
import stat
import struct
import sys
import threading
import time
import weakref

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import breakup_chunk, CRCValidationError, StreamReader
from mcap.writer import CompressionType, Writer
import yaml

from flex_deploy_sim import __version__
from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.resources import file_kind

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
ROS_DISTRO = 'jazzy'
#: rosbag2_storage's BagMetadata version in Jazzy (QoS policies as names, QoS as YAML lists).
METADATA_VERSION = 9
DEFAULT_CHUNK_SIZE = 768 * 1024
#: Wall seconds after which an open chunk is closed and written (0: only by its size).
DEFAULT_FLUSH_PERIOD = 1.0
#: Bytes of a Message record besides its data: opcode, length, channel id, sequence, times.
_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8
#: The chunk size given to the MCAP writer: never reached, chunks are closed here.
_WRITER_CHUNK_SIZE = 1 << 62
#: A Message record's head: opcode 0x05, record length, channel id, sequence, log and
#: publish times (the MCAP specification's Message record, little endian).
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_MESSAGE_OPCODE = 0x05

MCAP_MAGIC = bytes((137, 77, 67, 65, 80, 48, 13, 10))

#: The delimiter rosbag2 puts before each dependency of a ``ros2msg`` schema.
SCHEMA_DELIMITER = '=' * 80 + '\n'

#: Field types of the .msg language that are not messages (rosbag2 lists all but ``wstring``;
#: it is added here so a ``wstring`` field does not send the lookup to a nonexistent type).
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})

# Field types of a .msg text, as rosbag2_cpp's local_message_definition_source.cpp matches
# them: at the start of a line, a name of [a-zA-Z0-9_/] then an optional [..] array suffix
# and whitespace. Comments, blank lines and bounded strings (string<=N) do not match.
_FIELD_TYPE_RE = r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+'

# QoS policy names as rmw's qos_string_conversions (and rclpy's short keys) spell them,
# indexed by the rmw enum value, for the YAML rosbag2 writes (metadata version 9).
_QOS_POLICY_NAMES = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                   5: 'best_available'},
}
_QOS_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
_NS_PER_S = 1_000_000_000


# --------------------------------------------------------------------------- message types

#: Interface definitions the ROS 2 wheels lack (``tf2_msgs/msg/TFMessage``), searched last.
VENDORED_PREFIX = str(Path(__file__).resolve().parent / 'vendored')


def _search_prefixes():
    """Return the prefixes searched for ``share/<pkg>``: AMENT_PREFIX_PATH, sys.prefix, ours.

    The last, ``VENDORED_PREFIX``, holds what the wheels do not ship (its README.md).
    """
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    prefixes.append(VENDORED_PREFIX)
    return tuple(prefixes)


def _split_type(msg_type):
    """Return ``(pkg, namespace, Type)`` of ``pkg/msg/Type`` or ``pkg/Type``."""
    parts = msg_type.split('/')
    if len(parts) == 2 and all(parts):
        return parts[0], 'msg', parts[1]
    if len(parts) == 3 and all(parts):
        return parts[0], parts[1], parts[2]
    raise RecordingError(
        f'message type {msg_type!r} not understood: expected pkg/msg/Type or pkg/Type')


def _find_interface_file(msg_type, suffix, prefixes):
    """Return the path of ``share/<pkg>/<ns>/<Type><suffix>`` in the first prefix holding it."""
    pkg, namespace, name = _split_type(msg_type)
    for prefix in prefixes:
        candidate = Path(prefix, 'share', pkg, namespace, name + suffix)
        if candidate.is_file():
            return candidate
    raise RecordingError(
        f'no {suffix} definition of {msg_type!r} (looked for share/{pkg}/{namespace}/'
        f'{name}{suffix} under {list(prefixes)}); is the package installed and '
        f'AMENT_PREFIX_PATH set?')


def msg_dependencies(text, package):
    """Return the message types a .msg ``text`` of ``package`` refers to, sorted.

    Follows rosbag2's ``parse_msg_dependencies``: primitive types are skipped, a bare ``Type``
    is ``package/Type``, ``pkg/Type`` stays as written; additionally the ROS 1 shorthand
    ``Header`` is ``std_msgs/Header``.
    """
    dependencies = set()
    for match in re.finditer(_FIELD_TYPE_RE, text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        if '/' not in field_type:
            field_type = 'std_msgs/Header' if field_type == 'Header' else (
                f'{package}/{field_type}')
        dependencies.add(field_type)
    return sorted(dependencies)


@functools.lru_cache(maxsize=None)
def _schema_text_cached(msg_type, prefixes):
    """Build the ros2msg schema of ``msg_type`` from the .msg files under ``prefixes``."""
    seen = set()

    def load(type_name):
        path = _find_interface_file(type_name, '.msg', prefixes)
        return path.read_text(encoding='utf-8')

    def append_recursive(type_name, depth):
        # rosbag2_cpp LocalMessageDefinitionSource::get_full_text: the type's own text, then
        # each dependency not seen before anywhere in the tree, in sorted order, depth first,
        # each preceded by '\n', a line of 80 '=' and 'MSG: pkg/Type'.
        if depth <= 0:
            raise RecordingError(f'message definition of {msg_type!r} nests too deeply')
        text = load(type_name)
        result = text
        for dependency in msg_dependencies(text, _split_type(type_name)[0]):
            if dependency in seen:
                continue
            seen.add(dependency)
            result += '\n' + SCHEMA_DELIMITER + f'MSG: {dependency}\n'
            result += append_recursive(dependency, depth - 1)
        return result

    return append_recursive(msg_type, 50)


def schema_text(msg_type):
    """Return the ``ros2msg`` schema text of ``msg_type`` (e.g. ``'nav_msgs/msg/Odometry'``).

    The text is the type's installed ``.msg`` file followed by every message type it depends on
    (sorted, depth first, each once), each preceded by a line of 80 ``=`` and ``MSG: pkg/Type``.
    The files are looked up as ``<prefix>/share/<pkg>/msg/<Type>.msg`` along
    ``AMENT_PREFIX_PATH``, then ``sys.prefix``. Results are cached per type and search path.

    :raises RecordingError: the type name is malformed or a definition is not installed.
    """
    return _schema_text_cached(msg_type, _search_prefixes())


@functools.lru_cache(maxsize=None)
def _type_hash_cached(msg_type, prefixes):
    """Read the RIHS01 hash of ``msg_type`` from its installed type description JSON."""
    path = _find_interface_file(msg_type, '.json', prefixes)
    pkg, namespace, name = _split_type(msg_type)
    full_name = f'{pkg}/{namespace}/{name}'
    try:
        description = json.loads(path.read_text(encoding='utf-8'))
        for entry in description['type_hashes']:
            if entry['type_name'] == full_name:
                return entry['hash_string']
    except (ValueError, KeyError, TypeError) as exc:
        raise RecordingError(f'{path}: not a type description file ({exc})') from None
    raise RecordingError(f'{path}: no type hash for {full_name}')


def type_hash(msg_type):
    """Return the ``RIHS01_...`` type description hash of ``msg_type`` from its installed .json.

    :raises RecordingError: the type is not installed or its JSON holds no hash for it.
    """
    return _type_hash_cached(msg_type, _search_prefixes())


# --------------------------------------------------------------------------- QoS

def qos_dict(depth=10, reliability='reliable', durability='volatile', history='keep_last'):
    """Return a QoS profile as the plain dict :func:`qos_yaml` takes.

    Policies are rmw's names (``'reliable'``, ``'best_effort'``, ``'transient_local'``,
    ``'volatile'``, ``'keep_last'``, ``'keep_all'``, ...); deadline, lifespan and liveliness
    lease duration are unspecified (``{'sec': 0, 'nsec': 0}``) and liveliness is
    ``'system_default'``, as an rclpy ``QoSProfile(depth=...)`` declares them.
    """
    return {
        'history': history,
        'depth': depth,
        'reliability': reliability,
        'durability': durability,
        'deadline': {'sec': 0, 'nsec': 0},
        'lifespan': {'sec': 0, 'nsec': 0},
        'liveliness': 'system_default',
        'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False,
    }


def _policy_name(key, value):
    """Return the rmw name of QoS policy ``key`` given as a name or an rmw enum value."""
    names = _QOS_POLICY_NAMES[key]
    if isinstance(value, str):
        if value in names.values():
            return value
    elif isinstance(value, int) and not isinstance(value, bool) and value in names:
        return names[value]
    else:
        value = getattr(value, 'value', value)  # an enum such as rclpy's QoS*Policy
        if value in names:
            return names[value]
    raise RecordingError(
        f'QoS {key} must be one of {sorted(names.values())} (or their rmw values), '
        f'got {value!r}')


def _duration(key, value):
    """Return ``(sec, nsec)`` of a QoS duration given as ``{sec, nsec}`` or nanoseconds."""
    if isinstance(value, dict):
        sec, nsec = int(value.get('sec', 0)), int(value.get('nsec', 0))
    elif isinstance(value, int) and not isinstance(value, bool):
        sec, nsec = divmod(value, _NS_PER_S)
    else:
        raise RecordingError(f'QoS {key} must be {{sec, nsec}} or integer nanoseconds, '
                             f'got {value!r}')
    if sec < 0 or nsec < 0:
        raise RecordingError(f'QoS {key} must not be negative, got {value!r}')
    return sec, nsec


def _normalized_qos(profile):
    """Return ``profile`` (a dict as :func:`qos_dict` makes) completed and normalized."""
    if not isinstance(profile, dict):
        raise RecordingError(f'a QoS profile must be a dict, got {type(profile).__name__}')
    unknown = sorted(set(profile) - set(qos_dict()))
    if unknown:
        raise RecordingError(f'unknown QoS keys {unknown}; valid keys: {list(qos_dict())}')
    full = qos_dict()
    full.update(profile)
    depth = full['depth']
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise RecordingError(f'QoS depth must be an integer >= 0, got {depth!r}')
    out = {}
    for key in qos_dict():
        if key in _QOS_POLICY_NAMES:
            out[key] = _policy_name(key, full[key])
        elif key in _QOS_DURATIONS:
            out[key] = _duration(key, full[key])
        else:
            out[key] = full[key]
    out['avoid_ros_namespace_conventions'] = bool(out['avoid_ros_namespace_conventions'])
    return out


def qos_yaml(profiles):
    """Return rosbag2's ``offered_qos_profiles`` YAML for a list of QoS profile dicts.

    The text is what ``rosbag2_storage::serialize_rclcpp_qos_vector`` writes in Jazzy
    (rosbag2_storage/src/rosbag2_storage/qos.cpp, encoder for metadata version 9): a YAML
    sequence, policies by name (``history: keep_last``), durations as ``{sec, nsec}`` maps,
    in the key order history, depth, reliability, durability, deadline, lifespan, liveliness,
    liveliness_lease_duration, avoid_ros_namespace_conventions. A single dict is taken as a
    one-element list.
    """
    if isinstance(profiles, dict):
        profiles = [profiles]
    lines = []
    for profile in profiles:
        qos = _normalized_qos(profile)
        first = True
        for key, value in qos.items():
            lead = '- ' if first else '  '
            first = False
            if key in _QOS_DURATIONS:
                lines += [f'{lead}{key}:', f'    sec: {value[0]}', f'    nsec: {value[1]}']
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {str(value).lower()}')
            else:
                lines.append(f'{lead}{key}: {value}')
    return '\n'.join(lines) if lines else '[]'


def parse_qos_yaml(text):
    """Return the profiles of an ``offered_qos_profiles`` YAML string as normalized dicts.

    Accepts both metadata version 9 (policy names) and older bags (rmw enum integers).
    Durations come back as ``{'sec': s, 'nsec': ns}``.

    :raises RecordingError: the text is not such a YAML list.
    """
    if not text:
        return []
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise RecordingError(f'offered_qos_profiles is not YAML: {exc}') from None
    if not isinstance(loaded, list):
        raise RecordingError(f'offered_qos_profiles must be a YAML list, got {loaded!r}')
    profiles = []
    for entry in loaded:
        qos = _normalized_qos(entry)
        for key in _QOS_DURATIONS:
            qos[key] = {'sec': qos[key][0], 'nsec': qos[key][1]}
        profiles.append(qos)
    return profiles


# --------------------------------------------------------------------------- writing

def _non_regular_error(path, mode):
    """Return the RecordingError of recording to ``path``, which is not a regular file."""
    return RecordingError(f'cannot record to {path}: it is {file_kind(mode)}, not a regular '
                          'file (record to a file or a bag folder)')


def _refuse_non_regular(path):
    """Raise RecordingError if ``path`` exists and is not a regular file (a FIFO, a device)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return
    if not stat.S_ISREG(mode):
        raise _non_regular_error(path, mode)


class _UnbufferedFile:
    """A binary file whose every ``write`` goes to the OS at once (no user-space buffer).

    The MCAP writer emits a whole chunk (then its message indexes) per ``write`` call, so each
    chunk is in the OS's hands as soon as it is complete and survives a killed process. It is
    not a ``RawIOBase``, which the MCAP writer would wrap in a ``BufferedWriter``.
    """

    def __init__(self, path, overwrite=False):
        # O_EXCL creates the file or fails if it exists, atomically: no recording is lost.
        # The file is truncated only once this writer holds its lock: a second writer of the
        # same path fails on the lock and leaves the first one's file alone.
        # A FIFO or a device is refused (a recording is a file the recorder cuts back and
        # reads again); O_NONBLOCK keeps the open from waiting for a FIFO's reader should one
        # appear at the path in between, and leaves a regular file unaffected.
        _refuse_non_regular(path)
        flags = os.O_WRONLY | os.O_CREAT | os.O_NONBLOCK | (0 if overwrite else os.O_EXCL)
        fd = os.open(path, flags, 0o666)
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            os.close(fd)
            raise _non_regular_error(path, mode)
        try:
            os.set_blocking(fd, True)
            take_lock(fd, path)
            os.ftruncate(fd, 0)
            self._raw = open(fd, 'wb', buffering=0)
        except BaseException:
            os.close(fd)
            raise
        self.name = str(path)

    def fileno(self):
        return self._raw.fileno()

    def write(self, data):
        view = memoryview(data)
        while view:
            written = self._raw.write(view)
            view = view[written:]
        return len(data)

    def tell(self):
        return self._raw.tell()

    def truncate(self, size):
        """Cut the file to ``size`` bytes and write on from there."""
        self._raw.truncate(size)
        self._raw.seek(size)

    def flush(self):
        """Do nothing: there is no buffer (``fsync`` is left to the OS)."""

    def close(self):
        self._raw.close()


def _lock_holder(fd):
    """Return the pid holding a lock on the file of ``fd`` (Linux ``/proc/locks``), or None."""
    st = os.fstat(fd)
    device = f'{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}'
    try:
        with open('/proc/locks', encoding='ascii') as locks:
            for line in locks:
                fields = line.split()
                # '1: FLOCK  ADVISORY  WRITE 12345 08:01:131 0 EOF' (a waiter has '->').
                if len(fields) >= 6 and fields[1] == 'FLOCK' and fields[5] == device:
                    return int(fields[4])
    except (OSError, ValueError):
        pass
    return None


def take_lock(fd, path):
    """Take the exclusive advisory lock (``flock``) of the open recording ``fd``.

    Every writer of a recording holds it from before the file is truncated until it is
    closed (the OS releases it when the process ends, however it ends), so two writers
    never share a file.

    :raises RecordingError: another writer holds it (naming the path and, on Linux, the
        holder's pid; errno EWOULDBLOCK), or the file system refuses locks.
    """
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _lock_holder(fd)
        who = ('another writer' if holder is None else
               f'this process (pid {holder})' if holder == os.getpid() else
               f'process {holder}')
        raise _os_failure(errno.EWOULDBLOCK, f'cannot record to {path}: {who} is recording '
                          'to it (the file is locked); it is left untouched: choose another '
                          'path, or stop that writer first') from None
    except OSError as exc:
        raise _os_failure(exc.errno, f'cannot record to {path}: cannot lock it: '
                          f'{exc.strerror or exc}') from None


def _checked_flush_period(value):
    """Return ``value`` as a float if it is a finite number >= 0, else raise RecordingError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            0.0 <= value < float('inf')):
        raise RecordingError(f'flush_period must be a number of wall seconds >= 0 (0: by chunk '
                             f'size only), got {value!r}')
    return float(value)


def _open_recording(file_path, overwrite):
    """Create the parents and open ``file_path`` for writing; raise RecordingError if not."""
    try:
        file_path.parent.mkdir(parents=True, exist_ok=True)
        return _UnbufferedFile(file_path, overwrite)
    except RecordingError:
        raise
    except FileExistsError as exc:
        if file_path.exists():
            raise _os_failure(
                exc.errno, f'cannot record to {file_path}: it exists and holds an earlier '
                'recording, which is kept (choose another path, remove it, or allow '
                'overwriting: record_overwrite / --overwrite)') from None
        if not file_path.parent.is_dir():
            raise _os_failure(
                errno.ENOTDIR, f'cannot record to {file_path}: {os.strerror(errno.ENOTDIR)} '
                f'({file_path.parent} exists and is not a directory)') from None
        error = exc
    except OSError as exc:
        error = exc
    raise _os_failure(error.errno,
                      f'cannot record to {file_path}: {error.strerror or error}') from None


def _os_failure(code, message):
    """Return a RecordingError of ``message`` (its text) carrying the OS's errno ``code``."""
    err = RecordingError(message)
    err.errno = code
    return err


def _recording_file(path):
    """Return the .mcap file of ``path``: the file itself, or ``<dir>/<dir name>_0.mcap``."""
    path = Path(path)
    if path.suffix == '.mcap':
        return path, False
    return path / f'{path.name}_0.mcap', True


def _bag_metadata(file_name, topics, counts, start_ns, end_ns):
    """Return rosbag2's BagMetadata (version 9) as plain data, in rosbag2's key order."""
    total = sum(counts.values())
    starting_time = start_ns if total else 0
    duration = (end_ns - start_ns) if total else 0
    topic_entries = []
    for topic, (msg_type, qos_text, hash_string) in topics.items():
        topic_entries.append({
            'topic_metadata': {
                'name': topic,
                'type': msg_type,
                'serialization_format': MESSAGE_ENCODING,
                'offered_qos_profiles': [
                    _qos_as_yaml_data(q) for q in parse_qos_yaml(qos_text)],
                'type_description_hash': hash_string,
            },
            'message_count': counts[topic],
        })
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': starting_time},
        'message_count': total,
        'topics_with_message_count': topic_entries,
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': starting_time},
            'duration': {'nanoseconds': duration},
            'message_count': total,
        }],
        'custom_data': None,
        'ros_distro': ROS_DISTRO,
    }


def _qos_as_yaml_data(qos):
    """Return a parsed QoS profile in rosbag2's key order (durations already dicts)."""
    return {key: qos[key] for key in qos_dict()}


def _dump_yaml(data):
    """Return block-style YAML of ``data`` with its key order kept."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


def _fast_add_message(writer):
    """Return ``writer.add_message`` without its per-message Python objects, or None.

    mcap's ``Writer.add_message`` builds a ``Message`` record object and packs it field by
    field: some 15 us a message, the largest part of a recorded sample's cost. This writes
    the same bytes (one ``struct`` head and the data) into the open chunk and keeps the
    same books: the writer's statistics (message count, start and end times, count per
    channel) and the chunk builder's (its message index, start and end times, count).
    ``Writer.add_message``'s last step, closing a chunk that reached the writer's chunk
    size, never applies here (``_WRITER_CHUNK_SIZE``). These are private members of mcap's
    ``Writer`` (mcap 1.x, as :meth:`_Recording.salvage` uses them): None, so the library's
    own method is used, unless every one of them is there. ``test/test_recorder.py`` checks
    that both write the same file.
    """
    builder = getattr(writer, '_Writer__chunk_builder', None)
    stats = getattr(writer, '_Writer__statistics', None)
    records = getattr(builder, 'record_writer', None)     # its buffer is new every chunk
    needed = (hasattr(builder, 'message_indices') and hasattr(builder, 'num_messages')
              and hasattr(builder, 'message_start_time') and hasattr(builder, 'message_end_time')
              and hasattr(stats, 'channel_message_counts') and hasattr(stats, 'message_count')
              and hasattr(stats, 'message_start_time')
              and hasattr(getattr(records, '_buffer', None), 'write'))
    if not needed:
        return None
    pack = _MESSAGE_HEAD.pack

    def add_message(channel_id, log_time, data, publish_time, sequence=0):
        if stats.message_count == 0:
            stats.message_start_time = log_time
        else:
            stats.message_start_time = min(log_time, stats.message_start_time)
        stats.message_end_time = max(log_time, stats.message_end_time)
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if builder.num_messages == 0:
            builder.message_start_time = log_time
        else:
            builder.message_start_time = min(builder.message_start_time, log_time)
        builder.message_end_time = max(builder.message_end_time, log_time)
        indices = builder.message_indices
        index = indices.get(channel_id)
        if not index:
            index = indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        buffer = records._buffer
        index.records.append((log_time, buffer.tell()))
        builder.num_messages += 1
        buffer.write(pack(_MESSAGE_OPCODE, 22 + len(data), channel_id, sequence, log_time,
                          publish_time))
        buffer.write(data)

    return add_message


class _Recording:
    """The state of one open MCAP file; closed by :class:`McapRecorder` or its finalizer.

    Kept apart from :class:`McapRecorder` so that a ``weakref.finalize`` on the recorder can
    hold this object (and close the file) without keeping the recorder alive.

    Chunks are closed here (the MCAP writer's own chunk size is never reached): by size
    (``chunk_size`` bytes of Message records) or by age (``flush_period`` wall seconds since
    the chunk's first message), in :meth:`flush_chunk`, which also moves the chunk's
    messages from the pending to the written counts once all of it is in the file.
    """

    def __init__(self, stream, owns_stream, file_path, bag_dir, chunk_size, compression,
                 flush_period):
        self.lock = threading.RLock()
        self.stream = stream
        self.owns_stream = owns_stream
        self.file_path = file_path
        self.bag_dir = bag_dir
        self.chunk_size = chunk_size
        self.flush_period = flush_period
        self.writer = Writer(stream, chunk_size=_WRITER_CHUNK_SIZE, compression=compression)
        self.add_message = _fast_add_message(self.writer) or self.writer.add_message
        self.schema_ids = {}
        self.channels = {}      # topic -> (channel id, msg_type)
        self.topics = {}        # topic -> (msg_type, qos yaml, type hash)
        self.counts = {}        # topic -> messages accepted
        self.sequences = {}
        self.written = _Counts()   # messages in complete chunks in the file
        self.pending = _Counts()   # messages of the open chunk (in memory)
        self.pending_bytes = 0
        self.chunk_opened = 0.0    # time.monotonic() of the open chunk's first message
        self.is_open = True
        self.error = None
        self.finished_after_error = False

    def add(self, topic, nbytes, log_time_ns):
        """Count one message accepted into the open chunk; close the chunk if it is due.

        Return False if closing the chunk failed (the recording stopped).
        """
        if not self.pending.total:
            self.chunk_opened = time.monotonic()
        self.pending.add(topic, log_time_ns)
        self.pending_bytes += _MESSAGE_OVERHEAD + nbytes
        if self.pending_bytes >= self.chunk_size or self.chunk_due():
            return self.flush_chunk()
        return True

    def chunk_due(self):
        """Return True when the open chunk holds messages ``flush_period`` old (wall time)."""
        return bool(self.flush_period and self.pending.total
                    and time.monotonic() - self.chunk_opened >= self.flush_period)

    def flush_chunk(self):
        """Close the open chunk and write it to the file; return False if that failed.

        A failure stops the recording (:meth:`fail`) and keeps the complete chunks before
        it (:meth:`salvage`).
        """
        if not self.is_open:
            return False
        if not self.pending.total:
            return True
        start = self._tell()
        try:
            self.writer.flush()
        except OSError as exc:
            self.fail('writing a chunk', exc, salvage_at=start)
            return False
        self.written.merge(self.pending)
        self.pending = _Counts()
        self.pending_bytes = 0
        return True

    def _tell(self):
        try:
            return self.stream.tell()
        except (OSError, ValueError, AttributeError):
            return None

    def fail(self, action, exc, salvage_at=None):
        """Stop recording after an OS error: remember why, release the file, never raise.

        ``salvage_at``: the file offset where the failed write began (the end of the last
        complete record); the file is cut back there and finished if it can be.
        """
        reason = (getattr(exc, 'strerror', None) or str(exc)) or type(exc).__name__
        self.error = (f'recording to {self.file_path or "stream"} stopped: {action} failed: '
                      f'{reason}')
        self.is_open = False
        if salvage_at is not None and self.owns_stream:
            self.finished_after_error = self.salvage(salvage_at)
        self.release()

    def salvage(self, offset):
        """Cut the file back to ``offset`` and finish it with what was written before.

        The messages of the failed chunk are dropped from the writer (its chunk builder and
        statistics: private members of mcap's ``Writer``, checked for) so that the summary
        describes the file's ``written`` messages. Return True if the file was finished;
        otherwise it is left cut at ``offset`` (complete records only).
        """
        try:
            self.stream.truncate(offset)
        except (OSError, ValueError, AttributeError):
            return False
        writer = self.writer
        builder = getattr(writer, '_Writer__chunk_builder', None)
        stats = getattr(writer, '_Writer__statistics', None)
        if builder is None or stats is None:
            return False
        try:
            lost_chunk = builder.num_messages > 0
            builder.reset()
            if lost_chunk:
                stats.chunk_count -= 1
            ids = {topic: channel_id for topic, (channel_id, _) in self.channels.items()}
            stats.message_count = self.written.total
            stats.channel_message_counts.clear()
            for topic, n in self.written.by_topic.items():
                stats.channel_message_counts[ids[topic]] = n
            stats.message_start_time = self.written.start_ns or 0
            stats.message_end_time = self.written.end_ns or 0
            metadata = self.finish_file(self.written.by_topic, self.written.start_ns,
                                        self.written.end_ns)
        except (OSError, struct.error, ValueError, KeyError, AttributeError):
            try:
                self.stream.truncate(offset)
            except (OSError, ValueError):
                pass
            return False
        error = self.error
        self.write_bag_yaml(metadata)
        self.error = error
        return True

    def release(self):
        """Close the underlying file if this recording opened it."""
        if self.owns_stream:
            try:
                self.stream.close()
            except OSError:
                pass
        else:
            try:
                self.stream.flush()
            except (OSError, ValueError):
                pass

    def finish_file(self, counts, start_ns, end_ns):
        """Write the rosbag2 metadata record, the summary and the footer (may raise OSError)."""
        file_name = self.file_path.name if self.file_path else ''
        counts = {topic: counts.get(topic, 0) for topic in self.topics}
        metadata = _bag_metadata(file_name, self.topics, counts, start_ns, end_ns)
        self.writer.add_metadata('rosbag2', {'serialized_metadata': _dump_yaml(metadata)})
        self.writer.finish()
        return metadata

    def close(self):
        """Write the last chunk, the rosbag2 metadata record and the summary; close the file."""
        with self.lock:
            if not self.is_open:
                return self.error is None
            if not self.flush_chunk():
                return False
            start = self._tell()
            try:
                metadata = self.finish_file(self.written.by_topic, self.written.start_ns,
                                            self.written.end_ns)
            except (OSError, struct.error, ValueError) as exc:
                if start is not None and self.owns_stream:
                    # Leave the complete chunks, without the part of the summary written.
                    try:
                        self.stream.truncate(start)
                    except (OSError, ValueError):
                        pass
                self.fail('finishing the file', exc)
                return False
            self.is_open = False
            self.release()
            return self.write_bag_yaml(metadata)

    def write_bag_yaml(self, metadata):
        """Write a bag directory's ``metadata.yaml``; return False (and say why) if not."""
        if self.bag_dir is None:
            return True
        try:
            (self.bag_dir / 'metadata.yaml').write_text(
                _dump_yaml({'rosbag2_bagfile_information': metadata}), encoding='utf-8')
        except OSError as exc:
            self.error = f'{self.bag_dir / "metadata.yaml"}: not written: {exc}'
            return False
        return True


class _Counts:
    """Message counts of a part of a recording: in all, per topic, and their time range."""

    __slots__ = ('total', 'by_topic', 'start_ns', 'end_ns')

    def __init__(self):
        self.total = 0
        self.by_topic = {}
        self.start_ns = None
        self.end_ns = None

    def add(self, topic, log_time_ns):
        """Count one message of ``topic`` logged at ``log_time_ns``."""
        self.total += 1
        self.by_topic[topic] = self.by_topic.get(topic, 0) + 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if self.end_ns is None or log_time_ns > self.end_ns:
            self.end_ns = log_time_ns

    def merge(self, other):
        """Add the counts of ``other`` (a ``_Counts``)."""
        self.total += other.total
        for topic, n in other.by_topic.items():
            self.by_topic[topic] = self.by_topic.get(topic, 0) + n
        for t in (other.start_ns, other.end_ns):
            if t is not None:
                self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
                self.end_ns = t if self.end_ns is None else max(self.end_ns, t)


class McapRecorder:
    """Write serialized ROS 2 messages to an MCAP file that rosbag2 and Foxglove read.

    :param path: the ``.mcap`` file, or a bag directory (then the file is
        ``<dir>/<dir name>_0.mcap`` and a rosbag2 ``metadata.yaml`` is written next to it on
        close); parents are created. A writable binary stream (an object with ``write`` and
        ``tell``) is also accepted; it is flushed but not closed.
    :param metadata: ``{name: {key: value}}`` of strings, written at once as MCAP Metadata
        records (the node passes ``scenario``, ``parameters`` and ``package``).
    :param chunk_size: bytes of messages per chunk (rosbag2's default is 768 KiB): a chunk
        is closed and written once its Message records (data plus 31 bytes each) reach it.
    :param compression: ``'none'`` (rosbag2's default), ``'zstd'`` or ``'lz4'``.
    :param overwrite: replace an existing file; by default an existing recording is never
        touched and the constructor raises instead. A file another writer is recording to
        is never replaced: the recorder holds an exclusive ``flock`` on its file from before
        truncating it until it is closed, and a second recorder of the path raises.
    :param flush_period: [wall s] close the open chunk and write it to the file once its
        first message is this old (checked on each :meth:`write`, and by
        :meth:`flush_if_due`), so a killed process loses at most this much; ``0`` closes
        chunks by size only (rosbag2's behaviour: up to one chunk lost). Default 1 s.
    :raises RecordingError: the file exists (and ``overwrite`` is false), another writer
        holds it (its lock: see :func:`take_lock`), or the path cannot be created or opened
        for writing, naming the path and the OS's reason; or
        ``metadata``, ``chunk_size``, ``compression`` or ``flush_period`` is invalid.
    """

    _COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                    'lz4': CompressionType.LZ4}

    def __init__(self, path, metadata=None, chunk_size=DEFAULT_CHUNK_SIZE, compression='none',
                 overwrite=False, flush_period=DEFAULT_FLUSH_PERIOD):
        flush_period = _checked_flush_period(flush_period)
        if compression not in self._COMPRESSION:
            raise RecordingError(
                f'compression must be one of {sorted(self._COMPRESSION)}, got {compression!r}')
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size <= 0:
            raise RecordingError(f'chunk_size must be a positive integer, got {chunk_size!r}')
        metadata = self._checked_metadata(metadata)
        if hasattr(path, 'write'):
            stream, owns, file_path, bag_dir = path, False, None, None
        else:
            file_path, is_dir = _recording_file(path)
            bag_dir = file_path.parent if is_dir else None
            stream = _open_recording(file_path, overwrite)
            owns = True
        try:
            rec = _Recording(stream, owns, file_path, bag_dir, chunk_size,
                             self._COMPRESSION[compression], flush_period)
        except McapError as exc:  # compression library missing
            if owns:
                stream.close()
            raise RecordingError(f'cannot record with {compression}: {exc}') from None
        self._rec = rec
        self._finalizer = weakref.finalize(self, rec.close)
        try:
            rec.writer.start(profile=PROFILE, library=f'flex_deploy_sim {__version__}')
            for name, entries in metadata.items():
                rec.writer.add_metadata(name, entries)
        except OSError as exc:
            rec.fail('writing the header', exc)
            self._finalizer.detach()
            if owns and file_path.is_file():
                # Created here and holding nothing readable: do not leave it to block the
                # next attempt ("exists").
                try:
                    file_path.unlink()
                except OSError:
                    pass
            raise _os_failure(exc.errno, f'cannot record to {file_path or "stream"}: '
                              f'{exc.strerror or exc}') from None

    @staticmethod
    def _checked_metadata(metadata):
        """Return ``metadata`` if it is ``{str: {str: str}}``, else raise RecordingError."""
        if metadata is None:
            return {}
        if not isinstance(metadata, dict):
            raise RecordingError(f'metadata must be a dict of dicts, got {metadata!r}')
        for name, entries in metadata.items():
            if not isinstance(name, str) or not isinstance(entries, dict):
                raise RecordingError(
                    f'metadata[{name!r}] must be a dict of str under a str name')
            for key, value in entries.items():
                if not isinstance(key, str) or not isinstance(value, str):
                    raise RecordingError(
                        f'metadata[{name!r}][{key!r}] must be a str, got '
                        f'{type(value).__name__}')
        return metadata

    # -- properties

    @property
    def path(self):
        """The path of the .mcap file (None when recording to a stream)."""
        return self._rec.file_path

    @property
    def message_count(self):
        """The number of messages accepted by :meth:`write` so far.

        The last ones may still be in memory (the open chunk, :attr:`pending_count`) and
        are lost if the process dies or the disk fills up: :attr:`written_count` is what
        reached the file.
        """
        return sum(self._rec.counts.values())

    @property
    def written_count(self):
        """The number of messages in chunks written completely to the file.

        What a reader finds in the file (after a crash of the process too, though not of
        the OS: nothing is ``fsync``-ed). Equal to :attr:`message_count` after a
        successful :meth:`close`; after a write failure, the messages kept.
        """
        return self._rec.written.total

    @property
    def pending_count(self):
        """The number of accepted messages not yet in the file (the open chunk)."""
        return self._rec.pending.total if self._rec.is_open else 0

    @property
    def topic_counts(self):
        """The number of messages accepted per topic, as a new dict."""
        return dict(self._rec.counts)

    @property
    def flush_period(self):
        """The longest wall time [s] a message waits in memory (0: chunks by size only)."""
        return self._rec.flush_period

    @property
    def is_open(self):
        """True until :meth:`close` or a write failure."""
        return self._rec.is_open

    @property
    def error(self):
        """Why the recording stopped early (a message naming the file and reason), or None."""
        return self._rec.error

    @property
    def finished_after_error(self):
        """True if, after a write failure, the file was cut back and finished (summary)."""
        return self._rec.finished_after_error

    def file_missing(self):
        """Return why the file is no longer at its path, or None while it is (or no file).

        ``'removed'``: the file (or its folder) was deleted, so what is written goes to an
        unlinked file and is lost when it is closed; ``'replaced by another file'``: the path
        now names a different file. Two ``stat`` calls: cheap enough for every status.
        """
        rec = self._rec
        if rec.file_path is None or not rec.is_open:
            return None
        try:
            held = os.fstat(rec.stream.fileno())
        except (OSError, ValueError, AttributeError):
            return None
        if held.st_nlink == 0:
            return 'removed'
        try:
            named = os.stat(rec.file_path)
        except (FileNotFoundError, NotADirectoryError):
            return 'removed'
        except OSError:
            return None
        if (named.st_dev, named.st_ino) != (held.st_dev, held.st_ino):
            return 'replaced by another file'
        return None

    # -- recording

    def add_topic(self, topic, msg_type, qos=None):
        """Register ``topic`` of ``msg_type`` (``pkg/msg/Type``); return its channel id.

        The schema is written once per type; ``qos`` is a profile dict (see :func:`qos_dict`)
        or a list of them, default ``qos_dict()``. Registering a topic again with the same
        type returns the existing channel.

        :raises RecordingError: unknown or malformed type, a topic already registered with
            another type, bad QoS, or the recording is closed.
        """
        rec = self._rec
        with rec.lock:
            if topic in rec.channels:
                channel_id, known_type = rec.channels[topic]
                if known_type != msg_type:
                    raise RecordingError(
                        f'topic {topic} is already recorded as {known_type}, not {msg_type}')
                return channel_id
            if not rec.is_open:
                raise RecordingError(f'recording is closed ({rec.error or "close() called"})')
            pkg, namespace, name = _split_type(msg_type)
            full_type = f'{pkg}/{namespace}/{name}'
            qos_text = qos_yaml(qos_dict() if qos is None else qos)
            hash_string = type_hash(full_type)
            try:
                schema_id = rec.schema_ids.get(full_type)
                if schema_id is None:
                    text = schema_text(full_type).encode('utf-8')
                    schema_id = rec.writer.register_schema(full_type, SCHEMA_ENCODING, text)
                    rec.schema_ids[full_type] = schema_id
                    # The Schema record goes into the open chunk too.
                    rec.pending_bytes += 23 + len(full_type) + len(SCHEMA_ENCODING) + len(text)
                channel_meta = {'offered_qos_profiles': qos_text, 'topic_type_hash': hash_string}
                channel_id = rec.writer.register_channel(
                    topic, MESSAGE_ENCODING, schema_id, channel_meta)
                rec.pending_bytes += 25 + len(topic) + len(MESSAGE_ENCODING) + sum(
                    8 + len(k) + len(v) for k, v in channel_meta.items())
            except OSError as exc:
                rec.fail(f'registering {topic}', exc)
                raise RecordingError(rec.error) from None
            rec.channels[topic] = (channel_id, msg_type)
            rec.topics[topic] = (full_type, qos_text, hash_string)
            rec.counts[topic] = 0
            rec.sequences[topic] = 0
            return channel_id

    def write(self, topic, data, log_time_ns, publish_time_ns=None):
        """Write one serialized message; return True if it was recorded.

        :param topic: a topic registered with :meth:`add_topic`.
        :param data: the CDR bytes of the message.
        :param log_time_ns: the record time [ns] (sim time for the simulator), >= 0.
        :param publish_time_ns: the publish time [ns], default ``log_time_ns``.

        The message joins the open chunk, which is written to the file when it is full or
        ``flush_period`` old. An OS error (a full disk) stops the recording: :attr:`error`
        tells why, the file keeps its :attr:`written_count` messages and is released, and
        this and every later call return False. Nothing is raised for it.

        :raises RecordingError: ``topic`` was never registered or a time is negative (caller
            bugs, not I/O failures).
        """
        rec = self._rec
        with rec.lock:
            if not rec.is_open:
                return False
            entry = rec.channels.get(topic)
            if entry is None:
                raise RecordingError(
                    f'topic {topic} was not added to the recording; added: '
                    f'{sorted(rec.channels)}')
            log_time_ns = int(log_time_ns)
            publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
            if log_time_ns < 0 or publish_time_ns < 0:
                raise RecordingError(
                    f'message times must be >= 0 ns, got log {log_time_ns}, '
                    f'publish {publish_time_ns} on {topic}')
            sequence = rec.sequences[topic] + 1
            try:
                rec.add_message(entry[0], log_time_ns, bytes(data), publish_time_ns,
                                sequence=sequence)
            except OSError as exc:
                rec.fail(f'writing a message on {topic}', exc)
                return False
            rec.sequences[topic] = sequence
            rec.counts[topic] += 1
            return rec.add(topic, len(data), log_time_ns)

    def flush(self):
        """Close the open chunk now and write it to the file; return False if that failed.

        Also False once the recording is closed or stopped. Nothing is raised.
        """
        with self._rec.lock:
            return self._rec.flush_chunk()

    def flush_if_due(self):
        """Write the open chunk if its first message is ``flush_period`` old; see :meth:`flush`.

        For a caller that may stop writing for a while (a paused node): call it from a
        timer so that nothing waits in memory longer than ``flush_period``. Returns False
        only if a write failed (or the recording is closed).
        """
        rec = self._rec
        with rec.lock:
            if not rec.is_open:
                return False
            return rec.flush_chunk() if rec.chunk_due() else True

    def close(self):
        """Finish the file (rosbag2 metadata record, summary, footer); safe to call again.

        Return True if the file was finished properly, False if the recording had stopped on
        an error (see :attr:`error`). Never raises for an OS error.
        """
        self._finalizer.detach()
        return self._rec.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()
        return False


class FileWatch:
    """Whether a recorder's file is still at its path, checked at most once per period.

    For a status published often: :meth:`check` calls ``McapRecorder.file_missing`` only
    when ``period`` wall seconds have passed since its last call, and once the file is gone
    keeps saying so. ``found``: True on the one call that found it gone.
    """

    def __init__(self):
        self.warning = None
        self.found = False
        self._checked = None

    def check(self, recorder, ns, now, period):
        """Return ``'recording: file removed at t = ... s ...'`` once the file left, or None.

        ``ns``: the sim time [ns] of the status (the time given in the warning); ``now``,
        ``period``: wall seconds.
        """
        self.found = False
        probe = getattr(recorder, 'file_missing', None)
        if self.warning is None and probe is not None and (
                self._checked is None or now - self._checked >= period):
            self._checked = now
            reason = probe()
            if reason is not None:
                self.found = True
                self.warning = (f'recording: file {reason} at t = {ns * 1e-9:g} s (no longer '
                                f'at {recorder.path}); the simulation goes on')
        return self.warning


# --------------------------------------------------------------------------- reading

def _open_for_reading(path):
    """Open ``path`` for reading, raising RecordingError with the OS's reason."""
    try:
        return open(path, 'rb')
    except OSError as exc:
        raise _os_failure(exc.errno, f'cannot read recording {path}: '
                          f'{exc.strerror or exc}') from None


def _iter_records(path, strict, emit_chunks):
    """Yield the records of ``path`` in file order, stopping at a truncated tail.

    A file cut short (a killed recorder) ends in an incomplete record; the streaming reader
    then hits the end of the file inside it (it yields a record only once all of it was
    read). That tail is dropped (or, with ``strict``, reported as a RecordingError); every
    complete record before it is yielded.
    """
    with _open_for_reading(path) as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RecordingError(f'{path}: not an MCAP file (no MCAP magic at its start)')
        reader = StreamReader(stream, skip_magic=True, emit_chunks=emit_chunks)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except (McapError, struct.error, ValueError, UnicodeDecodeError) as exc:
                if strict:
                    raise RecordingError(
                        f'{path}: not a complete MCAP file ({type(exc).__name__}: {exc})'
                    ) from None
                return
            yield record


def _chunk_records(path, chunk):
    """Return the records inside ``chunk``, checking its CRC."""
    try:
        return breakup_chunk(chunk, validate_crc=True)
    except (CRCValidationError, McapError, struct.error) as exc:
        raise RecordingError(f'{path}: corrupt chunk ({exc})') from None


def read_messages(path, topics=None, strict=False):
    """Yield ``(topic, msg_type, log_time_ns, data, channel_metadata)`` of a recording.

    Messages come in file order (the order they were written). A file whose writer never
    closed it is read up to its last complete chunk; with ``strict`` its incomplete tail is
    an error instead.

    :param topics: an iterable of topic names to keep, default all.
    :raises RecordingError: the file cannot be opened or is not MCAP.
    """
    wanted = None if topics is None else set(topics)
    schemas = {}
    channels = {}

    def handle(record):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                raise RecordingError(f'{path}: message on unknown channel {record.channel_id}')
            if wanted is not None and channel.topic not in wanted:
                return None
            schema = schemas.get(channel.schema_id)
            msg_type = schema.name if schema is not None else ''
            return (channel.topic, msg_type, record.log_time, record.data,
                    dict(channel.metadata))
        return None

    for record in _iter_records(path, strict, emit_chunks=True):
        if isinstance(record, Chunk):
            # Whole chunks only: the streaming reader yields a chunk once all of it was read.
            for inner in _chunk_records(path, record):
                item = handle(inner)
                if item is not None:
                    yield item
        else:
            item = handle(record)
            if item is not None:
                yield item


def read_channels(path):
    """Return ``[(topic, msg_type, channel_metadata)]`` of every channel of a recording.

    Uses the summary of a finished file, or scans a file that was never finished.

    :raises RecordingError: the file cannot be opened or is not MCAP.
    """
    with _open_for_reading(path) as stream:
        try:
            summary = make_reader(stream).get_summary()
        except (McapError, struct.error, ValueError, OSError, StopIteration):
            summary = None
    if summary is not None and summary.channels:
        return [(c.topic, summary.schemas[c.schema_id].name if c.schema_id else '',
                 dict(c.metadata)) for c in summary.channels.values()]
    schemas = {}
    channels = []
    for record in _iter_records(path, strict=False, emit_chunks=False):
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channels.append((record.topic, schemas.get(record.schema_id, ''),
                             dict(record.metadata)))
    return channels


def read_metadata(path):
    """Return the MCAP Metadata records of a recording as ``{name: {key: value}}``.

    A later record of the same name replaces an earlier one.

    :raises RecordingError: the file cannot be opened or is not MCAP.
    """
    out = {}
    for record in _iter_records(path, strict=False, emit_chunks=True):
        if isinstance(record, Metadata):
            out[record.name] = dict(record.metadata)
    return out


__all__ = [
    'DEFAULT_CHUNK_SIZE', 'DEFAULT_FLUSH_PERIOD', 'FileWatch', 'McapRecorder', 'METADATA_VERSION',
    'msg_dependencies', 'parse_qos_yaml', 'qos_dict', 'qos_yaml', 'read_channels',
    'read_messages', 'read_metadata', 'schema_text', 'type_hash',
]
