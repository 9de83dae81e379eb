"""The Gaussian radial-basis-function network of the paper (§2) and the map it defines.

**The network.** For a delay vector u = (x(t), x(t + τ), …, x(t + (n − 1)τ)) of a scalar
series (forward delays, as in the paper and :func:`floodjax.timeseries.delay_embed`),

    f(u) = μ + s · [ Σ_j w_j exp(−B_j ‖z − c_j‖²) + aᵀz + b ],      z = (u − μ) / s,

predicts the value x(t + (n − 1)τ + h), h samples after the newest coordinate (the
*horizon*). The paper's basis is g(r) = exp(−B r²) with one coefficient B (Murashige,
Yamada & Aihara 2000, §2a); floodjax keeps one shared B unless the refinement is asked to
give every centre its own B_j.

- μ, s: the mean and standard deviation of the training series. Centres and widths live
  in these standardised coordinates, so B is dimensionless and the smoothing parameter
  means the same for a record in degrees or in radians; ``width_in_units`` gives B in
  the series' own units (1/deg² for a roll record in degrees).
- **Affine term aᵀz + b (a choice of floodjax, not stated in the paper).** A sum of
  Gaussians decays to 0 away from the data, so a free run that strays off the attractor
  is pulled towards the mean rather than following the local linear trend; the affine
  term carries the linear part of the dynamics, leaves the Gaussians the nonlinear
  part, and makes the model exact for linear dynamics. This is the polynomial term of
  radial-basis interpolation (Powell 1992; Casdagli 1989 and Smith 1992 add it for time
  series; scipy's ``RBFInterpolator`` uses degree 1 by default). It is not penalised by
  the smoothing term (it lies in the null space of the stabiliser, as in Wahba 1990).

**The map (which step it takes).** A network with horizon h defines a map on a window of
past samples spaced h apart, of length L = (n − 1)·τ/h + 1 (h must divide τ):

    T(s) = (s_2, …, s_L, f(s_1, s_{1+τ/h}, …, s_L)),

the shift structure of delay coordinates. Two readings of the paper are covered:

- h = 1 (the default): one iteration is one sample and the state is the full delay
  history (L = (n − 1)τ + 1 samples; 22 for n = 4, τ = 7); the Jacobian is L×L and its
  n leading exponents are the ones reported. This is the reading under which the
  paper's step counts make sense (3000 free-run iterations = 150 s of roll; prediction
  "useful for about 200 steps" = 10 s, a few Lyapunov times of λ1 ≈ 0.2 1/s, where 200
  steps of τ samples would be 70 s, some 15 Lyapunov times). It is also the robust
  one on the synthetic tank record: its free runs stay chaotic where the h = τ map
  often falls onto a periodic orbit (docs/rbf.md).
- h = τ: the state is the delay vector itself (L = n) and one iteration is τ samples.
  The n×n Jacobian has the n exponents of the reconstructed dynamics, per τ samples.

Lyapunov exponents are invariants of the underlying flow: sampled every h samples they
are h·Δt·λ_i. So the exponents of either map divided by h are *per sample*, the units of
the Sano–Sawada spectrum of the data with a one-sample evolution step (issue 9), and
divided by h·Δt they are per second, the units of the model's tangent-flow spectrum
(:func:`floodjax.lyapunov_spectrum`). That is how the paper's data spectrum (0.0118,
0.000378, −0.0580, −0.205) and model spectrum (0.0123, 0.00485, −0.109, −0.405) are
compared in the same units here; see docs/rbf.md.

References: M. Casdagli (1989), *Physica D* 35, 335–356; L. A. Smith (1992), *Physica D*
58, 50–76; M. J. D. Powell (1992), in *Advances in Numerical Analysis II*, 105–210;
G. Wahba (1990), *Spline Models for Observational Data*, SIAM.
"""

from __future__ import annotations

import math
from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..status import Status

__all__ = ["RBFNetwork", "DelayMap", "gaussian_design", "smoothness_gram"]


def _as_f64(x):
    return jnp.asarray(x, dtype=jnp.float64)


