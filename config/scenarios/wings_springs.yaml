# Two solar-array wings on opposite sides of the hub (as wings_symmetric: each the Part II
# Case 1 arm, mirror images, the hub Case 1's at IRATIO = 5 for one wing, its centre fixed,
# its rotation free), deployed not by schedules but by preloaded torsion springs in their
# elbow hinges with dampers and latches at pi (spring_latch's). Wing B's spring is 20 %
# weaker (560 against 700 N m/rad), so wing B deploys later and slower than wing A: the
# wings' angular momenta no longer cancel and the hub turns, until both have latched.
name: wings_springs
description: "Two Case 1 wings deployed by preloaded springs with dampers and latches at pi; wing B's spring 20 % weaker: the hub turns."
model: elastic
duration: 150.0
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
      limits: [-0.5, 3.5]
      drive: {type: spring, stiffness: 700.0, free_angle: 4.0, damping: 8000.0,
              latch: 3.141592653589793}   # N m/rad, rad, N m s/rad, rad (spring_latch's)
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
      limits: [-0.5, 3.5]
      drive: {type: spring, stiffness: 560.0, free_angle: 4.0, damping: 8000.0,
              latch: 3.141592653589793}   # 20 % weaker than wing A's
loads: []
orbit: null
solver:
  scheme: generalized_alpha   # damps the root nodes' local mode that the release excites
  rho_inf: 0.5
  dt: 0.1
  convergence: residual
  residual_tol: 1.0e-8
  increment_tol: 0.01
  max_iterations: 25
  max_step_cuts: 4
  predictor: auto
  rotary_inertia: true
