# Part I (Figs. 2 and 3): an unrestrained hub with one flexible beam under a sinusoidal hub
# moment. Data from the report as read in shared/reference/CASES.md. The beam length is
# not in the report: L = 36 m (CASES.md reading, w0 = first bending frequency with the
# report's mesh, hub translation fixed, beam clamped at the hub centre).
name: part1_hub_beam
description: 'Part I hub + beam, M(t) = 1e6 sin(8.77 t) N m on the hub, L = 36 m'
model: elastic
duration: 10.0                  # chosen: the report's figures show the first seconds
hub:
  mass: 7000.0                  # m0 (CASES.md)
  inertia: [52500.0, 52500.0, 52500.0]  # I0 = 5.25e4 kg m^2 (CASES.md), all axes
  translation: fixed            # CASES.md reading: 13 unknowns, hub translation suppressed
  rotation:
    mode: free
    axis: [0.0, 0.0, 1.0]
bars:
  - name: beam
    length: 36.0                # CASES.md reading
    elements: 2                 # the report's mesh: two 3-node elements
    section:
      E: 3.0e10                 # CASES.md
      G: 1.154e10               # CASES.md
      shear_factor: 0.83333     # CASES.md
      A: 0.25                   # CASES.md
      Iy: 5.0e-3                # Iyy = Izz = 5e-3 m^4 (CASES.md)
      Iz: 5.0e-3
      J: 1.0e-2                 # chosen: Iy + Iz (not in CASES.md)
      density: 1000.0           # CASES.md
    connection:
      type: clamp
      point: [0.0, 0.0, 0.0]
      direction: [1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
loads:
  - target: hub
    frame: N
    moment: [0.0, 0.0, 1.0e6]   # M0 = 1e6 N m (CASES.md)
    time_function:
      type: sine                # M(t) = M0 sin(w0 t)
      amplitude: 1.0
      omega: 8.77               # w0 = 8.77 rad/s (CASES.md)
solver:
  scheme: trapezoidal           # the report's scheme
  dt: 0.01                      # CASES.md: time step 0.01 s
