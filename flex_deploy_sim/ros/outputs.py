"""The publish-and-record layer shared by ``sim_node`` and the batch command's ``--mcap``.

:class:`Outputs` turns observations into ROS 2 messages (:mod:`flex_deploy_sim.ros.messages`),
serializes each message once (``rclpy.serialization.serialize_message``), publishes those
bytes when publishers are given and writes the same bytes to an MCAP recording
(:class:`flex_deploy_sim.recording.recorder.McapRecorder`) when a recorder is given. Without
publishers it needs no ROS graph (rclpy is only used for serialization), which is how
``python -m flex_deploy_sim simulate --mcap FILE`` writes the same file as the node.

The state topics of a sample have the same layout from one sample to the next, so their
bytes come from :mod:`flex_deploy_sim.ros.cdr_template` (the numbers written into a copy of
the first sample's bytes, checked against ``serialize_message`` when the template is made);
``templates=False`` builds and serializes message objects every time, which gives the same
bytes. A sample topic whose publisher has no subscriber is skipped when nothing records
(its modal amplitudes are then not computed either).

Topic names are the node's, resolved for a node ``sim_node`` in namespace ``/`` unless told
otherwise (``~/joint_states`` is ``/sim_node/joint_states``). QoS of every topic: reliable,
volatile, keep last 10 (see docs/reference.md, "ROS interface").
"""

from types import SimpleNamespace

import numpy as np
from rclpy.expand_topic_name import expand_topic_name
from rclpy.serialization import serialize_message
import yaml

from flex_deploy_sim import __version__
from flex_deploy_sim.errors import RecordingError
from flex_deploy_sim.fem.model import RigidPose
from flex_deploy_sim.fem.modes import compute_modes, modal_amplitudes
from flex_deploy_sim.recording.recorder import DEFAULT_FLUSH_PERIOD, McapRecorder, qos_dict
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros import tf_frames
from flex_deploy_sim.ros.cdr_template import TemplateCache

NODE_NAME = 'sim_node'

#: State topics: key -> (name relative to the node, message type).
STATE_TOPICS = {
    'clock': ('/clock', 'rosgraph_msgs/msg/Clock'),
    'odometry': ('~/hub/odometry', 'nav_msgs/msg/Odometry'),
    'poses': ('~/bars/poses', 'geometry_msgs/msg/PoseArray'),
    'joint_states': ('~/joint_states', 'sensor_msgs/msg/JointState'),
    'modal_amplitudes': ('~/modal/amplitudes', 'std_msgs/msg/Float64MultiArray'),
    'modal_frequencies': ('~/modal/frequencies', 'std_msgs/msg/Float64MultiArray'),
    'markers': ('~/markers', 'visualization_msgs/msg/MarkerArray'),
    'diagnostics': ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
}
#: Command topics: command kind (the hinge kinds of :mod:`flex_deploy_sim.ros.commands`,
#: ``wrench``: :mod:`flex_deploy_sim.ros.hub_wrench`, ``effort``:
#: :mod:`flex_deploy_sim.ros.hinge_efforts`) -> (name, type).
COMMAND_TOPICS = {
    'targets': ('~/hinge_targets', 'sensor_msgs/msg/JointState'),
    'trajectory': ('~/hinge_trajectory', 'trajectory_msgs/msg/JointTrajectory'),
    'array': ('~/hinge_commands', 'std_msgs/msg/Float64MultiArray'),
    'wrench': ('~/hub/wrench', 'geometry_msgs/msg/WrenchStamped'),
    'effort': ('~/hinge_efforts', 'sensor_msgs/msg/JointState'),
}
#: Event topics: what happened to the run besides stepping (``reset``), published and
#: recorded so that a re-simulation from the recording repeats it.
EVENT_TOPICS = {
    'events': ('~/events', 'std_msgs/msg/String'),
}
#: The keys published with every sample (after ``clock``, which goes out every step).
SAMPLE_KEYS = ('odometry', 'poses', 'joint_states', 'modal_amplitudes', 'modal_frequencies',
               'markers')
QOS_DEPTH = 10
#: The QoS profile of every topic, published and subscribed (as the recorder takes it).
TOPIC_QOS = qos_dict(depth=QOS_DEPTH, reliability='reliable', durability='volatile',
                     history='keep_last')
