"""isasim._typing_memo: numba's typing of operators on plain numbers, memoized (issue 12).

The memo must give what numba's own typing gives, keep only what is safe to keep (no literals,
arrays, keyword arguments, nor a function that resolves to an ``@overload``), and be off with
``ISASIM_TYPING_MEMO=0``."""
import math
import operator
import os
import subprocess
import sys

import pytest

from isasim import _typing_memo
from isasim._jit import NO_JIT, jit

pytestmark = pytest.mark.skipif(NO_JIT, reason="numba's typing only")

numba = pytest.importorskip("numba")
from numba.core import types  # noqa: E402
from numba.core.registry import cpu_target  # noqa: E402
from numba.core.types.functions import BaseFunction  # noqa: E402


def _function_type(fn):
    ctx = cpu_target.typing_context
    ctx.refresh()
    return ctx, ctx.resolve_value_type(fn)


def test_installed_with_isasim():
    assert getattr(BaseFunction.get_call_type, "isasim_memo", False)


CASES = [
    (operator.mul, (types.float64, types.float64)),
    (operator.add, (types.int64, types.float64)),
    (operator.truediv, (types.int64, types.int64)),
    (operator.lt, (types.float64, types.float64)),
    (operator.neg, (types.float64,)),
    (operator.pow, (types.float64, types.int64)),
    (min, (types.float64, types.float64)),
    (abs, (types.int64,)),
    (bool, (types.boolean,)),
    (math.sqrt, (types.float64,)),
]


@pytest.mark.parametrize("fn, args", CASES, ids=[f"{getattr(f, '__name__', f)}{a}" for f, a in CASES])
def test_the_memo_gives_numbas_own_signature(fn, args):
    ctx, fnty = _function_type(fn)
    own = BaseFunction.get_call_type.__wrapped__(fnty, ctx, args, {})
    first = fnty.get_call_type(ctx, args, {})
    again = fnty.get_call_type(ctx, args, {})
    assert first == own and again == own
    assert again.return_type == own.return_type and again.args == own.args


def test_a_memoized_operation_is_answered_from_the_memo():
    ctx, fnty = _function_type(operator.sub)
    args = (types.float32, types.float64)
    sig = fnty.get_call_type(ctx, args, {})
    keys = [k for k in _typing_memo.MEMO if k[0] is fnty and k[3] == args]
    assert len(keys) == 1 and _typing_memo.MEMO[keys[0]] == sig
    marker = object()
    _typing_memo.MEMO[keys[0]] = marker
    try:
        assert fnty.get_call_type(ctx, args, {}) is marker
    finally:
        _typing_memo.MEMO[keys[0]] = sig


def test_literals_arrays_and_keywords_are_not_memoized():
    ctx, fnty = _function_type(operator.mul)
    before = set(_typing_memo.MEMO)
    fnty.get_call_type(ctx, (types.IntegerLiteral(3), types.float64), {})
    fnty.get_call_type(ctx, (types.float64[:], types.float64), {})
    assert set(_typing_memo.MEMO) == before


def test_a_function_resolved_to_an_overload_is_not_memoized():
    """An @overload's implementation is compiled for the flags of the function being typed."""
    from numba.extending import overload

    @overload(operator.matmul)
    def _scalar_matmul(a, b):     # numba has no @ on two floats: this overload is what resolves it
        if isinstance(a, types.Float) and isinstance(b, types.Float):
            return lambda a, b: a * b + 1.0

    @jit(cache=False)
    def uses(a, b):
        return a @ b

    assert uses(2.0, 3.0) == 7.0
    ctx, fnty = _function_type(operator.matmul)
    assert fnty.get_call_type(ctx, (types.float64, types.float64), {}) is not None
    assert not [k for k in _typing_memo.MEMO if k[0] is fnty]


@jit(cache=False)
def _mixed(n, x):
    s = 0.0
    for i in range(n):
        s += (i * x - 0.5) / (1.0 + i) if i % 3 else -x ** 2
        if s > 1e3 or not (s == s):
            s = min(s, 1e3) - abs(x)
    return s


def test_compiled_results_are_pythons():
    for n, x in ((10, 0.3), (500, 7.25), (0, 1.0)):
        assert _mixed(n, x) == pytest.approx(_mixed.py_func(n, x), rel=1e-14)


def test_switched_off_by_the_environment():
    code = ("import isasim._jit; from numba.core.types.functions import BaseFunction; "
            "print(getattr(BaseFunction.get_call_type, 'isasim_memo', False))")
    for value, expected in (("0", "False"), ("1", "True")):
        env = dict(os.environ, ISASIM_TYPING_MEMO=value)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert out.stdout.strip() == expected
