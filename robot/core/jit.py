"""Optional numba compilation shared by the compiled kernels.

numba is a runtime dependency (see the README), but every kernel also runs
as plain Python/numpy, with identical results, where it is missing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

try:
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None

AVAILABLE = numba is not None
"""Whether numba is installed (kernels are compiled)."""


def jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Compile ``fn`` with numba (nogil, cached on disk) when it is installed."""
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True)(fn)


def jit_inline(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Like :func:`jit`, inlined into its callers at numba IR level (a call per
    pixel with array arguments would cost more than the loop it runs)."""
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True, inline="always")(fn)


_SQRT1_2 = math.sqrt(0.5)


@jit_inline
def normal_cdf(x: float) -> float:
    """The standard normal CDF of a scalar, as scipy.special.ndtr computes it
    (for kernels; numpy code calls scipy's)."""
    z = x * _SQRT1_2
    if abs(z) < _SQRT1_2:
        return 0.5 + 0.5 * math.erf(z)
    y = 0.5 * math.erfc(abs(z))
    return 1.0 - y if z > 0.0 else y
