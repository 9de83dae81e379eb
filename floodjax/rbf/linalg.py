"""The symmetric positive-definite solve of the RBF fit, without BLAS threads on the CPU.

Every closed-form fit and every step of the variable-projection refinement solves the
normal equations K c = r of the smoothing RBI, K of size M + n + 1 (205 for the paper's
200 bases and n = 4). On the CPU, JAX hands ``cholesky`` and ``triangular_solve`` to
LAPACK through scipy's bundled OpenBLAS, whose worker threads spin while they wait: on a
machine where other processes keep the cores busy (a laptop running a browser and a
build, a shared server, pytest with several workers) a 205 × 205 factorisation measured
0.4 ms with ``OPENBLAS_NUM_THREADS=1`` and 70–460 ms (median 245 ms) with the default
threads, on the same machine in the same minute. A user should not have to know that
environment variable, and floodjax should not change the thread count of the process
behind its back (it is global, and numpy's own BLAS would follow).

So, for systems up to :data:`NATIVE_CHOLESKY_MAX` unknowns on the CPU, :func:`spd_solve`
uses a Cholesky factorisation written in JAX (column by column, a ``fori_loop`` of
matrix–vector products that XLA compiles; then forward and back substitution): 0.9–1.0 ms
for 205 unknowns whatever the load, 2–3× the single-threaded LAPACK time and 250× faster
than oversubscribed LAPACK. Larger systems and accelerators (cuSOLVER on a GPU has no such
problem) use :func:`jax.scipy.linalg.cho_factor`; for those on a busy CPU, set
``OPENBLAS_NUM_THREADS=1`` before starting Python (docs/rbf.md, "BLAS threads").
Measured: benchmarks/bench_rbf.py.

The algorithm is the textbook Cholesky–Banachiewicz/Crout column form (Golub & Van Loan,
*Matrix Computations*, 4th ed., Algorithm 4.2.1): for j = 0 … M−1,
v = K[:, j] − L L[j, :]ᵀ, L[j:, j] = v[j:]/√v_j. A matrix that is not positive definite
gives √(negative) = NaN, which the fit reports as ``Status.NONFINITE``, as LAPACK's would.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["NATIVE_CHOLESKY_MAX", "spd_solve"]

#: the largest system solved by the JAX-native Cholesky on the CPU (above it LAPACK is
#: faster even with oversubscribed threads: 1005 unknowns, 0.36–0.73 s native against
#: 0.03–0.3 s LAPACK on the shared machine)
NATIVE_CHOLESKY_MAX = 512


def _cholesky_native(K):
    n = K.shape[-1]
    rows = jnp.arange(n)

    def column(j, L):
        v = K[:, j] - L @ L[j, :]
        return L.at[:, j].set(jnp.where(rows >= j, v / jnp.sqrt(v[j]), 0.0))

    return jax.lax.fori_loop(0, n, column, jnp.zeros_like(K))


def _cho_solve_native(K, rhs):
    L = _cholesky_native(K)
    n = K.shape[-1]

    def forward(i, y):
        return y.at[i].set((rhs[i] - L[i] @ y) / L[i, i])

    y = jax.lax.fori_loop(0, n, forward, jnp.zeros_like(rhs))

    def backward(k, x):
        i = n - 1 - k
        return x.at[i].set((y[i] - L[:, i] @ x) / L[i, i])

    return jax.lax.fori_loop(0, n, backward, jnp.zeros_like(rhs))


def _cho_solve_library(K, rhs):
    return jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(K), rhs)


def spd_solve(K, rhs):
    """x with K x = rhs for a symmetric positive-definite K (M, M) and rhs (M,)
    (traceable; see the module docstring for which factorisation runs where)."""
    if K.shape[-1] > NATIVE_CHOLESKY_MAX:
        return _cho_solve_library(K, rhs)
    return jax.lax.platform_dependent(K, rhs, cpu=_cho_solve_native, default=_cho_solve_library)
