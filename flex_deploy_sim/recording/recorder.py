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
(:func:`read_messages` reads such a file). A failed write (a full disk) stops the recording,
sets :attr:`McapRecorder.error` and never raises into the caller.

rclpy is not imported here: the batch command records without a ROS graph.
"""

import functools
import json
import os
from pathlib import Path
import re
import struct
import sys
import threading
import weakref

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk, CRCValidationError, StreamReader
from mcap.writer import CompressionType, Writer
import yaml

from flex_deploy_sim import __version__
from flex_deploy_sim.errors import RecordingError

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
ROS_DISTRO = 'jazzy'
#: rosbag2_storage's BagMetadata version in Jazzy (QoS policies as names, QoS as YAML lists).
METADATA_VERSION = 9
DEFAULT_CHUNK_SIZE = 768 * 1024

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

def _search_prefixes():
    """Return the install prefixes searched for ``share/<pkg>``: AMENT_PREFIX_PATH, sys.prefix."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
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

class _UnbufferedFile:
    """A binary file whose every ``write`` goes to the OS at once (no user-space buffer).

    The MCAP writer emits a whole chunk (then its message indexes) per ``write`` call, so each
    chunk is in the OS's hands as soon as it is complete and survives a killed process. It is
    not a ``RawIOBase``, which the MCAP writer would wrap in a ``BufferedWriter``.
    """

    def __init__(self, path, overwrite=False):
        # 'xb' creates the file or fails if it exists, atomically: no recording is lost.
        self._raw = open(path, 'wb' if overwrite else 'xb', buffering=0)
        self.name = str(path)

    def write(self, data):
        view = memoryview(data)
        while view:
            written = self._raw.write(view)
            view = view[written:]
        return len(data)

    def tell(self):
        return self._raw.tell()

    def flush(self):
        """Do nothing: there is no buffer (``fsync`` is left to the OS)."""

    def close(self):
        self._raw.close()


def _open_recording(file_path, overwrite):
    """Create the parents and open ``file_path`` for writing; raise RecordingError if not."""
    try:
        file_path.parent.mkdir(parents=True, exist_ok=True)
        return _UnbufferedFile(file_path, overwrite)
    except FileExistsError as exc:
        if file_path.exists():
            raise RecordingError(
                exc.errno, f'cannot record to {file_path}: it exists and holds an earlier '
                'recording, which is kept (choose another path, remove it, or allow '
                'overwriting: record_overwrite / --overwrite)') from None
        error = exc
    except OSError as exc:
        error = exc
    raise RecordingError(error.errno,
                         f'cannot record to {file_path}: {error.strerror or error}') from None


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


class _Recording:
    """The state of one open MCAP file; closed by :class:`McapRecorder` or its finalizer.

    Kept apart from :class:`McapRecorder` so that a ``weakref.finalize`` on the recorder can
    hold this object (and close the file) without keeping the recorder alive.
    """

    def __init__(self, stream, owns_stream, file_path, bag_dir, chunk_size, compression):
        self.lock = threading.RLock()
        self.stream = stream
        self.owns_stream = owns_stream
        self.file_path = file_path
        self.bag_dir = bag_dir
        self.writer = Writer(stream, chunk_size=chunk_size, compression=compression)
        self.schema_ids = {}
        self.channels = {}      # topic -> (channel id, msg_type)
        self.topics = {}        # topic -> (msg_type, qos yaml, type hash)
        self.counts = {}
        self.sequences = {}
        self.start_ns = None
        self.end_ns = None
        self.is_open = True
        self.error = None

    def fail(self, action, exc):
        """Stop recording after an OS error: remember why, release the file, never raise."""
        reason = (getattr(exc, 'strerror', None) or str(exc)) or type(exc).__name__
        self.error = (f'recording to {self.file_path or "stream"} stopped: {action} failed: '
                      f'{reason}')
        self.is_open = False
        self.release()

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

    def close(self):
        """Write the rosbag2 metadata record and the summary, then close the file."""
        with self.lock:
            if not self.is_open:
                return self.error is None
            self.is_open = False
            file_name = self.file_path.name if self.file_path else ''
            metadata = _bag_metadata(
                file_name, self.topics, self.counts, self.start_ns, self.end_ns)
            serialized = _dump_yaml(metadata)
            try:
                self.writer.add_metadata('rosbag2', {'serialized_metadata': serialized})
                self.writer.finish()
            except (OSError, struct.error, ValueError) as exc:
                self.fail('finishing the file', exc)
                return False
            self.release()
            if self.bag_dir is not None:
                try:
                    (self.bag_dir / 'metadata.yaml').write_text(
                        _dump_yaml({'rosbag2_bagfile_information': metadata}),
                        encoding='utf-8')
                except OSError as exc:
                    self.error = f'{self.bag_dir / "metadata.yaml"}: not written: {exc}'
                    return False
            return True


