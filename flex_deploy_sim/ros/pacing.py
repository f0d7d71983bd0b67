"""Real-time pacing of ``sim_node``'s stepping: how far sim time may run, and how fast it ran.

Plain arithmetic on wall seconds (the node's steady clock) and clock seconds (the published
clock), no ROS. The pacing anchor is a ``(wall, clock)`` pair: at wall time ``w`` the clock
may reach ``clock + (w - wall) * real_time_factor``. When the node falls behind by more than
a step and a tick's worth, the anchor moves to now, so no backlog builds up, and the node
reports itself behind for a window of wall time. The achieved factor is the clock's advance
over the wall time of that window.
"""

from collections import deque

#: Wall seconds over which the achieved real-time factor is measured.
RATE_WINDOW = 2.0


class RealTimePacer:
    """The pacing anchor and the achieved real-time factor (module docstring).

    Attributes:
        achieved_rtf: sim seconds per wall second over the last window, or None (not yet
            measured over 0.2 s of wall time).
        behind: True while the pacing was re-anchored (behind) within the window.
    """

    def __init__(self):
        self.restart()

    def restart(self):
        """Drop the anchor and the measurements (pause, reset, a failure, a new factor)."""
        self._anchor = None          # (wall s, clock s) of the pacing anchor
        self._behind_since = None    # wall s of the last re-anchoring when behind
        self._window = deque()        # (wall s, clock s) per tick
        self.achieved_rtf = None
        self.behind = False

    @property
    def anchored(self):
        """False after ``restart`` until the next ``target``."""
        return self._anchor is not None

    def target(self, wall_s, clock_s, rtf):
        """Return the clock [s] the node may reach by ``wall_s`` (anchoring there if needed)."""
        if self._anchor is None:
            self._anchor = (wall_s, clock_s)
        return self._anchor[1] + (wall_s - self._anchor[0]) * rtf

    @staticmethod
    def step_allowed(clock_s, dt, target, rtf):
        """Return True if a step of ``dt`` [s] from ``clock_s`` stays within ``target``.

        Always with ``rtf`` 0 (as fast as possible).
        """
        return not (rtf > 0.0 and clock_s + dt > target + 1e-9 * dt)

    def measure(self, now, clock_s, dt, rtf, budget):
        """Update the anchor, ``behind`` and ``achieved_rtf`` at the end of a tick.

        ``now`` [wall s], ``clock_s`` [s]: the tick's end; ``dt``: the solver step [s];
        ``budget``: the tick's wall budget [s] (``tick_period``).
        """
        # Measured over at least ten steps' worth of wall time, so that whole-step pacing
        # does not show up as a wrong factor.
        window = max(RATE_WINDOW, 10.0 * dt / rtf) if rtf > 0.0 else RATE_WINDOW
        if rtf > 0.0:
            lag = self._anchor[1] + (now - self._anchor[0]) * rtf - clock_s
            if lag > dt + rtf * budget:      # behind: no backlog, pace from here
                self._anchor = (now, clock_s)
                self._behind_since = now
            # Behind while a re-anchoring happened within the window.
            self.behind = (self._behind_since is not None
                           and now - self._behind_since <= window)
        self._window.append((now, clock_s))
        while self._window and now - self._window[0][0] > window:
            self._window.popleft()
        first = self._window[0]
        if now - first[0] > 0.2:
            self.achieved_rtf = (clock_s - first[1]) / (now - first[0])
