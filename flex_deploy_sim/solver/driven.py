"""Driven hinges: the free hinge angles as unknowns of the step's Newton system.

A hinge whose ``drive`` is not prescribed (``scenario.drives``) has its angle ``theta_k`` as an
unknown next to the free master dofs: ``z = (x, R, theta_free)``. Its rates follow from
the scheme as the nodes' do (Newmark for the end-point schemes, the midpoint relation for
the midpoint scheme), the slave maps take the iterate's angle, rate and acceleration, and
its equation is the virtual work of the node residuals along the hinge's motion::

    Q_k = a_N . sum_{p beyond k} (r_m,p + (x_p - x_root) x r_x,p) = tau_k(t, theta, theta_dot)

(``a_N`` the hinge axis in N; the nodes whose map turns with the hinge: the outer bar's
root in the elastic model, every node beyond the hinge in the rigid one). The drive's
torque acts on both sides of the hinge and so cancels from the master equations: the
structure's momentum is conserved by the schemes exactly as with prescribed hinges. The
end-point schemes hold the equation at ``t_n+1``, the midpoint scheme at the midpoint
(drive torque at ``theta_mid``, ``(theta_1 - theta_0) / dt``: the spring's work is exact).

The tangent is the prescribed one bordered by the hinges' rows and columns: the rows
analytic (``J_k^T K T`` plus the turn of the axis and the lever arms with the master), the
columns by forward differences of the residual in ``theta_k`` (one evaluation per free
hinge per factorisation; their 1e-6 relative error slows Newton only below that).

A latch (``drive.latch``) is an exact lock: the step in which the angle reaches the latch
is split at the instant it does (found by the secant rule on the substep, to 1e-11 rad),
the impact is perfectly plastic and instantaneous (``latch_impact``: the hinge's relative
rate drops to zero, every other generalised momentum is kept, so linear and angular
momentum are conserved and the energy lost is that of a plastic impact), the
accelerations are made consistent again and the hinge is prescribed at that angle from
then on. Why exact and not a stiff latch spring: a stiff spring makes the step resolve its
contact frequency, and its energy loss and latch-up load depend on an arbitrary stiffness.

Both solver paths take free hinges: the Python one here, and the compiled step
(``compiled.step_kernels.newton_step`` with its ``driven`` argument: the free angles in the
border of its bordered-band tangent, the same rows and columns), as with prescribed hinges
the default when numba is installed; test_driven.py holds them equal. The latch and the
consistent accelerations are computed here for both.
"""

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from flex_deploy_sim.fem import dynamics as dyn
from flex_deploy_sim.fem.observables import hinge_torques
from flex_deploy_sim.fem.rotations import cross
from flex_deploy_sim.solver.integrators import Stepper
from flex_deploy_sim.solver.linear import lu_solver
from flex_deploy_sim.solver.schemes import (midpoint_update, newmark_update,
                                            tangent_coefficients)
from flex_deploy_sim.solver.state import _freeze, initial_state, StepReport

# The angle step of the tangent's differenced hinge columns [rad] (forward differences).
FD_ANGLE = 1e-6
# The latch instant is found to this angle [rad], in at most LATCH_ITERATIONS solves.
LATCH_TOL = 1e-11
LATCH_ITERATIONS = 30


@dataclass(frozen=True)
class LatchEvent:
    """A hinge locking at its latch (``solver.driven``).

    Attributes:
        hinge: the hinge's index; name: its name.
        t: the instant it latched [s]; angle: its angle then [rad].
        rate: its relative rate just before [rad/s].
        energy_lost: the kinetic energy the plastic impact took [J].
    """

    hinge: int
    name: str
    t: float
    angle: float
    rate: float
    energy_lost: float


@dataclass(frozen=True)
class HingeState:
    """Every hinge's motion at one instant, and the driven hinges' running totals.

    Arrays of shape (n_hinges,): ``angle`` [rad], ``rate`` [rad/s], ``accel`` [rad/s^2],
    ``pseudo`` (generalized-alpha's pseudo-accelerations), ``torque`` (the drive's torque
    [N m]; a prescribed or latched hinge's from the reaction), ``dissipated`` (work of the
    damper, friction and stop damping, >= 0 [J]), ``motor_work`` (work the motor did [J]),
    ``impact_loss`` (kinetic energy taken by the latch [J]), ``peak_latched`` (largest
    ``|torque|`` since the latch [N m]). ``latched``: tuple of bool; ``events``: the
    ``LatchEvent`` of every latch so far.
    """

    angle: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    pseudo: np.ndarray
    torque: np.ndarray
    dissipated: np.ndarray
    motor_work: np.ndarray
    impact_loss: np.ndarray
    peak_latched: np.ndarray
    latched: tuple
    events: tuple = ()


