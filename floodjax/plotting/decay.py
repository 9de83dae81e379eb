"""Decay-test figures (angles in degrees): measured against fitted records, the fit
residual with its spectrum, the extinction curve, the equivalent damping against the
amplitude with both analyses and their uncertainty bands, and the classic analysis marked
on the record. Every figure carries the status of what it shows (a failed fit, a
warning), so a figure is never read without it."""

from __future__ import annotations

import math

import numpy as np

from .style import new_axes, use_agg_if_headless
from ..io import save_figure

_RED, _ORANGE, _GREEN = "#b2182b", "#e08214", "#1b7837"


def _mark(ax, text: str, level: str) -> None:
    """A status box in the upper left corner of `ax` (level: "fail", "warn", "ok")."""
    color = {"fail": _RED, "warn": _ORANGE, "ok": _GREEN}[level]
    ax.text(
        0.01, 0.98, text, transform=ax.transAxes, va="top", ha="left", fontsize="x-small", color="white" if level != "ok" else color,
        bbox=dict(boxstyle="round,pad=0.3", fc=color if level != "ok" else "white", ec=color, alpha=0.9), zorder=10,
    )


def _fit_status(fit):
    if not fit.ok:
        return f"FIT FAILED: {fit.status_line().split(': ', 1)[-1][:90]}", "fail"
    if fit.warnings:
        return f"WARNING: {fit.warnings[0][:90]}" + (f" (+{len(fit.warnings) - 1})" if len(fit.warnings) > 1 else ""), "warn"
    return "fit: SUCCESS", "ok"


def _classic_status(classic):
    if classic.warnings:
        return f"WARNING: {classic.warnings[0][:90]}" + (f" (+{len(classic.warnings) - 1})" if len(classic.warnings) > 1 else ""), "warn"
    return "classic analysis: OK", "ok"


def close_all() -> None:
    """Close every open figure (the command line calls this after writing them)."""
    import matplotlib.pyplot as plt

    plt.close("all")


def plot_decay_fit(fit, *, path=None, residuals: bool = True, title: str | None = None):
    """Measured and fitted decay records of a :class:`~floodjax.fitting.DecayFit`.

    One column per record; the top row shows φ (and θ where measured) measured (dots) and
    fitted (line) against time, the bottom row the residuals; the fit's status is marked.
    Saves to `path` when given.

    **Returns** the Figure.
    """
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    R = len(fit.records)
    rows = 2 if residuals else 1
    fig, axes = plt.subplots(
        rows, R, figsize=(max(6.5, 5.5 * R), 5.2 if residuals else 3.4), squeeze=False, sharex="col",
        gridspec_kw={"height_ratios": [2.2, 1] if residuals else [1]},
    )
    status, level = _fit_status(fit)
    for r, rec in enumerate(fit.records):
        w = fit.windows[r]
        t = rec.t[w]
        ax = axes[0, r]
        for cn, color in (("phi", "tab:blue"), ("theta", "tab:orange")):
            if cn not in fit.fitted[r]:
                continue
            meas = np.degrees(getattr(rec, cn)[w])
            sim = np.degrees(fit.fitted[r][cn])
            lab = "φ" if cn == "phi" else "θ"
            ax.plot(t, meas, ".", ms=1.6, color=color, alpha=0.45, label=f"{lab} measured")
            if np.all(np.isfinite(sim)):
                ax.plot(t, sim, "-", lw=0.8, color="k" if cn == "phi" else "tab:red", label=f"{lab} fitted")
                if residuals:
                    axes[1, r].plot(t, meas - sim, lw=0.5, color=color, label=f"{lab}")
        c = fit.classic[r]
        ax.axvline(fit.release[r]["time"], color="0.5", lw=0.8, ls=":")
        if abs(c.release.release_time - fit.release[r]["time"]) > 1e-9:
            ax.axvline(c.release.release_time, color="tab:purple", lw=0.8, ls="--")
        ax.set_title(f"{rec.name} ({type(fit.models[r]).__name__}); fit ends: {c.end_reason.value}", fontsize="medium")
        ax.set_ylabel("angle [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small", ncol=2)
        _mark(ax, status, level)
        if residuals:
            a2 = axes[1, r]
            rms = ", ".join(f"{k.split(':')[1]} {v:.3g}°" for k, v in fit.residual_rms_deg.items() if k.startswith(rec.name + ":"))
            a2.set_ylabel("residual [deg]")
            a2.set_title(f"residual rms {rms}", fontsize="small")
            a2.grid(True, alpha=0.3)
        axes[-1, r].set_xlabel("time t [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=130)
    return fig


def plot_decay_residual(fit, *, path=None):
    """The roll residual of each record against time, and its spectrum (periodogram,
    Hann window) with the roll frequency and its harmonics marked; a peak away from them
    (another mode beating with the roll, :mod:`floodjax.fitting.diagnose`) is named.

    **Returns** the Figure.
    """
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    from ..fitting.diagnose import residual_spectrum

    R = len(fit.records)
    fig, axes = plt.subplots(R, 2, figsize=(11, 3.2 * R), squeeze=False, gridspec_kw={"width_ratios": [1.6, 1]})
    status, level = _fit_status(fit)
    for r, rec in enumerate(fit.records):
        w = fit.windows[r]
        t = rec.t[w]
        e = np.degrees(fit.fitted[r]["phi"] - rec.phi[w])
        a0, a1 = axes[r, 0], axes[r, 1]
        _mark(a0, status, level)
        if not np.all(np.isfinite(e)):
            a0.set_title(f"{rec.name}: no residual (the fit failed)", fontsize="medium")
            continue
        a0.plot(t, e, lw=0.5, color="tab:blue")
        a0.set_xlabel("time t [s]")
        a0.set_ylabel("roll residual [deg]")
        a0.set_title(f"{rec.name}: fitted − measured, rms {np.sqrt(np.mean(e**2)):.3g}°", fontsize="medium")
        a0.grid(True, alpha=0.3)
        f, pw = residual_spectrum(t, e)
        a1.semilogy(f[1:], pw[1:], lw=0.7, color="tab:blue")
        fd = 1.0 / fit.classic[r].damped_period
        for h in (1, 2, 3):
            a1.axvline(h * fd, color="0.5", lw=0.8, ls=":", label="roll frequency and harmonics" if h == 1 else None)
        pk = fit.residual_peaks[r] if r < len(fit.residual_peaks) else None
        if pk is not None and pk["coupled"]:
            a1.axvline(pk["frequency_hz"], color=_RED, lw=1.0, ls="--", label=f"beat: {pk['frequency_hz']:.3g} Hz (another mode)")
        a1.set_xlim(0, min(f[-1], 5 * fd))
        a1.set_xlabel("frequency [Hz]")
        a1.set_ylabel("power")
        a1.set_title("residual spectrum", fontsize="medium")
        a1.grid(True, alpha=0.3)
        a1.legend(fontsize="x-small", loc="upper right")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=130)
    return fig


