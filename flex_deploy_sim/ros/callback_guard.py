"""Keep ``sim_node`` alive through an unexpected exception in one of its callbacks.

rclpy's executor re-raises an exception from a timer, service or parameter callback out of
``spin_once``, which ends the node (with a traceback). :class:`CallbackGuard` wraps each such
callback: an exception (``Exception``, not ``KeyboardInterrupt`` or ``SystemExit``) is
logged as ``<callback>: <Type>: <message>`` without its traceback, the first time for each
callback and then at most once per ``log_interval`` wall seconds with the number of repeats
left out (``error_safely``: if the logger itself raises, the line goes to stderr, so the
guard's own handling cannot raise); it is kept for the diagnostic status (``active``,
``values``) until the same callback next returns normally; and the callback's ``on_error``
gives what the executor gets instead (a service's response with ``success = False``, a
parameter result with ``successful = False``).
"""

import functools
import sys
import time

#: Wall seconds between two log lines of the same failing callback.
LOG_INTERVAL = 10.0


class CallbackGuard:
    """Wrap callbacks so that an exception is logged, counted and answered (module docstring).

    Args:
        logger: an object with ``error(text)`` (the node's rclpy logger).
        log_interval: wall seconds between two log lines of one callback.
        clock: wall seconds, monotonic (``time.monotonic``; tests pass their own).

    Attributes:
        counts: ``{callback name: exceptions caught}``.
        last: ``{callback name: 'Type: message'}`` of the last exception of each callback
            whose last call raised (removed when it next returns normally).
        logged: ``{callback name: log lines written}``.
        latest: ``'<name>: <Type>: <message>'`` of the latest exception caught, or None.
    """

    def __init__(self, logger, log_interval=LOG_INTERVAL, clock=time.monotonic):
        self.logger = logger
        self.log_interval = float(log_interval)
        self.clock = clock
        self.counts = {}
        self.last = {}
        self.logged = {}
        self.latest = None
        self._logged_at = {}
        self._suppressed = {}

    def wrap(self, name, callback, on_error=None):
        """Return ``callback`` guarded under ``name``.

        ``on_error(text, *args, **kwargs)`` (``text`` is ``'<name>: <Type>: <message>'``)
        is called after a caught exception with the callback's arguments; its result is
        returned in place of the callback's (None without ``on_error``). An exception of
        ``on_error`` itself is logged the same way and None is returned.
        """

        @functools.wraps(callback)
        def guarded(*args, **kwargs):
            try:
                result = callback(*args, **kwargs)
            except Exception as exc:
                text = self.caught(name, exc)
                if on_error is None:
                    return None
                try:
                    return on_error(text, *args, **kwargs)
                except Exception as inner:
                    self.caught(f'{name} (error handler)', inner)
                    return None
            self.last.pop(name, None)
            return result

        return guarded

    def caught(self, name, exc, log=True):
        """Count, remember and (rate-limited) log ``exc`` raised by callback ``name``.

        ``log``: False when the caller logged it already. Return ``'<name>: <Type>:
        <message>'``. Never raises.
        """
        try:
            return self._caught(name, exc, log)
        except Exception as inner:                        # noqa: B902 - the last defence
            text = f'{name}: {type(exc).__name__}'
            stderr_line(f'unexpected exception in {text}, and in reporting it: '
                        f'{type(inner).__name__}')
            self.latest = text
            return text

    def _caught(self, name, exc, log):
        text = f'{name}: {describe(exc)}'
        self.counts[name] = self.counts.get(name, 0) + 1
        self.last[name] = describe(exc)
        self.latest = text
        if not log:
            return text
        now = self.clock()
        at = self._logged_at.get(name)
        if at is not None and now - at < self.log_interval:
            self._suppressed[name] = self._suppressed.get(name, 0) + 1
            return text
        repeats = self._suppressed.pop(name, 0)
        more = f' ({repeats} more since the last report)' if repeats else ''
        error_safely(self.logger, f'unexpected exception in {text}{more}; the node goes on')
        self._logged_at[name] = now
        self.logged[name] = self.logged.get(name, 0) + 1
        return text

    def returned(self, name):
        """Note that callback ``name`` (not wrapped here) returned normally."""
        self.last.pop(name, None)

    @property
    def active(self):
        """``'<name>: <Type>: <message>'`` of a callback whose last call raised, or None."""
        for name, text in self.last.items():
            return f'{name}: {text}'
        return None

    @property
    def total(self):
        """Exceptions caught so far, all callbacks together."""
        return sum(self.counts.values())

    def values(self):
        """Return the diagnostic key-values: exceptions caught, the latest (or 'none')."""
        return [('callback exceptions', self.total),
                ('callback exception (latest)', self.latest or 'none')]


def describe(exc):
    """Return ``'<Type>: <message>'`` of an exception (the type alone when it has none)."""
    try:
        message = str(exc)
    except Exception:                                     # noqa: B902 - a broken __str__
        message = '(its message cannot be shown)'
    return f'{type(exc).__name__}: {message}' if message else type(exc).__name__


def stderr_line(text):
    """Write ``text`` as one line to stderr; never raise (the last resort of a log line)."""
    try:
        print(text, file=sys.stderr, flush=True)
    except Exception:                                     # noqa: B902 - nowhere left to say it
        pass


def error_safely(logger, text):
    """Log ``text`` with ``logger.error``; if that raises, write it to stderr with the reason.

    rclpy's logger raises from a call site whose severity changed between calls, and any
    logger can fail (a closed stream). rclpy keys that check on the line that calls it, so
    each severity has its own function here (``warning_safely``), never a shared call.
    """
    try:
        logger.error(text)
    except Exception as exc:                              # noqa: B902 - the last defence
        stderr_line(f'{text} (the logger failed: {type(exc).__name__})')


def warning_safely(logger, text):
    """Log ``text`` with ``logger.warning``; if that raises, write it to stderr (as above)."""
    try:
        logger.warning(text)
    except Exception as exc:                              # noqa: B902 - the last defence
        stderr_line(f'{text} (the logger failed: {type(exc).__name__})')
