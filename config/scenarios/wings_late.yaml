# The two wings of wings_symmetric (each the Part II Case 1 arm, mirror images on +x and
# -x), but wing B (bar3, bar4) starts its 100 s deployment 10 s after wing A: for 10 s
# only wing A unfolds and the hub turns against it, then wing B catches up and the hub
# turns back. With rigid bars the hub angle follows from zero angular momentum as a
# quadrature (flex_deploy_sim.studies.closed_form.tree_hub_angle_history); `study wings`
# sweeps the delay from 0 to 20 s.
name: wings_late
description: "Two Case 1 wings on opposite sides of the hub, wing B starting 10 s after wing A: the hub turns while they are out of step."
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
  - name: bar4                 # wing B, outer panel: A's hinge mirrored, 10 s late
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
      schedule: {type: cycloidal, start: 10.0, duration: 100.0, from: 0.0,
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
