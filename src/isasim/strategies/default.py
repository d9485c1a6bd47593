"""One kernel for the two default strategies: the conventional truck's and the paper's.

Each strategy's ``decide`` is bound into its own copy of the compiled loop
(:func:`isasim.simulation.kernel.kernel_for`), and compiling that loop is most of a cold
start (about 5 s each on the reference machine; docs/MODEL.md section 10).  The two
strategies that every study runs, :func:`~isasim.strategies.base.decide_none` (no ISA) and
:func:`~isasim.strategies.paper.decide_paper` (the paper's rule, and its ablation variants),
therefore share one loop: :func:`decide_default` calls one of them, chosen by the first
item of its parameters, ``sp = (which, none's params, paper's params)``.  The conventional
truck and the hybrid then compile one loop between them and load one from the cache.

What each strategy computes is unchanged: ``decide_default`` passes its arguments through
and returns what the chosen ``decide`` returns.  The slot of the strategy not chosen holds
placeholder parameters of the right types (zeros); it is never read.
"""
from typing import NamedTuple, get_type_hints

from .._jit import jit
from .base import NoParams, decide_none
from .paper import PaperParams, decide_paper

#: ``which`` (the first item of ``decide_default``'s parameters) for each default strategy's decide.
NONE, PAPER = 0, 1


@jit(inline="always")
def decide_default(sp, comp, x, state):
    """:func:`decide_paper` with ``sp[2]`` if ``sp[0]`` is :data:`PAPER`, else :func:`decide_none` with ``sp[1]``."""
    if sp[0] == PAPER:
        return decide_paper(sp[2], comp, x, state)
    return decide_none(sp[1], comp, x, state)


#: The default strategies' decide -> (which, their parameters' NamedTuple).
_SLOTS = {decide_none: (NONE, NoParams), decide_paper: (PAPER, PaperParams)}


def typed(cls, values=None) -> NamedTuple:
    """A ``cls`` whose items have the types its fields are annotated with (``values``, or zeros):
    the loop is compiled for the types, so a field given as ``1`` rather than ``1.0`` would
    otherwise compile a second loop."""
    hints = get_type_hints(cls)
    if values is None:
        return cls(*(hints[f]() for f in cls._fields))
    return cls(*(hints[f](v) for f, v in zip(cls._fields, values)))


def paper_part(sp):
    """``(decide_paper, its parameters)`` from the shared loop's parameters ``sp``: the strategy
    function the loop's compilation reaches through the inlined :func:`decide_default` (besides
    the trivial :func:`decide_none`), for a helper that compiles it beforehand."""
    return decide_paper, sp[PAPER + 1]


def loop_decide(decide):
    """The decide the loop is compiled with for a strategy whose decide is ``decide``."""
    return decide_default if decide in _SLOTS else decide


def shared(decide, sp):
    """``(decide, sp)`` for the loop: :func:`decide_default` and its parameters if ``decide`` is one
    of the default strategies' and ``sp`` its parameters' record (the same fields in the same
    order: they are copied by position), else ``decide`` and ``sp`` unchanged (a loop of its own,
    where numba reads a record's fields by name)."""
    if decide not in _SLOTS or getattr(type(sp), "_fields", None) != _SLOTS[decide][1]._fields:
        return decide, sp
    which, cls = _SLOTS[decide]
    params = {w: typed(c, sp if w == which else None) for w, c in _SLOTS.values()}
    return decide_default, (which, params[NONE], params[PAPER])
