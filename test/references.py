"""Analytic and published reference values for the verification tests, kept in one place.

Each entry names its source. Lengths, forces and stiffnesses are in consistent units.
"""

import numpy as np

from flex_deploy_sim.studies import closed_form

# Inextensible elastica: cantilever under a dead transverse tip load P (CASES.md,
# "Verification problems"; the classical elliptic-integral solution, e.g. Mattiasson 1981,
# IJNME 17). Keys: P L^2 / EI. Values: (vertical tip deflection / L,
# horizontal tip shortening / L).
ELASTICA_TIP = {
    1.0: (0.30172, 0.05643),
    2.0: (0.49346, 0.16064),
    3.0: (0.60325, 0.25442),
    5.0: (0.71379, 0.38763),
    10.0: (0.81061, 0.55500),
}

# Clamped-free Euler-Bernoulli beam: roots beta L of cos(bL) cosh(bL) = -1 (CASES.md).
BETA_L_CLAMPED_FREE = (1.87510, 4.69409, 7.85476)

# Bathe & Bolourchi (1979) 45-degree bend: arc radius 100, angle 45 degrees, unit square
# section, E = 1e7, G = 5e6, tip load P along z (CASES.md). Published tip positions, keyed by
# source and P, in the published coordinates, whose initial tip is (29.29, 70.71, 0): the
# root tangent along +y and the arc turning towards +x. CASES.md states the initial tip as
# (70.71, 29.29, 0) (root tangent along +x); the published values are read in that frame by
# swapping x and y (a mirror through the plane x = y, under which the problem with its
# symmetric section is invariant), see bathe_bolourchi_tip().
BATHE_BOLOURCHI = {
    'radius': 100.0,
    'angle': np.pi / 4.0,
    'E': 1e7,
    'G': 5e6,
    'A': 1.0,
    'I': 1.0 / 12.0,
    'tip': {
        ('Simo & Vu-Quoc 1986', 300.0): (22.33, 58.84, 40.08),
        ('Simo & Vu-Quoc 1986', 600.0): (15.79, 47.23, 53.37),
        ('Bathe & Bolourchi 1979', 300.0): (22.5, 59.2, 39.5),
        ('Bathe & Bolourchi 1979', 600.0): (15.9, 47.2, 53.4),
    },
}

# Saint-Venant torsion constant of a unit square, J = 0.1406 a^4 (Timoshenko & Goodier,
# Theory of Elasticity, section 109), and the polar moment I_2 + I_3 = 1/6.
J_SQUARE_SAINT_VENANT = 0.1406
J_SQUARE_POLAR = 1.0 / 6.0


def bathe_bolourchi_tip(source, P):
    """Return the published tip position (3,) read in the frame of CASES.md (x, y swapped)."""
    x, y, z = BATHE_BOLOURCHI['tip'][(source, float(P))]
    return np.array([y, x, z])


def timoshenko_tip_flexibility(L, EI, kGA):
    """Return the tip deflection per unit tip load of a Timoshenko cantilever [m/N].

    ``L^3 / (3 EI) + L / (k G A)`` (linear theory; Timoshenko & Gere, Mechanics of
    Materials, shear deflection of a cantilever).
    """
    return L ** 3 / (3.0 * EI) + L / kGA


def timoshenko_tip_rotation_per_force(L, EI):
    """Return the tip rotation per unit tip load of a cantilever, ``L^2 / (2 EI)`` [rad/N]."""
    return L ** 2 / (2.0 * EI)


def axial_flexibility(L, EA):
    """Return the tip elongation per unit axial tip load, ``L / EA`` [m/N]."""
    return L / EA


def clamped_free_omega(beta_L, EI, rho_A, L):
    """Return ``(beta L)^2 sqrt(EI / (rho_A L^4))`` [rad/s] (Euler-Bernoulli)."""
    return beta_L ** 2 * np.sqrt(EI / (rho_A * L ** 4))


def end_moment_circle(L, EI, M):
    """Return the tip position (axial, transverse) of a cantilever under an end moment.

    The inextensible bar bends into a circular arc of curvature ``M / EI`` (CASES.md):
    ``(sin(k L) / k, (1 - cos(k L)) / k)`` with ``k = M / EI``; the tip section turns by
    ``k L``.
    """
    k = M / EI
    return np.array([np.sin(k * L) / k, (1.0 - np.cos(k * L)) / k])


# The rigid Case 1 closed form (CASES.md) lives in the package, which the study commands
# draw with the rigid curves; it is independent of the simulator (first principles of a rod
# chain, flex_deploy_sim.studies.closed_form). The tests use it under these names.
case1_two_bar_rate = closed_form.two_bar_rate
planar_chain_momentum = closed_form.chain_momentum
planar_chain_rate = closed_form.chain_rate


def gravity_gradient_torque(n, e_R, I_N):
    """Return the gravity-gradient torque ``3 n^2 e_R x (I e_R)`` on a rigid body [N m].

    Basilisk's truth function (GravityGradientEffector tests); ``I_N`` the inertia tensor
    about the centre of mass in N components, ``e_R`` the unit radial direction.
    """
    return 3.0 * n * n * np.cross(e_R, I_N @ e_R)
