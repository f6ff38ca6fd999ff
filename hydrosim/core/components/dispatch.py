"""Dispatch by code in compiled code: numba has no function tables, so a registry's functions are composed.

:func:`chain` generates, at import, one function ``dispatch(code, *args)`` that tests the registered codes in
turn and calls the function of ``code``; a code no entry has raises ValueError. It and the functions are plain
functions marked :func:`controllers.jit.jitable`, so the dispatch is compiled into the loop that calls it and
cached with it (``controllers.jit``: the loop's cache is named after the hash of the sources it imports,
declarations included). It is generated for the arity because numba compiles a fixed argument list, not
``*args``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from controllers.jit import jitable


def chain(entries: Sequence[tuple[int, Callable]], arity: int, *, default: int | None) -> Callable:
    """``f(code, a0, .., a<arity-1>)``: the function of ``code`` among ``entries`` ((code, function) pairs, each
    taking ``arity`` arguments); ValueError for another code. ``default``: the argument (by position) the
    functions return transformed (the type the chain returns), or None for functions returning a bool.

    One generated function tests the codes in turn (``if code == C0: return F0(...)``, ...), inlined into its
    caller: the kind's function is called directly, as if the caller had written the test."""
    args = ", ".join(f"a{n}" for n in range(arity))
    namespace: dict = {}
    lines = [f"def dispatch(code, {args}):"]
    for n, (code, f) in enumerate(entries):
        namespace[f"C{n}"], namespace[f"F{n}"] = float(code), f
        lines += [f"    if code == C{n}:", f"        return F{n}({args})"]
    lines += ["    if code >= -1.0:", '        raise ValueError("a component code that no registered kind has")',
              f"    return {'False' if default is None else f'a{default}'}"]
    exec("\n".join(lines) + "\n", namespace)
    return jitable(namespace["dispatch"], inline=True)
