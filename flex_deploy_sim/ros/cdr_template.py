"""Serialize a fixed-layout message by writing its numbers into a copy of its CDR bytes.

A sample's messages keep their layout from one sample to the next: the same frame ids,
names, node count and marker strings; only numbers change. Building the message objects and
serializing them (``rclpy.serialization.serialize_message``) is most of the node's own cost
per sample, so :class:`CdrTemplate` does it once: it builds the message with a unique
sentinel in every number that varies, serializes it, and finds where each sentinel landed in
the bytes. From then on a sample's numbers are written straight into a copy of those bytes.

A template is checked when it is made: filled with the values of the sample that made it,
its bytes must read back (``deserialize_message``) as a message equal to the one built the
ordinary way (:func:`probe` returns None otherwise, and the caller keeps the ordinary path).
The bytes are not compared: the serializer leaves its alignment padding uninitialised, so two
serializations of one message can differ there (and so do a template's and the ordinary
path's bytes); a reader never looks at it. The
layout is XCDR1, little endian, as rmw_fastrtps_cpp and rmw_cyclonedds_cpp write it: after
the 4-byte encapsulation header, a float64 sits at a multiple of 8 and a uint32 at a
multiple of 4, counted from the end of that header.
"""

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

NS_PER_S = 1_000_000_000
#: The sentinel stamp: seconds and nanoseconds unlikely anywhere else in a message.
SENTINEL_SEC = 0x3A5C7E91
SENTINEL_NANOSEC = 0x1B3D5F07
SENTINEL_NS = SENTINEL_SEC * NS_PER_S + SENTINEL_NANOSEC
#: The sentinel floats are these bit patterns plus their index (finite, about 1e143).
_SENTINEL_BITS = np.uint64(0x5F3A6C0000000000)
_HEADER = 4


def _sentinels(count, start):
    """Return ``count`` distinct finite float64 sentinels, from index ``start``."""
    bits = _SENTINEL_BITS + np.arange(start + 1, start + count + 1, dtype=np.uint64) * np.uint64(
        0x10001)
    return bits.view(np.float64)


class CdrTemplate:
    """The CDR bytes of a message and where its varying numbers sit in them.

    Attributes:
        data: the serialized message (sentinels in place of the numbers), bytes.
        names: the float slots, in the order their values are concatenated.
        shapes: ``{name: shape}`` of each float slot.
        float_index: the float64 positions (counted in 8 bytes from the end of the
            encapsulation header) of the concatenated float values, shape (k,).
        stamp_index: the uint32 positions of every stamp's seconds (the nanoseconds follow),
            shape (s,).
    """

    def __init__(self, data, names, shapes, float_index, stamp_index):
        self.data = bytes(data)
        self.names = tuple(names)
        self.shapes = dict(shapes)
        self.float_index = np.asarray(float_index, dtype=np.intp)
        self.stamp_index = np.asarray(stamp_index, dtype=np.intp)
        # One buffer, written in place and copied out by every fill; the positions of each
        # slot in the shape of its values.
        self._buf = bytearray(self.data)
        self._f8 = np.frombuffer(self._buf, dtype='<f8', count=(len(self.data) - _HEADER) // 8,
                                 offset=_HEADER)
        self._u4 = np.frombuffer(self._buf, dtype='<u4', count=(len(self.data) - _HEADER) // 4,
                                 offset=_HEADER)
        self._slots = []
        start = 0
        for name in self.names:
            count = int(np.prod(self.shapes[name], dtype=np.int64))
            self._slots.append((name, self.float_index[start:start + count].reshape(
                self.shapes[name])))
            start += count
        self._nanosec_index = self.stamp_index + 1

    def fill(self, values, ns):
        """Return the serialized message with ``values`` (``{name: array}``) stamped ``ns``.

        ``values`` must have the slots' shapes (their :func:`signature` is the template's);
        ``ns`` >= 0 [ns] goes into every header stamp.
        """
        f8 = self._f8
        for name, index in self._slots:
            f8[index] = values[name]
        if self.stamp_index.size:
            sec, nanosec = divmod(int(ns), NS_PER_S)
            self._u4[self.stamp_index] = sec
            self._u4[self._nanosec_index] = nanosec
        return bytes(self._buf)


