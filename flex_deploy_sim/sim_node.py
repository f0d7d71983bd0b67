"""Entry point of the ``sim_node`` executable (placeholder until issue 4).

``ros2 run flex_deploy_sim sim_node --ros-args ...`` lands here. The ROS 2 node itself arrives
with issue 4; until then this prints that and exits with code 2. rclpy is not imported here.
"""

import argparse
import sys

EXIT_NOT_IMPLEMENTED = 2


def strip_ros_args(argv):
    """Return ``argv`` without the ROS arguments (``--ros-args`` and everything after it)."""
    argv = list(argv)
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return argv


def build_parser():
    """Return the argument parser of ``sim_node``."""
    return argparse.ArgumentParser(
        prog='sim_node',
        description='flex_deploy_sim simulation node (ROS 2). Not implemented yet: issue 4.',
        epilog='ROS arguments go after --ros-args, e.g. '
               '--ros-args --params-file config/sim_node.yaml')


def main(argv=None):
    """Run ``sim_node``: parse the arguments and report that the node is not there yet."""
    if argv is None:
        argv = sys.argv[1:]
    build_parser().parse_args(strip_ros_args(argv))
    print('flex_deploy_sim sim_node: the simulation node is not implemented yet (issue 4).',
          file=sys.stderr)
    return EXIT_NOT_IMPLEMENTED


if __name__ == '__main__':
    sys.exit(main())
