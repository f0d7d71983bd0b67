"""The ROS 2 layer: the executables and what they need of rclpy.

``sim_node``: the node that steps a scenario, composed of ``node_parameters`` (its
parameters), ``node_commands`` (hinge command intake), ``command_replay`` (re-simulation of
recorded commands), ``node_stepping`` and ``pacing`` (the timer tick, real-time pacing,
failures), ``node_publishing`` (the clock and the samples) and ``diagnostics`` (the status);
``replay``: republish a recording; ``messages``: Observation -> ROS messages; ``outputs``:
the publish-and-record layer; ``commands``: hinge command validation and motion planning.
Drives the physics only through the façade ``flex_deploy_sim.simulation``.
"""
