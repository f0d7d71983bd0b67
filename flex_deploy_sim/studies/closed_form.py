"""The rigid Case 1 closed form (CASES.md, Part II Case 1): hub angle from the hinge angle.

With the hub centre fixed, rigid bars and zero angular momentum, the hub angle ``psi``
depends on the hinge angle ``theta`` alone (all hinges open together, the accordion fold of
CASES.md). For two bars of mass ``m`` and length ``l`` each, CASES.md gives

    dpsi/dtheta = -(1/3 - cos(theta)/2) / (I_hub/(m l^2) + 5/3 - cos(theta))

(:func:`two_bar_rate`); for any number of bars :func:`chain_rate` derives it from first
principles (the chain's angular momentum about the hub centre, linear in the hub rate and
the hinge rate, set to zero). :func:`hub_angle` integrates it from 0 to ``theta`` (Gauss-
Legendre, exact to round-off for this smooth integrand), and :func:`hub_angle_history` maps
it to time through a scenario's hinge schedule ``theta(t)`` (the closed form holds for any
schedule, the cycloidal default and the report's printed form alike).

The section rotary inertia of the bars is not in the closed form; in the bundled cases it
adds ``rho I_z l`` (about 4 kg m^2 per bar) to rod inertias of about 1e6 kg m^2 and moves
the hub angle by less than 1e-6 rad.
"""

import numpy as np

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(48)


def two_bar_rate(theta, I_hub, m, length):
    """Return dpsi/dtheta of the rigid two-bar chain (CASES.md's printed form), like ``theta``.

    ``theta`` [rad] (scalar or array), ``I_hub`` [kg m^2], ``m`` [kg] and ``length`` [m] per
    bar.
    """
    c = np.cos(theta)
    return -(1.0 / 3.0 - c / 2.0) / (I_hub / (m * length * length) + 5.0 / 3.0 - c)


def chain_momentum(n_bars, I_hub, m, length, theta, psi_dot, theta_dot):
    """Return the angular momentum about the hub centre of the rigid chain [kg m^2/s].

    ``n_bars`` uniform rods of mass ``m`` and length ``length`` in the accordion fold (bar 1
    along the hub's x axis from its centre; hinge k opens by ``theta`` with alternating
    sense, so bar k's direction relative to the hub is 0, pi + theta, 0, pi + theta, ...),
    the hub turning at ``psi_dot``, every hinge at ``theta_dot`` [rad/s]. A rod with root
    ``c``, direction angle ``phi`` and rate ``phi_dot`` contributes
    ``m [c x c_dot + (l/2)(c x e_perp phi_dot + e x c_dot) + l^2/3 phi_dot]``.
    ``theta`` may be an array (any shape); the result has its shape.
    """
    theta = np.asarray(theta, dtype=float)
    H = I_hub * psi_dot * np.ones_like(theta)
    cx = np.zeros_like(theta)
    cy = np.zeros_like(theta)
    vx = np.zeros_like(theta)
    vy = np.zeros_like(theta)
    for k in range(n_bars):
        odd = k % 2 == 1
        phi = np.pi + theta if odd else np.zeros_like(theta)
        phi_dot = psi_dot + (theta_dot if odd else 0.0)
        ex, ey = np.cos(phi), np.sin(phi)
        px, py = -ey, ex
        H = H + m * ((cx * vy - cy * vx)
                     + 0.5 * length * ((cx * py - cy * px) * phi_dot + (ex * vy - ey * vx))
                     + length * length / 3.0 * phi_dot)
        vx = vx + length * phi_dot * px
        vy = vy + length * phi_dot * py
        cx = cx + length * ex
        cy = cy + length * ey
    return H


def chain_rate(n_bars, I_hub, m, length, theta):
    """Return dpsi/dtheta of the rigid chain from zero angular momentum, like ``theta``."""
    a = chain_momentum(n_bars, I_hub, m, length, theta, 1.0, 0.0)
    b = chain_momentum(n_bars, I_hub, m, length, theta, 0.0, 1.0)
    return -b / a


