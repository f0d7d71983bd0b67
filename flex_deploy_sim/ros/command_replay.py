"""Re-simulation in ``sim_node``: a recording's commands and resets, due at their times.

``load_replay`` reads the hinge commands (``outputs.COMMAND_TOPICS``) and the events
(``~/events``: ``reset``) of an MCAP recording, in time order; ``CommandReplay`` hands out
those that are due at the published clock. The node applies a due command before the step
that starts at its recorded time, and a reset at the clock it happened, so the same scenario,
parameters and recording give the same steps (README, "re-simulation").
"""

from pathlib import Path

from rclpy.serialization import deserialize_message

from flex_deploy_sim.recording.recorder import read_messages, read_metadata
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.node_commands import MESSAGE_CLASSES
from flex_deploy_sim.ros.node_parameters import NodeConfigError


def load_replay(path, sim, logger):
    """Return the recorded commands of ``path`` as ``[(log ns, kind, msg, data)]``, by time.

    Empty when ``path`` is empty. ``kind``: a command kind or ``'events'``; ``msg``: the
    decoded message; ``data``: its bytes. A missing file is a NodeConfigError; a recording
    of another scenario than ``sim``'s is read too, with a warning on ``logger``.
    """
    if not path:
        return []
    if not Path(path).exists():
        raise NodeConfigError(f'parameter replay_commands: no such file {path!r}')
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
    recorded = read_metadata(path).get('scenario', {}).get('yaml')
    current = out_mod.recording_metadata(sim, {})['scenario']['yaml']
    if recorded is not None and recorded != current:
        logger.warning(
            f'replay_commands: {path} was recorded with another scenario; the states '
            f'will differ from the recording')
    return out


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