#: Sample topics kept for late joiners: published transient-local with depth 1 and built
#: with every sample, subscribed or not, so that a viewer that joins late (also while the
#: node is paused, failed or finished) gets the current structure at once.
LATCHED = ('markers',)
LATCHED_QOS = qos_dict(depth=1, reliability='reliable', durability='transient_local',
                       history='keep_last')


def topic_qos(key):
    """Return the QoS profile dict of topic ``key`` (``LATCHED_QOS`` or ``TOPIC_QOS``)."""
    return LATCHED_QOS if key in LATCHED else TOPIC_QOS


def resolve_name(name, node_name=NODE_NAME, namespace='/'):
    """Return the absolute topic name of ``name`` for a node ``node_name`` in ``namespace``.

    ``rclpy.expand_topic_name`` (rcl's expansion: ``~/x`` private, ``/x`` absolute, ``x``
    relative to the namespace); without remappings this is what ``Node.resolve_topic_name``
    returns. The batch recording names its topics with it, as a node of that name would.
    """
    return expand_topic_name(name, node_name, '/' + namespace.strip('/'))


def topic_names(node_name=NODE_NAME, namespace='/', resolve=None):
    """Return ``{key: absolute topic name}`` of every state, command and event topic.

    ``resolve``: a function of the relative name (``Node.resolve_topic_name``), default
    :func:`resolve_name` for ``node_name`` in ``namespace``.
    """
    if resolve is None:
        def resolve(name):
            return resolve_name(name, node_name, namespace)
    specs = dict(STATE_TOPICS)
    specs.update(COMMAND_TOPICS)
    specs.update(EVENT_TOPICS)
    return {key: resolve(name) for key, (name, _) in specs.items()}


def topic_type(key):
    """Return the message type (``pkg/msg/Type``) of a state, command or event topic ``key``."""
    return {**STATE_TOPICS, **COMMAND_TOPICS, **EVENT_TOPICS}[key][1]


def recording_metadata(sim, parameters):
    """Return the MCAP metadata that makes a recording describe itself.

    ``scenario``: ``{'yaml': <the full validated scenario>}``; ``parameters``: the node's
    parameters as strings; ``package``: name and version.
    """
    return {
        'scenario': {'yaml': yaml.safe_dump(sim.scenario.to_dict(), sort_keys=False)},
        'parameters': {str(k): str(v) for k, v in parameters.items()},
        'package': {'name': 'flex_deploy_sim', 'version': __version__},
    }


class ModalTracker:
    """Modal amplitudes and frequencies, recomputing the modes only when the hinges moved.

    ``n_modes``: elastic modes kept; ``recompute_angle`` [rad]: the basis is recomputed when
    any hinge angle moved more than this since the last basis (and after :meth:`reset`).
    Attribute ``recomputations`` counts the eigensolves; ``label``: the published arrays'
    dimension label.
    """

    label = 'mode'

    def __init__(self, n_modes, recompute_angle):
        self.n_modes = int(n_modes)
        self.recompute_angle = float(recompute_angle)
        self.basis = None
        self.recomputations = 0
        self._rigid_key = None
        self._rigid = None
        self._pose = None

    def reset(self):
        """Forget the basis (after a reset of the simulation)."""
        self.basis = None
        self._rigid_key = None

    def update(self, sim, hinge_angles):
        """Return ``(frequencies [rad/s], amplitudes [kg^0.5 m])`` of the current state.

        ``hinge_angles`` [rad], shape (n_hinges,): the current hinge angles.
        """
        angles = np.asarray(hinge_angles, dtype=float)
        b = self.basis
        if b is None or (angles.size and np.max(np.abs(angles - b.hinge_angles))
                         > self.recompute_angle):
            self.basis = b = compute_modes(sim.model, sim.state, sim.inputs, self.n_modes)
            self.recomputations += 1
        model = sim.model
        rigid = None
        if model.has_hub and not model.rigid:
            # The rigid configuration at these angles: the same while the hinges hold still.
            if self._pose is None or self._pose.model is not model:
                self._pose, self._rigid_key = RigidPose(model), None
            key = angles.tobytes()
            if key != self._rigid_key:
                self._rigid, self._rigid_key = self._pose(angles), key
            rigid = self._rigid
        return b.frequencies, modal_amplitudes(b, model, sim.state, sim.inputs, rigid)

    def diagnostic_values(self, sim):
        """Return the key-values this source adds to the diagnostic status: none."""
        return []


