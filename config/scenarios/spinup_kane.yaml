# Spin-up of a beam on a driven hub: Kane, Ryan & Banerjee, J. Guidance 10 (1987), data as
# listed in shared/reference/CASES.md ("Verification problems"). Output of interest: the
# tip deflection in the hub frame; a geometrically exact model stays bounded.
name: spinup_kane
description: 'Kane, Ryan & Banerjee (1987) spin-up: 8 m beam, ws = 6 rad/s, T = 15 s'
model: elastic
duration: 20.0                  # CASES.md: simulated to 20 s
output:
  decimation: 1
hub:
  # The hub's motion is prescribed (translation fixed, rotation by the schedule), so its
  # mass and inertia do not affect the beam; nominal values.
  mass: 1.0
  inertia: [1.0, 1.0, 1.0]
  translation: fixed
  rotation:
    mode: prescribed
    axis: [0.0, 0.0, 1.0]
    schedule:                   # theta = (ws/T)(t^2/2 + (T/(2 pi))^2 (cos(2 pi t/T) - 1)), t < T
      type: spinup
      omega_s: 6.0              # ws = 6 rad/s (CASES.md)
      T: 15.0                   # T = 15 s (CASES.md)
      start: 0.0
bars:
  - name: beam
    length: 8.0                 # L = 8 m (CASES.md)
    elements: 8                 # issue 3: the stable scheme runs 8 elements at dt = 0.01 s
    section:
      E: 7.0e10                 # CASES.md
      G: 2.6923076923076923e10  # chosen: E / (2 (1 + 0.3)), nu = 0.3 (not in CASES.md)
      shear_factor: 0.8333333333333334  # chosen: 5/6 (not in CASES.md)
      A: 7.3e-5                 # CASES.md
      Iy: 8.218e-9              # I = 8.218e-9 m^4 (CASES.md), both axes
      Iz: 8.218e-9
      J: 1.6436e-8              # chosen: J = 2 I
      density: 2767.0           # CASES.md; mass per length = density A = 0.201991 kg/m
    connection:
      type: clamp
      point: [0.0, 0.0, 0.0]
      direction: [1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
loads: []
solver:
  scheme: midpoint
  dt: 0.01                      # issue 3: dt = 0.01 s
