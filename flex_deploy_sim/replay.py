"""Entry point of the ``replay`` executable (placeholder until issue 4).

``ros2 run flex_deploy_sim replay RUN.mcap`` lands here. Replaying a recorded run arrives with
issue 4; until then this prints that and exits with code 2. rclpy is not imported here.
"""

import argparse
import sys

from flex_deploy_sim.sim_node import strip_ros_args

EXIT_NOT_IMPLEMENTED = 2


def build_parser():
    """Return the argument parser of ``replay``."""
    parser = argparse.ArgumentParser(
        prog='replay',
        description='Replay a recorded flex_deploy_sim run (MCAP). Not implemented yet: '
                    'issue 4.')
    parser.add_argument('mcap', metavar='RUN.mcap', help='MCAP file recorded by sim_node')
    return parser


def main(argv=None):
    """Run ``replay``: parse the arguments and report that replay is not there yet."""
    if argv is None:
        argv = sys.argv[1:]
    build_parser().parse_args(strip_ros_args(argv))
    print('flex_deploy_sim replay: replay is not implemented yet (issue 4).', file=sys.stderr)
    return EXIT_NOT_IMPLEMENTED


if __name__ == '__main__':
    sys.exit(main())
