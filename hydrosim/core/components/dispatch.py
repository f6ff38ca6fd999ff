"""Dispatch by code in compiled code: numba has no function tables, so a registry's functions are chained.

:func:`chain` composes, at import, one function per registered code into a chain of compiled functions
(``link(code, *args)``: the function of ``code``, else the rest of the chain); a code no link has raises
ValueError. The chain is built from plain functions marked :func:`controllers.jit.jitable`, so it is
inlined into the compiled loop that calls it and cached with it (``controllers.jit``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from controllers.jit import jitable


def _unknown(arity: int) -> Callable:
    if arity == 4:
        def unknown(code, a, b, c, d):
            if code >= -1.0:
                raise ValueError("a component code that no registered kind has")
            return b
    elif arity == 6:
        def unknown(code, a, b, c, d, e, f):
            if code >= -1.0:
                raise ValueError("a component code that no registered kind has")
            return b
    else:  # pragma: no cover - the arities the pipeline uses
        raise ValueError(f"no chain of arity {arity}")
    return jitable(unknown)


def _link(arity: int, code: float, fn: Callable, rest: Callable) -> Callable:
    if arity == 4:
        def link(c, a, b, d, e):
            if c == code:
                return fn(a, b, d, e)
            return rest(c, a, b, d, e)
    else:
        def link(c, a, b, d, e, f, g):
            if c == code:
                return fn(a, b, d, e, f, g)
            return rest(c, a, b, d, e, f, g)
    return jitable(link)


def chain(entries: Sequence[tuple[int, Callable]], arity: int) -> Callable:
    """``f(code, *args)`` calling the function of ``code`` among ``entries`` ((code, function) pairs, each
    function taking ``arity`` arguments, the second of which it returns transformed); ValueError otherwise."""
    fn = _unknown(arity)
    for code, f in reversed(tuple(entries)):
        fn = _link(arity, float(code), f, fn)
    return fn
