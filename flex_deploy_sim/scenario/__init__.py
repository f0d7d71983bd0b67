"""The scenario layer: scenario files and their validation, and the schedules they prescribe.

``loader``: loading, validation, overrides and the immutable ``Scenario`` value;
``schedules``: prescribed motions (hinge and hub schedules) and load time functions.
Imports only the package's base modules (``errors``, ``resources``).
"""
