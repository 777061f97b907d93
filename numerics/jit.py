"""``jit``: numba's ``njit`` with the machine code cached on disk, for the compiled kernels.

``cache=True`` stores each function's machine code in ``__pycache__`` (or numba's user cache directory), so a
later process loads it instead of compiling again (seconds per kernel). Where no cache directory is writable
numba raises at decoration; the function is then compiled without a cache, in every process, with a warning.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from numba import njit

if TYPE_CHECKING:
    from numba.core.dispatcher import Dispatcher

__all__ = ["jit"]

F = TypeVar("F", bound=Callable[..., Any])


def jit(fn: F) -> Dispatcher[F]:
    """``njit(cache=True)(fn)``, or plain ``njit(fn)`` when numba finds no writable cache directory."""
    try:
        return njit(cache=True)(fn)
    except RuntimeError as e:  # "cannot cache function ...: no locator available for file ..."
        warnings.warn(f"numba: no writable cache directory, {fn.__name__} compiles in every process ({e})",
                      stacklevel=2)
        return njit(cache=False)(fn)
