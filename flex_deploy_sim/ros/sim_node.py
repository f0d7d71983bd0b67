"""The ``sim_node`` executable: the ROS 2 node that steps a scenario and publishes its state.

``ros2 run flex_deploy_sim sim_node --ros-args --params-file config/sim_node.yaml`` (or the
same entry point from the venv). The node wraps the ``Simulation`` façade and adds nothing to
the physics: a steady-clock timer advances whole solver steps at the requested real-time
factor, hinge commands replace the hinge schedules through ``HingeCommander``, and
:class:`flex_deploy_sim.ros.outputs.Outputs` builds, serializes, publishes and records every
message. Topics, parameters and services are listed in docs/reference.md.

Time: the published clock is ``offset + sim time`` [ns]; the offset grows at every reset so
``/clock`` never goes back. Every header stamp and every recorded ``log_time`` is that clock.
A command is applied at the sim time it is received, before the step that starts then; a
recorded command is re-applied (``replay_commands``) before the step that starts at its
recorded time, and a recorded reset (``~/events``) at the clock it happened, so a
re-simulation takes exactly the same steps.

``SimNode`` composes one part per concern: ``node_parameters`` (declaration and checks),
``node_commands`` (command intake), ``command_replay`` (re-simulation), ``node_stepping``
(the timer tick and failures, with ``pacing``), ``node_publishing`` (the clock and the
samples), ``diagnostics`` (the status); it wires them, serves the services, applies live
parameter changes and resets.

Faults: the timer, the services and the parameter callback are guarded
(``callback_guard.CallbackGuard``): an unexpected exception is logged (type and message,
rate-limited), shown as an ERROR status on ``/diagnostics``, answered (a service with
``success = False`` and the reason, a parameter change refused with it) and the node keeps
spinning; in the timer it stops the stepping as a failed step does. After a failed step the
recording stays open and ``~/reset`` goes on recording into the same file. With
``exit_on_failure`` (default: ``duration`` > 0) a failed step, or a failed recording,
finishes the recording and ends ``run`` with exit code 1.
"""

import argparse
import sys
import time

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import SetBool, Trigger

from flex_deploy_sim import jit
from flex_deploy_sim.errors import CommandError, FlexDeployError
from flex_deploy_sim.fem.modes import check_modes_memory
from flex_deploy_sim.recording.recorder import McapRecorder
from flex_deploy_sim.ros import node_parameters
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.callback_guard import CallbackGuard
from flex_deploy_sim.ros.command_replay import CommandReplay, load_replay
from flex_deploy_sim.ros.diagnostics import NodeDiagnostics, timer_period, world_frame
from flex_deploy_sim.ros.diagnostics import written_messages
from flex_deploy_sim.ros.hinge_efforts import EffortInput
from flex_deploy_sim.ros.hub_wrench import WrenchInput
from flex_deploy_sim.ros.node_commands import CommandIntake, hold_current_angles
from flex_deploy_sim.ros.node_commands import make_commander
from flex_deploy_sim.ros.node_parameters import NodeConfigError, PARAMETER_HELP
from flex_deploy_sim.ros.node_publishing import SamplePublisher
from flex_deploy_sim.ros.node_stepping import flush_recording, SteppingLoop
from flex_deploy_sim.ros.replay import message_class
from flex_deploy_sim.ros.stop_signals import init_rclpy, StopSignals
from flex_deploy_sim.ros.tf_frames import tf_message_class, TF_STATIC_TOPIC, TF_TOPIC
from flex_deploy_sim.simulation import Simulation

# What other modules import from here (tests, bench, the console script).
__all__ = ['main', 'message_class', 'NodeConfigError', 'run', 'SimNode']

EXIT_OK = 0
EXIT_ERROR = 1
NODE_NAME = 'sim_node'


def strip_ros_args(argv):
    """Return ``argv`` without the ROS arguments (``--ros-args`` and everything after it)."""
    argv = list(argv)
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return argv


def build_parser():
    """Return the argument parser of ``sim_node``."""
    return argparse.ArgumentParser(
        prog='sim_node',
        description='flex_deploy_sim simulation node (ROS 2): steps a scenario, publishes '
                    'its state, takes hinge commands, records MCAP.',
        epilog=(PARAMETER_HELP + '\nROS arguments go after --ros-args, e.g. '
                '--ros-args --params-file config/sim_node.yaml'),
        formatter_class=argparse.RawDescriptionHelpFormatter)


