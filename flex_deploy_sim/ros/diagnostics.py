"""The diagnostic status of ``sim_node`` on ``/diagnostics`` (docs/reference.md, "Topics").

One status, named ``'<node name>: solver'`` (the diagnostic_updater convention, so that two
simulators in a graph are told apart), published at its own rate: with a sample when
``diagnostics_period`` wall seconds have passed since the last one or its level changed,
with the first and last sample of a run, and at once on events (failure, end of the run,
pause, reset, a caught callback exception, a hub wrench timeout). A steady-clock timer
(``on_timer``, every ``diagnostics_period``, or ``IDLE_PERIOD`` when that is 0) publishes the
status when no sample did for most of a period, so a paused, failed or finished node still
reports at the diagnostics rate and a monitor that joins late sees its state. ``run_state``
chooses its level and message, the first that applies of: a failed step (ERROR), an
unexpected exception in a callback whose last call raised (ERROR, ``callback_guard``), a
failed recording (ERROR, naming the file and the OS's reason), a hub wrench dropped by its
timeout, the recording's file removed from its path (WARN, ``recorder.FileWatch``) or
another node of the same name in the graph (WARN, ``NameWatch``), behind the requested
real-time factor (WARN), paused, duration reached, running.
``NodeDiagnostics`` adds the key-values: the real-time factors and the state, the solver's
(``outputs.solver_values``), the commands' counts (and every counter of the command intake's
``stats()``), the hub wrench held, the mode recomputations, the callback exceptions;
``Outputs.publish_diagnostics`` then adds those of the reduced basis (for a ``reduced:``
scenario) and of the recording (its ``recorded messages`` are those that reached the file).
"""

import time

from flex_deploy_sim.recording.recorder import FileWatch
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.callback_guard import describe

#: The timer's period [wall s] when ``diagnostics_period`` is 0 (every sample).
IDLE_PERIOD = 1.0
#: The timer publishes when the last status is this fraction of its period old.
TIMER_DUE = 0.9


def timer_period(diagnostics_period):
    """Return the diagnostics timer's period [wall s] for ``diagnostics_period`` [s]."""
    return diagnostics_period if diagnostics_period > 0.0 else IDLE_PERIOD


def run_state(failure, recording_error, behind, paused, done, callback_error=None,
              wrench_warning=None):
    """Return ``(level, message)`` of the node's status (module docstring).

    ``failure``: the message of a failed step (``SteppingLoop.failure_status``) or None;
    ``recording_error``: why the recording stopped, or None; ``callback_error``: the
    ``'<callback>: <Type>: <message>'`` of a callback whose last call raised, or None;
    ``wrench_warning``: why the hub wrench dropped to zero (``wrench_timeout``), or None.
    """
    if failure is not None:
        return 'error', failure
    if callback_error is not None:
        return 'error', f'unexpected exception in {callback_error}'
    if recording_error is not None:
        return 'error', recording_error
    if wrench_warning is not None:
        return 'warn', wrench_warning
    if behind:
        return 'warn', 'behind the requested real-time factor'
    if paused:
        return 'ok', 'paused'
    if done:
        return 'ok', 'duration reached'
    return 'ok', 'running'


def written_messages(recorder):
    """Return the messages of ``recorder`` that reached its file (``written_count``)."""
    return int(recorder.written_count)


def command_stats(commands):
    """Return the key-values of ``commands.stats()`` (the intake's counters), if it has one.

    An exception of ``stats()`` becomes one key-value saying so (the status still goes out).
    """
    stats = getattr(commands, 'stats', None)
    if not callable(stats):
        return []
    try:
        return [(str(key), value) for key, value in stats().items()]
    except Exception as exc:
        return [('command stats', f'unavailable: {describe(exc)}')]


def latch_text(event):
    """Return the text of a ``solver.driven.LatchEvent`` (``~/events``, diagnostics)."""
    return (f'latch {event.name}: at t = {event.t:.9g} s, angle {event.angle:.9g} rad, '
            f'rate {event.rate:.6g} rad/s, energy lost {event.energy_lost:.6g} J')


def latch_values(state):
    """Return the key-values of the driven hinges' latches at ``state`` (none without)."""
    hs = getattr(state, 'hinges', None)
    if hs is None:
        return []
    return [(f'latch {ev.name}', f'{latch_text(ev)}; peak torque since '
                                 f'{hs.peak_latched[ev.hinge]:.6g} N m') for ev in hs.events]


def world_frame(sim):
    """Return what the node's world frame is for ``sim``: N, or the orbit frame O."""
    if sim.scenario.orbit is not None:
        return 'O (orbit frame, LVLH: x radial out, y along-track, z orbit normal)'
    return 'N (inertial)'


