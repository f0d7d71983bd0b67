"""SIGINT and SIGTERM as a request to stop, for executables spinning a private context.

rclpy installs no signal handlers for a private ``rclpy.Context`` (and its own handlers for
the default one shut the context down from the signal, under a running callback), and
Python's SIGINT handler raises KeyboardInterrupt anywhere, possibly inside a write. So each
executable (``sim_node``, ``replay``, ``attitude_hold``) initialises rclpy without handlers
and installs these: a signal only records the request (and calls ``on_stop``), and the
executable's loop, which spins with a short timeout, ends at its next check.
"""

import signal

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
