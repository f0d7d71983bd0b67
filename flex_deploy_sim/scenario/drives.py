"""Hinge drives: what turns a hinge whose angle is not prescribed.

A hinge's ``drive`` (scenario key ``bars[k].connection.drive``) is ``prescribed`` (the
default: the schedule gives the angle, the reaction gives the motor torque) or a free hinge
whose angle is an unknown of the step's Newton system, turned by the sum of

- a torsional spring ``-k (theta - theta_free)`` [N m] (``stiffness`` k [N m/rad] about
  ``free_angle`` theta_free [rad]; the preload at the initial angle follows from them);
- a viscous damper ``-c theta_dot`` (``damping`` c [N m s/rad]);
- regularised Coulomb friction ``-T_f tanh(theta_dot / w_f)`` (``friction.torque`` T_f
  [N m], ``friction.rate`` w_f [rad/s]: the rate below which it grows linearly);
- a motor ``tau_m(t)`` [N m] (``motor.scale`` [N m] times the load time function
  ``motor.torque`` (default: constant 1); or the torque a node command holds), saturated at
  ``motor.limit`` [N m] and, with ``motor.speed_limit`` w_max [rad/s], the torque-speed line
  of a DC motor: in the direction of motion it delivers ``tau_m (1 - |theta_dot| / w_max)``,
  nothing at and beyond w_max;
- hard stops at the hinge's ``limits`` (``stops``): a stiff, damped one-sided contact,
  ``-k_s p - c_s theta_dot`` while the angle is beyond a limit by ``p`` (and only while that
  pushes the hinge back: the contact never pulls);
- a latch (``latch`` [rad]): when the angle reaches it, the hinge locks for good, exactly:
  an instantaneous perfectly plastic impact (the relative rate is set to zero, every other
  generalised momentum kept, so the structure's momentum is conserved) and the hinge is
  prescribed at that angle from then on (``solver.driven``).

The torque acts on the outer body about the hinge axis and its reaction on the inner one.
"""

from dataclasses import dataclass
import math
from typing import Optional

DRIVE_TYPES = ('prescribed', 'spring', 'motor')


@dataclass(frozen=True)
class Drive:
    """A hinge's drive (module docstring); all torques about the hinge axis on the outer bar.

    Attributes:
        kind: one of ``DRIVE_TYPES``.
        stiffness [N m/rad], free_angle [rad]: the torsional spring (0: none).
        damping [N m s/rad]: the viscous damper (0: none).
        friction_torque [N m], friction_rate [rad/s]: regularised Coulomb friction (0: none).
        motor_function: the motor's time function (``evaluate(t)[0]``, dimensionless) or
            None; motor_scale [N m]: its factor; motor_limit [N m] (inf: none);
            speed_limit [rad/s] (inf: none).
        stops: hard stops at ``limits``; stop_stiffness [N m/rad], stop_damping
            [N m s/rad]; limits (lower, upper) [rad].
        latch: the latch angle [rad] or None.
    """

    kind: str = 'prescribed'
    stiffness: float = 0.0
    free_angle: float = 0.0
    damping: float = 0.0
    friction_torque: float = 0.0
    friction_rate: float = 1e-3
    motor_function: object = None
    motor_scale: float = 0.0
    motor_limit: float = math.inf
    speed_limit: float = math.inf
    stops: bool = False
    stop_stiffness: float = 0.0
    stop_damping: float = 0.0
    limits: tuple = (-math.inf, math.inf)
    latch: Optional[float] = None

    @property
    def free(self):
        """Whether the hinge's angle is an unknown (not prescribed)."""
        return self.kind != 'prescribed'

    @property
    def has_motor(self):
        """Whether the drive has a motor (a time function, or commands from the node)."""
        return self.kind == 'motor'

    def commanded_torque(self, t, command=None):
        """Return the motor's torque [N m] before its limits: the command, else the profile."""
        if command is not None:
            return float(command)
        if self.motor_function is not None:
            return self.motor_scale * self.motor_function.evaluate(t)[0]
        return self.motor_scale

    def motor_torque(self, t, rate, command=None):
        """Return the motor's torque [N m] at ``t`` [s] turning at ``rate`` [rad/s].

        ``command``: a commanded torque [N m] that replaces the time function, or None.
        """
        if not self.has_motor:
            return 0.0
        tau = self.commanded_torque(t, command)
        tau = min(max(tau, -self.motor_limit), self.motor_limit)
        if math.isfinite(self.speed_limit) and tau * rate > 0.0:
            tau *= max(0.0, 1.0 - abs(rate) / self.speed_limit)
        return tau

    def _push(self, angle):
        """Return the stops' elastic torque [N m] at ``angle`` (0 within the limits)."""
        if not self.stops:
            return 0.0
        low, high = self.limits
        if angle > high:
            return -self.stop_stiffness * (angle - high)
        if angle < low:
            return -self.stop_stiffness * (angle - low)
        return 0.0

    def conservative_torque(self, angle):
        """Return the spring's and the stops' elastic torque [N m] at ``angle`` [rad]."""
        return -self.stiffness * (angle - self.free_angle) + self._push(angle)

    def dissipative_torque(self, angle, rate):
        """Return the damper's, the friction's and the stops' damping torque [N m].

        A stop's contact torque is ``push - c_s theta_dot`` limited to the sign of its push
        (the contact never pulls); its damping share is that minus the push.
        """
        tau = -self.damping * rate
        if self.friction_torque > 0.0:
            tau -= self.friction_torque * math.tanh(rate / self.friction_rate)
        push = self._push(angle)
        if push < 0.0:
            tau += min(0.0, push - self.stop_damping * rate) - push
        elif push > 0.0:
            tau += max(0.0, push - self.stop_damping * rate) - push
        return tau

    def torque(self, t, angle, rate, command=None):
        """Return the drive's whole torque [N m] on the outer bar about the axis."""
        return (self.conservative_torque(angle) + self.dissipative_torque(angle, rate)
                + self.motor_torque(t, rate, command))

    def potential(self, angle):
        """Return the spring's and the stops' stored energy [J] at ``angle`` [rad]."""
        e = 0.5 * self.stiffness * (angle - self.free_angle) ** 2
        if self.stops:
            low, high = self.limits
            p = max(angle - high, 0.0) + min(angle - low, 0.0)
            e += 0.5 * self.stop_stiffness * p * p
        return e

    def to_dict(self):
        """Return the scenario mapping of this drive."""
        out = {'type': self.kind}
        if not self.free:
            return out
        if self.stiffness:
            out.update(stiffness=self.stiffness, free_angle=self.free_angle)
        if self.damping:
            out['damping'] = self.damping
        if self.friction_torque:
            out['friction'] = {'torque': self.friction_torque, 'rate': self.friction_rate}
        if self.has_motor:
            motor = {'scale': self.motor_scale}
            if self.motor_function is not None:
                motor['torque'] = self.motor_function.to_dict()
            if math.isfinite(self.motor_limit):
                motor['limit'] = self.motor_limit
            if math.isfinite(self.speed_limit):
                motor['speed_limit'] = self.speed_limit
            out['motor'] = motor
        if self.stops:
            out['stops'] = {'stiffness': self.stop_stiffness, 'damping': self.stop_damping}
        if self.latch is not None:
            out['latch'] = self.latch
        return out


PRESCRIBED = Drive()
"""The drive of a hinge without a ``drive`` key: its schedule prescribes the angle."""
