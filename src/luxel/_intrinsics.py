"""Machine-level helpers for numba kernels that numba does not expose.

``prefetch(arr, i, j)`` asks the CPU to start loading the cache line holding ``arr[i, j]``
(a 2-D array) without waiting for it; it never faults and changes no result. The PLT lookup
uses it: the textures of the spheres seen by one image row are scattered over an array of
~100 MB, and issuing their loads a row's worth of work ahead took the lookup pass from 11.0 to
7.6 ms at 0.5M particles, 1024x1024 (2026-12-15, Intel Xeon, 2 threads): the loads in the
lookup loop each waited on the one before (pixel -> particle -> texture row).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def prefetch(typingctx, arr, i, j):  # type: ignore[no-untyped-def]
    """Prefetch the cache line of ``arr[i, j]`` for reading (kept in all cache levels).

    Indices are not checked (a prefetch of an address outside the array is harmless)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 2
            and isinstance(i, types.Integer) and isinstance(j, types.Integer)):
        return None
    sig = types.void(arr, i, j)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, args[1], signature.args[1], types.intp),
               context.cast(builder, args[2], signature.args[2], types.intp)]
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, idx, wraparound=False)
        i8p = builder.bitcast(ptr, ir.IntType(8).as_pointer())
        i32 = ir.IntType(32)
        # The typed-pointer name: what LLVM 14 (numba 0.60) expects, and newer LLVMs
        # (opaque pointers) upgrade it to ``llvm.prefetch.p0`` when the module is read.
        fnty = ir.FunctionType(ir.VoidType(), [i8p.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
        # rw = 0 (read), locality = 3 (keep in every level), cache type = 1 (data).
        builder.call(fn, [i8p, i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return sig, codegen