class SimNode(Node):
    """Step a scenario on a steady-clock timer; publish, record, take hinge commands.

    Keyword arguments go to ``rclpy.node.Node`` (``context``, ``parameter_overrides``,
    ``namespace``). Raises NodeConfigError (a bad parameter), ScenarioError or
    RecordingError at construction; the node is destroyed first.

    Attributes (read by tests and the bench): ``sim``, ``outputs``, ``cfg`` (the parameter
    values), ``paused``, ``failure`` (the error text of a failed step, or None), ``done``
    (duration reached), ``exit_reason`` (why ``run`` must exit with code 1, or None),
    ``rejected`` and ``accepted`` (per command kind), ``replayed``, ``steps``,
    ``achieved_rtf``, ``behind``. Its parts: ``guard`` (``CallbackGuard``), ``commands``
    (``CommandIntake``), ``replay`` (``CommandReplay``), ``publishing``
    (``SamplePublisher``), ``stepping`` (``SteppingLoop``), ``diagnostics``
    (``NodeDiagnostics``).
    """

    def __init__(self, node_name=NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self.outputs = None
        try:
            self._setup()
        except BaseException:
            self.close()
            self.destroy_node()
            raise

    def _setup(self):
        self.guard = CallbackGuard(self.get_logger())
        self.cfg = node_parameters.declare_parameters(self)
        cfg = self.cfg
        # A cold kernel cache compiles for a minute: say so at once, in the node's log.
        jit.set_compile_notice(self.get_logger().info)
        self.sim = Simulation(cfg['scenario'], cfg['scenario_overrides'] or None)
        frames = node_parameters.frame_names(cfg, self.sim.scenario)
        if not self.sim.reduced:
            # The modal outputs' dense analysis: refuse a model too large for it now, not
            # in a callback (ScenarioError, ends in 'cannot start').
            check_modes_memory(self.sim.model)
        node_parameters.publish_steps(cfg['publish_period'], self.sim.dt)
        commander = make_commander(self.sim.model, cfg['default_max_rate'], cfg['max_accel'],
                                   cfg['max_jerk'])
        self._apply_auto_deploy()
        L0_N = self.sim.observe().angular_momentum_N.copy()
        self.replay = CommandReplay(load_replay(cfg['replay_commands'], self.sim,
                                                self.get_logger()))

        names = out_mod.topic_names(resolve=self.resolve_topic_name)
        qos = QoSProfile(depth=out_mod.QOS_DEPTH)
        publishers = {}
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        for key, (rel, _) in {**out_mod.STATE_TOPICS, **out_mod.EVENT_TOPICS}.items():
            msg_class = message_class(out_mod.topic_type(key))
            publishers[key] = self.create_publisher(
                msg_class, rel, latched if key in out_mod.LATCHED else qos)
        tf_class = tf_message_class()            # None without tf2_msgs: /tf is recorded only
        if tf_class is not None:
            publishers['tf'] = self.create_publisher(tf_class, TF_TOPIC, qos)
            publishers['tf_static'] = self.create_publisher(tf_class, TF_STATIC_TOPIC, latched)
        recorder = self._open_recorder() if cfg['record_path'] else None
        self.outputs = out_mod.Outputs(
            self.sim, cfg['frame_id'], cfg['hub_frame_id'], names=names,
            publishers=publishers, recorder=recorder, n_modes=cfg['modal.n_modes'],
            recompute_angle=cfg['modal.recompute_angle'], frames=frames)
        self.outputs.diagnostic_name = f'{self.get_name()}: solver'
        self.diagnostics = NodeDiagnostics(self, L0_N)
        self.publishing = SamplePublisher(self.sim, self.outputs, self.publish_diagnostics)
        self.wrench = WrenchInput(self.sim, cfg['wrench_timeout'])
        self.efforts = EffortInput(self.sim, cfg['effort_timeout'])
        self.commands = CommandIntake(
            self, self.sim, self.outputs, commander, self.clock_ns, qos, wrench=self.wrench,
            wrench_frames=(cfg['hub_frame_id'], cfg['frame_id'],
                           self.sim.scenario.orbit is not None),
            on_wrench=self._wake, guard=self.guard, refusal=self._refusal,
            efforts=self.efforts)
        self._lockstep_wait = None
        self.lockstep_timeouts = 0
        guard = self.guard
        self.create_service(Trigger, '~/reset', guard.wrap('the ~/reset service',
                                                           self._on_reset, self._answer_failed))
        self.create_service(SetBool, '~/pause', guard.wrap('the ~/pause service',
                                                           self._on_pause, self._answer_failed))
        self.stepping = SteppingLoop(self, self.sim, cfg, self.publishing, self.outputs,
                                     self._before_step, self.publish_diagnostics, guard)
        self.stepping.gate = self._lockstep_gate
        self._diagnostics_timer = self.create_timer(
            timer_period(cfg['diagnostics_period']),
            guard.wrap('the diagnostics timer', self.diagnostics.on_timer),
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(guard.wrap(
            'the parameter callback', self._on_set_parameters, self._parameters_failed))
        self.get_logger().info(
            f'scenario {self.sim.scenario.name} ({self.sim.scenario.model}, dt = '
            f'{self.sim.dt:g} s), real_time_factor {cfg["real_time_factor"]:g}, publishing '
            f'every {node_parameters.publish_steps(cfg["publish_period"], self.sim.dt)} steps'
            f', world frame {cfg["frame_id"]!r} = {world_frame(self.sim)}'
            + (f', recording to {recorder.path}' if recorder else '')
            + (f', replaying {len(self.replay)} commands' if self.replay else ''))

    def _open_recorder(self):
        """Return the ``McapRecorder`` of ``record_path`` (``record_flush_period`` passed on)."""
        cfg = self.cfg
        return McapRecorder(
            cfg['record_path'],
            metadata=out_mod.recording_metadata(self.sim,
                                                node_parameters.parameter_strings(cfg)),
            overwrite=cfg['record_overwrite'], flush_period=cfg['record_flush_period'])

    # -- the parts' status, as attributes of the node

    @property
    def paused(self):
        """True while sim time stands still (the ``~/pause`` service)."""
        return self.stepping.paused

    @property
    def failure(self):
        """The error text of the failed step the node stopped at, or None."""
        return self.stepping.failure

    @property
    def failure_status(self):
        """The diagnostic message of the failure the node stopped at, or None."""
        return self.stepping.failure_status

    @property
    def exit_reason(self):
        """Why the node must exit with code 1 (``exit_on_failure``), or None."""
        return self.stepping.exit_reason

    @property
    def done(self):
        """True once ``duration`` is reached."""
        return self.stepping.done

    @property
    def steps(self):
        """Solver steps taken since the node started (resets included)."""
        return self.stepping.steps

    @property
    def achieved_rtf(self):
        """The measured real-time factor, or None (``pacing.RealTimePacer``)."""
        return self.stepping.pacer.achieved_rtf

    @property
    def behind(self):
        """True while the node cannot keep the requested real-time factor."""
        return self.stepping.pacer.behind

    @property
    def rejected(self):
        """Rejected commands per kind."""
        return self.commands.rejected

    @property
    def accepted(self):
        """Accepted commands per kind."""
        return self.commands.accepted

    @property
    def replayed(self):
        """Recorded commands and resets re-applied so far (``replay_commands``)."""
        return self.replay.replayed

    @property
    def commander(self):
        """The ``HingeCommander`` the commands go through."""
        return self.commands.commander

    # -- wiring

    def clock_ns(self):
        """Return the published clock [ns]: the reset offset plus the sim time."""
        return self.publishing.clock_ns()

    def publish_diagnostics(self, obs=None, ns=None, periodic=False):
        """Publish the diagnostic status of ``obs`` at ``ns`` (default: now).

        ``periodic``: only if ``diagnostics_period`` of wall time has passed since the last
        status or its level changed (the samples' status); else at once (events).
        """
        self.diagnostics.publish(obs, ns, periodic)

    def handle_command(self, kind, msg, data):
        """Record a command, then apply it or reject it (``CommandIntake.handle``)."""
        return self.commands.handle(kind, msg, data)

    def _apply_auto_deploy(self):
        if not self.cfg['auto_deploy']:
            hold_current_angles(self.sim)

    def _before_step(self):
        """Before each step: re-apply what is due, drop a wrench older than its timeout."""
        self._apply_due_replay()
        if self.wrench.expire(self.clock_ns()):
            self.get_logger().warning(
                f'~/hub/wrench: no new wrench for {self.cfg["wrench_timeout"]:g} s of sim '
                f'time (wrench_timeout): the hub wrench drops to zero at '
                f'{self.clock_ns() * 1e-9:.9g} s')
            self.publish_diagnostics()
        dropped = self.efforts.expire(self.clock_ns())
        if dropped:
            self.get_logger().warning(
                f'~/hinge_efforts: no new effort for {", ".join(dropped)} for '
                f'{self.cfg["effort_timeout"]:g} s of sim time (effort_timeout): back to the '
                f"drive's own torque at {self.clock_ns() * 1e-9:.9g} s")
            self.publish_diagnostics()

    def _refusal(self):
        """Return why commands are refused now (the node stopped after a failure), or None."""
        stepping = getattr(self, 'stepping', None)
        if stepping is None or stepping.failure is None:
            return None
        return (f'the node stopped advancing at sim time {self.sim.t:g} s after a failure '
                f'({stepping.failure}); call ~/reset first')

    def _wake(self):
        """Let a waiting lockstep step on at once (a wrench arrived)."""
        stepping = getattr(self, 'stepping', None)
        if stepping is not None and self._lockstep_wait is not None:
            stepping.kick()

    def _lockstep_gate(self):
        """Return True if the next step may go (``wrench_lockstep``, hub_wrench module).

        The step after a published sample waits until a wrench stamped at that sample (or
        later) has been taken, at most ``lockstep_timeout`` wall seconds (then WARN, on).
        """
        if not self.cfg['wrench_lockstep']:
            return True
        sample_ns = self.publishing.last_sample_ns
        if sample_ns is None or self.wrench.answered(sample_ns):
            self._lockstep_wait = None
            return True
        now = time.monotonic()
        if self._lockstep_wait is None or self._lockstep_wait[0] != sample_ns:
            self._lockstep_wait = (sample_ns, now)
            return False
        if now - self._lockstep_wait[1] < self.cfg['lockstep_timeout']:
            return False
        self.lockstep_timeouts += 1
        self.get_logger().warning(
            f'wrench_lockstep: no ~/hub/wrench answered the sample at {sample_ns * 1e-9:.9g} '
            f's within {self.cfg["lockstep_timeout"]:g} s: stepping on with the held wrench',
            throttle_duration_sec=5.0)
        self._lockstep_wait = None
        return True

    def _apply_due_replay(self):
        """Re-apply the recorded commands and resets that are due at the current clock."""
        for kind, msg, data in self.replay.due(self.clock_ns):
            if kind != 'events':
                self.handle_command(kind, msg, data)
            elif msg.data == 'reset':
                self.reset()

    # -- services

    def _on_reset(self, request, response):
        response.message = self.reset()
        response.success = True
        return response

    def _answer_failed(self, text, request, response):
        """Answer a service whose callback raised: ``success`` false, the reason."""
        response.success = False
        response.message = f'failed: unexpected exception in {text}'
        self._report_quietly()
        return response

    def _parameters_failed(self, text, params):
        """Refuse a parameter change whose callback raised, with the reason."""
        self._report_quietly()
        return SetParametersResult(successful=False,
                                   reason=f'unexpected exception in {text}')

    def _report_quietly(self):
        """Publish the diagnostic status now; if that fails too, leave it to the next one."""
        try:
            self.publish_diagnostics()
        except Exception:
            pass

    def reset(self):
        """Return to the scenario's initial state; the clock goes on. Return a report.

        The reset is published and recorded on ``~/events`` at the clock it happened, so a
        re-simulation (``replay_commands``) repeats it there.
        """
        last = self.publishing.latest_ns()
        self.outputs.publish_event('reset', last)
        self.sim.reset()
        self.wrench.reset()
        self.efforts.reset()
        self._apply_auto_deploy()
        self.publishing.continue_after(last)
        self.stepping.restart()
        self.outputs.modal.reset()
        self.publishing.publish_initial()
        message = (f'reset to the initial state of {self.sim.scenario.name}; '
                   f'clock continues at {self.publishing.offset_ns * 1e-9:.9g} s')
        message += self._recording_after_reset()
        self.get_logger().info(message)
        return message

    def _recording_after_reset(self):
        """Return what a reset report says about the recording (empty without one)."""
        outputs = self.outputs
        rec = outputs.recorder
        if rec is None:
            return ''
        if outputs.recording_error is not None:
            return f'; the recording does not go on: {outputs.recording_error}'
        if not rec.is_open:
            return f'; the recording does not go on: {rec.path} was already finished'
        return f'; recording goes on into {rec.path}'

    def _on_pause(self, request, response):
        self.stepping.paused = bool(request.data)
        self.stepping.pacer.restart()
        if self.stepping.paused:
            flush_recording(self.outputs)
        response.success = True
        response.message = (f'{"paused" if self.paused else "running"} at sim time '
                            f'{self.sim.t:g} s')
        self.publish_diagnostics()
        return response

    # -- parameters at runtime

    def _on_set_parameters(self, params):
        try:
            updates = node_parameters.checked_updates(params, self.sim.dt)
            if {'default_max_rate', 'max_accel', 'max_jerk'} & set(updates):
                commander = make_commander(
                    self.sim.model,
                    *(updates.get(key, self.cfg[key])
                      for key in ('default_max_rate', 'max_accel', 'max_jerk')))
            else:
                commander = self.commands.commander
        except (NodeConfigError, CommandError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.cfg.update(updates)
        self.commands.commander = commander
        if 'tick_period' in updates:
            self.stepping.set_tick_period(updates['tick_period'])
        if 'modal.recompute_angle' in updates:
            self.outputs.modal.recompute_angle = updates['modal.recompute_angle']
        if 'real_time_factor' in updates:
            self.stepping.pacer.restart()
        if 'wrench_timeout' in updates:
            self.wrench.set_timeout(updates['wrench_timeout'])
        if 'effort_timeout' in updates:
            self.efforts.set_timeout(updates['effort_timeout'])
        if 'diagnostics_period' in updates:
            self._diagnostics_timer.timer_period_ns = int(round(
                timer_period(updates['diagnostics_period']) * 1e9))
        return SetParametersResult(successful=True)

    # -- end

    def close(self):
        """Finish the recording (idempotent); return True if it ended properly."""
        if self.outputs is None:
            return True
        return self.outputs.close()

    def destroy_node(self):
        """Finish the recording, then destroy the node."""
        self.close()
        return super().destroy_node()


def run(argv):
    """Initialise rclpy with ``argv``, spin a ``SimNode`` until done or stopped; exit code.

    SIGINT and SIGTERM end the run between two callbacks, never inside one. rclpy's own
    handlers (Jazzy) shut the context down from the signal, so a timer callback that is
    publishing at that moment fails ("publisher's context is invalid"), and Python's SIGINT
    handler raises KeyboardInterrupt anywhere, possibly while a message is being recorded.
    So rclpy is initialised without signal handlers and ``stop_signals.StopSignals`` only
    asks the loop to stop; the loop then ends, the recording is finished in ``finally`` and the
    context is shut down. ``ExternalShutdownException`` still ends the loop if something
    else shuts the context down.

    Exit code 0, or 1 when the node could not start or asked to exit (``exit_reason``,
    ``exit_on_failure``); at exit it prints the recording's state and the messages that
    reached the file, then the reason for exit code 1.
    """
    with StopSignals() as stop:
        return _spin(argv, stop)


def _spin(argv, stop):
    """Initialise rclpy, spin a ``SimNode`` until done, asked to exit or ``stop``; exit code."""
    if not init_rclpy(NODE_NAME, argv):
        return EXIT_ERROR
    node = None
    code = EXIT_OK
    try:
        try:
            node = SimNode()
        except (FlexDeployError, InvalidParameterTypeException,
                InvalidParameterValueException) as exc:
            get_logger(NODE_NAME).error(f'cannot start: {exc}')
            code = EXIT_ERROR
        if node is not None:
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while rclpy.ok() and not node.done and node.exit_reason is None and not stop:
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            ok = node.close()
            if node.outputs is not None and node.outputs.recorder is not None:
                print(f'sim_node: {recording_report(node.outputs, ok)}', file=sys.stderr)
            if node.exit_reason is not None:
                code = EXIT_ERROR
                print(f'sim_node: exit code 1 (exit_on_failure): {node.exit_reason}',
                      file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def recording_report(outputs, ok):
    """Return the line ``run`` prints about the recording at exit: its state, what is in it.

    ``ok``: the recording was finished properly. The count is of the messages that reached
    the file (``diagnostics.written_messages``), not of those handed to the recorder.
    """
    rec = outputs.recorder
    written = written_messages(rec)
    given = rec.message_count
    if written == given:
        count = f'{written} messages in the file'
    else:
        count = f'{written} of {given} messages in the file'
    if ok:
        return f'recording {rec.path} finished ({count})'
    reason = str(outputs.recording_error or rec.error)
    prefix = f'recording to {rec.path} stopped: '
    if reason.startswith(prefix):               # the recorder's message names the file too
        reason = reason[len(prefix):]
    return f'recording {rec.path} ended early: {reason} ({count})'


def main(argv=None):
    """Run ``sim_node`` until its duration is reached, Ctrl-C or SIGTERM (exit 0).

    ``--help`` prints the usage without starting ROS. A bad parameter or scenario at
    start-up is logged and gives exit code 1, and so does a failed step or recording with
    ``exit_on_failure`` (after the recording was finished).
    """
    if argv is None:
        argv = sys.argv[1:]
    build_parser().parse_args(strip_ros_args(argv))
    return run(['sim_node'] + list(argv))


if __name__ == '__main__':
    sys.exit(main())
