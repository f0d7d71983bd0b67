# As spring_latch, with a spring too weak for the job: its unloaded angle is 2.0 rad, short
# of the latch at pi, its damper twice as strong, and a regularised Coulomb friction of 150 N m in the hinge holds it
# there. The arm stops short of the latch and never locks: the stall a deployment engineer
# must rule out.
name: spring_stall
description: "The Case 1 arm with a spring too weak to reach the latch: it stalls."
model: elastic                 # Figs. 3 to 5 compare with model: rigid
duration: 150.0
output:
  decimation: 1
hub:
  # MRATIO = M / m_hub = 0.2: m_hub = 1459.39 kg / 0.2 (irrelevant: translation fixed)
  mass: 7296.95
  # IRATIO = (M L^2 / 3) / I_hub = 1: I_hub = 1459.39 kg * (129.316 m)^2 / 3 / 1
  # (CASES.md); the same value on all three axes.
  inertia: [8134945.288922613, 8134945.288922613, 8134945.288922613]
  translation: fixed           # CASES.md: the hub centre of mass is fixed in space
  position: [0.0, 0.0, 0.0]
  initial_rate: zero_momentum  # CASES.md: all momentum zero at t = 0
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
      limits: [-0.5, 3.5]
      drive:
        type: spring
        stiffness: 700.0       # N m/rad
        free_angle: 2.0        # rad: short of the latch
        damping: 16000.0       # N m s/rad
        friction: {torque: 150.0, rate: 0.001}   # N m; rad/s (tanh regularisation)
        latch: 3.141592653589793
loads: []
orbit: null
solver:
  scheme: generalized_alpha   # damps the root node's local mode that the release excites
  rho_inf: 0.5
  dt: 0.1
  convergence: residual
  residual_tol: 1.0e-8
  increment_tol: 0.01          # the report's Lambda
  max_iterations: 25
  max_step_cuts: 4
  predictor: auto
  rotary_inertia: true
