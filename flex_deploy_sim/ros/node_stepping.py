"""The stepping loop of ``sim_node``: the timer tick, real-time pacing, failures, the end.

A steady-clock timer (a ROS-time timer in a node that itself uses sim time never fires)
ticks ``SteppingLoop.on_tick``: it takes whole solver steps towards the paced target
(``pacing.RealTimePacer``) for at most one ``tick_period`` of wall time. Before each step the
recorded commands that are due are re-applied; after it the clock, and every
``publish_period`` a sample, go out. ``duration`` reached ends the run (``done``).

A step that does not converge leaves the state as it was, and so does an unexpected
exception anywhere in a tick (the tick is guarded, ``callback_guard``): the loop logs it,
reports it, writes out what the recording holds so far and stops advancing until a reset;
the recording stays open, so that after ``~/reset`` the run goes on into the same file. With
``exit_on_failure`` the loop instead finishes the recording and asks the node to exit with
code 1 (``exit_reason``); it does the same when the recording fails (a full disk).
"""

from rclpy.clock import Clock, ClockType

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.ros import messages
from flex_deploy_sim.ros.diagnostics import latch_text
from flex_deploy_sim.ros.node_parameters import publish_steps
from flex_deploy_sim.ros.pacing import RealTimePacer


def flush_recording(outputs, due_only=False):
    """Write out the open chunk of the recording of ``outputs`` (if its recorder can).

    ``due_only``: only if it is ``record_flush_period`` old (``McapRecorder.flush_if_due``,
    called at every tick so that nothing waits in memory longer than that while the node
    writes nothing: paused, failed, done); otherwise now (``flush``: a failure, a pause). A
    failed write stops the recording like a failed message: ``outputs.recording_error``.
    """
    rec = outputs.recorder
    flush = getattr(rec, 'flush_if_due' if due_only else 'flush', None)
    if not callable(flush) or not rec.is_open:
        return
    if flush() is False and rec.error is not None and outputs.recording_error is None:
        outputs.recording_error = rec.error


class SteppingLoop:
    """Advance the simulation on a steady-clock timer (module docstring).

    Args:
        node: the ``rclpy`` node that owns the timer and the guard condition (and logs).
        sim: the ``Simulation``.
        cfg: the node's live parameter values (``real_time_factor``, ``tick_period``,
            ``duration``, ``publish_period``), read at every tick.
        publishing: the node's ``SamplePublisher`` (clock and samples).
        outputs: the node's ``Outputs`` (written out after a failure, finished before an
            exit).
        before_step: called before each step (re-applies the due recorded commands).
        report: called without arguments to publish the diagnostic status now.
        guard: a ``CallbackGuard`` for the timer and guard-condition callbacks (None: not
            guarded); an exception it catches is a failure of the loop.

    Attributes:
        paused, failure (the failed step's error text, or None), failure_status (the
        diagnostic message of the failure, or None), done (``duration`` reached),
        exit_reason (why the node must exit with code 1, ``exit_on_failure``, or None),
        steps (steps taken), pacer.
    """

    def __init__(self, node, sim, cfg, publishing, outputs, before_step, report, guard=None):
        self.node = node
        self.sim = sim
        self.cfg = cfg
        self.publishing = publishing
        self.outputs = outputs
        self.before_step = before_step
        self.report = report
        self.paused = False
        self.failure = None
        self.failure_status = None
        self.exit_reason = None
        self.done = False
        self.steps = 0
        self.pacer = RealTimePacer()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        tick = self.on_tick
        if guard is not None:
            tick = guard.wrap('the stepping timer', self.on_tick, on_error=self._tick_failed)
        self._timer = node.create_timer(cfg['tick_period'], tick, clock=self._steady)
        self._kick = node.create_guard_condition(tick)
        #: ``gate()`` -> False holds the next step (``wrench_lockstep``); None: never.
        self.gate = None

    def kick(self):
        """Run a tick as soon as the executor is free (a held step may go on now)."""
        self._kick.trigger()

    def set_tick_period(self, period):
        """Change the timer's period [wall s]."""
        self._timer.timer_period_ns = int(round(period * 1e9))

    def restart(self):
        """Clear a failure and the end of the run, and restart the pacing (a reset)."""
        self.failure = None
        self.failure_status = None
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
        if self.exit_reason is not None:
            return
        flush_recording(self.outputs, due_only=True)
        if not self.publishing.initial_published:
            self.publishing.publish_initial()
        if self._recording_failed() or self.paused or self.failure is not None or self.done:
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
            if self.gate is not None and not self.gate():
                break                 # the lockstep waits for a wrench (sim_node)
            if not self._advance() or self._recording_failed():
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
        hinges = getattr(self.sim.state, 'hinges', None)
        n_events = len(hinges.events) if hinges is not None else 0
        try:
            self.sim.advance()
        except ConvergenceError as exc:
            self._fail(str(exc), f'solver failed: {exc}', 'solver step failed')
            return False
        self.steps += 1
        if hinges is not None:
            # A latch in this step: an event on ~/events (recorded; replay shows it).
            for ev in self.sim.state.hinges.events[n_events:]:
                self.outputs.publish_event(latch_text(ev), self.publishing.clock_ns())
        every = publish_steps(self.cfg['publish_period'], self.sim.dt)
        self.publishing.publish_step(every, self.duration_reached())
        return True

    def _tick_failed(self, text):
        """Stop advancing after an unexpected exception in a tick (the guard's handler)."""
        if self.failure is None and self.exit_reason is None:
            self._fail(f'unexpected exception in {text}',
                       f'stepping stopped: unexpected exception in {text}',
                       'the stepping timer failed')

    def _fail(self, failure, status, what):
        """Stop advancing: log ``what`` and ``failure``, report, keep or finish the recording."""
        logger = self.node.get_logger()
        self.failure = failure
        self.failure_status = status
        self.pacer.restart()
        if self.cfg.get('exit_on_failure'):
            logger.error(f'{what} at sim time {self.sim.t:g} s: {failure}; exit_on_failure is '
                         'true: finishing the recording and exiting with code 1')
            self._report()
            self._exit(f'{what} at sim time {self.sim.t:g} s: {failure}')
            return
        logger.error(f'{what} at sim time {self.sim.t:g} s, the node stops advancing (call '
                     f'~/reset to recover): {failure}')
        self._report()
        flush_recording(self.outputs)

    def _recording_failed(self):
        """With ``exit_on_failure``, exit once the recording failed; return True then."""
        error = self.outputs.recording_error
        if error is None or not self.cfg.get('exit_on_failure'):
            return False
        if self.exit_reason is None:
            self._report()          # the ERROR status and its log line, once
            self._exit(f'the recording failed: {error}')
        return True

    def _exit(self, reason):
        """Finish the recording and ask the node to exit with code 1 (``exit_reason``)."""
        self.exit_reason = reason
        recorder = self.outputs.recorder
        if recorder is not None and recorder.is_open:
            self.outputs.close()
            self.node.get_logger().info(f'recording {recorder.path} finished')

    def _report(self):
        """Publish the diagnostic status; an exception there must not hide the failure."""
        try:
            self.report()
        except Exception as exc:
            self.node.get_logger().error(f'the diagnostic status could not be published: '
                                         f'{type(exc).__name__}: {exc}')

    def _finish(self):
        if not self.done:
            self.done = True
            self.report()
            self.node.get_logger().info(f'duration {self.cfg["duration"]:g} s reached at sim '
                                        f'time {self.sim.t:g} s')
