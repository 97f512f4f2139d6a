"""Thread settings: Pinocchio's OpenMP pool does the parallel work.

Pinocchio's batched algorithms run on an OpenMP pool sized ``Robot.n_threads``
(default: all cores). NumPy's BLAS has a thread pool of its own; when both
pools spin on the same cores, alternating small matrix products and RNEA
batches become ~20x slower. So, the first time a :class:`~synergy_pin.Robot`
is built, BLAS is limited to ``$SYNERGY_PIN_BLAS_THREADS`` threads (default 1)
through ``threadpoolctl``. Set that variable to ``0`` to leave BLAS alone.
"""

from __future__ import annotations

import os

_applied = False


def limit_blas_threads() -> None:
    """Apply the BLAS thread limit once per process (see module docstring)."""
    global _applied
    if _applied:
        return
    _applied = True
    try:
        n = int(os.environ.get("SYNERGY_PIN_BLAS_THREADS", "1"))
    except ValueError:
        n = 1
    if n <= 0:
        return
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=n, user_api="blas")