class NameWatch:
    """Notice another node with this node's name and namespace in the ROS graph.

    ROS 2 lets two nodes take one name; their topics, services and parameters then mix
    (two simulators answer one ``~/reset``, a monitor sees two streams on one topic).
    ``check`` looks at the graph at most once per ``period`` wall seconds (discovery takes a
    moment, so a twin started at the same time is found within a period or two) and returns
    the warning while the twin is there; ``found`` is true at the check that found it, so
    the caller logs it once.
    """

    def __init__(self):
        self.warning = None
        self.found = False
        self._next = None

    def check(self, node, now, period):
        """Return the warning (or None) of ``node`` at wall time ``now`` [s]."""
        self.found = False
        graph = getattr(node, 'get_node_names_and_namespaces', None)
        if not callable(graph) or (self._next is not None and now < self._next):
            return self.warning
        self._next = now + max(period, 0.5)
        name, namespace = node.get_name(), node.get_namespace()
        count = sum(1 for n, ns in graph() if n == name and ns == namespace)
        if count <= 1:
            self.warning = None
            return None
        full = namespace.rstrip('/') + '/' + name
        warning = (f'{count} nodes named {full} are in the ROS graph: their topics, services '
                   f'and parameters mix; start each simulator with its own name '
                   f'(--ros-args -r __node:=NAME)')
        self.found = self.warning is None
        self.warning = warning
        return warning


class NodeDiagnostics:
    """Publish a ``SimNode``'s diagnostic status; log a stopped recording once.

    Args:
        node: the ``SimNode``; its public status is read at every publish (``sim``,
            ``outputs``, ``cfg``, ``failure_status``, ``behind``, ``paused``, ``done``,
            ``achieved_rtf``, ``rejected``, ``accepted``, ``replayed``, ``commands``,
            ``guard``, ``clock_ns()``).
        L0_N: the initial angular momentum [kg m^2/s], shape (3,), of the drift values.
    """

    def __init__(self, node, L0_N, clock=time.monotonic):
        self.node = node
        self.L0_N = L0_N
        self._recording_reported = False
        self.file_watch = FileWatch()    # the recording's file removed from its path: WARN
        self.name_watch = NameWatch()    # another node of this name in the graph: WARN
        self._clock = clock
        self._last = None            # (wall s, level) of the last status published
        self.published = 0

    def on_timer(self):
        """Publish the current status unless one went out within most of the timer's period.

        Returns True if published.
        """
        period = timer_period(self.node.cfg.get('diagnostics_period', 0.0))
        if self._last is not None and self._clock() - self._last[0] < TIMER_DUE * period:
            return False
        return self.publish()

    def publish(self, obs=None, ns=None, periodic=False):
        """Publish the status of ``obs`` at ``ns`` [ns] (default: the current state, now).

        ``periodic``: skip it unless ``diagnostics_period`` wall seconds have passed since
        the last status or the level changed (0 = never skip). Returns True if published.
        """
        node = self.node
        outputs = node.outputs
        guard = getattr(node, 'guard', None)
        wrench = getattr(node, 'wrench', None)
        wrench_warn, wrench_text = wrench.status() if wrench is not None else (False, 'none')
        now = self._clock()
        period = node.cfg.get('diagnostics_period', 0.0)
        ns = node.clock_ns() if ns is None else ns
        warnings = [f'hub wrench {wrench_text}' if wrench_warn else None,
                    self.file_watch.check(outputs.recorder, ns, now, period),
                    self.name_watch.check(node, now, period)]
        for watch in (self.file_watch, self.name_watch):
            if watch.found:
                node.get_logger().warning(watch.warning)
        level, message = run_state(node.failure_status, outputs.recording_error, node.behind,
                                   node.paused, node.done,
                                   guard.active if guard is not None else None,
                                   '; '.join(w for w in warnings if w) or None)
        if (periodic and period > 0.0 and self._last is not None and self._last[1] == level
                and now - self._last[0] < period):
            return False
        self._last = (now, level)
        self.published += 1
        obs = node.sim.observe() if obs is None else obs
        # The state of the run itself: a callback's or the recording's error is not one.
        state = ('failed' if node.failure is not None
                 else run_state(None, None, node.behind, node.paused, node.done)[1])
        achieved = 'n/a' if node.achieved_rtf is None else float(node.achieved_rtf)
        values = [('real time factor (requested)', float(node.cfg['real_time_factor'])),
                  ('real time factor (achieved)', achieved),
                  ('state', state),
                  ('world frame', f'{node.cfg.get("frame_id", "world")} = '
                                  f'{world_frame(node.sim)}')]
        values += out_mod.solver_values(obs, self.L0_N)
        values += [(f'rejected commands ({k})', n) for k, n in node.rejected.items()]
        values += [(f'accepted commands ({k})', n) for k, n in node.accepted.items()]
        values += command_stats(node.commands)
        efforts = getattr(node, 'efforts', None)
        values += [('hinge efforts', efforts.status()[1] if efforts is not None else 'none')]
        values += [('hub wrench', wrench_text),
                   ('lockstep timeouts', getattr(node, 'lockstep_timeouts', 0))]
        values += [('replayed commands', node.replayed),
                   ('modal recomputations', outputs.modal.recomputations)]
        values += latch_values(node.sim.state)
        if guard is not None:
            values += guard.values()
        outputs.publish_diagnostics(ns, level, message, values)
        if outputs.recording_error is not None and not self._recording_reported:
            self._recording_reported = True
            goes_on = ('exit_on_failure is true: the node finishes and exits with code 1'
                       if node.cfg.get('exit_on_failure') else 'the simulation goes on')
            node.get_logger().error(f'{outputs.recording_error}; {goes_on}')
        return True
