"""The three spectra of §2 side by side: the fitted network's (Fig. 7), the record's own
(Sano–Sawada, Fig. 4) on the same record and embedding, and, for a synthetic record, the
tangent-flow spectrum of the model that produced it — with the paper's values beside them.

**Units.** Every spectrum is given *per sample* (the paper's units as floodjax reads them,
docs/rbf.md: Δt = 0.05 s) and *per second* (÷ Δt, the units of
:func:`floodjax.lyapunov_spectrum`):

- the network's map takes h samples per iteration: per sample = per iteration / h
  (:class:`~floodjax.rbf.ModelSpectrum`);
- the data spectrum (:func:`floodjax.timeseries.data_lyapunov_spectrum`, the same n and
  τ as the network, k = 35 neighbours as in the paper, evolution step one sample) is per
  sample by construction;
- the tangent-flow spectrum of a forced flow is per second; a delay embedding of one of
  its coordinates lives in the extended phase space (state, forcing phase), so the
  reference for the n embedded exponents is {λ1, 0, λ2, …}
  (:func:`~floodjax.rbf.ship.embedded_flow_reference`), per sample = per second × Δt.

References: M. Sano & Y. Sawada (1985), *Phys. Rev. Lett.* 55, 1082–1085; G. Benettin,
L. Galgani, A. Giorgilli & J.-M. Strelcyn (1980), *Meccanica* 15, 9–30; R. Gençay &
W. D. Dechert (1992), *Physica D* 59, 142–157.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Union

import numpy as np
from jaxtyping import ArrayLike, Float

from ..lyapunov import kaplan_yorke_dimension
from ..timeseries import DataLyapunovSpectrum, Series, data_lyapunov_spectrum
from . import paper
from .fit import RBFFit
from .ship import embedded_flow_reference, record_flow_parameters
from .spectrum import ModelSpectrum, SpectrumOrbit, model_spectrum

__all__ = ["SpectrumComparison", "compare_spectra"]


@dataclasses.dataclass(frozen=True, eq=False)
class SpectrumComparison:
    """The network's, the data's and the tangent flow's spectra of one record
    (:func:`compare_spectra`).

    **Fields**

    - `model`: the network's :class:`~floodjax.rbf.ModelSpectrum`.
    - `data`: the record's :class:`floodjax.timeseries.DataLyapunovSpectrum` (same n, τ).
    - `flow`: the tangent-flow :class:`floodjax.LyapunovSpectrum` of the model that
      produced a synthetic record (1/s), or ``None`` (a measured record, or not asked).
    - `flow_embedded` (n,): the reference for the embedded exponents, {λ1, 0, λ2, …} for a
      forced flow, per second; ``None`` without `flow`.
    - `dt`: the sampling interval [s]; `synthetic`: the record was simulated.
    """

    model: ModelSpectrum
    data: DataLyapunovSpectrum
    flow: Optional[object]
    flow_embedded: Optional[np.ndarray]
    dt: float
    synthetic: bool

    def per_sample(self) -> dict:
        """Exponents per sample: ``{"model", "data", "flow", "paper_model", "paper_data"}``
        (``flow`` ``None`` without a flow reference)."""
        return {
            "model": np.asarray(self.model.per_sample),
            "data": np.asarray(self.data.exponents),
            "flow": None if self.flow_embedded is None else self.flow_embedded * self.dt,
            "paper_model": np.asarray(paper.MODEL_SPECTRUM),
            "paper_data": np.asarray(paper.DATA_SPECTRUM),
        }

    def per_second(self) -> dict:
        """Exponents per second (the paper's values with the paper's Δt = 0.05 s)."""
        return {
            "model": np.asarray(self.model.per_sample) / self.dt,
            "data": np.asarray(self.data.exponents) / self.dt,
            "flow": None if self.flow_embedded is None else np.asarray(self.flow_embedded),
            "paper_model": np.asarray(paper.MODEL_SPECTRUM) / paper.SAMPLING_INTERVAL,
            "paper_data": np.asarray(paper.DATA_SPECTRUM) / paper.SAMPLING_INTERVAL,
        }

    def dimensions(self) -> dict:
        """Kaplan–Yorke dimensions of the n exponents of each."""
        return {
            "model": self.model.kaplan_yorke_dimension,
            "data": self.data.kaplan_yorke,
            "flow": None if self.flow_embedded is None else kaplan_yorke_dimension(self.flow_embedded),
            "paper_model": paper.MODEL_DIMENSION,
            "paper_data": paper.DATA_DIMENSION,
        }

    def summary(self) -> dict:
        def lst(d):
            return {k: (None if v is None else np.asarray(v, dtype=float).tolist()) for k, v in d.items()}

        return {
            "units": "per_sample: exponents per sample of dt seconds (the paper's units as floodjax reads them); "
                     "per_second: divided by dt. flow: the tangent-flow reference {l1, 0, l2, ...} of the model "
                     "that produced the synthetic record",
            "dt": self.dt,
            "synthetic": self.synthetic,
            "model_orbit": self.model.orbit.value,
            "data_method": f"Sano-Sawada, n = {self.data.dim}, lag = {self.data.lag}, k = {self.data.neighbours}, "
                           f"evolution step {self.data.evolution_step} sample(s)",
            "per_sample": lst(self.per_sample()),
            "per_second": lst(self.per_second()),
            "kaplan_yorke": self.dimensions(),
            "status": {"model": self.model.spectrum.summary()["status"], "data": self.data.status.name,
                       "flow": None if self.flow is None else
                       ("SUCCESS" if np.all(np.isfinite(np.asarray(self.flow.exponents))) else "FAILED")},
        }


def compare_spectra(
    fit: RBFFit,
    record: Union[Series, Float[ArrayLike, " N"]],
    *,
    model: Optional[ModelSpectrum] = None,
    orbit: SpectrumOrbit = SpectrumOrbit.FREE_RUN,
    n_transient: int = 1000,
    n_average: int = 10_000,
    neighbours: int = 35,
    flow: bool = True,
    flow_model=None,
    flow_params=None,
    flow_transient: Optional[int] = None,
    flow_average: Optional[int] = None,
    dt: Optional[float] = None,
) -> SpectrumComparison:
    """The network's spectrum beside the data spectrum and the tangent-flow spectrum (see the
    module docstring for the units).

    **Arguments**

    - `fit`: the :class:`~floodjax.rbf.RBFFit`; `record`: the record it was fitted to (a
      :class:`floodjax.timeseries.Series` or an array with `dt`).
    - `model`: an already computed :class:`~floodjax.rbf.ModelSpectrum` of
      ``fit.network``; else one is computed along `orbit` (free run from
      ``fit.last_state`` after `n_transient` iterations, or the record from
      ``fit.first_unseen``), averaged over `n_average` iterations.
    - `neighbours`: k of the Sano–Sawada fits (default 35, the paper's).
    - `flow`: compute the tangent-flow reference (default True; only possible for a
      synthetic record whose provenance names a FloodedShip, or with `flow_model` and
      `flow_params`); `flow_transient`, `flow_average`: forcing periods (default 200, 1000).
    - `dt` [s]: sampling interval for an array record (default the Series' or the
      network's).

    **Returns** a :class:`SpectrumComparison`.

    **Raises** (before any computation) ``TypeError`` for a `fit` that is not an RBFFit or
    a bad `orbit`; ``ValueError`` without a sampling interval, for `neighbours` < n, or for
    `flow_model` without `flow_params` (or the reverse).
    """
    from ..lyapunov import LyapunovOptions, lyapunov_spectrum

    if not isinstance(fit, RBFFit):
        raise TypeError(f"fit must be an RBFFit, got {type(fit).__name__}")
    net = fit.network
    if isinstance(record, Series):
        series = record
    else:
        step = dt if dt is not None else net.sampling_interval
        if step is None:
            raise ValueError("dt is required for an array record without a sampling interval on the network")
        series = Series(values=np.asarray(record, dtype=np.float64), dt=float(step), name="record")
    dt_ = series.dt if dt is None else float(dt)
    if isinstance(neighbours, bool) or not isinstance(neighbours, (int, np.integer)) or neighbours < net.dim:
        raise ValueError(f"neighbours must be an integer >= dim = {net.dim} (a local n×n map), got {neighbours!r}")
    if not isinstance(orbit, SpectrumOrbit):
        raise TypeError(f"orbit must be a SpectrumOrbit, got {orbit!r}")
    if (flow_model is None) != (flow_params is None):
        raise ValueError("give flow_model and flow_params together (or neither: read from the record's provenance)")
    if model is None:
        if orbit is SpectrumOrbit.DATA:
            model = model_spectrum(net, orbit=orbit, series=series.values, first=fit.first_unseen,
                                   n_average=n_average)
        else:
            model = model_spectrum(net, fit.last_state, n_transient=n_transient, n_average=n_average)
    elif not isinstance(model, ModelSpectrum):
        raise TypeError(f"model must be a ModelSpectrum, got {type(model).__name__}")
    data = data_lyapunov_spectrum(series, dim=net.dim, lag=net.lag, neighbours=neighbours, evolution_step=1)
    flow_res, ref = None, None
    if flow:
        mp = (flow_model, flow_params) if flow_model is not None else record_flow_parameters(series)
        if mp is not None:
            fm, fp = mp
            opts = LyapunovOptions(n_transient=200 if flow_transient is None else int(flow_transient),
                                   n_average=1000 if flow_average is None else int(flow_average))
            flow_res = lyapunov_spectrum(fm, fp, options=opts)
            ref = embedded_flow_reference(np.asarray(flow_res.exponents), net.dim,
                                          forced=fm.frequency_parameter is not None)
    return SpectrumComparison(model=model, data=data, flow=flow_res, flow_embedded=ref, dt=dt_,
                              synthetic=bool(series.synthetic))
