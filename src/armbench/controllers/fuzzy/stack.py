"""Scratch arrays on the stack, for compiled code that must not allocate (``_nrt=False``).

``stack_empty(n)`` (``n`` a literal integer) is a float64 array of ``n`` values placed in
the calling function's stack frame: numba's ``alloca_once`` puts the allocation in the
function's entry block, so a call inside a loop reserves it once, and the array has no
reference count (its meminfo is null), so code compiled without reference counting may
index and slice it.  It lives as long as the function's frame: never return it or keep
it past the call.  Its values are not initialised.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

__all__ = ["stack_empty"]


@intrinsic
def stack_empty(typingctx, n):
    """A float64 array of the literal length ``n`` in the caller's stack frame."""
    if not isinstance(n, types.IntegerLiteral) or n.literal_value < 1:
        return None
    size = int(n.literal_value)
    aty = types.Array(types.float64, 1, "C")

    def codegen(context, builder, sig, args):
        ty = context.get_value_type(types.float64)
        intp = context.get_value_type(types.intp)
        ptr = cgutils.alloca_once(builder, ty, size=context.get_constant(types.intp, size))
        ary = make_array(aty)(context, builder)
        itemsize = context.get_abi_sizeof(ty)
        populate_array(ary, data=ptr, shape=[intp(size)], strides=[intp(itemsize)],
                       itemsize=intp(itemsize), meminfo=None)
        return ary._getvalue()

    return aty(n), codegen
