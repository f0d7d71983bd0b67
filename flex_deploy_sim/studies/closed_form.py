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
