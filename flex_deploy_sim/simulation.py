"""The façade: one object that steps a scenario and returns observables.

The batch command, the ROS node and the recorder all drive the physics through
``Simulation``; none of them touches the solver directly, so a batch run and a node run take
the same code path.
"""

import math

from flex_deploy_sim.errors import ConvergenceError, NonFiniteError, ScenarioError
from flex_deploy_sim.fem.dynamics import Inputs
from flex_deploy_sim.fem.model import build_model
from flex_deploy_sim.fem.observables import observe
from flex_deploy_sim.jit import limit_blas_threads
from flex_deploy_sim.reduced import make_reduced_stepper
from flex_deploy_sim.scenario.loader import load_scenario, Scenario
from flex_deploy_sim.solver.driven import DrivenStepper
from flex_deploy_sim.solver.integrators import initial_state, Stepper


def make_stepper(model, scenario):
    """Return the integrator of ``scenario``: the full model's, or the ``reduced:`` one."""
    reduced = scenario.reduced
    if reduced is None:
        if model.driven_hinges:
            return DrivenStepper(model, scenario.solver)
        return Stepper(model, scenario.solver)
    return make_reduced_stepper(model, reduced, scenario.solver)


def default_inputs(scenario):
    """Return the schedules the scenario prescribes (``Inputs``)."""
    hinges = tuple(scenario.bars[k].connection.schedule for k in scenario.hinge_bars)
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
        scenario: the validated scenario.
        model: its immutable model.
        state: the current ``State``; it is only ever replaced by a converged step.
        inputs: the current ``Inputs`` (hinge schedules); commands replace them.
        last_report: the ``StepReport`` of the last step (None before the first).

    Time is kept as a whole number of steps: after ``n_steps`` steps since ``reset`` the
    state's time is exactly ``t0 + n_steps * dt`` (``time_at``), never a running sum of
    ``dt`` (which falls short by round-off and used to take one step too many), and the run
    ends after ``steps_for(duration)`` steps.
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
    def n_steps(self):
        """Solver steps taken since the last ``reset`` (int)."""
        return self._n_steps

    @property
    def t0(self):
        """The time of the initial state [s] (that of ``reset``)."""
        return self._t0

    def steps_for(self, duration):
        """Return the number of steps (int >= 0) that cover ``duration`` [s] from ``t0``.

        ``round(duration / dt)`` when ``duration`` is a whole number of steps to round-off
        (a relative 1e-9), else the next whole number of steps (the run ends at the first
        step at or after ``duration``, as before). ``duration <= 0`` gives 0.

        Raises:
            ScenarioError: ``duration / dt`` overflows (not a finite number of steps).
        """
        duration = float(duration)
        if not duration > 0.0:
            return 0
        ratio = duration / self.dt
        if not math.isfinite(ratio):
            raise ScenarioError(f'a duration of {duration!r} s is not a finite number of '
                                f'steps of solver.dt = {self.dt!r} s', key='duration')
        n = round(ratio)
        if abs(ratio - n) <= 1e-9 * max(1.0, ratio):
            return int(n)
        return int(math.ceil(ratio))

    def time_at(self, n):
        """Return the time [s] after ``n`` steps from the initial state: ``t0 + n dt``."""
        return self._t0 + n * self.dt

    @property
    def finished(self):
        """True once the scenario's duration is reached (``n_steps >= steps_for(duration)``)."""
        return self._n_steps >= self.steps_for(self.scenario.duration)

    def reset(self):
        """Return to the scenario's initial state and schedules."""
        self.inputs = default_inputs(self.scenario)
        self.stepper.reset()
        # A reduced integrator may carry its own coordinates in its states.
        start = getattr(self.stepper, 'initial_state', None)
        self.state = start(self.inputs) if start else initial_state(self.model, self.inputs)
        self._t0 = float(self.state.t)
        self._n_steps = 0
        self.last_report = None

    def set_inputs(self, inputs):
        """Replace the time-dependent inputs (for example after a hinge command)."""
        self.inputs = inputs

    def advance(self):
        """Advance one solver step without computing observables.

        Raises:
            ConvergenceError: the step failed after all step cuts; ``state`` is unchanged
                and the error carries the ``StepReport``.
            NonFiniteError: the step converged to a state with a non-finite number (its
                quantity and time named); ``state`` is unchanged.
        """
        new, report = self.stepper.step(self.state, self.dt, self.inputs)
        self.last_report = report
        if new is None:
            last = report.residual_norms[-1] if report.residual_norms else ()
            raise ConvergenceError(
                f'step from t = {report.t:.6g} s with dt = {report.dt:.6g} s did not converge '
                f'after {report.step_cuts} step cuts ({report.iterations} Newton iterations; '
                f'{report.reason}; last residual history {list(last)})', report)
        n = self._n_steps + 1
        t = self.time_at(n)
        bad = non_finite_field(new)
        if bad is not None:
            raise NonFiniteError(
                f'the step from t = {report.t:.6g} s to t = {t:.6g} s (dt = {self.dt:g} s) '
                f'gave a non-finite {bad} ({STATE_FIELDS[bad]}); the run stops at '
                f't = {self.t:.6g} s, the last finite state', report, bad, t)
        if new.t != t:
            # The stepper adds dt to the previous time: equal to t0 + n dt up to an ulp or
            # so per step; the integer count keeps it exact over any number of steps.
            new = _at_time(new, t)
        self.state = new
        self._n_steps = n

    def step(self):
        """Advance one solver step like ``advance`` and return the new ``Observation``."""
        self.advance()
        return self.observe()

    def observe(self):
        """Return the ``Observation`` of the current state."""
        return observe(self.model, self.inputs, self.state, self.last_report)

    def run(self, callback=None, until=None):
        """Step to ``until`` [s] (default: the scenario's duration); return the last observation.

        ``callback(observation)`` is called at the start and after every
        ``output.decimation``-th step of this call and after its last step. The run ends
        after ``steps_for(until - t0)`` steps since ``reset`` (none if already there). No
        observation is kept: a caller that wants them all collects them in ``callback``
        (``sim.run(observations.append)``). Returns the ``Observation`` of the last state
        (the last one passed to ``callback``).
        """
        end = self.scenario.duration if until is None else until
        end_steps = self.steps_for(end - self._t0)
        dec = self.scenario.decimation
        obs = self.observe()
        if callback:
            callback(obs)
        k = 0
        while self._n_steps < end_steps:
            self.advance()
            k += 1
            if k % dec == 0 or self._n_steps >= end_steps:
                obs = self.observe()
                if callback:
                    callback(obs)
        return obs