def plot_extinction_curve(classic, *, fit=None, record: int = 0, ax=None, path=None):
    """The extinction curve Δφ against φm (degrees, per half cycle) of a
    :class:`~floodjax.fitting.ClassicDecay`: the half-cycle points, the fitted
    aφm + bφm² (+ cφm³), and, with `fit`, the curve the fitted one-degree-of-freedom model
    implies, Δφ = π ζ_e(φm) φm (Himeno 1981). The analysis' warnings are marked. Returns
    the Axes."""
    ax = new_axes(ax)
    pm, dp = np.degrees(classic.phi_m), np.degrees(classic.delta_phi)
    ax.plot(pm, dp, "o", ms=4, color="tab:blue", label="half cycles")
    x = np.linspace(0.0, max(pm) * 1.05, 200)
    xr = np.radians(x)
    ed = classic.extinction_deg()
    poly = " + ".join(f"{v:.3g}·φm{['', '²', '³'][k]}" for k, v in enumerate(ed))
    ax.plot(x, math.pi * classic.equivalent_damping_ratio(xr) * x, "-", color="tab:blue", lw=1.2, label=f"classic: Δφ = {poly}")
    if fit is not None and fit.ok:
        from ..fitting.compare import _model_functions

        try:
            zeta, _, _ = _model_functions(fit, record, classic)
            ax.plot(x, math.pi * np.asarray(zeta(xr)) * x, "--", color="k", lw=1.2, label="fitted model: π ζ_e(φm) φm")
        except ValueError:
            pass
    ax.set_xlabel("mean amplitude φm [deg]")
    ax.set_ylabel("decrement Δφ per half cycle [deg]")
    ax.set_xlim(0, None)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    ax.set_title(f"extinction curve: {classic.record_name} (R² = {classic.extinction_r2:.3f})", fontsize="medium")
    _mark(ax, *_classic_status(classic))
    if path is not None:
        ax.figure.tight_layout()
        save_figure(ax.figure, path, dpi=130)
    return ax


def plot_extinction_curves(classics, *, fit=None, path=None):
    """:func:`plot_extinction_curve` of several records side by side. Returns the Figure."""
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    classics = list(classics)
    fig, axes = plt.subplots(1, len(classics), figsize=(6.2 * len(classics), 4.4), squeeze=False)
    for r, c in enumerate(classics):
        plot_extinction_curve(c, fit=fit, record=r, ax=axes[0, r])
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=130)
    return fig


