"""The hub wrench input of ``sim_node``: ``~/hub/wrench``, validated, held, timed out.

A ``geometry_msgs/WrenchStamped`` on ``~/hub/wrench`` carries a force [N] and a torque [N m]
on the hub, in ``header.frame_id``: the hub frame (parameter ``hub_frame_id``, body-fixed B)
or the world frame (``frame_id``: N, or the orbit frame O in orbit, where the wrench is held
constant in O). It acts from the sim time it is taken (the next solver step) and is held
until the next one (zero-order hold; ``fem.dynamics.HubWrench``). A wrench with a NaN or
infinite component or one beyond ``MAX_WRENCH`` (the scenario loads' range), an unknown
frame, or sent to a scenario without a hub is rejected with the reason and counted; nothing
changes.

``wrench_timeout`` [s of sim time, 0 = never]: a wrench held that long without a newer one
drops back to zero (it acts over exactly ``wrench_timeout`` when that is whole steps), with
a WARN diagnostic until the next wrench, as an actuator interface that loses its commands
would. The drop happens at a sim time fixed by the
recorded commands, so a re-simulation repeats it.

``wrench_lockstep``: the node waits, after each published sample, until a wrench stamped
with that sample's time (or later) has arrived before it steps on (at most
``lockstep_timeout`` wall seconds, then it steps on with a WARN). A controller that answers
every odometry sample then closes the loop with exactly one sample of delay, however fast
the node runs (docs/reference.md, "Attitude hold").
"""

import dataclasses
import math

from flex_deploy_sim.errors import CommandError, short_repr
from flex_deploy_sim.fem.dynamics import HubWrench
from flex_deploy_sim.ros import messages

#: The command kind of ``~/hub/wrench`` (``outputs.COMMAND_TOPICS``).
WRENCH_KIND = 'wrench'
#: Largest force [N] and torque [N m] component of a hub wrench: the range of a scenario
#: load's ``force`` and ``moment`` (``scenario.loader.RANGES``), far past any actuator.
MAX_WRENCH = 1e12


def wrench_from_message(msg, hub_frame_id, world_frame_id, in_orbit, has_hub=True):
    """Return the ``HubWrench`` of a ``WrenchStamped``, or raise CommandError with why.

    ``hub_frame_id``, ``world_frame_id``: the node's frame ids; ``in_orbit``: the world frame
    is the orbit frame O (else N).
    """
    if not has_hub:
        raise CommandError('hub/wrench: this scenario has no hub (a free bar): nothing to '
                           'apply a hub wrench to')
    frame_id = msg.header.frame_id
    if frame_id == hub_frame_id:
        frame = 'B'
    elif frame_id == world_frame_id:
        frame = 'O' if in_orbit else 'N'
    else:
        raise CommandError(
            f'hub/wrench: header.frame_id {short_repr(frame_id)} is neither the hub '
            f'frame {hub_frame_id!r} nor the world frame {world_frame_id!r}')
    w = msg.wrench
    values = {'force.x': w.force.x, 'force.y': w.force.y, 'force.z': w.force.z,
              'torque.x': w.torque.x, 'torque.y': w.torque.y, 'torque.z': w.torque.z}
    for name, value in values.items():
        if not math.isfinite(value):
            raise CommandError(f'hub/wrench: wrench.{name} = {value!r} is not a finite number')
        if abs(value) > MAX_WRENCH:
            unit = 'N' if name.startswith('force') else 'N m'
            raise CommandError(f'hub/wrench: wrench.{name} = {value!r} {unit} is outside '
                               f'[-{MAX_WRENCH:g}, {MAX_WRENCH:g}] {unit}')
    return HubWrench(frame, (w.force.x, w.force.y, w.force.z),
                     (w.torque.x, w.torque.y, w.torque.z))


class WrenchInput:
    """The held hub wrench of a node: apply, time out, answer the lockstep (module docstring).

    Attributes:
        applied_ns: the clock [ns] the held wrench was applied at, or None (none held).
        stamp_ns: the header stamp [ns] of the newest wrench taken, or None.
        timed_out: the last wrench was dropped by ``wrench_timeout`` (WARN until the next).
        timeouts: wrenches dropped so far; expired_ns: the clock [ns] of the last drop.
    """

    def __init__(self, sim, timeout_s):
        self.sim = sim
        self.timeout_ns = messages.seconds_to_ns(timeout_s) if timeout_s > 0.0 else 0
        self.reset()

    def reset(self):
        """Forget the held wrench (the simulation's inputs were reset to none)."""
        self.applied_ns = None
        self.stamp_ns = None
        self.timed_out = False
        self.timeouts = 0
        self.expired_ns = None
        self.last = None

    def set_timeout(self, timeout_s):
        """Change ``wrench_timeout`` [s of sim time]; 0 = never."""
        self.timeout_ns = messages.seconds_to_ns(timeout_s) if timeout_s > 0.0 else 0

    def apply(self, wrench, now_ns, stamp_ns):
        """Hold ``wrench`` from the clock ``now_ns`` on; remember its header ``stamp_ns``."""
        self.sim.set_inputs(dataclasses.replace(self.sim.inputs, hub_wrench=wrench))
        self.applied_ns = now_ns
        self.stamp_ns = stamp_ns if self.stamp_ns is None else max(self.stamp_ns, stamp_ns)
        self.timed_out = False
        self.last = wrench

    def expire(self, now_ns):
        """Drop the held wrench if it is older than the timeout at ``now_ns``; True if so."""
        if (self.timeout_ns <= 0 or self.applied_ns is None
                or now_ns - self.applied_ns < self.timeout_ns):
            return False
        self.sim.set_inputs(dataclasses.replace(self.sim.inputs, hub_wrench=None))
        self.applied_ns = None
        self.expired_ns = now_ns
        self.timed_out = True
        self.timeouts += 1
        return True

    def answered(self, sample_ns):
        """Return True if a wrench stamped at ``sample_ns`` or later has been taken."""
        return self.stamp_ns is not None and self.stamp_ns >= sample_ns

    def status(self):
        """Return ``(warn, text)`` for the diagnostics: the held wrench or the timeout."""
        if self.timed_out:
            return True, (f'timed out after {self.timeout_ns * 1e-9:g} s without a newer '
                          'command: zero')
        if self.applied_ns is None or self.last is None:
            return False, 'none'
        w = self.last
        return False, (f'frame {w.frame}, force {list(w.force)} N, torque {list(w.torque)} '
                       f'N m since {self.applied_ns * 1e-9:.9g} s')
