"""A compiled kernel bound to the types of its arguments, for calls in a hot loop.

A call of a numba dispatcher first finds the compiled version for the argument types: for a
(named) tuple of arrays, such as the simulator's ``KernelArrays``, that lookup alone costs
about 2-4 us (``benchmarks/dispatch.py``, docs/benchmarks.md "Found back"). :func:`bind` does
it once and returns the compiled entry point, which converts the arguments and runs the
machine code.

The entry point trusts its caller: every later call must pass arguments of exactly the types
it was bound with (the same dtypes, dimensions and memory layout, tuples of the same shape).
Bind only over arrays an object allocates itself and never replaces by another type.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def bind(dispatcher: Any, args: tuple) -> Callable[..., Any]:
    """The compiled entry point of ``dispatcher`` for the types of ``args``.

    Compiles the kernel for those types, or loads it from numba's cache (with the notice of
    :mod:`aerobat_gym._numba_cache` while it compiles), exactly as a first call would.

    Args:
        dispatcher: an ``@njit`` function.
        args: arguments of a call, whose types every later call repeats.

    Returns:
        a callable taking the same arguments as ``dispatcher``.
    """
    signature = tuple(dispatcher.typeof_pyval(a) for a in args)
    return dispatcher.compile(signature)