class ReducedCoordinates:
    """The coordinates of a reduced-basis integrator, in place of the modal amplitudes.

    For a scenario with a ``reduced:`` block (``Simulation.reduced``): the amplitudes are
    ``sim.reduced_coordinates()`` (layout label ``reduced``), no modes are computed, and the
    frequencies are an empty array. Same interface as :class:`ModalTracker`
    (``recompute_angle`` is kept but unused; ``recomputations`` stays 0).
    """

    label = 'reduced'

    def __init__(self, recompute_angle=0.05):
        self.recompute_angle = float(recompute_angle)
        self.recomputations = 0

    def reset(self):
        """Nothing to forget: the integrator owns its basis."""

    def update(self, sim, hinge_angles):
        """Return ``(frequencies, amplitudes)``: an empty array and the reduced coordinates.

        ``amplitudes``: ``sim.reduced_coordinates()``, shape (n,), in the integrator's
        units (``sim.basis_description()``); ``hinge_angles`` is not used.
        """
        return _NO_FREQUENCIES, np.asarray(sim.reduced_coordinates(), dtype=float).ravel()

    def diagnostic_values(self, sim):
        """Return ``[('reduced basis', description), ('reduced coordinates', n)]``."""
        n = int(np.size(sim.reduced_coordinates()))
        return [('reduced basis', str(sim.basis_description())), ('reduced coordinates', n)]


_NO_FREQUENCIES = np.zeros(0)


def _reach(model):
    """Return the longest sum of bar lengths from the hub to a bar's tip [m].

    A chain's is its total length (the same sum, in the same order); a tree's, its longest
    arm's, so that four booms do not draw a hub four times as large.
    """
    path = []
    for k, length in enumerate(model.bar_lengths):
        parent = model.bar_parent[k]
        path.append((path[parent] if parent >= 0 else 0.0) + float(length))
    return max(path)


