"""Per-call scratch memory on the machine stack, and a count-trailing-zeros, for the BVH traversal kernels.

Why not numpy scratch arrays passed in by the caller: LLVM cannot prove that a store into a caller-owned array
(the 8 slab-test entry distances of a wide node) does not alias the node arrays it reads, so it keeps the 8-way
slab loop scalar and reloads after every store. An ``alloca`` is provably private: the loop becomes a handful
of 8-wide vector instructions (measured: 2× on 1 000-sphere closest hit). The buffers are ``alloca``'d once
in the entry block of the function they end up in (the traversal functions are inlined into their kernels),
never per iteration, and need no reference counting (``_nrt=False`` kernels).
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from reference_tracer.bvh import LANES, STACK_SIZE, WIDTH


def _stack_array(count: int, fixed_dtype: Any = None) -> Any:
    """An intrinsic ``f(like) -> 1-D C array`` of ``count`` elements on the stack; the element type is
    ``fixed_dtype`` or the float type of ``like`` (a scalar or an array)."""

    @intrinsic
    def stack_array(typingctx: Any, like: Any) -> Any:
        if fixed_dtype is not None:
            dt = fixed_dtype
        else:
            dt = like.dtype if isinstance(like, types.Array) else like
        arrty = types.Array(dt, 1, "C")

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            lty = context.get_value_type(dt)
            ptr = cgutils.alloca_once(builder, lty, size=count)
            ary = context.make_array(arrty)(context, builder)
            itemsize = context.get_abi_sizeof(lty)
            context.populate_array(ary, data=ptr, shape=[context.get_constant(types.intp, count)],
                                   strides=[context.get_constant(types.intp, itemsize)],
                                   itemsize=context.get_constant(types.intp, itemsize), meminfo=None)
            return ary._getvalue()

        return arrty(like), codegen

    return stack_array


#: ``slab_buffer(x)``: WIDTH floats (of ``x``'s float type) for one wide node's child entry distances.
slab_buffer = _stack_array(WIDTH)
#: ``lane_buffer(x)``: LANES floats: the leaf triangle test's per-lane ``t``.
lane_buffer = _stack_array(LANES)
#: ``node_stack(x)``: STACK_SIZE int32 traversal-stack node indices.
node_stack = _stack_array(STACK_SIZE, types.int32)
#: ``dist_stack(x)``: STACK_SIZE floats: the entry distance of each stacked node (culled when ≥ the best hit).
dist_stack = _stack_array(STACK_SIZE)


@intrinsic
def lowest_bit(typingctx: Any, x: Any) -> Any:
    """Index of the lowest set bit of the integer ``x`` (``x != 0``; LLVM ``cttz``, one ``tzcnt``)."""
    if not isinstance(x, types.Integer):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.cttz(args[0], ir.Constant(ir.IntType(1), 1))

    return x(x), codegen