def _check_int(name: str, v, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
    return int(v)


def gaussian_design(Z: Float[Array, "N n"], centres: Float[Array, "M n"], width) -> Float[Array, "N M"]:
    """The design matrix Φ_ij = exp(−B_j ‖z_i − c_j‖²) (`width` B: a scalar or (M,))."""
    d2 = (
        jnp.sum(Z * Z, axis=-1)[:, None]
        - 2.0 * Z @ centres.T
        + jnp.sum(centres * centres, axis=-1)[None, :]
    )
    return jnp.exp(-jnp.asarray(width) * jnp.maximum(d2, 0.0))


def smoothness_gram(centres: Float[Array, "M n"], width) -> Float[Array, "M M"]:
    """The Gram matrix G of the smoothing penalty wᵀGw.

    For one shared width B it is G_jk = exp(−B ‖c_j − c_k‖²): wᵀGw is then the squared
    norm of Σ_j w_j g(‖· − c_j‖) in the reproducing-kernel Hilbert space of the Gaussian
    kernel, the stabiliser of regularisation networks (Poggio & Girosi 1990). For
    per-centre widths B_j no single kernel exists; floodjax uses
    G_jk = (2√(B_j B_k)/(B_j + B_k))^{n/2} exp(−2 B_j B_k/(B_j + B_k) ‖c_j − c_k‖²), the
    normalised L² Gram matrix of exp(−2B_j ‖x − c_j‖²): positive definite, and equal to
    the shared-width matrix when all B_j are equal (a choice of floodjax).
    """
    width = jnp.asarray(width)
    sq = jnp.sum(centres * centres, axis=-1)
    d2 = jnp.maximum(sq[:, None] + sq[None, :] - 2.0 * centres @ centres.T, 0.0)
    if width.ndim == 0:
        return jnp.exp(-width * d2)
    bj, bk = width[:, None], width[None, :]
    n = centres.shape[-1]
    return (2.0 * jnp.sqrt(bj * bk) / (bj + bk)) ** (0.5 * n) * jnp.exp(-(2.0 * bj * bk / (bj + bk)) * d2)


class DelayMap(eqx.Module):
    """The map T(state, network) -> (state_next, status) of a delay-coordinate predictor.

    The state is the window of the last L samples spaced `horizon` apart
    (L = (dim − 1)·lag/horizon + 1); the network reads every (lag/horizon)-th of them
    (the delay vector) and its prediction is appended while the oldest sample drops
    out (see the module docstring). It follows floodjax's map protocol
    ``T(u, params) -> (u_next, status)`` with the network as the parameter pytree, so
    :func:`floodjax.map_lyapunov_spectrum`, :func:`floodjax.find_fixed_point` and the
    other map tools apply. A non-finite prediction gives ``Status.NONFINITE``.

    **Fields** (static): `dim` n, `lag` τ and `horizon` h, in samples.
    """

    dim: int = eqx.field(static=True)
    lag: int = eqx.field(static=True)
    horizon: int = eqx.field(static=True)

    def __check_init__(self):
        _check_int("dim", self.dim, 1)
        _check_int("lag", self.lag, 1)
        _check_int("horizon", self.horizon, 1)
        if self.lag % self.horizon:
            raise ValueError(
                f"horizon must divide lag (the map's state is a window of samples spaced horizon apart); "
                f"got horizon = {self.horizon}, lag = {self.lag}"
            )

    @property
    def stride(self) -> int:
        """Positions between two delay coordinates inside the state (lag / horizon)."""
        return self.lag // self.horizon

    @property
    def state_size(self) -> int:
        """L = (dim − 1)·lag/horizon + 1."""
        return (self.dim - 1) * self.stride + 1

    @property
    def span(self) -> int:
        """Samples from the oldest to the newest entry of the state, (dim − 1)·lag."""
        return (self.dim - 1) * self.lag

    def delay_vector(self, state):
        """The delay vector (x(t), x(t + τ), …) read from a state (…, L)."""
        return state[..., :: self.stride]

    def state_at(self, x, end: int) -> np.ndarray:
        """The state whose newest sample is ``x[end]`` (samples end − (L−1)h, …, end)."""
        x = np.asarray(x, dtype=np.float64)
        end = int(end)
        first = end - self.span
        if first < 0 or end >= x.size:
            raise ValueError(
                f"a state ending at sample {end} needs samples {first}..{end}; the series has 0..{x.size - 1}"
            )
        return x[first : end + 1 : self.horizon].copy()

    def __call__(self, state, network: "RBFNetwork"):
        nxt = network(self.delay_vector(state))
        out = jnp.concatenate([state[1:], nxt[None]])
        ok = jnp.all(jnp.isfinite(out))
        return out, jnp.where(ok, Status.SUCCESS, Status.NONFINITE).astype(jnp.int32)


class RBFNetwork(eqx.Module):
    """A Gaussian RBF network f: delay vector -> next value (see the module docstring).

    **Fields** (arrays; standardised coordinates z = (u − offset)/scale)

    - `centres` (M, n): the centres c_j.
    - `log_width` () or (M,): log B (one shared width, or one per centre); B > 0 by
      construction.
    - `weights` (M,): the linear weights w_j.
    - `linear` (n,), `bias` (): the affine term aᵀz + b.
    - `offset`, `scale` (): mean and standard deviation of the training series (fixed
      by the fit, never trained).

    **Static fields**: `dim` n, `lag` τ, `horizon` h (samples; default 1); `sampling_interval` Δt
    [s] (``None`` if unknown) and `units` of the series (e.g. ``"deg"``), for reports.

    Call it on a delay vector (n,) in the series' units; :meth:`predict` takes (N, n).
    """

    centres: Float[Array, "M n"]
    log_width: Float[Array, "..."]
    weights: Float[Array, " M"]
    linear: Float[Array, " n"]
    bias: Float[Array, ""]
    offset: Float[Array, ""]
    scale: Float[Array, ""]
    dim: int = eqx.field(static=True)
    lag: int = eqx.field(static=True)
    horizon: int = eqx.field(static=True)
    sampling_interval: Optional[float] = eqx.field(static=True, default=None)
    units: str = eqx.field(static=True, default="")

    def __init__(self, centres, log_width, weights, linear, bias, offset, scale, *, dim: int, lag: int,
                 horizon: int = 1, sampling_interval: Optional[float] = None, units: str = ""):
        self.centres = _as_f64(centres)
        self.log_width = _as_f64(log_width)
        self.weights = _as_f64(weights)
        self.linear = _as_f64(linear)
        self.bias = _as_f64(bias)
        self.offset = _as_f64(offset)
        self.scale = _as_f64(scale)
        self.dim = _check_int("dim", dim, 1)
        self.lag = _check_int("lag", lag, 1)
        self.horizon = _check_int("horizon", horizon, 1)
        if sampling_interval is not None:
            if not (isinstance(sampling_interval, (int, float)) and math.isfinite(sampling_interval)
                    and sampling_interval > 0):
                raise ValueError(f"sampling_interval must be a positive number [s] or None, got {sampling_interval!r}")
            sampling_interval = float(sampling_interval)
        self.sampling_interval = sampling_interval
        if not isinstance(units, str):
            raise TypeError(f"units must be a string, got {type(units).__name__}")
        self.units = units

    def __check_init__(self):
        # shapes are checked on concrete construction only (vmapped/stacked networks
        # carry leading batch axes and are built by JAX, not by a user)
        if isinstance(self.centres, jax.core.Tracer) or self.centres.ndim != 2:
            return
        M, n = self.centres.shape
        if n != self.dim:
            raise ValueError(f"centres must have shape (M, dim = {self.dim}), got {self.centres.shape}")
        if self.log_width.shape not in ((), (M,)):
            raise ValueError(f"log_width must be a scalar or have shape ({M},), got {self.log_width.shape}")
        if self.weights.shape != (M,):
            raise ValueError(f"weights must have shape ({M},), got {self.weights.shape}")
        if self.linear.shape != (n,):
            raise ValueError(f"linear must have shape ({n},), got {self.linear.shape}")
        for name in ("bias", "offset", "scale"):
            if getattr(self, name).shape != ():
                raise ValueError(f"{name} must be a scalar, got shape {getattr(self, name).shape}")
        DelayMap(self.dim, self.lag, self.horizon)  # checks that horizon divides lag

    # ------------------------------------------------------------------ properties
    @property
    def n_centres(self) -> int:
        return int(self.centres.shape[-2])

    @property
    def per_centre_widths(self) -> bool:
        """True when every centre has its own width B_j."""
        return self.log_width.ndim == self.centres.ndim - 1

    @property
    def width(self):
        """B in standardised coordinates (dimensionless): () or (M,)."""
        return jnp.exp(self.log_width)

    @property
    def width_in_units(self):
        """B in the series' own units, B / scale² (1/deg² for a roll record in degrees)."""
        return self.width / self.scale**2

    @property
    def map(self) -> DelayMap:
        """The map T(state, network) -> (state_next, status) this network defines."""
        return DelayMap(self.dim, self.lag, self.horizon)

    @property
    def step_seconds(self) -> Optional[float]:
        """Duration of one map iteration, horizon·Δt [s] (``None`` without Δt)."""
        return None if self.sampling_interval is None else self.horizon * self.sampling_interval

    # ------------------------------------------------------------------ evaluation
    def standardise(self, u):
        return (u - self.offset) / self.scale

    def basis(self, Z):
        """Φ (N, M) of standardised inputs Z (N, n)."""
        return gaussian_design(Z, self.centres, self.width)

    def predict_standardised(self, Z):
        """Predictions in standardised units for standardised inputs Z (N, n)."""
        return self.basis(Z) @ self.weights + Z @ self.linear + self.bias

    def __call__(self, u: Float[Array, " n"]) -> Float[Array, ""]:
        z = self.standardise(u)
        g = jnp.exp(-self.width * jnp.sum((z[None, :] - self.centres) ** 2, axis=-1))
        return self.offset + self.scale * (g @ self.weights + z @ self.linear + self.bias)

    def predict(self, U: Float[Array, "N n"]) -> Float[Array, " N"]:
        """Predictions for delay vectors U (N, n), in the series' units."""
        Z = self.standardise(jnp.asarray(U, dtype=jnp.float64))
        return self.offset + self.scale * self.predict_standardised(Z)

    def smoothness(self):
        """The smoothing functional wᵀGw (see :func:`smoothness_gram`)."""
        return self.weights @ smoothness_gram(self.centres, self.width) @ self.weights

    def settings(self) -> dict:
        """The static settings and shapes (the JSON written beside a saved network)."""
        return {
            "dim": self.dim,
            "lag": self.lag,
            "horizon": self.horizon,
            "n_centres": self.n_centres,
            "per_centre_widths": self.per_centre_widths,
            "sampling_interval": self.sampling_interval,
            "units": self.units,
        }