class Outputs:
    """Build, serialize, publish and record the node's messages.

    Args:
        sim: the ``Simulation`` (model, scenario, state for the modal amplitudes).
        frame_id, hub_frame_id: the world frame and the hub frame ids.
        names: ``{key: absolute topic name}`` (default :func:`topic_names`).
        publishers: ``{key: rclpy publisher}`` or None (record only).
        recorder: an open ``McapRecorder`` or None; every state and command topic is added.
        n_modes, recompute_angle: of the :class:`ModalTracker`.
        templates: serialize the sample topics through templates
            (:mod:`~flex_deploy_sim.ros.cdr_template`; the same bytes, cheaper), default True.

    Attributes:
        modal: where the modal topics come from: a :class:`ModalTracker`, or for a
            reduced-basis scenario (``sim.reduced``) :class:`ReducedCoordinates`.
        recording_error: why the recording stopped early, or None.
        last: ``{key: (stamp_ns, serialized bytes)}`` of the last message of each topic.
        templates: the :class:`~flex_deploy_sim.ros.cdr_template.TemplateCache`, or None.
        skipped: ``{key: count}`` of sample messages not built (no subscriber, no recording).
    """

    def __init__(self, sim, frame_id='world', hub_frame_id='hub', names=None,
                 publishers=None, recorder=None, n_modes=4, recompute_angle=0.05,
                 templates=True, frames=None):
        self.sim = sim
        self.frame_id = frame_id
        self.frames = frames or tf_frames.FrameNames(frame_id, hub_frame_id)
        self.static_sent = False
        #: The diagnostic status name, ``'<node name>: solver'`` (the node sets its own).
        self.diagnostic_name = messages.DIAGNOSTIC_NAME
        self.hub_frame_id = hub_frame_id
        self.names = dict(names) if names else topic_names()
        self.publishers = dict(publishers or {})
        self.recorder = recorder
        self.recording_error = None
        if sim.reduced:
            self.modal = ReducedCoordinates(recompute_angle)
        else:
            self.modal = ModalTracker(n_modes, recompute_angle)
        self.last = {}
        self.templates = TemplateCache() if templates else None
        self.skipped = {key: 0 for key in SAMPLE_KEYS}
        model = sim.model
        self.hinge_names = tuple(model.hinge_names)
        orbit = sim.scenario.orbit
        self.mean_motion = orbit.mean_motion if orbit is not None else None
        starts = np.cumsum([0] + [len(nodes) for nodes in model.bar_nodes])
        self.bar_slices = [slice(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:])]
        # The structure's reach: the longest path of bars from the hub (all of a chain).
        reach = _reach(model) if model.bar_parent else float(np.sum(model.bar_lengths))
        self.hub_size = 0.1 * reach
        self.line_width = 0.005 * reach
        self.has_hub = bool(model.has_hub)
        self.bar_names = tuple(bar.name for bar in sim.scenario.bars)
        self.names.setdefault('tf', tf_frames.TF_TOPIC)
        self.names.setdefault('tf_static', tf_frames.TF_STATIC_TOPIC)
        if recorder is not None:
            for key in list(STATE_TOPICS) + list(COMMAND_TOPICS) + list(EVENT_TOPICS):
                recorder.add_topic(self.names[key], topic_type(key), topic_qos(key))
            recorder.add_topic(self.names['tf'], tf_frames.TF_TYPE, TOPIC_QOS)
            recorder.add_topic(self.names['tf_static'], tf_frames.TF_TYPE, LATCHED_QOS)

    # -- the one path every message takes

    def emit(self, key, msg, ns):
        """Serialize ``msg`` once, publish the bytes and record them at ``ns``; return them."""
        return self._send(key, serialize_message(msg), ns)

    def emit_values(self, key, build, values, ns, stamped=True):
        """Publish and record the message ``build(values, ns)``; return its bytes.

        ``values``: ``{name: float64 array}``, copied unchanged into the message's float
        fields (what a template needs, :func:`~flex_deploy_sim.ros.cdr_template.probe`);
        ``stamped``: the message carries ``ns`` in its header stamps.
        """
        msg = build(values, ns) if self.templates is None else None
        data = (serialize_message(msg) if msg is not None
                else self.templates.serialize(key, build, values, ns, stamped))
        if any(not len(v) for v in values.values()):    # an empty float64[]: cdr_trimmed
            data = messages.cdr_trimmed(data, type(build(values, ns) if msg is None else msg))
        return self._send(key, data, ns)

    def _send(self, key, data, ns):
        publisher = self.publishers.get(key)
        if publisher is not None:
            publisher.publish(data)
        self._record(self.names[key], data, ns)
        self.last[key] = (ns, data)
        return data

    def wanted(self, key):
        """Return True if a message of ``key`` is needed: recorded, latched, or subscribed.

        Without a publisher for ``key`` (a batch recording, a test reading :attr:`last`) it
        is always built.
        """
        if key in LATCHED or (self.recorder is not None and self.recording_error is None):
            return True
        publisher = self.publishers.get(key)
        if key in ('tf', 'tf_static') and publisher is None:
            return False                # no tf2_msgs to publish it with: recorded only
        return publisher is None or publisher.get_subscription_count() > 0

    def _record(self, topic, data, ns):
        rec = self.recorder
        if rec is None or self.recording_error is not None:
            return
        if not rec.write(topic, data, ns):
            self.recording_error = rec.error or 'the recording was closed'

    # -- what the node and the batch call

    def publish_clock(self, ns):
        """Publish and record ``/clock`` at ``ns`` [ns]."""
        return self.emit_values('clock', _clock, {}, ns)

    def publish_sample(self, obs, ns):
        """Publish and record the state topics of ``obs``, stamped ``ns`` [ns].

        Odometry, bar poses, joint states, modal amplitudes and frequencies (for a
        reduced-basis scenario: its coordinates and an empty array), markers.
        """
        view = messages.world_view(obs, self.mean_motion)
        wanted = {key: self.wanted(key) for key in SAMPLE_KEYS}
        for key, on in wanted.items():
            if not on:
                self.skipped[key] += 1
        hub = {'hub_position_W': _floats(view.hub_position_W),
               'hub_quat_WB': _floats(view.hub_quat_WB)}
        nodes = _floats(view.node_positions_W)
        if wanted['odometry']:
            self.emit_values('odometry', self._odometry, {
                **hub, 'v_hub_B': _floats(view.v_hub_B),
                'omega_BW_B': _floats(view.omega_BW_B)}, ns)
        if wanted['poses']:
            self.emit_values('poses', self._poses, {
                'node_positions_W': nodes, 'node_quats_WS': _floats(view.node_quats_WS)}, ns)
        if wanted['joint_states']:
            self.emit_values('joint_states', self._joint_state, {
                'hinge_angles': _floats(obs.hinge_angles),
                'hinge_rates': _floats(obs.hinge_rates),
                'hinge_torques': _floats(obs.hinge_torques)}, ns)
        if wanted['modal_amplitudes'] or wanted['modal_frequencies']:
            frequencies, amplitudes = self.modal.update(self.sim, obs.hinge_angles)
            if wanted['modal_amplitudes']:
                self.emit_values('modal_amplitudes', self._amplitudes,
                                 {'data': _floats(amplitudes)}, ns, stamped=False)
            if wanted['modal_frequencies']:
                self.emit_values('modal_frequencies', self._frequencies,
                                 {'data': _floats(frequencies)}, ns, stamped=False)
        if wanted['markers']:
            values = {'node_positions_W': nodes}
            if self.has_hub:
                values.update(hub)
            self.emit_values('markers', self._markers, values, ns)
        if self.wanted('tf'):
            self._send('tf', tf_frames.encode_tf_message(tf_frames.sample_transforms(
                view, ns, self.frame_id, self.hub_frame_id, self.bar_names, self.bar_slices,
                self.has_hub, self.mean_motion, obs.t, self.frames)), ns)
        if not self.static_sent and (self.wanted('tf_static') or 'tf_static' in
                                     self.publishers):
            # Once, with the first sample (latched: a late joiner gets it).
            self.static_sent = True
            self._send('tf_static', tf_frames.encode_tf_message(tf_frames.static_transforms(
                ns, self.frames, self.sim.scenario)), ns)

    # -- the sample messages from their values (``emit_values``)

    def _odometry(self, values, ns):
        return messages.odometry(SimpleNamespace(**values), ns, self.frame_id,
                                 self.hub_frame_id)

    def _poses(self, values, ns):
        return messages.pose_array(SimpleNamespace(**values), ns, self.frame_id)

    def _joint_state(self, values, ns):
        return messages.joint_state(self.hinge_names, SimpleNamespace(**values), ns)

    def _amplitudes(self, values, ns):
        return messages.labelled_array(values['data'], self.modal.label)

    def _frequencies(self, values, ns):
        return messages.labelled_array(values['data'])

    def _markers(self, values, ns):
        values = {'hub_position_W': None, 'hub_quat_WB': None, **values}
        return messages.markers(SimpleNamespace(**values), ns, self.frame_id, self.bar_slices,
                                self.hub_size, self.line_width, self.has_hub)

    def publish_diagnostics(self, ns, level, message, values):
        """Publish and record the solver's diagnostic status (``level`` 'ok', 'warn', ...).

        ``values`` are followed by the reduced basis's key-values (a reduced-basis scenario
        only) and the recording's.
        """
        values = list(values) + self.modal.diagnostic_values(self.sim) + self.recording_values()
        return self.emit('diagnostics', messages.diagnostic_array(
            ns, level, message, values, self.diagnostic_name), ns)

    def publish_event(self, text, ns):
        """Publish and record an event of the run (``'reset'``) at ``ns`` [ns]."""
        return self.emit('events', messages.event(text), ns)

    def record_command(self, kind, data, ns):
        """Record a received command's bytes on its own topic at ``ns`` (sim time) [ns]."""
        self._record(self.names[kind], data, ns)

    # -- recording state

    def recording_values(self):
        """Return the diagnostic key-values of the recording: state, path, messages.

        ``recorded messages``: those that reached the file (the recorder's
        ``written_count``); ``recording buffer (messages)``: those accepted but still in
        memory (its open chunk, written within its ``flush_period``).
        """
        rec = self.recorder
        if rec is None:
            return [('recording', 'off')]
        if self.recording_error is not None:
            state = f'stopped: {self.recording_error}'
        elif rec.is_open:
            state = 'on'
        else:
            state = 'closed'
        written = getattr(rec, 'written_count', rec.message_count)
        pending = getattr(rec, 'pending_count', rec.message_count - written)
        return [('recording', state), ('recording path', str(rec.path)),
                ('recorded messages', written), ('recording buffer (messages)', pending)]

    def close(self):
        """Finish the recording (if any); return True if it was finished properly."""
        if self.recorder is None:
            return True
        ok = self.recorder.close()
        if not ok and self.recording_error is None:
            self.recording_error = self.recorder.error
        return ok


