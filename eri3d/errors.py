"""Exceptions raised for bad input.

Every error raised for a user's input names the argument or file and says what a valid
value looks like. They subclass :class:`ValueError` so that callers that already catch
``ValueError`` keep working.
"""


class InputError(ValueError):
    """An argument or input file is invalid; the message names it and what was wrong."""


class RenderingUnavailableError(RuntimeError):
    """No usable OpenGL stack (EGL/Mesa); the message says what to install."""


class FitError(InputError):
    """Registering the face model to a user's mesh failed a stated bound (landmarks that
    do not fit, a residual too large, faces turned over); the message gives the numbers."""


class InputWarning(UserWarning):
    """A user's file is usable but incomplete (a material library or texture it names is
    missing); the message names the file and what was done instead. The CLI prints these
    as ``eri3d: warning: ...``."""
