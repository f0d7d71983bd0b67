"""The façade: one object that steps a scenario and returns observables.

The batch command, the ROS node and the recorder all drive the physics through
``Simulation``; none of them touches the solver directly, so a batch run and a node run take
the same code path.
"""

from flex_deploy_sim.errors import ConvergenceError
from flex_deploy_sim.fem.dynamics import Inputs
from flex_deploy_sim.fem.model import build_model
from flex_deploy_sim.fem.observables import observe
from flex_deploy_sim.jit import limit_blas_threads
from flex_deploy_sim.reduced import make_reduced_stepper
from flex_deploy_sim.scenario.loader import load_scenario, Scenario
from flex_deploy_sim.solver.integrators import initial_state, Stepper


def make_stepper(model, scenario):
    """Return the integrator of ``scenario``: the full model's, or the ``reduced:`` one."""
    reduced = scenario.reduced
    if reduced is None:
        return Stepper(model, scenario.solver)
    return make_reduced_stepper(model, reduced, scenario.solver)


def default_inputs(scenario):
    """Return the schedules the scenario prescribes (``Inputs``)."""
    hinges = tuple(b.connection.schedule for b in scenario.bars[1:])
    hub = None
    if scenario.hub is not None and scenario.hub.rotation_mode == 'prescribed':
        hub = scenario.hub.rotation_schedule
    return Inputs(hinge_schedules=hinges, hub_schedule=hub)


class Simulation:
    """Step a scenario in time.

    Args:
        scenario: a ``Scenario``, a scenario file path or a bundled scenario name.
        overrides: dotted-key overrides (only when ``scenario`` is not already loaded).

    Attributes:
        scenario, model: the validated scenario and its immutable model.
        state: the current ``State``; it is only ever replaced by a converged step.
        inputs: the current ``Inputs`` (hinge schedules); commands replace them.
        last_report: the ``StepReport`` of the last step (None before the first).
    """

    def __init__(self, scenario, overrides=None):
        limit_blas_threads()
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario, overrides)
        self.scenario = scenario
        self.model = build_model(scenario)
        self.stepper = make_stepper(self.model, scenario)
        self.reset()

    @property
    def reduced(self):
        """True when a reduced-basis integrator steps the scenario (its ``reduced:`` block)."""
        return self.scenario.reduced is not None

    def reduced_coordinates(self):
        """Return the reduced coordinates of the current state (1-D array), or None.

        None for the full model. For a reduced-basis integrator: its coordinates (see
        ``basis_description``), published by the node on its modal-amplitudes topic.
        """
        if not self.reduced:
            return None
        return self.stepper.reduced_coordinates(self.state)

    def basis_description(self):
        """Return a one-line description of the reduced basis in use (str), or None."""
        if not self.reduced:
            return None
        return self.stepper.describe()

    @property
    def dt(self):
        """The solver step [s]."""
        return self.scenario.solver.dt

    @property
    def t(self):
        """Current simulated time [s]."""
        return self.state.t

    @property
    def finished(self):
        """True once the scenario's duration is reached."""
        return self.state.t >= self.scenario.duration - 1e-9 * self.dt

    def reset(self):
        """Return to the scenario's initial state and schedules."""
        self.inputs = default_inputs(self.scenario)
        self.stepper.reset()
        # A reduced integrator may carry its own coordinates in its states.
        start = getattr(self.stepper, 'initial_state', None)
        self.state = start(self.inputs) if start else initial_state(self.model, self.inputs)
        self.last_report = None

    def set_inputs(self, inputs):
        """Replace the time-dependent inputs (for example after a hinge command)."""
        self.inputs = inputs

    def advance(self):
        """Advance one solver step without computing observables.

        Raises:
            ConvergenceError: the step failed after all step cuts; ``state`` is unchanged
                and the error carries the ``StepReport``.
        """
        new, report = self.stepper.step(self.state, self.dt, self.inputs)
        self.last_report = report
        if new is None:
            last = report.residual_norms[-1] if report.residual_norms else ()
            raise ConvergenceError(
                f'step from t = {report.t:.6g} s with dt = {report.dt:.6g} s did not converge '
                f'after {report.step_cuts} step cuts ({report.iterations} Newton iterations; '
                f'{report.reason}; last residual history {list(last)})', report)
        self.state = new

    def step(self):
        """Advance one solver step like ``advance`` and return the new ``Observation``."""
        self.advance()
        return self.observe()

    def observe(self):
        """Return the ``Observation`` of the current state."""
        return observe(self.model, self.inputs, self.state, self.last_report)

    def run(self, callback=None, until=None):
        """Step to ``until`` (default: the scenario's duration).

        ``callback(observation)`` is called at t = 0 and after every ``output.decimation``-th
        step. Returns the list of the observations passed to the callback.
        """
        end = self.scenario.duration if until is None else until
        dec = self.scenario.decimation
        out = [self.observe()]
        if callback:
            callback(out[0])
        n = 0
        while self.state.t < end - 1e-9 * self.dt:
            self.advance()
            n += 1
            if n % dec == 0 or self.state.t >= end - 1e-9 * self.dt:
                obs = self.observe()
                out.append(obs)
                if callback:
                    callback(obs)
        return out
