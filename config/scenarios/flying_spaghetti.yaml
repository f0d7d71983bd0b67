# Planar flying spaghetti: Simo & Vu-Quoc (1986), data as listed in
# shared/reference/CASES.md: L = 10 from (0, 8) to (6, 0); EA = GA = 1e4, EI = 100,
# rho A = 1, rho I = 10; at the (6, 0) end a force (8, 0) and a moment -80 for t <= 2.5 s,
# then free; no gravity. Only the products are data: E = 1e4, A = 1, G = 1e4, k = 1,
# Iy = Iz = 0.01, J = 0.02 and rho I = [20, 10, 10] (polar = 2 x bending) are a chosen
# consistent set; so is the mesh (10 elements). Duration 200 s as in issue 3's
# momentum/energy test (not run in CI).
name: flying_spaghetti
description: 'Simo & Vu-Quoc (1986) planar flying spaghetti, free-free, 10 elements'
model: elastic
duration: 200.0
bars:
  - name: spaghetti
    length: 10.0                # |(6, 0) - (0, 8)| = 10
    elements: 10                # chosen
    section:
      E: 1.0e4                  # EA = 1e4
      G: 1.0e4                  # with shear_factor 1 and A = 1: GA = 1e4
      shear_factor: 1.0
      A: 1.0
      Iy: 0.01                  # EI = 1e4 * 0.01 = 100
      Iz: 0.01
      J: 0.02
      mass_per_length: 1.0      # rho A = 1
      rotary_inertia_per_length: [20.0, 10.0, 10.0]  # rho I = 10 (bending), polar 20
    connection:
      type: free
      position: [0.0, 8.0, 0.0]  # root at (0, 8)
      direction: [0.6, -0.8, 0.0]  # towards (6, 0)
      up: [0.0, 0.0, 1.0]       # e3 normal to the plane of motion
loads:
  - target: node
    bar: 0
    node: -1                    # the (6, 0) end
    frame: N
    force: [8.0, 0.0, 0.0]
    moment: [0.0, 0.0, -80.0]
    time_function:
      type: window
      t_on: 0.0
      t_off: 2.5
solver:
  scheme: midpoint              # the plain trapezoidal rule blows up here (CASES.md)
  dt: 0.1
