"""The diagnostic status of ``sim_node`` on ``/diagnostics`` (README, "Topics").

One status (``messages.DIAGNOSTIC_NAME``), published with every sample and on events
(failure, end of the run, pause). ``run_state`` chooses its level and message, the first
that applies of: a failed step (ERROR), a stopped recording (WARN), behind the requested
real-time factor (WARN), paused, duration reached, running. ``NodeDiagnostics`` adds the
key-values: the real-time factors and the state, the solver's (``outputs.solver_values``),
the commands' counts, the mode recomputations; ``Outputs.publish_diagnostics`` then adds
those of the reduced basis (for a ``reduced:`` scenario) and of the recording.
"""

from flex_deploy_sim.ros import outputs as out_mod


def run_state(failure, recording_error, behind, paused, done):
    """Return ``(level, message)`` of the node's status (module docstring)."""
    if failure is not None:
        return 'error', f'solver failed: {failure}'
    if recording_error is not None:
        return 'warn', recording_error
    if behind:
        return 'warn', 'behind the requested real-time factor'
    if paused:
        return 'ok', 'paused'
    if done:
        return 'ok', 'duration reached'
    return 'ok', 'running'


class NodeDiagnostics:
    """Publish a ``SimNode``'s diagnostic status; log a stopped recording once.

    Args:
        node: the ``SimNode``; its public status is read at every publish (``sim``,
            ``outputs``, ``cfg``, ``failure``, ``behind``, ``paused``, ``done``,
            ``achieved_rtf``, ``rejected``, ``accepted``, ``replayed``, ``clock_ns()``).
        L0_N: the initial angular momentum [kg m^2/s], shape (3,), of the drift values.
    """

    def __init__(self, node, L0_N):
        self.node = node
        self.L0_N = L0_N
        self._recording_reported = False

    def publish(self, obs=None, ns=None):
        """Publish the status of ``obs`` at ``ns`` [ns] (default: the current state, now)."""
        node = self.node
        outputs = node.outputs
        obs = node.sim.observe() if obs is None else obs
        ns = node.clock_ns() if ns is None else ns
        level, message = run_state(node.failure, outputs.recording_error, node.behind,
                                   node.paused, node.done)
        achieved = 'n/a' if node.achieved_rtf is None else float(node.achieved_rtf)
        values = [('real time factor (requested)', float(node.cfg['real_time_factor'])),
                  ('real time factor (achieved)', achieved),
                  ('state', message if level != 'error' else 'failed')]
        values += out_mod.solver_values(obs, self.L0_N)
        values += [(f'rejected commands ({k})', n) for k, n in node.rejected.items()]
        values += [(f'accepted commands ({k})', n) for k, n in node.accepted.items()]
        values += [('replayed commands', node.replayed),
                   ('modal recomputations', outputs.modal.recomputations)]
        outputs.publish_diagnostics(ns, level, message, values)
        if outputs.recording_error is not None and not self._recording_reported:
            self._recording_reported = True
            node.get_logger().error(outputs.recording_error + '; the simulation goes on')
