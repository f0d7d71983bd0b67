"""The published clock of ``sim_node`` and its samples.

Time (the ``sim_node`` module docstring): the published clock is ``offset + sim time``
[ns]; the offset grows at every reset so ``/clock`` never goes back. Every header stamp and
every recorded ``log_time`` is that clock. ``/clock`` goes out after every step, a sample
(the state topics of ``Outputs.publish_sample`` and a diagnostic status) every
``publish_period`` and at the end of the run.
"""

from flex_deploy_sim.ros import messages


class SamplePublisher:
    """Publish the clock and the samples of a simulation through an ``Outputs``.

    Args:
        sim: the ``Simulation``.
        outputs: the node's ``Outputs``.
        report: ``report(obs, ns, periodic)`` publishes the diagnostic status with a sample
            (``periodic``: only if its own period has passed or its level changed).

    Attributes:
        offset_ns: the published clock at sim time 0 [ns].
        initial_published: the sample of the current start state went out.
    """

    def __init__(self, sim, outputs, report):
        self.sim = sim
        self.outputs = outputs
        self.report = report
        self.offset_ns = 0
        self.initial_published = False
        self._last_clock_ns = -1
        #: The stamp [ns] of the last published sample, or None.
        self.last_sample_ns = None

    def clock_ns(self):
        """Return the published clock [ns]: the reset offset plus the sim time."""
        return self.offset_ns + messages.seconds_to_ns(self.sim.t)

    def latest_ns(self):
        """Return the later of the last published ``/clock`` and the clock now [ns]."""
        return max(self._last_clock_ns, self.clock_ns())

    def continue_after(self, ns):
        """Set the offset so that the clock, at sim time 0, is one step after ``ns`` [ns]."""
        self.offset_ns = ns + messages.seconds_to_ns(self.sim.dt)

    def publish_clock(self, ns):
        """Publish ``/clock`` at ``ns`` if that is later than the last one."""
        if ns > self._last_clock_ns:
            self.outputs.publish_clock(ns)
            self._last_clock_ns = ns

    def publish_initial(self):
        """Publish the clock and a sample of the current (start) state."""
        self.initial_published = False
        ns = self.clock_ns()
        self.publish_clock(ns)
        self.publish_sample(self.sim.observe(), ns)
        self.initial_published = True

    def publish_sample(self, obs, ns, last=False):
        """Publish the state topics of ``obs`` and the diagnostic status, stamped ``ns``.

        The status goes out at its own rate (``report(obs, ns, periodic=True)``), except
        with the first and the ``last`` sample of a run.
        """
        self.outputs.publish_sample(obs, ns)
        self.last_sample_ns = ns
        self.report(obs, ns, periodic=not last and self.initial_published)

    def publish_step(self, every, last):
        """After a step: publish the clock; a sample every ``every`` steps or when ``last``."""
        ns = self.clock_ns()
        self.publish_clock(ns)
        if self.sim.state.step_index % every == 0 or last:
            self.publish_sample(self.sim.observe(), ns, last)
