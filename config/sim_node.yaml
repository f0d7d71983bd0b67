# Parameters of the flex_deploy_sim simulation node (the node arrives with issue 4).
# Use: ros2 run flex_deploy_sim sim_node --ros-args --params-file <this file>
sim_node:
  ros__parameters:
    scenario: case1_2bar_L1_iratio5
    real_time_factor: 0.0
    publish_period: 0.5
    duration: 0.0
    record_path: ''