def signature(values):
    """Return a hashable key of the slots and shapes of ``values`` (``{name: array}``)."""
    return tuple((name, np.shape(value)) for name, value in values.items())


def probe(build, values, ns, stamped=True):
    """Return the :class:`CdrTemplate` of ``build``'s message, or None if it cannot be made.

    ``build(values, ns)`` returns the message of ``values`` (``{name: float array}``) stamped
    ``ns`` [ns]; every float of the values must be copied into a float64 field of the
    message unchanged, and nothing else of the message may depend on them. ``stamped``:
    the message has header stamps that carry ``ns``.

    None when a sentinel is not found exactly once where a float64 can sit, when no stamp is
    found, or when the template filled with ``values`` does not read back as the message
    ``build(values, ns)``: the check that the template is right.
    """
    names = list(values)
    shapes = {name: np.shape(values[name]) for name in names}
    probes = {}
    start = 0
    for name in names:
        count = int(np.prod(shapes[name], dtype=np.int64))
        probes[name] = _sentinels(count, start).reshape(shapes[name])
        start += count
    data = serialize_message(build(probes, SENTINEL_NS if stamped else ns))
    body = len(data) - _HEADER
    f8 = np.frombuffer(data, dtype='<u8', count=body // 8, offset=_HEADER)
    float_index = np.zeros(0, dtype=np.intp)
    if names:
        bits = np.concatenate([probes[name].ravel() for name in names]).view(np.uint64)
    else:
        bits = np.zeros(0, dtype=np.uint64)
    if bits.size:
        order = np.argsort(bits)
        sorted_bits = bits[order]
        hits = np.minimum(np.searchsorted(sorted_bits, f8), bits.size - 1)
        positions = np.nonzero(sorted_bits[hits] == f8)[0]
        which = order[hits[positions]]
        if positions.size != bits.size or np.unique(which).size != bits.size:
            return None
        float_index = np.empty(bits.size, dtype=np.intp)
        float_index[which] = positions
    stamp_index = np.zeros(0, dtype=np.intp)
    if stamped:
        u4 = np.frombuffer(data, dtype='<u4', count=body // 4, offset=_HEADER)
        stamp_index = np.nonzero((u4[:-1] == SENTINEL_SEC) & (u4[1:] == SENTINEL_NANOSEC))[0]
        if stamp_index.size == 0:
            return None
    template = CdrTemplate(data, names, shapes, float_index, stamp_index)
    expected = build(values, ns)
    cls = type(expected)
    # Both read back: the ordinary message's float32 fields (a marker's colour) hold Python
    # floats until they pass through the serializer.
    if (deserialize_message(template.fill(values, ns), cls)
            != deserialize_message(serialize_message(expected), cls)):
        return None
    return template


class TemplateCache:
    """Templates by topic key and slot shapes; the ordinary path where none can be made.

    :meth:`serialize` returns the bytes of ``build(values, ns)``: from the template of the
    key and shapes (made on first use by :func:`probe`), or from ``serialize_message`` when
    the template could not be made (then it does not try again for those shapes).
    Attributes ``filled`` and ``built`` count the messages of each path.
    """

    def __init__(self):
        self._templates = {}
        self._last = {}
        self.filled = 0
        self.built = 0

    def serialize(self, key, build, values, ns, stamped=True):
        """Return the CDR bytes of the message ``build(values, ns)`` (see :func:`probe`)."""
        sig = signature(values)
        last = self._last.get(key)
        if last is not None and last[0] == sig:
            template = last[1]
        else:
            template = self._templates.get((key, sig), False)
            if template is False:
                template = self._templates[(key, sig)] = probe(build, values, ns, stamped)
            self._last[key] = (sig, template)
        if template is None:
            self.built += 1
            return serialize_message(build(values, ns))
        self.filled += 1
        return template.fill(values, ns)
