"""Physical components, one module each.

Each module holds a frozen parameter object (a ``NamedTuple``, so the compiled loop
can take it as an argument), a ``build_*`` function that makes it from a validated
vehicle-file section, and pure functions (compiled by numba unless
``ISASIM_NO_JIT=1``) that state the component's equations.
"""
