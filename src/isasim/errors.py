"""Errors raised for bad user input.

Every problem a user can cause (a bad schedule file, a bad vehicle file, a bad
command-line argument) is raised as :class:`InputError`, whose message names the
file, line, column or key and what was expected.  The command line prints the
message on one line and exits non-zero; it never shows a traceback for these.
"""


class InputError(ValueError):
    """A user-supplied file or value is unusable; the message says where and why."""


class InputWarning(UserWarning):
    """A user-supplied file was read with part of it ignored or assumed; the message says which.

    The command line prints it as ``isasim: warning: <message>`` (no file and line of isasim's
    own code); in Python it is an ordinary warning (:mod:`warnings`)."""


class StepRoundingWarning(InputWarning):
    """A period asked for (a strategy's ``decision_period_s``, the output interval ``sample_dt_s``) is
    not a whole number of time steps: the run uses the nearest that is; the message names both."""


import contextlib
import threading

#: Per thread: the warning classes :func:`silenced` holds back (a tuple).
_SILENCED = threading.local()


@contextlib.contextmanager
def silenced(category):
    """A block in which this thread's :func:`warn_user` drops warnings of ``category``: the sweep's
    runs and the warm-up, whose rounding the sweep says once.  (``warnings.catch_warnings`` changes
    the process's filters: on a Dask worker running tasks in threads, one task's block hid another's
    warnings, and its exit restored filters under another task's block.)"""
    before = getattr(_SILENCED, "categories", ())
    _SILENCED.categories = before + (category,)
    try:
        yield
    finally:
        _SILENCED.categories = before


def warn_user(warning: Warning) -> None:
    """Issue ``warning`` (an :class:`InputWarning`) attributed to the first caller outside isasim (the
    user's line, where Python shows a file and line), whichever way through isasim it came; not in a
    block :func:`silenced` for its class, in this thread."""
    import os
    import sys
    import warnings
    if isinstance(warning, getattr(_SILENCED, "categories", ())):
        return
    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    frame, level = sys._getframe(0), 1
    while frame.f_back is not None and os.path.abspath(frame.f_code.co_filename).startswith(package):
        frame, level = frame.f_back, level + 1
    warnings.warn(warning, stacklevel=level)