def hub_angle(n_bars, I_hub, m, length, theta):
    """Return ``psi(theta) = int_0^theta dpsi/dtheta`` [rad], like ``theta`` [rad]."""
    theta = np.asarray(theta, dtype=float)
    half = 0.5 * theta[..., None]
    nodes = half * (_NODES + 1.0)
    return np.sum(_WEIGHTS * half * chain_rate(n_bars, I_hub, m, length, nodes), axis=-1)


def case1_parameters(scenario):
    """Return ``(n_bars, I_hub, m, length)`` of a Case 1 scenario (hub z inertia, bar 1's)."""
    bar = scenario.bars[0]
    return (len(scenario.bars), float(scenario.hub.inertia_B[2, 2]),
            bar.section.rho_A * bar.length, bar.length)


def hub_angle_history(scenario, t):
    """Return the closed-form rigid hub angle [rad] at times ``t`` (1-D array) [s].

    ``theta(t)`` is the schedule of the scenario's hinge 1 (all hinges of the bundled cases
    share it); the closed form holds only for a Case 1 structure (hub centre fixed, at rest).
    """
    n_bars, I_hub, m, length = case1_parameters(scenario)
    schedule = scenario.bars[1].connection.schedule
    theta = np.array([schedule.evaluate(float(x))[0] for x in t])
    return hub_angle(n_bars, I_hub, m, length, theta)


# -- trees -------------------------------------------------------------------------------------
# A planar tree of rigid rods on a hub whose centre is fixed: every bar in the hub's x-y plane
# and every hinge axis along the hub's z axis (the wings, booms and masts of the bundled tree
# scenarios). The hub angle psi obeys zero angular momentum about the hub centre,
# ``H = a(theta) psi_dot + H(0, theta_dot; theta) = 0``, with every hinge on its own schedule,
# so psi(t) is a quadrature in time (composite Gauss-Legendre between the schedules' start and
# end times). An implementation of its own (2-D rods, from the scenario's numbers), not the
# model's kinematics: the check of the rigid model's tree it is used for.

def _planar_bars(scenario):
    """Return the rods of a planar tree as dicts, or raise ValueError saying why not."""
    from flex_deploy_sim.scenario.loader import Hinge
    bars = []
    for k, bar in enumerate(scenario.bars):
        c = bar.connection
        rod = {'m': bar.section.rho_A * bar.length, 'l': bar.length, 'parent': -1,
               's': 0.0, 'point': np.zeros(2), 'phi0': 0.0, 'sign': 0.0, 'offset': 0.0,
               'schedule': None}
        if isinstance(c, Hinge):
            if abs(abs(c.axis[2]) - 1.0) > 1e-12:
                raise ValueError(f'bars[{k}]: hinge axis {c.axis.tolist()} is not along z')
            rod.update(sign=float(np.sign(c.axis[2])), offset=c.offset, schedule=c.schedule)
            if c.on_hub:
                direction = c.dcm_BS[:, 0]
                rod.update(point=np.asarray(c.point_B[:2], float),
                           phi0=float(np.arctan2(direction[1], direction[0])))
                _planar_point(k, c.point_B, direction)
            else:
                parent = scenario.bars[c.parent_index]
                rod.update(parent=c.parent_index,
                           s=parent.length * c.node / (parent.n_nodes - 1))
        else:
            direction = c.dcm_BS[:, 0]
            _planar_point(k, c.point_B, direction)
            rod.update(point=np.asarray(c.point_B[:2], float),
                       phi0=float(np.arctan2(direction[1], direction[0])))
        bars.append(rod)
    return bars


def _planar_point(k, point, direction):
    if abs(point[2]) > 1e-12 or abs(direction[2]) > 1e-12:
        raise ValueError(f'bars[{k}]: root point {point.tolist()} or direction '
                         f'{direction.tolist()} is out of the hub x-y plane')


