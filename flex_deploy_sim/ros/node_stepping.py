"""The stepping loop of ``sim_node``: the timer tick, real-time pacing, failures, the end.

A steady-clock timer (a ROS-time timer in a node that itself uses sim time never fires)
ticks ``SteppingLoop.on_tick``: it takes whole solver steps towards the paced target
(``pacing.RealTimePacer``) for at most one ``tick_period`` of wall time. Before each step the
recorded commands that are due are re-applied; after it the clock, and every
``publish_period`` a sample, go out. A step that does not converge leaves the state as it
was: the loop logs it, reports it, finishes the recording and stops advancing until a reset.
``duration`` reached ends the run (``done``).
"""

from rclpy.clock import Clock, ClockType

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros.node_parameters import publish_steps
from flex_deploy_sim.ros.pacing import RealTimePacer


class SteppingLoop:
    """Advance the simulation on a steady-clock timer (module docstring).

    Args:
        node: the ``rclpy`` node that owns the timer and the guard condition (and logs).
        sim: the ``Simulation``.
        cfg: the node's live parameter values (``real_time_factor``, ``tick_period``,
            ``duration``, ``publish_period``), read at every tick.
        publishing: the node's ``SamplePublisher`` (clock and samples).
        outputs: the node's ``Outputs`` (its recording is finished after a failure).
        before_step: called before each step (re-applies the due recorded commands).
        report: called without arguments to publish the diagnostic status now.

    Attributes:
        paused, failure (the failed step's error text, or None), done (``duration``
        reached), steps (steps taken), pacer.
    """

    def __init__(self, node, sim, cfg, publishing, outputs, before_step, report):
        self.node = node
        self.sim = sim
        self.cfg = cfg
        self.publishing = publishing
        self.outputs = outputs
        self.before_step = before_step
        self.report = report
        self.paused = False
        self.failure = None
        self.done = False
        self.steps = 0
        self.pacer = RealTimePacer()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(cfg['tick_period'], self.on_tick, clock=self._steady)
        self._kick = node.create_guard_condition(self.on_tick)

    def set_tick_period(self, period):
        """Change the timer's period [wall s]."""
        self._timer.timer_period_ns = int(round(period * 1e9))

    def restart(self):
        """Clear a failure and the end of the run, and restart the pacing (a reset)."""
        self.failure = None
        self.done = False
        self.pacer.restart()

    def _wall(self):
        return self._steady.now().nanoseconds * 1e-9

    def duration_reached(self):
        """Return True once the published clock reached ``duration`` (when it is > 0)."""
        duration = self.cfg['duration']
        return duration > 0.0 and self.publishing.clock_ns() >= messages.seconds_to_ns(
            duration) - messages.seconds_to_ns(1e-9 * self.sim.dt)

    def on_tick(self):
        """Advance whole steps towards the paced target, for at most one tick's wall budget.

        If the budget ran out with work still due (real_time_factor 0, or behind), the
        guard condition is triggered so the executor comes back as soon as it has served
        the other ready callbacks: waiting for the timer instead would idle, since a timer
        whose callback overran its period skips to the next period boundary.
        """
        if not self.publishing.initial_published:
            self.publishing.publish_initial()
        if self.paused or self.failure is not None or self.done:
            return
        pacer = self.pacer
        start = self._wall()
        rtf = self.cfg['real_time_factor']
        budget = self.cfg['tick_period']
        dt = self.sim.dt
        target = pacer.target(start, self.publishing.clock_ns() * 1e-9, rtf)
        while True:
            if self.duration_reached():
                self._finish()
                break
            if not pacer.step_allowed(self.publishing.clock_ns() * 1e-9, dt, target, rtf):
                break
            if not self._advance():
                break
            if self._wall() - start >= budget:
                if not self.done:
                    self._kick.trigger()
                break
        if not pacer.anchored:        # a failed step (or a replayed reset) restarted it
            return
        pacer.measure(self._wall(), self.publishing.clock_ns() * 1e-9, dt, rtf, budget)

    def _advance(self):
        """Take one solver step (after due replayed commands); return False on failure."""
        self.before_step()
        try:
            self.sim.advance()
        except ConvergenceError as exc:
            self._fail(exc)
            return False
        self.steps += 1
        every = publish_steps(self.cfg['publish_period'], self.sim.dt)
        self.publishing.publish_step(every, self.duration_reached())
        return True

    def _fail(self, exc):
        logger = self.node.get_logger()
        self.failure = str(exc)
        logger.error(f'solver step failed, the node stops advancing (call ~/reset to '
                     f'recover): {exc}')
        self.report()
        recorder = self.outputs.recorder
        if recorder is not None and recorder.is_open:
            self.outputs.close()
            logger.info(f'recording {recorder.path} finished after the solver failure')
        self.pacer.restart()

    def _finish(self):
        if not self.done:
            self.done = True
            self.report()
            self.node.get_logger().info(f'duration {self.cfg["duration"]:g} s reached at sim '
                                        f'time {self.sim.t:g} s')
