"""A reference to a tuple of arrays for compiled code: the one argument of the one-world step's compiled call.

numba unboxes each argument of a compiled call from its Python object: a tuple of arrays array by array (a
world's tuple holds some fifty), a typed List through a type check that calls back into Python, a StructRef by
one attribute read. Measured beside each other on the step path's own arguments when this was built, the
StructRef's call took about half the typed List's (docs/serving.md, "The step boundary"). :class:`Box` is
numba's StructRef with one field,
``items``: compiled code reads ``box.items``; the arrays in it stay the caller's (writing into them between
calls is what the next call reads).

Imported only where numba is on (it imports numba's StructRef machinery, ``numba.experimental.structref``: an
API numba marks experimental, stable since 0.51; the lock pins the version it was tested with). The classes are
module-level so that numba's on-disk cache can name the type (a compiled function taking a Box is cached like
any other: checked in a fresh process, no recompile).
"""

from __future__ import annotations

from numba import types
from numba.experimental import structref

from hydrosim.core.threads import jit_nogil


@structref.register
class BoxType(types.StructRef):
    """numba's type of a :class:`Box` (its field's type without literal values)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class Box(structref.StructRefProxy):
    """A StructRef of one field, ``items`` (a tuple), made by :func:`box`."""

    @property
    def items(self):
        return _items(self)


structref.define_proxy(Box, BoxType, ["items"])


@jit_nogil
def _make(items):
    return Box(items)


@jit_nogil
def _items(b):
    return b.items


def box(items: tuple) -> Box:
    """A :class:`Box` holding ``items`` (compiled once per tuple type, and cached)."""
    return _make(items)