class McapRecorder:
    """Write serialized ROS 2 messages to an MCAP file that rosbag2 and Foxglove read.

    :param path: the ``.mcap`` file, or a bag directory (then the file is
        ``<dir>/<dir name>_0.mcap`` and a rosbag2 ``metadata.yaml`` is written next to it on
        close); parents are created. A writable binary stream (an object with ``write`` and
        ``tell``) is also accepted; it is flushed but not closed.
    :param metadata: ``{name: {key: value}}`` of strings, written at once as MCAP Metadata
        records (the node passes ``scenario``, ``parameters`` and ``package``).
    :param chunk_size: bytes of messages per chunk (rosbag2's default is 768 KiB).
    :param compression: ``'none'`` (rosbag2's default), ``'zstd'`` or ``'lz4'``.
    :param overwrite: replace an existing file; by default an existing recording is never
        touched and the constructor raises instead.
    :raises RecordingError: the file exists (and ``overwrite`` is false), or the path cannot
        be created or opened for writing, naming the path and the OS's reason; or
        ``metadata``, ``chunk_size`` or ``compression`` is invalid.
    """

    _COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                    'lz4': CompressionType.LZ4}

    def __init__(self, path, metadata=None, chunk_size=DEFAULT_CHUNK_SIZE, compression='none',
                 overwrite=False):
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
                             self._COMPRESSION[compression])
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
            raise RecordingError(exc.errno, f'cannot record to {file_path or "stream"}: '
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
        """The number of messages written so far."""
        return sum(self._rec.counts.values())

    @property
    def topic_counts(self):
        """The number of messages written per topic, as a new dict."""
        return dict(self._rec.counts)

    @property
    def is_open(self):
        """True until :meth:`close` or a write failure."""
        return self._rec.is_open

    @property
    def error(self):
        """Why the recording stopped early (a message naming the file and reason), or None."""
        return self._rec.error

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
                    text = schema_text(full_type)
                    schema_id = rec.writer.register_schema(
                        full_type, SCHEMA_ENCODING, text.encode('utf-8'))
                    rec.schema_ids[full_type] = schema_id
                channel_id = rec.writer.register_channel(
                    topic, MESSAGE_ENCODING, schema_id,
                    {'offered_qos_profiles': qos_text, 'topic_type_hash': hash_string})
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

        An OS error (a full disk) stops the recording: :attr:`error` tells why, the file is
        released, and this and every later call return False. Nothing is raised for it.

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
                rec.writer.add_message(entry[0], log_time_ns, bytes(data), publish_time_ns,
                                       sequence=sequence)
            except OSError as exc:
                rec.fail(f'writing a message on {topic}', exc)
                return False
            rec.sequences[topic] = sequence
            rec.counts[topic] += 1
            if rec.start_ns is None or log_time_ns < rec.start_ns:
                rec.start_ns = log_time_ns
            if rec.end_ns is None or log_time_ns > rec.end_ns:
                rec.end_ns = log_time_ns
            return True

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


# --------------------------------------------------------------------------- reading

def _open_for_reading(path):
    """Open ``path`` for reading, raising RecordingError with the OS's reason."""
    try:
        return open(path, 'rb')
    except OSError as exc:
        raise RecordingError(exc.errno, f'cannot read recording {path}: '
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
    'DEFAULT_CHUNK_SIZE', 'McapRecorder', 'METADATA_VERSION', 'msg_dependencies',
    'parse_qos_yaml', 'qos_dict', 'qos_yaml', 'read_channels', 'read_messages',
    'read_metadata', 'schema_text', 'type_hash',
]
