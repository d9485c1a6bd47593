"""Power-management strategies: objects passed to ``simulate(..., strategy=...)``.

A strategy is any object with

* ``name`` (str) and ``describe()`` (a dict of plain values for the summary),
* ``params()`` returning a ``NamedTuple`` of floats (its settings, for the loop),
* ``decide``: a compiled function (``isasim._jit.jit``) with the signature of
  :func:`isasim.strategies.base.decide_none`,
* ``decision_period_s`` (float): how often ``decide`` is called.

The loop calls ``decide`` at the decision rate and holds its outputs in between; it
never looks inside a strategy, so new strategies need no change to the loop.
"""
from .base import NoStrategy
from .paper import PaperStrategy

__all__ = ["NoStrategy", "PaperStrategy"]
