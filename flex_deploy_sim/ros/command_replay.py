"""Re-simulation in ``sim_node``: a recording's commands and resets, due at their times.

``load_replay`` reads the hinge commands (``outputs.COMMAND_TOPICS``) and the events
(``~/events``: ``reset``) of an MCAP recording, in time order; ``CommandReplay`` hands out
those that are due at the published clock. The node applies a due command before the step
that starts at its recorded time, and a reset at the clock it happened, so the same scenario,
parameters and recording give the same steps (docs/reference.md, "re-simulation"). A recording of
another scenario (its ``scenario`` metadata differs from the node's) is refused.
"""

from pathlib import Path

from rclpy.serialization import deserialize_message
import yaml

from flex_deploy_sim.recording.recorder import read_messages, read_metadata
from flex_deploy_sim.recording.scan import CORRUPT, EMPTY, scan, TRUNCATED
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.node_commands import MESSAGE_CLASSES
from flex_deploy_sim.ros.node_parameters import NodeConfigError


def load_replay(path, sim, logger):
    """Return the recorded commands of ``path`` as ``[(log ns, kind, msg, data)]``, by time.

    Empty when ``path`` is empty. ``kind``: a command kind or ``'events'``; ``msg``: the
    decoded message; ``data``: its bytes. A truncated recording (a killed recorder) gives
    the commands before its cut, with a warning on ``logger``.

    :raises NodeConfigError: the file is missing, empty or corrupt, or it was recorded with
        another scenario than ``sim``'s (naming both, and the settings that differ): its
        commands would not reproduce the recording.
    """
    if not path:
        return []
    if not Path(path).exists():
        raise NodeConfigError(f'parameter replay_commands: no such file {path!r}')
    check = scan(path)
    if check.status in (CORRUPT, EMPTY):
        raise NodeConfigError(f'parameter replay_commands: {path}: {check.status}: '
                              f'{check.problem}')
    if check.status == TRUNCATED:
        logger.warning(f'replay_commands: {path}: truncated: {check.problem}; re-applying '
                       'the commands recorded before the cut')
    _check_scenario(path, read_metadata(path), sim)
    wanted = {}
    for kind, (rel, msg_type) in {**out_mod.COMMAND_TOPICS, **out_mod.EVENT_TOPICS}.items():
        wanted[rel[1:]] = (kind, msg_type)   # '/hinge_targets', '/events'
    out = []
    for topic, msg_type, log_ns, data, _ in read_messages(path):
        for suffix, (kind, expected) in wanted.items():
            if topic.endswith(suffix) and msg_type == expected:
                msg = deserialize_message(data, MESSAGE_CLASSES[kind])
                out.append((int(log_ns), kind, msg, bytes(data)))
    out.sort(key=lambda item: item[0])     # stable: file order at equal times
    return out


def _flat(data, prefix=''):
    """Return ``{dotted key: value}`` of nested dicts (lists as values)."""
    if not isinstance(data, dict):
        return {prefix: data}
    out = {}
    for key, value in data.items():
        out.update(_flat(value, f'{prefix}.{key}' if prefix else str(key)))
    return out


def _check_scenario(path, metadata, sim):
    """Raise NodeConfigError if the recording's scenario is not ``sim``'s (module doc)."""
    text = metadata.get('scenario', {}).get('yaml')
    if text is None:
        return
    # As the recorder wrote it (tuples become lists), so that the same scenario compares equal.
    current = yaml.safe_load(out_mod.recording_metadata(sim, {})['scenario']['yaml'])
    try:
        recorded = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise NodeConfigError(f'parameter replay_commands: {path}: its scenario metadata is '
                              f'not YAML ({exc})') from None
    if not isinstance(recorded, dict):
        recorded = {}
    if recorded == current:
        return
    ours, theirs = _flat(current), _flat(recorded)
    differ = sorted(k for k in set(ours) | set(theirs) if ours.get(k) != theirs.get(k))
    shown = ', '.join(f'{k}: {theirs.get(k)!r} recorded, {ours.get(k)!r} here'
                      for k in differ[:5])
    more = f' and {len(differ) - 5} more' if len(differ) > 5 else ''
    raise NodeConfigError(
        f'parameter replay_commands: {path} was recorded with scenario '
        f'{recorded.get("name", "?")!r} and this node runs scenario '
        f'{current.get("name", "?")!r}; its commands would not reproduce the recording '
        f'(differences: {shown}{more}). Start the node with the scenario of the recording '
        '(its YAML is the recording metadata "scenario") and scenario_overrides.')


class CommandReplay:
    """The recorded commands still to re-apply (``load_replay``'s list), in time order.

    Attribute ``replayed``: how many have been handed out.
    """

    def __init__(self, entries):
        self.entries = list(entries)
        self.index = 0
        self.replayed = 0

    def __len__(self):
        """Return the number of recorded commands and events (handed out or not)."""
        return len(self.entries)

    def due(self, clock_ns):
        """Yield ``(kind, msg, data)`` of each entry due at ``clock_ns()`` [ns], in order.

        The clock is read again before each entry, so an entry that changes it (a
        replayed reset) decides which entries follow.
        """
        while self.index < len(self.entries) and self.entries[self.index][0] <= clock_ns():
            _, kind, msg, data = self.entries[self.index]
            self.index += 1
            self.replayed += 1
            yield kind, msg, data
