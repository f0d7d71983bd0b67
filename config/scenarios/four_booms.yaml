# Four booms at 90 degrees, as on a magnetometer or antenna spacecraft: each boom is the
# Part II Case 1 arm (2 bars of 64.658 m, the Case 1 tube), clamped at the hub centre along
# +x, +y, -x and -y, its outer bar folded back and opened by pi over 100 s. All four hinges
# turn about +z: the structure is symmetric under a quarter turn, not under a mirror, so the
# four booms' angular momenta add and the hub turns against them, four times as much
# inertia as Case 1's one arm against the same hub (Case 1's, IRATIO = 5 for one arm).
# The elastic model's cost per step is that of the same elements in one chain: the hub's
# dofs are the border of a bordered-band solve (docs/performance.md).
name: four_booms
description: "Four Case 1 booms at 90 degrees on one hub, all hinges about +z, deploying together over 100 s."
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
  - name: boom1_root
    length: 64.658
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
    connection: {type: clamp, point: [0.0, 0.0, 0.0], direction: [1.0, 0.0, 0.0],
                 up: [0.0, 0.0, 1.0]}
  - name: boom1_tip
    length: 64.658
    elements: 4
    section: *tube
    connection: &fold          # folded back at angle 0, opened by pi about +z
      type: hinge
      axis: [0.0, 0.0, 1.0]
      offset: 3.141592653589793
      initial_angle: 0.0
      limits: [-6.283185307179586, 6.283185307179586]
      schedule: {type: cycloidal, start: 0.0, duration: 100.0, from: 0.0,
                 to: 3.141592653589793}
  - name: boom2_root
    length: 64.658
    elements: 4
    section: *tube
    connection: {type: clamp, point: [0.0, 0.0, 0.0], direction: [0.0, 1.0, 0.0],
                 up: [0.0, 0.0, 1.0]}
  - name: boom2_tip            # the default parent: the previous bar's tip (boom2_root)
    length: 64.658
    elements: 4
    section: *tube
    connection: *fold
  - name: boom3_root
    length: 64.658
    elements: 4
    section: *tube
    connection: {type: clamp, point: [0.0, 0.0, 0.0], direction: [-1.0, 0.0, 0.0],
                 up: [0.0, 0.0, 1.0]}
  - name: boom3_tip
    length: 64.658
    elements: 4
    section: *tube
    connection: *fold
  - name: boom4_root
    length: 64.658
    elements: 4
    section: *tube
    connection: {type: clamp, point: [0.0, 0.0, 0.0], direction: [0.0, -1.0, 0.0],
                 up: [0.0, 0.0, 1.0]}
  - name: boom4_tip
    length: 64.658
    elements: 4
    section: *tube
    connection: *fold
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
