"""One switch between compiled (numba) and plain-Python execution.

Set the environment variable ``ISASIM_NO_JIT=1`` before importing isasim to run
every kernel as ordinary Python (slow, but debuggable with pdb and prints).
"""
import os

NO_JIT = os.environ.get("ISASIM_NO_JIT", "0") not in ("", "0", "false", "False")

if NO_JIT:
    def jit(func=None, **_kwargs):
        """Identity decorator used when ISASIM_NO_JIT is set."""
        if func is None:
            return lambda f: f
        return func
else:
    import numba

    def jit(func=None, **kwargs):
        """numba.njit with the project's defaults (cached, no fastmath)."""
        opts = {"cache": True, "nogil": True}
        opts.update(kwargs)
        if func is None:
            return numba.njit(**opts)
        return numba.njit(**opts)(func)
