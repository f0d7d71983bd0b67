"""One exception hierarchy for flex_deploy_sim.

Every error the package raises on purpose derives from :class:`FlexDeployError`, so a caller
can catch the package's errors without catching programming errors.
"""


class FlexDeployError(Exception):
    """Base class of every error raised on purpose by flex_deploy_sim."""


class ScenarioError(FlexDeployError, ValueError):
    """A scenario file or override is invalid.

    The message names the file, the dotted key path, the offending value and what is allowed,
    for example ``case.yaml: bars[1].section.E must be > 0, got -3.0``. ``key`` is the key
    path at fault; ``related``: other key paths the fault depends on (a step count on both
    ``duration`` and ``solver.dt``); ``keys`` is all of them.
    """

    def __init__(self, message, source=None, key=None, related=()):
        self.source = source
        self.key = key
        self.keys = tuple(k for k in (key, *related) if k is not None)
        prefix = f'{source}: ' if source else ''
        super().__init__(prefix + message)


class ConvergenceError(FlexDeployError, RuntimeError):
    """A time step failed to converge even after the allowed step cuts.

    ``report`` carries the step report(s): time, step size, iterations and residual history.
    """

    def __init__(self, message, report=None):
        self.report = report
        super().__init__(message)


class NonFiniteError(ConvergenceError):
    """A step or an output produced a non-finite number (NaN or infinity).

    A failed step as far as a caller is concerned (a ``ConvergenceError``): the state is not
    replaced and nothing non-finite is written. ``quantity`` names what was non-finite,
    ``t`` the time [s] it belongs to.
    """

    def __init__(self, message, report=None, quantity=None, t=None):
        self.quantity = quantity
        self.t = t
        super().__init__(message, report)


class CommandError(FlexDeployError, ValueError):
    """A command (hinge target, trajectory) is invalid and was rejected."""


class RecordingError(FlexDeployError, OSError):
    """A recording cannot be opened or written (unwritable path, full disk, bad file)."""


SHORT_REPR_LIMIT = 200
"""The longest value :func:`short_repr` prints in an error message [characters]."""


def short_repr(value, limit=SHORT_REPR_LIMIT):
    """Return ``repr(value)`` cut to at most ``limit`` characters (``...`` marks a cut).

    Builds the text piece by piece and stops once ``limit`` is passed, so a huge value (a
    YAML alias bomb expands to gigabytes; a recursive list never ends) costs O(limit) time
    and memory. Lists, tuples and dicts are walked; any other value is ``repr``'d (a string
    only up to ``limit`` characters of it first).
    """
    pieces = []
    size = 0
    for piece in _repr_pieces(value, limit):
        pieces.append(piece)
        size += len(piece)
        if size > limit:
            return ''.join(pieces)[:max(limit - 3, 0)] + '...'
    return ''.join(pieces)


def _repr_pieces(value, limit):
    """Yield the pieces of ``repr(value)`` in order (lazily: the caller stops early)."""
    if isinstance(value, (list, tuple)):
        opening, closing = ('[', ']') if isinstance(value, list) else ('(', ')')
        yield opening
        for i, item in enumerate(value):
            if i:
                yield ', '
            yield from _repr_pieces(item, limit)
        if isinstance(value, tuple) and len(value) == 1:
            yield ','
        yield closing
    elif isinstance(value, dict):
        yield '{'
        for i, (key, item) in enumerate(value.items()):
            if i:
                yield ', '
            yield from _repr_pieces(key, limit)
            yield ': '
            yield from _repr_pieces(item, limit)
        yield '}'
    elif isinstance(value, str) and len(value) > limit:
        yield repr(value[:limit + 1])
    else:
        try:
            text = repr(value)
        except ValueError:          # an int of more than sys.get_int_max_str_digits() digits
            text = f'<{type(value).__name__} of {value.bit_length()} bits>'
        yield text if len(text) <= limit + 1 else text[:limit + 1]
