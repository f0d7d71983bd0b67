# Part II Case 2 (Figs. 6 to 9): Case 1 in a circular Earth orbit, 2 bars, L1, IRATIO = 5,
# MRATIO = 0.2, hub free.
# Source: Choi, Christensen & Lee (1986), Part II; every number as read in
# shared/reference/CASES.md (its SI table; derived values computed in full precision
# from the formulas given next to them).
name: case2_2bar_L1_mratio02
description: "Part II Case 2 (Figs. 6 to 9): Case 1 in a circular Earth orbit, 2 bars, L1, IRATIO = 5, MRATIO = 0.2, hub free."
model: elastic                 # Figs. 3 to 5 compare with model: rigid
duration: 200.0                # CASES.md: simulated time 200 s
output:
  decimation: 1
hub:
  # MRATIO = M / m_hub = 0.2: m_hub = 1459.39 kg / 0.2
  mass: 7296.95
  # IRATIO = (M L^2 / 3) / I_hub = 5: I_hub = 1459.39 kg * (129.316 m)^2 / 3 / 5
  # (CASES.md); the same value on all three axes.
  inertia: [1626989.0577845224, 1626989.0577845224, 1626989.0577845224]
  translation: free            # CASES.md Case 2: the hub is free
  position: [0.0, 0.0, 0.0]
  initial_rate: zero_momentum  # CASES.md: all momentum zero at t = 0 (relative to LVLH)
  rotation:
    mode: free                 # CASES.md: the hub rotates freely
    axis: [0.0, 0.0, 1.0]      # deployment axis (the hinge axes)
bars:
  - name: bar1
    length: 64.658   # L / 2, L = L1 = 300 sqrt(2) ft = 129.316 m (total)
    elements: 4
    section:
      E: 6.8948e10             # 10e6 psi
      G: 2.6545e10             # 3.85e6 psi
      shear_factor: 0.5        # CASES.md reading: thin-walled circular tube
      A: 0.0042364              # 4.56e-2 ft^2
      Iy: 2.4944e-05            # Iyy = Izz = 2.89e-3 ft^4
      Iz: 2.4944e-05
      J: 4.9888e-05   # J = 2 I (CASES.md reading)
      density: 2671.7          # 3e-3 slug/in^3 (sets the rotary inertia)
      mass_per_length: 11.285455782733768  # M / L = 1459.39 kg / 129.316 m (CASES.md)
    connection:              # CASES.md: clamped at the hub centre along +x
      type: clamp
      point: [0.0, 0.0, 0.0]
      direction: [1.0, 0.0, 0.0]
      up: [0.0, 0.0, 1.0]
  - name: bar2
    length: 64.658   # L / 2, L = L1 = 300 sqrt(2) ft = 129.316 m (total)
    elements: 4
    section:
      E: 6.8948e10             # 10e6 psi
      G: 2.6545e10             # 3.85e6 psi
      shear_factor: 0.5        # CASES.md reading: thin-walled circular tube
      A: 0.0042364              # 4.56e-2 ft^2
      Iy: 2.4944e-05            # Iyy = Izz = 2.89e-3 ft^4
      Iz: 2.4944e-05
      J: 4.9888e-05   # J = 2 I (CASES.md reading)
      density: 2671.7          # 3e-3 slug/in^3 (sets the rotary inertia)
      mass_per_length: 11.285455782733768  # M / L = 1459.39 kg / 129.316 m (CASES.md)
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
loads: []
orbit:
  altitude: 321869.0           # 200 statute miles (CASES.md)
  mu: 3.986004418e14
  earth_radius: 6371000.0      # mean Earth radius (CASES.md reading)
  initial_direction: along_track  # folded bars along the velocity vector
  initial_rate: lvlh           # at rest in LVLH (CASES.md reading)
  gravity_gradient: true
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