def _clock(values, ns):
    return messages.clock(ns)


def _floats(values):
    """Return ``values`` as a float64 array (what a template fills)."""
    return np.asarray(values, dtype=np.float64)


def solver_values(obs, L0_N):
    """Return the solver key-values of ``obs``: Newton iterations, step cuts, errors, drift.

    ``L0_N``: the initial angular momentum [kg m^2/s], shape (3,). The momentum drift is
    ``|L - L0|`` [kg m^2/s], and relative to ``|L0|`` when that is not zero; it is conserved
    only when no external moment acts (free hub, no gravity gradient, no loads).
    """
    drift = float(np.linalg.norm(np.asarray(obs.angular_momentum_N) - L0_N))
    norm0 = float(np.linalg.norm(L0_N))
    relative = repr(drift / norm0) if norm0 > 0.0 else 'n/a (L0 = 0)'
    return [('sim time [s]', float(obs.t)),
            ('newton iterations', int(obs.newton_iterations)),
            ('step cuts', int(obs.step_cuts)),
            ('hinge constraint error [rad]', float(obs.hinge_error)),
            ('angular momentum drift [kg m^2/s]', drift),
            ('angular momentum drift (relative)', relative)]


class BatchRecording:
    """Record a batch run (no ROS graph) to MCAP through the same :class:`Outputs` path.

    Every sample passed to :meth:`sample` gives ``/clock``, the state topics and a diagnostic
    status, stamped with its sim time. ``flush_period`` [wall s]: of the
    :class:`~flex_deploy_sim.recording.recorder.McapRecorder` (a killed run loses at most
    that much). Raises RecordingError if ``path`` is unwritable, or exists and
    ``overwrite`` is false.
    """

    def __init__(self, sim, path, parameters=None, frame_id='world', hub_frame_id='hub',
                 overwrite=False, flush_period=DEFAULT_FLUSH_PERIOD):
        params = {'scenario': sim.scenario.name}
        params.update(parameters or {})
        self.recorder = McapRecorder(path, metadata=recording_metadata(sim, params),
                                     overwrite=overwrite, flush_period=flush_period)
        self.outputs = Outputs(sim, frame_id, hub_frame_id, recorder=self.recorder)
        self.L0_N = None

    def sample(self, obs):
        """Record ``obs`` (an ``Observation`` of the simulation being run).

        Raises:
            RecordingError: the recording stopped (a full disk): the message names the file,
                the OS's reason and how many messages the file keeps (:meth:`failure`).
        """
        ns = messages.seconds_to_ns(obs.t)
        if self.L0_N is None:
            self.L0_N = np.asarray(obs.angular_momentum_N, dtype=float)
        self.outputs.publish_clock(ns)
        self.outputs.publish_sample(obs, ns)
        self.outputs.publish_diagnostics(ns, 'ok', 'batch run', solver_values(obs, self.L0_N))
        if self.outputs.recording_error is not None:
            raise RecordingError(self.failure())

    def close(self):
        """Finish the file; return True if it was finished properly."""
        return self.outputs.close()

    @property
    def error(self):
        """Why the recording stopped early, or None."""
        return self.outputs.recording_error

    @property
    def path(self):
        """The .mcap file."""
        return self.recorder.path

    @property
    def written_count(self):
        """Messages that reached the file (``McapRecorder.written_count``)."""
        return self.recorder.written_count

    @property
    def message_count(self):
        """Messages handed to the recorder (``McapRecorder.message_count``)."""
        return self.recorder.message_count

    def failure(self):
        """Return what a user is told when the recording stopped: why, and what was kept."""
        rec = self.recorder
        kept = ('the file was finished' if rec.finished_after_error
                else 'the file was left unfinished, readable up to its last complete chunk')
        return (f'{self.error}; {rec.written_count} of {rec.message_count} messages reached '
                f'the file and are kept ({kept})')
