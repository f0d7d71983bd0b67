"""Recording: MCAP files in rosbag2's layout, written and read back (``recorder``).

Uses mcap, never rclpy: messages arrive already serialized. Imports only the base modules.
"""
