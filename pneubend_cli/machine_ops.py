"""Machine operations that compiled code has no Python spelling for, as numba intrinsics.

The log's float formatter (`experiment/csv_rows.py`) needs them to keep pace with the
loop: an exact product in two instructions instead of Dekker's seventeen, a leading-zero
count in one, and the eight ASCII digits of a word stored in one unaligned store instead
of eight byte stores. Each is LLVM's own intrinsic or instruction; compiled code calls
them as functions, and numba's on-disk cache keeps them like any other code.
"""

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_DOUBLE = ir.DoubleType()
_WORD = ir.IntType(64)


def _is_byte_vector(array) -> bool:
    return isinstance(array, types.Array) and array.dtype == types.uint8 and array.ndim == 1


def _byte_address(context, builder, array_type, array, at_type, at):
    """The address of array[at] as a pointer to a 64-bit word (no bounds check)."""
    data = context.make_array(array_type)(context, builder, array).data
    address = builder.gep(data, [context.cast(builder, at, at_type, types.intp)])
    return builder.bitcast(address, _WORD.as_pointer())


@intrinsic
def fused_multiply_add(typingctx, a, b, c):
    """``a * b + c`` rounded once (IEEE 754 fma).

    Parameters
    ----------
    a, b, c : float64

    Returns
    -------
    float64
        Exact to the last bit whether or not the processor has the instruction (LLVM falls back
        to a software fma), so ``fused_multiply_add(a, b, -(a * b))`` is the rounding error of a
        product.
    """
    if not all(isinstance(x, types.Float) for x in (a, b, c)):
        return None
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        function = builder.module.declare_intrinsic("llvm.fma", [_DOUBLE], ir.FunctionType(_DOUBLE, [_DOUBLE] * 3))
        values = [context.cast(builder, v, t, types.float64) for v, t in zip(args, signature.args)]
        return builder.call(function, values)

    return signature, codegen


@intrinsic
def leading_zero_bits(typingctx, word):
    """Leading zero bits of `word` as a uint64, 0 to 64 (64 for zero)."""
    if not isinstance(word, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        function_type = ir.FunctionType(_WORD, [_WORD, ir.IntType(1)])
        function = builder.module.declare_intrinsic("llvm.ctlz", [_WORD], function_type)
        value = context.cast(builder, args[0], signature.args[0], types.uint64)
        return builder.call(function, [value, ir.Constant(ir.IntType(1), 0)])

    return types.uint64(word), codegen


@intrinsic
def store_word(typingctx, array, at, word):
    """``array[at:at + 8]`` = the 8 bytes of `word` (a uint64), least significant first, in one store.

    `array` is a 1-d uint8 array; `at` need not be aligned. Nothing is checked: the caller keeps
    ``at + 8 <= array.size``.
    """
    if not (_is_byte_vector(array) and isinstance(at, types.Integer) and isinstance(word, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        array_type, at_type, word_type = signature.args
        pointer = _byte_address(context, builder, array_type, args[0], at_type, args[1])
        builder.store(context.cast(builder, args[2], word_type, types.uint64), pointer, align=1)
        return context.get_dummy_value()

    return types.void(array, at, word), codegen


@intrinsic
def load_word(typingctx, array, at):
    """The 8 bytes ``array[at:at + 8]`` as a uint64, the first the least significant, in one load.

    As `store_word`: `at` need not be aligned, and ``at + 8 <= array.size`` is the caller's to keep.
    """
    if not (_is_byte_vector(array) and isinstance(at, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        array_type, at_type = signature.args
        return builder.load(_byte_address(context, builder, array_type, args[0], at_type, args[1]), align=1)

    return types.uint64(array, at), codegen
