# Part II Case 1 (Figs. 3 to 5): 3 flexible bars, total length L2 = 158.377 m, IRATIO = 5,
# hub centre fixed, hub rotation free.
# Source: Choi, Christensen & Lee (1986), Part II; every number as read in
# shared/reference/CASES.md (its SI table; derived values computed in full precision
# from the formulas given next to them).
name: case1_3bar_L2_iratio5
description: "Part II Case 1 (Figs. 3 to 5): 3 flexible bars, total length L2 = 158.377 m, IRATIO = 5, hub centre fixed, hub rotation free."
model: elastic                 # Figs. 3 to 5 compare with model: rigid
duration: 200.0                # CASES.md: simulated time 200 s
output:
  decimation: 1
hub:
  # MRATIO = M / m_hub = 0.2: m_hub = 1459.39 kg / 0.2 (irrelevant: translation fixed)
  mass: 7296.95
  # IRATIO = (M L^2 / 3) / I_hub = 5: I_hub = 1459.39 kg * (158.377 m)^2 / 3 / 5
  # (CASES.md); the same value on all three axes.
  inertia: [2440418.628741421, 2440418.628741421, 2440418.628741421]
  translation: fixed           # CASES.md: the hub centre of mass is fixed in space
  position: [0.0, 0.0, 0.0]
  initial_rate: zero_momentum  # CASES.md: all momentum zero at t = 0
  rotation:
    mode: free                 # CASES.md: the hub rotates freely
    axis: [0.0, 0.0, 1.0]      # deployment axis (the hinge axes)
bars:
  - name: bar1
    length: 52.79233333333334   # L / 3, L = L2 = 300 sqrt(3) ft = 158.377 m (total)
    elements: 4
    section:
      E: 6.8948e10             # 10e6 psi
      G: 2.6545e10             # 3.85e6 psi
      shear_factor: 0.5        # CASES.md reading: thin-walled circular tube
      A: 0.0034590521502490894   # A2 = A1 L1 / L2 = 4.2364e-3 * 129.316 / 158.377
      Iy: 1.6629775965243726e-05  # I2 = I1 (A2/A1)^2 (CASES.md reading)
      Iz: 1.6629775965243726e-05
      J: 3.325955193048745e-05   # J = 2 I (CASES.md reading)
      density: 2671.7          # 3e-3 slug/in^3 (sets the rotary inertia)
      mass_per_length: 9.214658694128566  # M / L = 1459.39 kg / 158.377 m (CASES.md)
    connection:              # CASES.md: clamped at the hub centre along +x
      type: clamp
      point: [0.0, 0.0, 0.0]
      direction: [1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
  - name: bar2
    length: 52.79233333333334   # L / 3, L = L2 = 300 sqrt(3) ft = 158.377 m (total)
    elements: 4
    section:
      E: 6.8948e10             # 10e6 psi
      G: 2.6545e10             # 3.85e6 psi
      shear_factor: 0.5        # CASES.md reading: thin-walled circular tube
      A: 0.0034590521502490894   # A2 = A1 L1 / L2 = 4.2364e-3 * 129.316 / 158.377
      Iy: 1.6629775965243726e-05  # I2 = I1 (A2/A1)^2 (CASES.md reading)
      Iz: 1.6629775965243726e-05
      J: 3.325955193048745e-05   # J = 2 I (CASES.md reading)
      density: 2671.7          # 3e-3 slug/in^3 (sets the rotary inertia)
      mass_per_length: 9.214658694128566  # M / L = 1459.39 kg / 158.377 m (CASES.md)
    connection:
      type: hinge
      # accordion fold; consecutive hinges open in opposite senses (axis +z) so
      # that bar 3 stays parallel to bar 1 (CASES.md)
      axis: [0.0, 0.0, 1.0]
      offset: 3.141592653589793  # pi: folded back at hinge angle 0
      initial_angle: 0.0
      limits: [-6.283185307179586, 6.283185307179586]
      schedule:                # CASES.md default: cycloidal 0 -> pi over Td
        type: cycloidal
        start: 0.0
        duration: 100.0        # Td = 100 s
        from: 0.0
        to: 3.141592653589793
  - name: bar3
    length: 52.79233333333334   # L / 3, L = L2 = 300 sqrt(3) ft = 158.377 m (total)
    elements: 4
    section:
      E: 6.8948e10             # 10e6 psi
      G: 2.6545e10             # 3.85e6 psi
      shear_factor: 0.5        # CASES.md reading: thin-walled circular tube
      A: 0.0034590521502490894   # A2 = A1 L1 / L2 = 4.2364e-3 * 129.316 / 158.377
      Iy: 1.6629775965243726e-05  # I2 = I1 (A2/A1)^2 (CASES.md reading)
      Iz: 1.6629775965243726e-05
      J: 3.325955193048745e-05   # J = 2 I (CASES.md reading)
      density: 2671.7          # 3e-3 slug/in^3 (sets the rotary inertia)
      mass_per_length: 9.214658694128566  # M / L = 1459.39 kg / 158.377 m (CASES.md)
    connection:
      type: hinge
      # accordion fold; consecutive hinges open in opposite senses (axis -z) so
      # that bar 3 stays parallel to bar 1 (CASES.md)
      axis: [0.0, 0.0, -1.0]
      offset: 3.141592653589793  # pi: folded back at hinge angle 0
      initial_angle: 0.0
      limits: [-6.283185307179586, 6.283185307179586]
      schedule:                # CASES.md default: cycloidal 0 -> pi over Td
        type: cycloidal
        start: 0.0
        duration: 100.0        # Td = 100 s
        from: 0.0
        to: 3.141592653589793
loads: []
orbit: null
solver:
  scheme: midpoint
  dt: 0.1
  convergence: residual
  residual_tol: 1.0e-8
  increment_tol: 0.01          # the report's Lambda
  max_iterations: 25
  max_step_cuts: 4
  predictor: auto              # eqs. 3.15-3.16 (trapezoidal), second order (midpoint)
  rotary_inertia: true
