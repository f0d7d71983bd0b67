"""SIGINT and SIGTERM as a request to stop, for executables spinning a private context.

rclpy installs no signal handlers for a private ``rclpy.Context`` (and its own handlers for
the default one shut the context down from the signal, under a running callback), and
Python's SIGINT handler raises KeyboardInterrupt anywhere, possibly inside a write. So each
executable (``sim_node``, ``replay``, ``attitude_hold``) initialises rclpy without handlers
and installs these: a signal only records the request (and calls ``on_stop``), and the
executable's loop, which spins with a short timeout, ends at its next check.

``init_rclpy`` initialises rclpy that way for each of them, and it and ``non_ros_args``
turn a command line that rcl cannot parse (``-p name:=[a, 1]``, a list of mixed types) into
one line on stderr.
"""

import os
import signal
import sys

#: The largest ROS_DOMAIN_ID whose ports Fast DDS can compute (the ROS 2 docs' limit);
#: beyond it the middleware fails at node creation with only its own log line.
MAX_DOMAIN_ID = 232
#: The signals that ask an executable to stop.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Record SIGINT and SIGTERM instead of their default actions (module docstring).

    ``on_stop()``: called from the handler (keep it to setting a flag). Use as a context
    manager: the previous handlers come back on exit. ``received``: the signals so far;
    the object is true once one arrived.
    """

    def __init__(self, on_stop=None):
        self.on_stop = on_stop
        self.received = []
        self._previous = {}

    def __bool__(self):
        return bool(self.received)

    def _handle(self, signum, frame):
        self.received.append(signum)
        if self.on_stop is not None:
            self.on_stop()

    def __enter__(self):
        self._previous = {sig: signal.signal(sig, self._handle) for sig in STOP_SIGNALS}
        return self

    def __exit__(self, *exc_info):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}
        return False


def init_rclpy(program, args, context=None):
    """Initialise rclpy without signal handlers (module docstring); return True if it is.

    ``args``: the full argument list (its first entry the program). When rcl refuses the
    ROS arguments (``RCLError``), print ``<program>: cannot start: ...`` with rcl's reason on
    stderr and return False: the caller exits with code 1.
    """
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.signals import SignalHandlerOptions
    domain = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if domain.isdigit() and int(domain) > MAX_DOMAIN_ID:
        print(f'{program}: cannot start: ROS_DOMAIN_ID={domain} is out of range 0..'
              f'{MAX_DOMAIN_ID} (rmw_fastrtps_cpp derives its UDP ports from it; 0 to 101 '
              'are safe on Linux)', file=sys.stderr)
        return False
    try:
        rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        _refused(program, exc)
        return False
    return True


def non_ros_args(program, args):
    """Return ``args`` without its ROS arguments (``remove_ros_args``), or None.

    None when rcl cannot parse them: ``<program>: cannot start: ...`` is on stderr.
    """
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.utilities import remove_ros_args
    try:
        return remove_ros_args(args)
    except RCLError as exc:
        _refused(program, exc)
        return None


def _refused(program, exc):
    """Print the reason of rcl's refusal of the command line (without its C source lines)."""
    reason = str(exc).split(', at /')[0]
    print(f'{program}: cannot start: the ROS arguments are invalid: {reason}', file=sys.stderr)
