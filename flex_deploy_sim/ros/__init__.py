"""The ROS 2 layer: the executables and what they need of rclpy.

``sim_node``: the node that steps a scenario; ``replay``: republish a recording;
``messages``: Observation -> ROS messages; ``outputs``: the publish-and-record layer;
``commands``: hinge command validation and motion planning. Drives the physics only through
the façade ``flex_deploy_sim.simulation``.
"""
