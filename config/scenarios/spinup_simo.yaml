# Spin-up of a beam on a driven hub: Simo & Vu-Quoc, J. Appl. Mech. 53 (1986), data as
# listed in shared/reference/CASES.md: L = 10 m, EA = 2.8e7 N, EI = 1.4e4 N m^2,
# rho A = 1.2 kg/m, the Kane spin-up profile with T = 15 s, ws = 4 rad/s.
# Only EA, EI and rho A are given; the individual E, A, I are a chosen consistent set
# (E = 2.8e10 Pa, A = 1e-3 m^2, I = 5e-7 m^4), and G (nu = 0.3), the shear factor (5/6),
# J (= 2 I), the mesh (8 elements) and the rotary inertia (rho A / A * [2I, I, I]) are
# choices, not data.
name: spinup_simo
description: 'Simo & Vu-Quoc (1986) spin-up: 10 m beam, ws = 4 rad/s, T = 15 s'
model: elastic
duration: 20.0                  # chosen: as the Kane case
hub:
  # Prescribed hub motion: its mass and inertia do not affect the beam; nominal values.
  mass: 1.0
  inertia: [1.0, 1.0, 1.0]
  translation: fixed
  rotation:
    mode: prescribed
    axis: [0.0, 0.0, 1.0]
    schedule:
      type: spinup
      omega_s: 4.0              # ws = 4 rad/s (CASES.md)
      T: 15.0                   # T = 15 s (CASES.md)
bars:
  - name: beam
    length: 10.0                # CASES.md
    elements: 8                 # chosen
    section:
      E: 2.8e10                 # chosen: EA = 2.8e10 * 1e-3 = 2.8e7 N (CASES.md)
      G: 1.0769230769230769e10  # chosen: E / (2 (1 + 0.3))
      shear_factor: 0.8333333333333334  # chosen: 5/6
      A: 1.0e-3                 # chosen
      Iy: 5.0e-7                # chosen: EI = 2.8e10 * 5e-7 = 1.4e4 N m^2 (CASES.md)
      Iz: 5.0e-7
      J: 1.0e-6                 # chosen: 2 I
      mass_per_length: 1.2      # rho A = 1.2 kg/m (CASES.md)
    connection:
      type: clamp
      direction: [1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
solver:
  scheme: midpoint
  dt: 0.01                      # chosen