def tree_momentum(bars, I_hub, t, psi_dot, rates_on):
    """Angular momentum [kg m^2/s] about the hub centre at ``t`` [s] with the hub at ``psi = 0``.

    ``psi_dot`` [rad/s]: the hub rate; ``rates_on``: whether the hinges turn at their
    schedules' rates (else they are held). A rod with root ``c``, direction angle ``phi`` and
    inertial rates ``c_dot``, ``phi_dot`` contributes
    ``m [c x c_dot + (l/2)(c x e_perp phi_dot + e x c_dot) + l^2/3 phi_dot]``.
    """
    H = I_hub * psi_dot
    kin = []
    for rod in bars:
        beta, beta_dot = 0.0, 0.0
        if rod['schedule'] is not None:
            th, th_d, _ = rod['schedule'].evaluate(t)
            beta = rod['sign'] * (rod['offset'] + th)
            beta_dot = rod['sign'] * th_d if rates_on else 0.0
        if rod['parent'] < 0:
            c = rod['point']
            c_dot = psi_dot * np.array([-c[1], c[0]])
            phi, phi_dot = rod['phi0'] + beta, psi_dot + beta_dot
        else:
            cp, cp_dot, phip, phip_dot = kin[rod['parent']]
            ep = np.array([np.cos(phip), np.sin(phip)])
            c = cp + rod['s'] * ep
            c_dot = cp_dot + rod['s'] * phip_dot * np.array([-ep[1], ep[0]])
            phi, phi_dot = phip + beta, phip_dot + beta_dot
        kin.append((c, c_dot, phi, phi_dot))
        e = np.array([np.cos(phi), np.sin(phi)])
        ep = np.array([-e[1], e[0]])
        m, length = rod['m'], rod['l']
        H += m * (_cross2(c, c_dot) + 0.5 * length * (_cross2(c, ep) * phi_dot
                                                      + _cross2(e, c_dot))
                  + length * length / 3.0 * phi_dot)
    return H


def _cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def tree_hub_angle_history(scenario, t, panels_per_second=2.0):
    """Return the rigid tree's hub angle [rad] at the times ``t`` (1-D, increasing) [s].

    For a hub whose centre is fixed, turning freely from zero momentum, with a planar tree
    (``_planar_bars``; ValueError otherwise). ``psi_dot = -H(0, theta_dot) / H(1, 0)``,
    integrated by 8-point Gauss-Legendre on panels of at most ``1 / panels_per_second`` s
    that break at every schedule's start and end (the rates' kinks).
    """
    bars = _planar_bars(scenario)
    I_hub = float(scenario.hub.inertia_B[2, 2])
    t = np.asarray(t, dtype=float)
    breaks = {0.0, float(t[-1])}
    for rod in bars:
        d = rod['schedule'].to_dict() if rod['schedule'] is not None else {}
        for key in ('start',):
            if key in d:
                breaks.add(float(d[key]))
                if 'duration' in d:
                    breaks.add(float(d[key] + d['duration']))
    nodes, weights = np.polynomial.legendre.leggauss(8)

    def rate(x):
        driven = tree_momentum(bars, I_hub, x, 0.0, True)
        return -driven / tree_momentum(bars, I_hub, x, 1.0, False)

    def integral(a, b):
        if b <= a:
            return 0.0
        pts = sorted(v for v in breaks if a < v < b)
        edges = [a] + pts + [b]
        total = 0.0
        for lo, hi in zip(edges[:-1], edges[1:]):
            n = max(1, int(np.ceil((hi - lo) * panels_per_second)))
            for i in range(n):
                x0 = lo + (hi - lo) * i / n
                x1 = lo + (hi - lo) * (i + 1) / n
                half = 0.5 * (x1 - x0)
                total += half * sum(w * rate(x0 + half * (z + 1.0))
                                    for z, w in zip(nodes, weights))
        return total

    out = np.zeros(t.size)
    prev_t, acc = 0.0, 0.0
    for i, ti in enumerate(t):
        acc += integral(prev_t, float(ti))
        out[i] = acc
        prev_t = float(ti)
    return out
