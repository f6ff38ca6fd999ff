"""Dispatch by code in compiled code: numba has no function tables, so a registry's functions are chained.

:func:`chain` composes, at import, one function per registered code into a chain of compiled functions
(``link(code, *args)``: the function of ``code``, else the rest of the chain); a code no link has raises
ValueError. The links are plain functions marked :func:`controllers.jit.jitable`, so the chain is inlined into
the compiled loop that calls it and cached with it (``controllers.jit``: the loop's cache is named after the
hash of the sources it imports, declarations included). Each link is generated from a short template for the
arity (numba compiles a fixed argument list, not ``*args``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from controllers.jit import jitable

_LINK = """
def link(code, {args}):
    if code == CODE:
        return fn({args})
    return rest(code, {args})
"""
_UNKNOWN = """
def unknown(code, {args}):
    if code >= -1.0:
        raise ValueError("a component code that no registered kind has")
    return {default}
"""


def chain(entries: Sequence[tuple[int, Callable]], arity: int, *, default: int | None) -> Callable:
    """``f(code, a0, .., a<arity-1>)``: the function of ``code`` among ``entries`` ((code, function) pairs, each
    taking ``arity`` arguments); ValueError for another code. ``default``: the argument (by position) the
    functions return transformed (the type the chain returns), or None for functions returning a bool."""
    args = ", ".join(f"a{n}" for n in range(arity))
    namespace: dict = {}
    exec(_UNKNOWN.format(args=args, default="False" if default is None else f"a{default}"), namespace)
    fn = jitable(namespace["unknown"])
    for code, f in reversed(tuple(entries)):
        namespace = {"CODE": float(code), "fn": f, "rest": fn}
        exec(_LINK.format(args=args), namespace)
        fn = jitable(namespace["link"])
    return fn
