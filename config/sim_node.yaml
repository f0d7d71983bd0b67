# Parameters of the flex_deploy_sim simulation node (README, "ROS interface").
# Use: ros2 run flex_deploy_sim sim_node --ros-args --params-file <this file>
# Keyed /** so that it also applies to a renamed node (__node:=other_name).
# Every value is the node's documented default (test/test_config_file.py keeps it so):
# edit a copy. Doubles must be written with a decimal point (0.0, not 0): ROS parameters
# are typed.
/**:
  ros__parameters:
    scenario: case1_2bar_L1_iratio5   # file path or bundled name (read-only)
    scenario_overrides: []            # e.g. ['solver.dt=0.05', 'model=rigid'] (read-only)
    real_time_factor: 1.0             # 1.0 = wall-clock pace, 0.0 = as fast as possible
    publish_period: 0.1               # sim s between samples, whole solver steps, >= dt
    tick_period: 0.02                 # wall s between stepping timer ticks
    duration: 0.0                     # sim s, then exit; 0.0 = run until stopped
    auto_deploy: true                 # follow the scenario's hinge schedules from t = 0
    frame_id: world                   # world frame N (orbit frame O in orbit) (read-only)
    hub_frame_id: hub                 # hub body frame B (read-only)
    inertial_frame_id: inertial       # inertial frame N (read-only)
    orbit_frame_id: lvlh              # orbit frame O, LVLH (read-only)
    bar_frame_prefix: ''              # prefix of <bar>_root, _tip, _mount (read-only)
    record_path: ''                   # MCAP file or bag folder; '' = no recording (read-only)
    record_overwrite: false           # replace an existing recording, else refuse (read-only)
    record_flush_period: 1.0          # wall s between chunk ends: a crash loses <= this (read-only)
    # exit_on_failure: true           # default: true when duration > 0 at start, else false
    replay_commands: ''               # MCAP whose commands are re-applied (read-only)
    modal:
      n_modes: 4                      # elastic modes published, 1..50 (read-only)
      recompute_angle: 0.05           # rad of hinge motion before the modes are recomputed
    default_max_rate: 0.05            # rad/s, rate limit of a hinge target without one
    max_accel: 0.01                   # rad/s^2, acceleration limit of hinge moves
    max_jerk: 0.0                     # rad/s^3, jerk limit of moves; 0 = max_accel^2/max_rate
    diagnostics_period: 1.0           # wall s between diagnostic statuses; 0.0 = every sample
    wrench_timeout: 0.0               # sim s a ~/hub/wrench is held; 0.0 = until the next one
    effort_timeout: 0.0               # sim s a ~/hinge_efforts torque is held; 0.0 = until the next one
    wrench_lockstep: false            # wait for a ~/hub/wrench answering each sample
    lockstep_timeout: 1.0             # wall s the lockstep waits before stepping on (WARN)