@dataclass(frozen=True)
class _Fixed:
    """A constant hinge motion standing in for a schedule within one evaluation."""

    angle: float
    rate: float
    accel: float

    def evaluate(self, t):
        """Return ``(angle, rate, accel)`` at any ``t``."""
        return self.angle, self.rate, self.accel


def newmark_rate_slope(newmark, dt):
    """Return ``d theta_dot_1 / d theta_1`` of the end-point schemes (``c_V``)."""
    return tangent_coefficients(newmark, dt)[2]


def drive_energy(model, hinges):
    """Return the stored energy of every drive's spring and stops [J] at ``hinges``."""
    return float(sum(h.drive.potential(hinges.angle[h.index]) for h in model.hinges
                     if h.drive.free))


def _hinge_nodes(model, h):
    """Return the nodes whose map turns with hinge ``h`` (module docstring)."""
    if model.rigid:
        return np.asarray(h.outer_nodes)
    return np.array([h.outer_root])


class DrivenStepper(Stepper):
    """A ``Stepper`` whose free hinges' angles are unknowns (module docstring).

    Args:
        model, settings: as ``Stepper``; the model has at least one driven hinge.
    """

    takes_driven_hinges = True
    #: Build the tangent's hinge columns by differences of the residual (one evaluation per
    #: hinge) instead of from the physical tangent (``_columns``).
    differenced_columns = False

    def __init__(self, model, settings, compiled=None):
        super().__init__(model, settings, compiled=compiled)
        self._base_inc = self.inc_weights
        self.nodes = [_hinge_nodes(model, h) for h in model.hinges]
        idx = -np.ones(6 * model.n_nodes, dtype=int)
        idx[model.free_dofs] = np.arange(model.n_free)
        self._dof = idx.reshape(-1, 6)
        self._free = ()

    # -- the state ------------------------------------------------------------------------
    def initial_state(self, inputs, t0=0.0):
        """Return ``initial_state`` with the hinges' state and consistent accelerations."""
        s = initial_state(self.model, inputs, t0)
        th, th_d, th_dd = inputs.hinge_motion(t0)
        n = len(self.model.hinges)
        zeros = np.zeros(n)
        hs = HingeState(angle=np.array(th, float), rate=np.array(th_d, float),
                        accel=np.array(th_dd, float), pseudo=np.array(th_dd, float),
                        torque=zeros, dissipated=zeros, motor_work=zeros,
                        impact_loss=zeros, peak_latched=zeros, latched=(False,) * n)
        s = replace(s, hinges=hs)
        return self.consistent(s, inputs, rigid_modes=not self.model.rigid)

    def free_hinges(self, state):
        """Return the indices of the hinges whose angle is an unknown at ``state``."""
        hs = state.hinges
        return tuple(k for k in self.model.driven_hinges if not hs.latched[k])

    def _motion(self, s0, th_free, dt, inputs, t1):
        """Return every hinge's ``(angle, rate, accel, pseudo)`` at ``t1`` (arrays)."""
        hs = s0.hinges
        th, th_d, th_dd = (np.array(v, dtype=float) for v in inputs.hinge_motion(t1))
        ab = th_dd.copy()
        for k in self.model.driven_hinges:
            if hs.latched[k]:
                th[k], th_d[k], th_dd[k], ab[k] = hs.angle[k], 0.0, 0.0, 0.0
        for j, k in enumerate(self._free):
            dq = th_free[j] - hs.angle[k]
            if self.end_point:
                ab[k], th_d[k], th_dd[k] = newmark_update(dq, hs.rate[k], hs.pseudo[k],
                                                          hs.accel[k], dt, self.newmark)
            else:
                th_d[k], th_dd[k] = midpoint_update(dq, hs.rate[k], dt)
                ab[k] = th_dd[k]
            th[k] = th_free[j]
        return th, th_d, th_dd, ab

    @staticmethod
    def _fixed_inputs(inputs, th, th_d, th_dd):
        return replace(inputs, hinge_schedules=tuple(
            _Fixed(float(a), float(b), float(c)) for a, b, c in zip(th, th_d, th_dd)))

    def _drive_torques(self, s0, th, th_d, dt, inputs):
        """Return the free hinges' drive torques where the equations hold, and theirs parts.

        ``(tau, dissipative, motor)``, each (n_free_hinges,) [N m].
        """
        hs = s0.hinges
        if self.end_point:
            t, ang, rate = s0.t + dt, th, th_d
        else:
            t = s0.t + 0.5 * dt
            ang = 0.5 * (hs.angle + th)
            rate = (th - hs.angle) / dt
        efforts = getattr(inputs, 'hinge_efforts', ()) or ()
        out = np.zeros((3, len(self._free)))
        for j, k in enumerate(self._free):
            drv = self.model.hinges[k].drive
            cmd = efforts[k] if k < len(efforts) else None
            dis = drv.dissipative_torque(ang[k], rate[k])
            mot = drv.motor_torque(t, rate[k], cmd)
            out[:, j] = drv.conservative_torque(ang[k]) + dis + mot, dis, mot
        return out

    def _axis_and_arms(self, s0, d, k):
        """Return hinge k's axis in N and its nodes' lever arms where the equations hold."""
        h = self.model.hinges[k]
        p = h.outer_root
        R = d['R'][p] if self.end_point else dyn.mid_rotation(s0.R[p], d['R'][p])
        xa = d['x_arm']
        nodes = self.nodes[k]
        return R @ h.axis_S, xa[nodes] - xa[p], nodes

    def _generalised(self, s0, d):
        """Return ``Q_k`` of every free hinge from the node residuals (module docstring)."""
        out = np.zeros(len(self._free))
        for j, k in enumerate(self._free):
            a_N, arm, nodes = self._axis_and_arms(s0, d, k)
            out[j] = a_N @ (d['r_m'][nodes].sum(0) + cross(arm, d['r_x'][nodes]).sum(0))
        return out

    # -- the Newton pieces ----------------------------------------------------------------
    def _evaluate(self, s0, z, dt, inputs):
        x1m, R1m, th_free = z
        th, th_d, th_dd, ab = self._motion(s0, th_free, dt, inputs, s0.t + dt)
        ev = super()._evaluate(s0, (x1m, R1m), dt, self._fixed_inputs(inputs, th, th_d, th_dd))
        if not self._free:
            ev.data.update(th=th, th_d=th_d, th_dd=th_dd, th_ab=ab, tau=np.zeros((3, 0)))
            return ev
        d = ev.data
        d['z'] = z
        Q = self._generalised(s0, d)
        tau = self._drive_torques(s0, th, th_d, dt, inputs)
        r_h = (Q - tau[0]) / self.L
        d.update(th=th, th_d=th_d, th_dd=th_dd, th_ab=ab, tau=tau)
        scale = max(ev.scale, float(np.max(np.abs(Q))) / self.L,
                    float(np.max(np.abs(tau[0]))) / self.L)
        return type(ev)(r=np.concatenate([ev.r, r_h]), scale=scale, data=d,
                        at_floor=ev.at_floor, floor=ev.floor)

    def _tangent(self, s0, ev, dt, turned=False):
        n_h = len(self._free)
        if not n_h:
            return super()._tangent(s0, ev, dt, turned)
        model = self.model
        d = ev.data
        K, T = self._physical_tangent(s0, ev, dt, turned)
        KT = K @ T
        K_red = T.T @ KT
        if not isinstance(K_red, np.ndarray):
            K_red = K_red.toarray()
            KT = KT.toarray() if hasattr(KT, 'toarray') else KT
        n = model.n_free
        c_arm = 1.0 if self.end_point else 0.5
        rows = np.zeros((n_h, n + n_h))
        for j, k in enumerate(self._free):
            a_N, arm, nodes = self._axis_and_arms(s0, d, k)
            J = np.zeros((model.n_nodes, 6))
            J[nodes, :3] = cross(a_N[None, :], arm)
            J[nodes, 3:] = a_N
            rows[j, :n] = J.ravel() @ KT
            # The axis and the lever arms turn with the master of the hinge's nodes.
            r_x, r_m = d['r_x'][nodes], d['r_m'][nodes]
            geo = (cross(cross(a_N[None, :], arm), r_x) + cross(a_N[None, :], r_m)).sum(0)
            cols = self._dof[model.master[model.hinges[k].outer_root], 3:]
            keep = cols >= 0
            rows[j, cols[keep]] += c_arm * geo[keep]
        rows /= self.L
        if self.differenced_columns:
            cols = self._differenced_columns(s0, ev, dt)
        else:
            cols = self._columns(s0, ev, dt, K, T, c_arm)
        rows[:, n:] = cols[n:]
        out = np.vstack([np.hstack([self.res_weights[:, None] * K_red, cols[:n]]), rows])
        return out if out.shape[0] <= dyn.DENSE_MAX_DOFS else sp.csc_matrix(out)

    def _differenced_columns(self, s0, ev, dt):
        """Return the tangent's hinge columns by forward differences (n + n_h, n_h)."""
        x1m, R1m, th_free = ev.data['z']
        n_h = len(self._free)
        cols = np.zeros((ev.r.size, n_h))
        for j in range(n_h):
            e = np.zeros(n_h)
            e[j] = FD_ANGLE
            r_p = self._evaluate(s0, (x1m, R1m, th_free + e), dt, self._inputs).r
            cols[:, j] = (r_p - ev.r) / FD_ANGLE
        return cols

    def _columns(self, s0, ev, dt, K, T, c_arm):
        """Return the tangent's hinge columns (n + n_h, n_h), weighted as the residual.

        A hinge's increment moves the nodes beyond it by ``J_k`` (end geometry), so its
        column is ``T^T K J_k`` on the masters' rows and ``J_j^T K J_k`` on the hinges'
        (the physical tangent holds the inertia of the scheme's rates), plus the turn of
        the lever arms with the hinge (rigid model) and the drive's own derivative
        ``d tau / d theta_1`` (through the scheme's rate; by differences of the drive law,
        a scalar function).
        """
        model = self.model
        d = ev.data
        n, n_h, P = model.n_free, len(self._free), model.n_nodes
        J = np.zeros((6 * P, n_h))
        for j, k in enumerate(self._free):
            h = model.hinges[k]
            nodes = self.nodes[k]
            a_N = d['R'][h.outer_root] @ h.axis_S
            Jk = np.zeros((P, 6))
            Jk[nodes, :3] = cross(a_N[None, :], d['x'][nodes] - d['x'][h.outer_root])
            Jk[nodes, 3:] = a_N
            J[:, j] = Jk.ravel()
        KJ = K @ J
        cols = np.zeros((n + n_h, n_h))
        cols[:n] = self.res_weights[:, None] * (T.T @ KJ)
        cols[n:] = (J.T @ KJ) / self.L
        for j, k in enumerate(self._free):
            nodes = self.nodes[k]
            if model.rigid:
                # The masters' moments take arm x r_x: the arms turn with the hinge.
                dx = J.reshape(P, 6, n_h)[nodes, :3, j]
                geo = cross(dx, d['r_x'][nodes]).sum(0)
                mdofs = self._dof[model.master[nodes[0]], 3:]
                keep = mdofs >= 0
                cols[mdofs[keep], j] += c_arm * geo[keep] / self.L
                a_N, arm, _ = self._axis_and_arms(s0, d, k)
                cols[n + j, j] += c_arm * (a_N @ cross(cross(a_N[None, :], arm),
                                                       d['r_x'][nodes]).sum(0)) / self.L
            cols[n + j, j] -= self._drive_slope(s0, d, dt, k) / self.L
        return cols

    def _drive_slope(self, s0, d, dt, k):
        """Return ``d tau / d theta_1`` of hinge k's drive where its equation holds."""
        drv = self.model.hinges[k].drive
        hs = s0.hinges
        efforts = getattr(self._inputs, 'hinge_efforts', ()) or ()
        cmd = efforts[k] if k < len(efforts) else None
        th1, w1 = d['th'][k], d['th_d'][k]
        if self.end_point:
            t, dang, drate = s0.t + dt, 1.0, newmark_rate_slope(self.newmark, dt)
            ang, rate = th1, w1
        else:
            t, dang, drate = s0.t + 0.5 * dt, 0.5, 1.0 / dt
            ang, rate = 0.5 * (hs.angle[k] + th1), (th1 - hs.angle[k]) / dt
        h = 1e-7 * max(1.0, abs(ang))
        g = 1e-7 * max(1.0, abs(rate))
        t_a = (drv.torque(t, ang + h, rate, cmd) - drv.torque(t, ang - h, rate, cmd)) / (2 * h)
        t_r = (drv.torque(t, ang, rate + g, cmd) - drv.torque(t, ang, rate - g, cmd)) / (2 * g)
        return t_a * dang + t_r * drate

    def _apply(self, z, dz):
        n = self.model.n_free
        x, R = super()._apply(z[:2], dz[:n])
        return x, R, z[2] + dz[n:]

    def _predict(self, s0, dt):
        x, R = super()._predict(s0, dt)
        hs = s0.hinges
        f = list(self._free)
        # First order: a free hinge's acceleration may be that of the root node's own
        # rotary inertia (in the elastic model the drive turns that node first), far from
        # the step's mean.
        return x, R, hs.angle[f] + dt * hs.rate[f]

    def _distance(self, s0, z):
        base = super()._distance(s0, z[:2])
        f = list(self._free)
        return float(np.sqrt(base ** 2 + np.sum(((z[2] - s0.hinges.angle[f]) * self.L) ** 2)))

    def _try(self, s0, dt, inputs):
        free = self.free_hinges(s0)
        if free != self._free:
            # The kept tangent has the old set's size.
            self._factor = self._factor_dt = None
            self._free = free
        self.inc_weights = np.concatenate([self._base_inc, np.full(len(free), self.L)])
        self._inputs = inputs
        if not self.compiled:
            return super()._try(s0, dt, inputs)
        th, th_d, th_dd, _ = self._motion(s0, s0.hinges.angle[list(free)], dt, inputs,
                                          s0.t + dt)
        driven = self._driven_data(s0, dt, inputs, th, th_d, th_dd) if free else None
        fixed = self._fixed_inputs(inputs, th, th_d, th_dd)
        s, res = self.compiled_path.try_step(s0, dt, fixed, driven)
        if s is None:
            return None, res
        return self._with_hinges(s0, dt, s, self._hinge_outputs(driven, th, th_d, th_dd)), res

    def _driven_data(self, s0, dt, inputs, th, th_d, th_dd):
        """Return the compiled step's ``driven`` tuple (``step_kernels``, ``_drive_parts``)."""
        model = self.model
        hs = s0.hinges
        free = self._free
        n_h = len(free)
        in_hinge = np.zeros((model.n_nodes, n_h), dtype=bool)
        prm = np.zeros((n_h, 14))
        t = s0.t + dt if self.end_point else s0.t + 0.5 * dt
        efforts = getattr(inputs, 'hinge_efforts', ()) or ()
        for j, k in enumerate(free):
            in_hinge[self.nodes[k], j] = True
            drv = model.hinges[k].drive
            cmd = efforts[k] if k < len(efforts) else None
            prm[j] = (drv.stiffness, drv.free_angle, drv.damping, drv.friction_torque,
                      drv.friction_rate, drv.commanded_torque(t, cmd), drv.motor_limit,
                      drv.speed_limit,
                      float(drv.has_motor), float(drv.stops), drv.stop_stiffness,
                      drv.stop_damping, drv.limits[0], drv.limits[1])
        c = np.ascontiguousarray
        return (np.array(free, dtype=np.int64),
                c(np.array([hs.angle, hs.rate, hs.accel, hs.pseudo], dtype=float)),
                in_hinge, prm, c(np.array([th, th_d, th_dd], dtype=float)),
                np.zeros((7, n_h)))

    @staticmethod
    def _hinge_outputs(driven, th, th_d, th_dd):
        """Return the evaluation data of the hinges (``_new_state``) from a compiled step."""
        th, th_d, th_dd = th.copy(), th_d.copy(), th_dd.copy()
        ab = th_dd.copy()
        if driven is None:
            return dict(th=th, th_d=th_d, th_dd=th_dd, th_ab=ab, tau=np.zeros((3, 0)))
        out = driven[5]
        for j, k in enumerate(driven[0]):
            th[k], th_d[k], th_dd[k], ab[k] = out[0, j], out[1, j], out[2, j], out[3, j]
        return dict(th=th, th_d=th_d, th_dd=th_dd, th_ab=ab, tau=out[4:7].copy())

    def _new_state(self, s0, dt, d):
        return self._with_hinges(s0, dt, super()._new_state(s0, dt, d), d)

    def _with_hinges(self, s0, dt, s, d):
        """Return the step's end state ``s`` with the hinges' state (``d``: their motion)."""
        hs = s0.hinges
        n = len(self.model.hinges)
        # The reaction's torque of the prescribed and latched hinges (the free ones' is
        # their drive's).
        torque = (hinge_torques(self.model, s) if len(self._free) < n else np.zeros(n))
        dissipated = hs.dissipated.copy()
        motor = hs.motor_work.copy()
        tau = d['tau']
        for j, k in enumerate(self._free):
            dq = d['th'][k] - hs.angle[k]
            drv = self.model.hinges[k].drive
            torque[k] = tau[0, j]
            if self.end_point:
                # The trapezoidal rule in time on the powers (generalized-alpha's rates and
                # angle increments do not pair as the midpoint's do).
                dis0 = drv.dissipative_torque(hs.angle[k], hs.rate[k])
                efforts = getattr(self._inputs, 'hinge_efforts', ()) or ()
                cmd = efforts[k] if k < len(efforts) else None
                mot0 = drv.motor_torque(s0.t, hs.rate[k], cmd)
                w0, w1 = hs.rate[k], d['th_d'][k]
                dissipated[k] -= 0.5 * dt * (dis0 * w0 + tau[1, j] * w1)
                motor[k] += 0.5 * dt * (mot0 * w0 + tau[2, j] * w1)
            else:
                dissipated[k] -= tau[1, j] * dq
                motor[k] += tau[2, j] * dq
        peak = hs.peak_latched.copy()
        for k in range(n):
            if hs.latched[k]:
                peak[k] = max(peak[k], abs(torque[k]))
        new = replace(hs, angle=d['th'], rate=d['th_d'], accel=d['th_dd'], pseudo=d['th_ab'],
                      torque=torque, dissipated=dissipated, motor_work=motor, peak_latched=peak)
        _freeze(new.angle, new.rate, new.accel, new.pseudo, new.torque, new.dissipated,
                new.motor_work, new.peak_latched)
        return replace(s, hinges=new)

    # -- the step with its latches ------------------------------------------------------------
    def step(self, state, dt, inputs):
        """Advance ``state`` by ``dt`` as ``Stepper.step``, splitting the step at a latch."""
        s1, rep = super().step(state, dt, inputs)
        if s1 is None:
            return s1, rep
        k, frac = self._first_latch(state, s1)
        if k is None:
            return s1, rep
        s_c, h, its = self._to_latch(state, s1, dt, inputs, k, frac)
        if s_c is None:
            return None, StepReport(False, state.t, dt, rep.iterations + its, rep.step_cuts,
                                    rep.residual_norms, 'the step to the latch failed')
        s_c = self.consistent(self.latch_impact(s_c, k), inputs)
        rest = dt - h
        s2, rep2 = (s_c, None) if rest <= 1e-9 * dt else self.step(s_c, rest, inputs)
        if s2 is None:
            return None, rep2
        s2 = replace(s2, t=state.t + dt, step_index=state.step_index + 1, dt_last=dt,
                     previous=None)
        its = rep.iterations + its + (rep2.iterations if rep2 else 0)
        return s2, StepReport(True, state.t, dt, its, rep.step_cuts, rep.residual_norms,
                              at_floor=rep.at_floor)

    def _first_latch(self, s0, s1):
        """Return ``(hinge, fraction)`` of the first latch reached in the step, or None's."""
        best = (None, 2.0)
        for k in self.free_hinges(s0):
            lt = self.model.hinges[k].drive.latch
            if lt is None:
                continue
            a0, a1 = s0.hinges.angle[k], s1.hinges.angle[k]
            if (a0 - lt) * (a1 - lt) <= 0.0 and a0 != lt:
                frac = (lt - a0) / (a1 - a0)
                if frac < best[1]:
                    best = (k, frac)
        return best if best[0] is not None else (None, None)

    def _to_latch(self, s0, s1, dt, inputs, k, frac):
        """Return ``(state, h, iterations)``: the step from ``s0`` that ends at hinge k's latch.

        The regula falsi on ``h`` in ``(0, dt]`` with the Illinois rule, from the bracket
        ``[0, dt]`` (``g(h) = angle(h) - latch``).
        """
        lt = self.model.hinges[k].drive.latch
        lo, g_lo = 0.0, s0.hinges.angle[k] - lt
        hi, g_hi = dt, s1.hinges.angle[k] - lt
        best, its, side = s1, 0, 0
        h = dt
        for _ in range(LATCH_ITERATIONS):
            if abs(g_hi) <= LATCH_TOL and best is not None:
                break
            h = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
            h = min(max(h, 1e-9 * dt), dt)
            s, rep = Stepper.step(self, s0, h, inputs)
            its += rep.iterations
            if s is None:
                return None, h, its
            g = s.hinges.angle[k] - lt
            best = s
            if abs(g) <= LATCH_TOL:
                return s, h, its
            if g * g_lo > 0.0:
                lo, g_lo = h, g
                if side == -1:
                    g_hi *= 0.5
                side = -1
            else:
                hi, g_hi = h, g
                if side == 1:
                    g_lo *= 0.5
                side = 1
        return best, h, its

    # -- the impact and the consistent accelerations --------------------------------------------
    def _rigid_maps(self, s, free):
        """Return ``(M, G)``: the mass matrix and the map of the structure moving rigidly.

        The columns: the hub's free dofs turning and moving every node with it, and each
        hinge of ``free`` turning every node beyond it about its axis (``consistent``).
        """
        model = self.model
        M = dyn.physical_tangent(model, s.x, s.R, 0.0, 1.0)
        M = M.toarray() if hasattr(M, 'toarray') else M
        P = model.n_nodes
        cols = []
        hub = self._dof[0]
        for c in range(3):
            if hub[c] >= 0:
                g = np.zeros((P, 6))
                g[:, c] = 1.0
                cols.append(g.ravel())
        for c in range(3):
            if hub[3 + c] >= 0:
                e = np.eye(3)[c]
                g = np.zeros((P, 6))
                g[:, :3] = cross(e[None, :], s.x - s.x[0])
                g[:, 3:] = e
                cols.append(g.ravel())
        for k in free:
            h = model.hinges[k]
            nodes = np.asarray(h.outer_nodes)
            a_N = s.R[h.outer_root] @ h.axis_S
            g = np.zeros((P, 6))
            g[nodes, :3] = cross(a_N[None, :], s.x[nodes] - s.x[h.outer_root])
            g[nodes, 3:] = a_N
            cols.append(g.ravel())
        return M, np.column_stack(cols) if cols else np.zeros((6 * P, 0))

    def _velocity_maps(self, s, free):
        """Return ``(M, G, J)``: the mass matrix, the velocity map and the hinges' columns.

        ``M`` (6P, 6P); ``G`` (6P, n_free + len(free)): the free masters' map T and the
        hinges ``free``'s columns ``J`` (6P, len(free)).
        """
        model = self.model
        M = dyn.physical_tangent(model, s.x, s.R, 0.0, 1.0)
        M = M.toarray() if hasattr(M, 'toarray') else M
        T = dyn.map_matrix(model, s.x - s.x[model.master])
        T = T.toarray() if hasattr(T, 'toarray') else T
        J = np.zeros((6 * model.n_nodes, len(free)))
        for j, k in enumerate(free):
            h = model.hinges[k]
            nodes = self.nodes[k]
            a_N = s.R[h.outer_root] @ h.axis_S
            Jk = np.zeros((model.n_nodes, 6))
            Jk[nodes, :3] = cross(a_N[None, :], s.x[nodes] - s.x[h.outer_root])
            Jk[nodes, 3:] = a_N
            J[:, j] = Jk.ravel()
        return M, np.hstack([T, J]), J

    def latch_impact(self, s, k):
        """Return ``s`` with hinge k locked by a perfectly plastic impact (module docstring).

        ``G^T M G du = G^T M J_k rate_k`` over every other free coordinate (the free master
        dofs and the other free hinges), ``V+ = V- + G du - J_k rate_k``.
        """
        model = self.model
        hs = s.hinges
        others = tuple(j for j in self.free_hinges(s) if j != k)
        M, G, J_o = self._velocity_maps(s, others)
        _, _, J_k = self._velocity_maps(s, (k,))
        V = np.hstack([s.v, np.einsum('pij,pj->pi', s.R, s.W)]).ravel()
        rate = float(hs.rate[k])
        A = G.T @ M @ G
        du = np.linalg.solve(A, G.T @ (M @ J_k[:, 0])) * rate if A.size else np.zeros(0)
        V_new = V + G @ du - J_k[:, 0] * rate
        lost = 0.5 * float(V @ M @ V - V_new @ M @ V_new)
        Vn = V_new.reshape(-1, 6)
        v = Vn[:, :3].copy()
        W = np.einsum('pji,pj->pi', s.R, Vn[:, 3:])
        rates = hs.rate.copy()
        for j, o in enumerate(others):
            rates[o] += du[model.n_free + j]
        rates[k] = 0.0
        latched = tuple(True if i == k else b for i, b in enumerate(hs.latched))
        loss = hs.impact_loss.copy()
        loss[k] += lost
        event = LatchEvent(hinge=k, name=model.hinges[k].name, t=float(s.t),
                           angle=float(hs.angle[k]), rate=rate, energy_lost=lost)
        new = replace(hs, rate=rates, latched=latched, impact_loss=loss,
                      events=hs.events + (event,))
        _freeze(v, W, new.rate, new.impact_loss)
        return replace(s, v=v, W=W, hinges=new, previous=None)

    def consistent(self, s, inputs, rigid_modes=False):
        """Return ``s`` with accelerations that satisfy the equations of motion at ``s.t``.

        Unknowns: the free masters' accelerations and the free hinges'; the equations are
        linear in them with the generalised mass matrix ``G^T M G``.

        ``rigid_modes``: the elastic model's start. There the instantaneous response to a
        drive's step in torque is the outer bar's root node's alone (its small rotary
        inertia: some 1e5 rad/s^2 for a few hundred N m, a local mode far above what the
        step resolves), and the schemes started from it take a rate of hundreds of rad/s
        in their first step. Instead the acceleration imbalance is projected on the
        structure moving rigidly (``_rigid_maps``: the hub and each free hinge turning
        everything beyond it), the response the step resolves.
        """
        model = self.model
        free = self.free_hinges(s)
        hs = s.hinges
        th, th_d, th_dd = (np.array(v, dtype=float) for v in inputs.hinge_motion(s.t))
        for k in model.driven_hinges:
            th[k], th_d[k], th_dd[k] = hs.angle[k], hs.rate[k], hs.accel[k]
            if hs.latched[k]:
                th_d[k], th_dd[k] = 0.0, 0.0
        fixed = self._fixed_inputs(inputs, th, th_d, th_dd)
        maps = dyn.slave_maps(model, fixed, s.t)
        x, R, v, W, a, A, arm = dyn.physical_kinematics(model, maps, s.x, s.R, s.v, s.W,
                                                        s.a, s.A)
        f_in, m_in = dyn.inertia_trapezoidal(model, R, W, a, A)
        f_int, m_int, _ = dyn.internal_forces(model, x, R)
        f_ext, m_ext = dyn.external_loads(model, s.t, x, R, inputs)
        r_x, r_m = f_in + f_int - f_ext, m_in + m_int - m_ext
        if rigid_modes:
            M, G = self._rigid_maps(replace(s, x=x, R=R), free)
        else:
            M, G, _ = self._velocity_maps(replace(s, x=x, R=R), free)
        r = np.hstack([r_x, r_m]).ravel()
        rhs = G.T @ r
        n = G.shape[1] - len(free)
        efforts = getattr(inputs, 'hinge_efforts', ()) or ()
        for j, k in enumerate(free):
            cmd = efforts[k] if k < len(efforts) else None
            rhs[n + j] -= model.hinges[k].drive.torque(s.t, th[k], th_d[k], cmd)
        if rhs.size:
            sol = -lu_solver(G.T @ M @ G)(rhs)
            dV = (G @ sol).reshape(-1, 6)
            a = a + dV[:, :3]
            A = A + np.einsum('pji,pj->pi', R, dV[:, 3:])
            for j, k in enumerate(free):
                th_dd[k] += sol[n + j]
        accel = hs.accel.copy()
        for k in model.driven_hinges:
            accel[k] = th_dd[k]
        new = replace(hs, rate=np.array(th_d), accel=accel, pseudo=accel.copy())
        _freeze(a, A, new.rate, new.accel, new.pseudo)
        return replace(s, x=x, R=R, v=v, W=W, a=a, A=A, pseudo=None, hinges=new)
