"""A memo of numba's typing of operators on plain numbers (issue 12: the cold compile).

numba types each operation of each function it compiles afresh.  For ``a * b`` on two floats it
tries the templates registered for ``operator.mul`` in turn until one gives a signature: numpy's
ufunc rules first work out the ufunc loop and only then see that no array is involved, and each
``@overload`` hashes the compiler flags to look up its cache.  The forward loop and its callees
type about 3,800 such operations, 46 distinct ones (function and argument types): about 1 s of
a 10-11 s cold compile on one core (docs/MODEL.md section 10, seventh part).

For arguments that are numbers or booleans and not literals, and no keyword arguments, the
answer depends only on the function's type (its templates), the argument types, and the typing
context and its target.  :func:`install` keys a memo on exactly these and keeps the signature
numba found the first time, where numba's own typing will also give the implementation: where
the implementation key numba recorded is the template's own key (numba's built-in typing of
operators, ``bool``, ``min``, ``math`` functions...).  An ``@overload``'s implementation is a
dispatcher compiled for the compiler flags of the function being typed, so a function it
resolves to is never memoized.  A template registered later gives the function a new type, and
so a new key.  A failed typing raises as before and is not kept.

Set ``ISASIM_TYPING_MEMO=0`` to run numba's typing unchanged; where numba's internals are not
those this was written for (numba >= 0.58: ``BaseFunction.get_call_type(self, context, args,
kws)`` and its ``_impl_keys``), nothing is installed.
"""
import inspect
import os

#: ``(function type, typing context, target, argument types) -> signature``: what :func:`install` keeps.
MEMO = {}


def install() -> bool:
    """Wrap numba's ``BaseFunction.get_call_type`` with the memo (once); False where it was not
    installed (switched off, or numba's internals differ)."""
    if os.environ.get("ISASIM_TYPING_MEMO", "1") in ("0", "false", "False"):
        return False
    try:
        from numba.core import types
        from numba.core.target_extension import get_local_target
        from numba.core.types.functions import BaseFunction
    except ImportError:
        return False
    original = BaseFunction.get_call_type
    if getattr(original, "isasim_memo", False):
        return True
    if list(inspect.signature(original).parameters) != ["self", "context", "args", "kws"]:
        return False
    plain_types = (types.Number, types.Boolean)
    literal = types.Literal

    def get_call_type(self, context, args, kws):
        if kws or not all(isinstance(a, plain_types) and not isinstance(a, literal) for a in args):
            return original(self, context, args, kws)
        key = (self, context, get_local_target(context), args)
        sig = MEMO.get(key)
        if sig is None:
            sig = original(self, context, args, kws)
            impl = getattr(self, "_impl_keys", {}).get(getattr(sig, "args", None))
            if sig is not None and any(impl is t.key for t in self.templates):
                MEMO[key] = sig
        return sig

    get_call_type.isasim_memo = True
    get_call_type.__wrapped__ = original
    get_call_type.__doc__ = original.__doc__
    BaseFunction.get_call_type = get_call_type
    return True
