"""One exception hierarchy for flex_deploy_sim.

Every error the package raises on purpose derives from :class:`FlexDeployError`, so a caller
can catch the package's errors without catching programming errors.
"""


class FlexDeployError(Exception):
    """Base class of every error raised on purpose by flex_deploy_sim."""


class ScenarioError(FlexDeployError, ValueError):
    """A scenario file or override is invalid.

    The message names the file, the dotted key path, the offending value and what is allowed,
    for example ``case.yaml: bars[1].section.E must be > 0, got -3.0``.
    """

    def __init__(self, message, source=None, key=None):
        self.source = source
        self.key = key
        prefix = f'{source}: ' if source else ''
        super().__init__(prefix + message)


class ConvergenceError(FlexDeployError, RuntimeError):
    """A time step failed to converge even after the allowed step cuts.

    ``report`` carries the step report(s): time, step size, iterations and residual history.
    """

    def __init__(self, message, report=None):
        self.report = report
        super().__init__(message)


class CommandError(FlexDeployError, ValueError):
    """A command (hinge target, trajectory) is invalid and was rejected."""


class RecordingError(FlexDeployError, OSError):
    """A recording cannot be opened or written (unwritable path, full disk, bad file)."""
