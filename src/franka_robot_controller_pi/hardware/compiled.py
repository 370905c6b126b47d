"""Compiling the 1 kHz kernels with numba, or not.

A *kernel* is a plain Python function over float arrays and numbers, written in the subset numba
compiles (loops, scalar arithmetic, ``math``; no numpy calls that allocate in the loop's hot path).
:func:`kernel` compiles it with ``numba.njit`` (cached on disk next to the source, so a process
loads it instead of compiling it again) when numba can be imported, and returns the function itself
otherwise: the same code then runs as Python, exactly, only slower.  :data:`ENABLED` says which.

The callers use a kernel only where :data:`ENABLED` is true and keep their numpy / PyBullet path
otherwise, so a machine without numba, or ``FRANKA_PI_JIT=0`` in the environment (to compare, or to
run mutation testing, which needs the Python functions), behaves as before.  ``NUMBA_DISABLE_JIT=1``
(numba's own switch) has the same effect.
"""

from __future__ import annotations

import os

try:
    if os.environ.get("FRANKA_PI_JIT", "1").strip() == "0":
        raise ImportError("FRANKA_PI_JIT=0")
    import numba
except ImportError:  # no numba, or switched off: the kernels run as Python
    numba = None

#: True when kernels are compiled (numba importable, not switched off).
ENABLED: bool = numba is not None and not numba.config.DISABLE_JIT


def kernel(fn):
    """``fn`` compiled (nopython, cached), or ``fn`` itself.

    The GIL stays held while a kernel runs (``nogil`` off): a kernel takes a few microseconds, and a
    release would hand the GIL to the node's other threads at every call (measured in the node: the
    loop thread then waited ~15 us per call for it back)."""
    if not ENABLED:
        return fn
    return numba.njit(cache=True, nogil=False)(fn)
