"""The motor effort input of ``sim_node``: ``~/hinge_efforts``, validated, held, timed out.

A ``sensor_msgs/JointState`` on ``~/hinge_efforts`` carries motor torques [N m] by hinge
name: ``name[i]`` a hinge with a motor drive (``drive.type: motor``), ``effort[i]`` its
commanded torque (positions and velocities are ignored). Why JointState and not
``forward_command_controller``'s ``Float64MultiArray``: the names say which hinges a command
is for, so a controller of one motor does not have to know the others, and a command can not
be misread after a change of the structure. A commanded torque replaces the motor's time
function from the sim time it is taken (the next solver step) and is held until the next
command for that hinge (zero-order hold); the drive still saturates it at its ``limit`` and
its torque-speed line. Rejected with the reason, counted, nothing changes: a name that is not
a hinge, a hinge without a motor (a prescribed one takes angle commands, a spring none), a
NaN or infinite torque or one beyond ``MAX_EFFORT``, ``effort`` not one value per name.

``effort_timeout`` [s of sim time, 0 = never]: a hinge's effort held that long without a
newer one drops back to the drive's own time function, with a WARN diagnostic until the
next, as an actuator interface that loses its commands would.
"""

import dataclasses
import math

from flex_deploy_sim.errors import CommandError, short_repr
from flex_deploy_sim.ros import messages

#: The command kind of ``~/hinge_efforts`` (``outputs.COMMAND_TOPICS``).
EFFORT_KIND = 'effort'
#: Largest commanded torque [N m] (the scenario's torque range).
MAX_EFFORT = 1e12


def efforts_from_message(msg, model):
    """Return ``{hinge index: torque [N m]}`` of a JointState, or raise CommandError."""
    names = list(msg.name)
    efforts = list(msg.effort)
    if len(efforts) != len(names):
        raise CommandError(f'hinge_efforts: {len(names)} names but {len(efforts)} efforts '
                           f'(one effort per name)')
    index = {h.name: h.index for h in model.hinges}
    motors = [h.name for h in model.hinges if h.drive.has_motor]
    out = {}
    for name, value in zip(names, efforts):
        if name not in index:
            raise CommandError(f'hinge_efforts: {short_repr(name)} is not a hinge (hinges with '
                               f'a motor: {motors or "none"})')
        h = model.hinges[index[name]]
        if not h.drive.has_motor:
            how = ('its angle is prescribed: command it on hinge_targets'
                   if not h.drive.free else f'its drive is a {h.drive.kind} without a motor')
            raise CommandError(f'hinge_efforts: {name} takes no effort ({how}; hinges with a '
                               f'motor: {motors or "none"})')
        if not math.isfinite(value) or abs(value) > MAX_EFFORT:
            raise CommandError(f'hinge_efforts: effort {value!r} N m for {name} is not a finite '
                               f'number within [-{MAX_EFFORT:g}, {MAX_EFFORT:g}] N m')
        out[h.index] = float(value)
    return out


class EffortInput:
    """The held motor efforts of a node (module docstring).

    Attributes:
        applied_ns: per hinge index, the clock [ns] its held effort was applied at.
        timeouts: efforts dropped so far; timed_out: the hinges whose last effort was dropped.
    """

    def __init__(self, sim, timeout_s):
        self.sim = sim
        self.set_timeout(timeout_s)
        self.reset()

    def reset(self):
        """Forget the held efforts (the simulation's inputs were reset to none)."""
        self.applied_ns = {}
        self.timed_out = set()
        self.timeouts = 0

    def set_timeout(self, timeout_s):
        """Change ``effort_timeout`` [s of sim time]; 0 = never."""
        self.timeout_ns = messages.seconds_to_ns(timeout_s) if timeout_s > 0.0 else 0

    def _set(self, values):
        n = len(self.sim.model.hinges)
        held = list(self.sim.inputs.hinge_efforts or (None,) * n)
        for k, v in values.items():
            held[k] = v
        self.sim.set_inputs(dataclasses.replace(self.sim.inputs, hinge_efforts=tuple(held)))

    def apply(self, efforts, now_ns):
        """Hold ``efforts`` (``{hinge index: torque}``) from the clock ``now_ns`` on."""
        self._set(efforts)
        for k in efforts:
            self.applied_ns[k] = now_ns
            self.timed_out.discard(k)

    def expire(self, now_ns):
        """Drop the efforts older than the timeout at ``now_ns``; return the names dropped."""
        if self.timeout_ns <= 0:
            return []
        old = [k for k, t in self.applied_ns.items() if now_ns - t >= self.timeout_ns]
        if not old:
            return []
        self._set({k: None for k in old})
        for k in old:
            del self.applied_ns[k]
            self.timed_out.add(k)
        self.timeouts += len(old)
        return [self.sim.model.hinges[k].name for k in old]

    def status(self):
        """Return ``(warn, text)`` for the diagnostics: the held efforts or the timeouts."""
        hinges = self.sim.model.hinges
        held = self.sim.inputs.hinge_efforts or ()
        parts = [f'{hinges[k].name} {v:g} N m' for k, v in enumerate(held) if v is not None]
        if self.timed_out:
            names = ', '.join(sorted(hinges[k].name for k in self.timed_out))
            return True, (f'{names}: timed out after {self.timeout_ns * 1e-9:g} s without a '
                          f"newer command (back to the drive's own torque)")
        return False, ', '.join(parts) if parts else 'none'
