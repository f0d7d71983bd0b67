# A mast hinged to the hub that first swings out, then unfolds a two-bar array at its tip.
# The mast (20 m, the Case 1 tube) is hinged at the hub's side, point [1, 0, 0] m, about
# the hub's z axis: stowed along +y (hinge angle pi/2 from its deployed direction +x), it
# swings out to +x over 0 to 40 s. At its tip a two-bar array (2 x 40 m, folded back on
# each other as in Case 1) opens from 50 s to 150 s: panel1 opens by pi about +z (folded
# back on the mast at t = 0), panel2 by pi about -z so that it ends along the mast. The hub
# is Case 1's, its centre fixed, its rotation free.
name: mast_array
description: "A 20 m mast hinged at the hub swings out over 40 s, then a two-panel array at its tip unfolds from 50 s to 150 s."
model: elastic
duration: 200.0
output:
  decimation: 1
hub:
  mass: 7296.95
  inertia: [1626989.0577845224, 1626989.0577845224, 1626989.0577845224]
  translation: fixed
  position: [0.0, 0.0, 0.0]
  initial_rate: zero_momentum
  rotation:
    mode: free
    axis: [0.0, 0.0, 1.0]
bars:
  - name: mast
    length: 20.0
    elements: 4
    section: &tube             # the Case 1 tube (CASES.md)
      E: 6.8948e10
      G: 2.6545e10
      shear_factor: 0.5
      A: 0.0042364
      Iy: 2.4944e-05
      Iz: 2.4944e-05
      J: 4.9888e-05
      density: 2671.7
      mass_per_length: 11.285455782733768
    connection:
      type: hinge
      parent: hub              # a hub hinge: point, direction and up in B (at angle 0)
      point: [1.0, 0.0, 0.0]
      direction: [1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
      axis: [0.0, 0.0, 1.0]    # in B
      offset: 0.0              # the default on the hub: direction is the angle-0 frame
      initial_angle: 1.5707963267948966   # stowed along +y
      limits: [-0.1, 1.6]
      schedule: {type: cycloidal, start: 0.0, duration: 40.0, from: 1.5707963267948966,
                 to: 0.0}
  - name: panel1
    length: 40.0
    elements: 4
    section: *tube
    connection:
      type: hinge
      parent: mast             # at the mast's tip (node -1)
      node: -1
      axis: [0.0, 0.0, 1.0]
      offset: 3.141592653589793
      initial_angle: 0.0
      limits: [-6.283185307179586, 6.283185307179586]
      schedule: {type: cycloidal, start: 50.0, duration: 100.0, from: 0.0,
                 to: 3.141592653589793}
  - name: panel2
    length: 40.0
    elements: 4
    section: *tube
    connection:
      type: hinge
      parent: panel1
      axis: [0.0, 0.0, -1.0]
      offset: 3.141592653589793
      initial_angle: 0.0
      limits: [-6.283185307179586, 6.283185307179586]
      schedule: {type: cycloidal, start: 50.0, duration: 100.0, from: 0.0,
                 to: 3.141592653589793}
loads: []
orbit: null
solver:
  scheme: midpoint
  dt: 0.1
  convergence: residual
  residual_tol: 1.0e-8
  increment_tol: 0.01
  max_iterations: 25
  max_step_cuts: 4
  predictor: auto
  rotary_inertia: true
