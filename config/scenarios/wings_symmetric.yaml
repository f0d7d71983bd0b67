# Two solar-array wings on opposite sides of the hub, each the Part II Case 1 arm (2 bars,
# L1 = 129.316 m in all per wing, the Case 1 tube), deploying together. Wing A (bar1, bar2)
# is clamped at the hub centre along +x, wing B (bar3, bar4) along -x and is A's mirror
# image in the hub's y-z plane: its hinge axis is -z where A's is +z, so the two wings'
# angular momenta cancel and the hub does not turn (to round-off). The hub is Case 1's
# (IRATIO = 5 for one wing), its centre fixed, its rotation free, all momentum zero at t = 0.
# Compare wings_late (wing B 10 s late) and `study wings`.
name: wings_symmetric
description: "Two Case 1 wings on opposite sides of the hub, mirror images, deploying together over 100 s: the hub does not turn."
model: elastic
duration: 200.0
output:
  decimation: 1
hub:
  mass: 7296.95
  # Case 1's I_hub = M L1^2 / 3 / 5 with M = 1459.39 kg (one wing's mass; CASES.md)
  inertia: [1626989.0577845224, 1626989.0577845224, 1626989.0577845224]
  translation: fixed
  position: [0.0, 0.0, 0.0]
  initial_rate: zero_momentum
  rotation:
    mode: free
    axis: [0.0, 0.0, 1.0]
bars:
  - name: bar1                 # wing A, inner panel
    length: 64.658             # L1 / 2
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
      type: clamp              # parent: hub (a clamp's only parent)
      point: [0.0, 0.0, 0.0]
      direction: [1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
  - name: bar2                 # wing A, outer panel: folded back on bar1 at t = 0
    length: 64.658
    elements: 4
    section: *tube
    connection:
      type: hinge
      parent: bar1             # at bar1's tip (node: -1, the default)
      axis: [0.0, 0.0, 1.0]
      offset: 3.141592653589793
      initial_angle: 0.0
      limits: [-6.283185307179586, 6.283185307179586]
      schedule: {type: cycloidal, start: 0.0, duration: 100.0, from: 0.0,
                 to: 3.141592653589793}
  - name: bar3                 # wing B, inner panel, along -x
    length: 64.658
    elements: 4
    section: *tube
    connection:
      type: clamp
      point: [0.0, 0.0, 0.0]
      direction: [-1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
  - name: bar4                 # wing B, outer panel: A's hinge mirrored (axis -z)
    length: 64.658
    elements: 4
    section: *tube
    connection:
      type: hinge
      parent: bar3
      axis: [0.0, 0.0, -1.0]
      offset: 3.141592653589793
      initial_angle: 0.0
      limits: [-6.283185307179586, 6.283185307179586]
      schedule: {type: cycloidal, start: 0.0, duration: 100.0, from: 0.0,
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