def plot_damping_vs_amplitude(fit, *, record=None, ship=None, uncertainty: str = "bootstrap", path=None):
    """The equivalent linear damping against the amplitude — ζ_e(φa), or B_e(φa) [N·m·s]
    with `ship` (:class:`~floodjax.fitting.ShipData`) — of both analyses: the classic
    extinction curve (a + bφa + cφa²)/π with its regression band, the half cycles, and the
    fitted one-degree-of-freedom model with its band (±1 standard error, `uncertainty`:
    ``"bootstrap"``, ``"ar1"`` or ``"independent"``). One panel per record (or `record`).

    **Returns** the Figure.
    """
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    from ..fitting.compare import equivalent_damping

    recs = range(len(fit.records)) if record is None else [fit._rec(record)]
    recs = list(recs)
    fig, axes = plt.subplots(1, len(recs), figsize=(6.2 * len(recs), 4.4), squeeze=False)
    status, level = _fit_status(fit)
    unc = uncertainty if (uncertainty != "bootstrap" or fit.bootstrap is not None) else "ar1"
    for k, r in enumerate(recs):
        ax = axes[0, k]
        c = fit.classic[r]
        A = np.linspace(max(float(np.min(c.phi_m)) * 0.9, 1e-4), float(np.max(c.phi_m)) * 1.05, 120)
        factor, ylab = 1.0, "equivalent damping ratio ζ_e"
        if ship is not None:
            a44, _ = ship.inertia(c.omega0)
            factor, ylab = 2.0 * a44 * c.omega0, "equivalent damping B_e [N·m·s]"
        zc, zcs = equivalent_damping(c, A)
        ax.fill_between(np.degrees(A), factor * (zc - zcs), factor * (zc + zcs), color="tab:blue", alpha=0.2, lw=0)
        ax.plot(np.degrees(A), factor * zc, "-", color="tab:blue", lw=1.3, label="classic (extinction curve) ±1 s.e.")
        ax.plot(np.degrees(c.phi_m), factor * c.zeta_half_cycles, "o", ms=3, color="tab:blue", alpha=0.5, label="half cycles")
        if fit.ok:
            try:
                zf, zfs = equivalent_damping(fit, A, record=r, uncertainty=unc)
                fac_f = factor
                if ship is not None:
                    from ..fitting.ship import dimensional_damping

                    dd = dimensional_damping(fit, ship, amplitudes_deg=np.degrees(A), record=r, uncertainty=unc)
                    zf, zfs, fac_f = dd.b_e, dd.b_e_se, 1.0
                ax.fill_between(np.degrees(A), fac_f * (zf - zfs), fac_f * (zf + zfs), color="k", alpha=0.15, lw=0)
                ax.plot(np.degrees(A), fac_f * zf, "--", color="k", lw=1.3, label=f"fitted model ±1 s.e. ({unc})")
            except ValueError:
                pass
        ax.set_xlabel("amplitude φa [deg]")
        ax.set_ylabel(ylab)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize="x-small")
        ax.set_title(f"{fit.records[r].name}: equivalent damping", fontsize="medium")
        _mark(ax, status, level)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=130)
    return fig


def plot_decay_analysis(classic, record, *, ax=None, path=None):
    """A record with its classic analysis marked: release, extremes, zero crossings, the
    mean line, the start of the fit and of the analysis, and where (and why) it ends.
    Returns the Axes."""
    ax = new_axes(ax, figsize=(10, 3.6))
    x = np.degrees(getattr(record, classic.channel))
    ax.plot(record.t, x, lw=0.6, color="0.35", label=classic.channel)
    tt = np.linspace(classic.release.time, classic.t_end, 400)
    ax.plot(tt, np.degrees(classic.mean_level(tt)), "-", color="tab:green", lw=0.9, label="mean line")
    ax.plot(classic.peak_times, np.degrees(classic.peak_values), "o", ms=3.5, color="tab:red", label="extremes")
    yc = np.degrees(classic.mean_level(classic.crossing_times))
    ax.plot(classic.crossing_times, yc, "|", ms=7, color="tab:green", label="zero crossings")
    rel = classic.release
    ax.axvline(rel.release_time, color="tab:purple", lw=1.0, ls="--", label=f"release ({rel.kind})")
    if abs(rel.time - rel.release_time) > 1e-9:
        ax.axvline(rel.time, color="tab:purple", lw=0.8, ls=":", label="fit starts")
    if math.isfinite(classic.analysis_start) and abs(classic.analysis_start - rel.time) > 1e-9:
        ax.axvline(classic.analysis_start, color="tab:cyan", lw=0.8, ls=":", label="analysis starts")
    ax.axvline(classic.t_end, color=_RED if classic.end_reason.name not in ("RECORD_END", "NOISE_FLOOR") else "0.5", lw=0.9,
               ls="-.", label=f"end: {classic.end_reason.value}")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"{classic.channel} [deg]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="x-small", ncol=3)
    _mark(ax, *_classic_status(classic))
    if path is not None:
        ax.figure.tight_layout()
        save_figure(ax.figure, path, dpi=130)
    return ax


def plot_decay_analyses(classics, records, *, path=None):
    """:func:`plot_decay_analysis` of several records, one above the other. Returns the
    Figure."""
    use_agg_if_headless()
    import matplotlib.pyplot as plt

    classics = list(classics)
    fig, axes = plt.subplots(len(classics), 1, figsize=(10, 3.6 * len(classics)), squeeze=False)
    for k, (c, rec) in enumerate(zip(classics, records)):
        plot_decay_analysis(c, rec, ax=axes[k, 0])
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=130)
    return fig