STATE_FIELDS = {'x': 'node positions', 'R': 'node rotations', 'v': 'node velocities',
                'W': 'node angular velocities', 'a': 'node accelerations',
                'A': 'node angular accelerations', 'hub_angle': 'hub angle'}
"""The fields of a ``State`` checked after every step, and what they hold."""


def non_finite_field(state):
    """Return the name of the first field of ``STATE_FIELDS`` of ``state`` that is not finite.

    None when every value is finite. One sum over the fields first (finite exactly when all
    values are, short of an overflow, itself a failure), so the check costs a few
    microseconds a step.
    """
    values = [getattr(state, name) for name in STATE_FIELDS]
    if math.isfinite(sum(float(v.sum()) if hasattr(v, 'sum') else float(v) for v in values)):
        return None
    for name, value in zip(STATE_FIELDS, values):
        total = float(value.sum()) if hasattr(value, 'sum') else float(value)
        if not math.isfinite(total):
            return name
    return 'sum of the state'


def _at_time(state, t):
    """Return a copy of ``state`` (a ``State`` or subclass) at time ``t`` [s].

    Copies the instance's fields at once (as ``State.of_fields`` builds one), so a subclass
    keeps its own fields; the arrays are shared (they are read-only).
    """
    s = object.__new__(type(state))
    s.__dict__.update(state.__dict__)
    s.__dict__['t'] = float(t)
    return s
