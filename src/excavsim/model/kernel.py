"""How excavsim compiles a law: one numba decorator for the scalar kernels every path shares.

A law written once (a physical or control law: the servo's Eq. 15, the valve feed-forward, the
time-delay estimate, ...) is a ``@kernel`` function of plain floats (and, where it needs them,
preallocated arrays it writes into): the compiled loop calls it, and so does the Python path,
through numba's dispatcher (a compiled call from Python costs about a microsecond). Kernels never
allocate, so they run without numba's reference-counting runtime (``_nrt=False``; a kernel that
tried to allocate would fail to compile with "NRT required but not enabled"), are cached on disk
and release the GIL. ``law.py_func`` is the same source as plain Python: a law written in pure
arithmetic also evaluates element-wise on numpy arrays through it.
"""

from __future__ import annotations

import numba as nb

# (_nrt is numba's switch for code without its runtime; numba's type stubs do not list it)
kernel = nb.njit(cache=True, nogil=True, error_model="numpy", _nrt=False)  # type: ignore[call-overload]
# inlined into its callers at numba level (a call with many scalar arguments measured slower)
inline_kernel = nb.njit(  # type: ignore[call-overload]
    cache=True, nogil=True, error_model="numpy", inline="always", _nrt=False
)
