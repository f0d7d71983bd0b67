"""The ``sim_node`` executable: the ROS 2 node that steps a scenario and publishes its state.

``ros2 run flex_deploy_sim sim_node --ros-args --params-file config/sim_node.yaml`` (or the
same entry point from the venv). The node wraps the ``Simulation`` façade and adds nothing to
the physics: a steady-clock timer advances whole solver steps at the requested real-time
factor, hinge commands replace the hinge schedules through ``HingeCommander``, and
:class:`flex_deploy_sim.ros.outputs.Outputs` builds, serializes, publishes and records every
message. Topics, parameters and services are listed in the README ("ROS interface").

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
"""

import argparse
import signal
import sys

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import SetBool, Trigger

from flex_deploy_sim.errors import CommandError, FlexDeployError
from flex_deploy_sim.recording.recorder import McapRecorder
from flex_deploy_sim.ros import node_parameters
from flex_deploy_sim.ros import outputs as out_mod
from flex_deploy_sim.ros.command_replay import CommandReplay, load_replay
from flex_deploy_sim.ros.diagnostics import NodeDiagnostics
from flex_deploy_sim.ros.node_commands import CommandIntake, hold_current_angles
from flex_deploy_sim.ros.node_commands import make_commander
from flex_deploy_sim.ros.node_parameters import NodeConfigError, PARAMETER_HELP
from flex_deploy_sim.ros.node_publishing import SamplePublisher
from flex_deploy_sim.ros.node_stepping import SteppingLoop
from flex_deploy_sim.ros.replay import message_class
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
    (duration reached), ``rejected`` and ``accepted`` (per command kind), ``replayed``,
    ``steps``, ``achieved_rtf``, ``behind``. Its parts: ``commands`` (``CommandIntake``),
    ``replay`` (``CommandReplay``), ``publishing`` (``SamplePublisher``), ``stepping``
    (``SteppingLoop``), ``diagnostics`` (``NodeDiagnostics``).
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
        self.cfg = node_parameters.declare_parameters(self)
        cfg = self.cfg
        self.sim = Simulation(cfg['scenario'], cfg['scenario_overrides'] or None)
        node_parameters.publish_steps(cfg['publish_period'], self.sim.dt)
        commander = make_commander(self.sim.model, cfg['default_max_rate'], cfg['max_accel'])
        self._apply_auto_deploy()
        L0_N = self.sim.observe().angular_momentum_N.copy()
        self.replay = CommandReplay(load_replay(cfg['replay_commands'], self.sim,
                                                self.get_logger()))

        names = out_mod.topic_names(resolve=self.resolve_topic_name)
        qos = QoSProfile(depth=out_mod.QOS_DEPTH)
        publishers = {}
        for key, (rel, _) in {**out_mod.STATE_TOPICS, **out_mod.EVENT_TOPICS}.items():
            msg_class = message_class(out_mod.topic_type(key))
            publishers[key] = self.create_publisher(msg_class, rel, qos)
        recorder = None
        if cfg['record_path']:
            recorder = McapRecorder(
                cfg['record_path'],
                metadata=out_mod.recording_metadata(
                    self.sim, node_parameters.parameter_strings(cfg)),
                overwrite=cfg['record_overwrite'])
        self.outputs = out_mod.Outputs(
            self.sim, cfg['frame_id'], cfg['hub_frame_id'], names=names,
            publishers=publishers, recorder=recorder, n_modes=cfg['modal.n_modes'],
            recompute_angle=cfg['modal.recompute_angle'])
        self.diagnostics = NodeDiagnostics(self, L0_N)
        self.publishing = SamplePublisher(self.sim, self.outputs, self.publish_diagnostics)
        self.commands = CommandIntake(self, self.sim, self.outputs, commander, self.clock_ns,
                                      qos)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)
        self.stepping = SteppingLoop(self, self.sim, cfg, self.publishing, self.outputs,
                                     self._apply_due_replay, self.publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f'scenario {self.sim.scenario.name} ({self.sim.scenario.model}, dt = '
            f'{self.sim.dt:g} s), real_time_factor {cfg["real_time_factor"]:g}, publishing '
            f'every {node_parameters.publish_steps(cfg["publish_period"], self.sim.dt)} steps'
            + (f', recording to {recorder.path}' if recorder else '')
            + (f', replaying {len(self.replay)} commands' if self.replay else ''))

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

    def publish_diagnostics(self, obs=None, ns=None):
        """Publish the diagnostic status of ``obs`` at ``ns`` (default: now)."""
        self.diagnostics.publish(obs, ns)

    def handle_command(self, kind, msg, data):
        """Record a command, then apply it or reject it (``CommandIntake.handle``)."""
        return self.commands.handle(kind, msg, data)

    def _apply_auto_deploy(self):
        if not self.cfg['auto_deploy']:
            hold_current_angles(self.sim)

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

    def reset(self):
        """Return to the scenario's initial state; the clock goes on. Return a report.

        The reset is published and recorded on ``~/events`` at the clock it happened, so a
        re-simulation (``replay_commands``) repeats it there.
        """
        last = self.publishing.latest_ns()
        self.outputs.publish_event('reset', last)
        self.sim.reset()
        self._apply_auto_deploy()
        self.publishing.continue_after(last)
        self.stepping.restart()
        self.outputs.modal.reset()
        self.publishing.publish_initial()
        message = (f'reset to the initial state of {self.sim.scenario.name}; '
                   f'clock continues at {self.publishing.offset_ns * 1e-9:.9g} s')
        self.get_logger().info(message)
        return message

    def _on_pause(self, request, response):
        self.stepping.paused = bool(request.data)
        self.stepping.pacer.restart()
        response.success = True
        response.message = (f'{"paused" if self.paused else "running"} at sim time '
                            f'{self.sim.t:g} s')
        self.publish_diagnostics()
        return response

    # -- parameters at runtime

    def _on_set_parameters(self, params):
        try:
            updates = node_parameters.checked_updates(params, self.sim.dt)
            if 'default_max_rate' in updates or 'max_accel' in updates:
                commander = make_commander(
                    self.sim.model,
                    updates.get('default_max_rate', self.cfg['default_max_rate']),
                    updates.get('max_accel', self.cfg['max_accel']))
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
    So rclpy is initialised without signal handlers and two Python handlers only ask the
    loop to stop; the loop then ends, the recording is finished in ``finally`` and the
    context is shut down. ``ExternalShutdownException`` still ends the loop if something
    else shuts the context down.
    """
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        try:
            node = SimNode()
        except (FlexDeployError, InvalidParameterTypeException,
                InvalidParameterValueException) as exc:
            get_logger(NODE_NAME).error(f'cannot start: {exc}')
            return EXIT_ERROR
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.done and not stop:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            ok = node.close()
            if node.outputs is not None and node.outputs.recorder is not None:
                rec = node.outputs.recorder
                status = 'finished' if ok else f'ended early: {node.outputs.recording_error}'
                print(f'sim_node: recording {rec.path} {status} ({rec.message_count} '
                      f'messages)', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return EXIT_OK


def main(argv=None):
    """Run ``sim_node`` until its duration is reached, Ctrl-C or SIGTERM (exit 0).

    ``--help`` prints the usage without starting ROS. A bad parameter or scenario at
    start-up is logged and gives exit code 1.
    """
    if argv is None:
        argv = sys.argv[1:]
    build_parser().parse_args(strip_ros_args(argv))
    return run(['sim_node'] + list(argv))


if __name__ == '__main__':
    sys.exit(main())
