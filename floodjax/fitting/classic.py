"""The classic roll-decay analysis: release, peaks, logarithmic decrement, extinction
curve and natural period from zero crossings.

What it does, in order (all angles in radians inside, degrees in tables and plots):

1. **Noise and quantisation** of the record: the noise level from the median absolute
   deviation of fourth differences (a smooth roll signal contributes almost nothing to
   them at the sampling rates of model tests), the quantisation step from the spacing of
   the distinct values; the *amplitude floor* below which peaks are not trusted is
   ``max(8 σ_noise, 3 q)`` (or the user's `min_amplitude`).
2. **Release**: the largest excursion from the final level. If the signal sits there
   (the model was held heeled and let go), the release is where it starts to move:
   the least-squares join of a constant and a parabola (free motion from rest). If it
   is a sharp extremum (the model was pushed and let go), the release is that extremum.
3. **Zero crossings and peaks** about a mean line that may drift slowly: crossings of
   the mean line with hysteresis (a noisy tail does not make spurious crossings), each
   refined by a straight-line fit over ±T/16 around it; one extremum per half cycle,
   refined by a least-squares quartic over ±T/5 around the largest sample (robust to
   noise and quantisation: the vertex bias is below 2e-4 of the amplitude and the noise
   is averaged over the window). The mean line is a least-squares straight line
   (`drift_order` = 1) through the three-point mid-values (φ_{k−1} + 2φ_k + φ_{k+1})/4
   of successive extremes, which cancel the decay to second order. Crossings, peaks and
   mean line are iterated to a fixed point.
4. **Damping**: amplitudes φ_k about the mean line; the extinction curve (Δφ against
   mean amplitude φm per half cycle, Δφ = φ_k − φ_{k+1}, φm = (φ_k + φ_{k+1})/2), fitted
   by least squares as Δφ = a φm + b φm² (+ c φm³); the logarithmic decrement from a
   regression of ln φ_k on k; equivalent linear damping ratios.
5. **Period**: the damped period from a regression of the crossing times on their
   index, the natural period T0 = T_d √(1 − ζ²), and the half periods against the
   mean amplitude (for nonlinear restoring the period depends on amplitude).

**Relation to the damping coefficients** (Himeno 1981, "Prediction of ship roll
damping – state of the art", Univ. Michigan NAME report 239, §2; ITTC recommended
procedure 7.5-02-07-04.5, 2011, §3). For φ̈ + 2αφ̇ + βφ̇|φ̇| + γφ̇³ + ω²φ = 0 the energy
dissipated over a half cycle of φ ≈ φm cos ωt equals the loss of potential energy
ω²φmΔφ, which gives

    a = π α / ω,     b = 4 β / 3,     c = 3 π ω γ / 8       (φm in radians)

and the equivalent linear damping ratio at amplitude φa,
ζ_e(φa) = (a + b φa + c φa²) / π. In floodjax's notation ν_φ = 2α, ν_q = β, ν_c = γ
(see :class:`~floodjax.models.RollModel`). The relations are first order in the damping;
for a linear system the exact relation is Δφ/φm = 2 tanh(πζ / (2√(1 − ζ²))), and the
logarithmic decrement regression uses the exact ln(φ_k/φ_{k+1}) = πζ/√(1 − ζ²).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional

import numpy as np

from .records import DecayRecord
from .regimes import EndReason

#: half-width of the window of the local peak fit, as a fraction of the period
PEAK_WINDOW = 0.2
#: half-width of the window of the local zero-crossing fit, as a fraction of the period
CROSSING_WINDOW = 1.0 / 16.0


# ----------------------------------------------------------------------------- pieces
def estimate_noise(x) -> tuple[float, float]:
    """Noise rms and quantisation step of a sampled signal.

    The noise is 1.4826·MAD(Δ⁴x)/√70 (Δ⁴ the fourth difference: for white noise its
    variance is 70σ², while a roll signal sampled at ≥ 10 samples per period contributes
    < 2 % of its amplitude). The quantisation step q is the smallest spacing of the
    distinct values when at least 90 % of the spacings are integer multiples of it (else
    0). The effective noise returned is max(σ, q/√12).

    **Returns** ``(sigma_effective, quantum)`` in the units of `x`.
    """
    x = np.asarray(x, dtype=float)
    sigma = 0.0
    if x.size > 8:
        d4 = np.diff(x, 4)
        sigma = 1.4826 * float(np.median(np.abs(d4 - np.median(d4)))) / math.sqrt(70.0)
    u = np.unique(x)
    q = 0.0
    if u.size > 2:
        dd = np.diff(u)
        q0 = float(np.min(dd))
        if q0 > 0:
            ratio = dd / q0
            if np.mean(np.abs(ratio - np.round(ratio)) < 0.05) >= 0.9 and u.size < 0.8 * x.size:
                q = q0
    return max(sigma, q / math.sqrt(12.0)), q


def _local_poly_extremum(t, x, i, half: int, sign: float):
    """Vertex of a least-squares quartic (quadratic if few samples) around sample `i`.

    Returns ``(t_peak, x_peak)`` or ``None`` when the window leaves the data or the fit
    has no extremum inside it."""
    n = x.size
    lo, hi = i - half, i + half
    if lo < 0 or hi >= n:
        return None
    tt = t[lo : hi + 1] - t[i]
    xx = x[lo : hi + 1]
    scale = max(abs(tt[0]), abs(tt[-1]))
    s = tt / scale
    deg = 4 if tt.size >= 9 else 2
    if tt.size < deg + 2:
        return None
    c = np.polyfit(s, xx, deg)
    dc = np.polyder(c)
    roots = np.roots(dc)
    roots = roots[np.abs(roots.imag) < 1e-9].real
    roots = roots[np.abs(roots) <= 0.75]
    if roots.size == 0:
        return None
    vals = np.polyval(c, roots)
    j = int(np.argmax(sign * vals))
    return float(t[i] + roots[j] * scale), float(vals[j])


def _local_harmonic_extremum(t, dev, i, half: int, sign: float, omega: float):
    """Extremum of a least-squares p cos ωτ + q sin ωτ (τ = t − t_i) fitted to the
    deviation from the mean line around sample `i`: for coarse sampling (fewer than nine
    samples in the window), where a polynomial would be biased. Exact for a sinusoid at
    any sampling phase. Returns ``(t_peak, dev_peak)`` or ``None``."""
    lo, hi = i - half, i + half
    if lo < 0 or hi >= dev.size:
        return None
    tau = t[lo : hi + 1] - t[i]
    A = np.column_stack([np.cos(omega * tau), np.sin(omega * tau)])
    (p, q), *_ = np.linalg.lstsq(A, dev[lo : hi + 1], rcond=None)
    amp = math.hypot(p, q)
    phase = math.atan2(q, p) if sign > 0 else math.atan2(-q, -p)
    if abs(phase) > omega * (tau[-1] - tau[0]) / 2:
        return None
    return float(t[i] + phase / omega), float(sign * amp)


def _sides(dev, h):
    """Sample indices with |dev| > h and their sides (+1/−1)."""
    idx = np.flatnonzero(np.abs(dev) > h)
    return idx, np.sign(dev[idx]).astype(int)


def _crossings(t, dev, h, half: int):
    """Crossings of zero by `dev` with hysteresis `h`, each refined by a line fit.

    Returns a list of ``(time, i_before, i_after, new_side)`` where ``i_before`` is the
    last sample beyond the threshold on the old side and ``i_after`` the first on the
    new side."""
    idx, side = _sides(dev, h)
    out = []
    if idx.size < 2:
        return out
    ch = np.flatnonzero(side[1:] != side[:-1])
    for k in ch:
        a, b = int(idx[k]), int(idx[k + 1])
        seg = dev[a : b + 1] * side[k]
        i0 = a + int(np.argmax(seg <= 0.0))  # first sample at or past zero
        out.append((_refine_crossing(t, dev, i0, half, a, b), a, b, int(side[k + 1])))
    return out


def _refine_crossing(t, dev, i0, half, a, b):
    lo, hi = max(i0 - half, 0), min(i0 + half, dev.size - 1)
    if hi - lo < 2:
        lo, hi = a, b
    tt = t[lo : hi + 1] - t[i0]
    c = np.polyfit(tt, dev[lo : hi + 1], 1)
    if c[0] == 0:
        return float(t[i0])
    tc = float(t[i0] - c[1] / c[0])
    # a fit that puts the root outside the bracket (noise at a slow crossing) falls back
    # to linear interpolation between the two samples around the sign change
    if not (t[a] <= tc <= t[b]):
        j = max(i0 - 1, a)
        x0, x1 = dev[j], dev[i0]
        tc = float(t[j] + (t[i0] - t[j]) * x0 / (x0 - x1)) if x0 != x1 else float(t[i0])
    return tc


def _median_filter(x, w=5):
    if x.size < w:
        return x.copy()
    pad = w // 2
    xp = np.pad(x, pad, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(xp, w)
    return np.median(win, axis=1)


@dataclasses.dataclass(frozen=True)
class Release:
    """Where the free decay starts.

    **Fields**: `time` [s]; `value` the roll angle there [rad]; `index` the first sample
    at or after it; `kind` ``"peak"`` (pushed and let go at an extremum), ``"held"``
    (held heeled, then released from rest), ``"start"`` (the record starts at the
    release) or ``"given"`` (after a time given by the user); `where` the data row, for
    messages; `skipped` the half cycles skipped after the detected release (then `time`
    is the extremum the analysis starts at), `detected` the detected release time [s]
    and `detected_value` the roll angle there [rad]; `reason` why the start is not the
    detected release (skipped half cycles, an amplitude window), in words.
    """

    time: float
    value: float
    index: int
    kind: str
    where: str = ""
    skipped: int = 0
    detected: Optional[float] = None
    detected_value: Optional[float] = None
    reason: str = ""

    @property
    def value_deg(self) -> float:
        return math.degrees(self.value)

    @property
    def release_time(self) -> float:
        """The detected release time [s] (where the free motion starts)."""
        return self.time if self.detected is None else self.detected

    @property
    def release_value(self) -> float:
        """The roll angle at the detected release [rad]."""
        return self.value if self.detected_value is None else self.detected_value


def _period_estimate(t, dev, h):
    cr = _crossings(t, dev, h, 1)
    if len(cr) < 2:
        return None
    ct = np.array([c[0] for c in cr[:12]])
    return 2.0 * float(np.median(np.diff(ct)))


def turning_points(x, h: float) -> np.ndarray:
    """Indices of the alternating extremes of `x` with hysteresis `h` (a zig-zag filter:
    an extremum counts once the signal has moved back from it by more than `h`). The
    first sample counts as an extremum when the signal leaves it by more than `h`
    before turning (a record that starts at the release); the last, unconfirmed,
    extremum is not returned."""
    x = np.asarray(x, dtype=float)
    out = []
    i_hi = i_lo = 0
    mode = 0  # 0: undecided, +1: tracking a maximum, -1: tracking a minimum
    for i in range(1, x.size):
        v = x[i]
        if mode >= 0 and v > x[i_hi]:
            i_hi = i
        if mode <= 0 and v < x[i_lo]:
            i_lo = i
        if mode == 0:
            if v < x[i_hi] - h:
                out.append(i_hi)
                mode, i_lo = -1, i
            elif v > x[i_lo] + h:
                out.append(i_lo)
                mode, i_hi = 1, i
        elif mode == 1 and v < x[i_hi] - h:
            out.append(i_hi)
            mode, i_lo = -1, i
        elif mode == -1 and v > x[i_lo] + h:
            out.append(i_lo)
            mode, i_hi = 1, i
    return np.asarray(out, dtype=int)


def _release_extremum(xs, h) -> Optional[int]:
    """The extremum where the free decay starts: the first turning point whose following
    swing (peak to peak) is at least half the largest swing of the record and at least
    85 % of the largest of the next three swings (a free decay starts with its largest
    swing; a push or a disturbance before it swings less). Works about any mean level,
    so asymmetric and cross-well decays (a lolling ship) are found too."""
    tp = turning_points(xs, h)
    if tp.size < 3:
        return None
    sw = np.abs(np.diff(xs[tp]))
    big = float(np.max(sw))
    for k in range(sw.size):
        ahead = float(np.max(sw[k : k + 4]))
        if sw[k] >= 0.5 * big and sw[k] >= 0.85 * ahead:
            return int(tp[k])
    return int(tp[int(np.argmax(sw))])


def detect_release(record: DecayRecord, *, channel: str = "phi", after: Optional[float] = None) -> Release:
    """Find the release of a free decay in a record (see the module docstring, step 2).

    **Arguments**: `record`; `channel` (``"phi"``); `after` [s]: look only at samples from
    this time on (the release is then the first large extremum after it).

    **Raises** ``ValueError`` when the record shows no oscillation above its noise.
    """
    t = record.t
    x = getattr(record, channel)
    i_from = 0 if after is None else record.index_at(after)
    if i_from >= t.size - 8:
        raise ValueError(f"release time {after} s leaves fewer than 8 samples of the record {record.name!r}")
    tt, xx = t[i_from:], x[i_from:]
    sig, q = estimate_noise(xx)
    n = xx.size
    eq0 = float(np.mean(xx[int(0.75 * n) :]))
    xs = _median_filter(xx, 5)
    dev = xs - eq0
    A_all = float(np.max(np.abs(dev)))
    floor = max(8.0 * sig, 3.0 * q)
    if A_all <= 2.0 * floor:
        raise ValueError(
            f"no decay found in {record.name!r}: the largest deviation from the final level is "
            f"{math.degrees(A_all):.3g}°, not above the noise floor {math.degrees(floor):.3g}°"
        )
    half_range = 0.5 * float(np.max(xs) - np.min(xs))
    h = max(3.0 * sig, 2.0 * q, 0.05 * half_range)
    i_max = _release_extremum(xs, h)
    if i_max is None:
        raise ValueError(
            f"fewer than three peaks in {record.name!r}: the signal turns fewer than three times "
            f"(by more than {math.degrees(h):.3g}°) after {tt[0]:.4g} s ({record.where(i_from)})"
        )
    tp_after = turning_points(xs[i_max:], h)
    # the side of the extremum: it is a maximum when the signal goes down from it
    later = tp_after[tp_after > 0]
    nxt = i_max + int(later[0]) if later.size else n - 1
    s = 1.0 if xs[nxt] < xs[i_max] else -1.0
    A = 0.5 * abs(float(xs[nxt] - xs[i_max])) if nxt != i_max else abs(float(dev[i_max]))
    T = None
    if tp_after.size >= 3:
        T = 2.0 * float(np.median(np.diff(tt[i_max + tp_after[: 8]])))
    if T is None:
        T = _period_estimate(tt[i_max:], dev[i_max:], h)
    if T is None:
        raise ValueError(
            f"fewer than three peaks in {record.name!r}: the signal crosses its mean level fewer than "
            f"two times after the excursion at t = {tt[i_max]:.4g} s ({record.where(i_from + i_max)})"
        )
    dt = float(np.median(np.diff(tt)))
    delta = max(0.01 * A, 3.0 * sig, q)
    ext = float(xs[i_max])
    j0 = i_max
    while j0 > 0 and s * (xs[j0 - 1] - ext) >= -delta:
        j0 -= 1
    j1 = i_max
    while j1 < n - 1 and s * (xs[j1 + 1] - ext) >= -delta:
        j1 += 1
    half = max(2, int(round(PEAK_WINDOW * T / dt)))
    if (tt[j1] - tt[j0]) > 0.2 * T:
        kind = "held"
        k, c = _held_release(tt, xx, j0, j1, T, dt)
        if k <= 1 and j0 == 0:
            return Release(float(tt[0]), float(xx[0]), i_from, "start", record.where(i_from))
        return Release(float(tt[k]), c, i_from + k, kind, record.where(i_from + k))
    if i_max - half < 0:
        return Release(float(tt[0]), float(xx[0]), i_from, "start", record.where(i_from))
    pk = _local_poly_extremum(tt, xx, i_max, half, s)
    if pk is None:
        pk = (float(tt[i_max]), float(xx[i_max]))
    tr = pk[0]
    idx = i_from + int(np.searchsorted(tt, tr))
    return Release(tr, pk[1], idx, "given" if after is not None else "peak", record.where(min(idx, t.size - 1)))


def _held_release(t, x, j0, j1, T, dt):
    """Release time of a held heel: the least-squares join of a constant (held) and a
    parabola (free start from rest), searched over samples near the plateau's end."""
    n = x.size
    lo = max(j0, j1 - int(round(0.25 * T / dt)))
    hi = min(n - 1, j1 + int(round(T / 6.0 / dt)))
    best = (math.inf, j1, float(np.mean(x[lo : j1 + 1])))
    seg_t, seg_x = t[lo : hi + 1], x[lo : hi + 1]
    for k in range(lo + 1, hi - 1):
        tau = np.where(seg_t > t[k], seg_t - t[k], 0.0) ** 2
        Amat = np.column_stack([np.ones_like(tau), tau])
        coef, *_ = np.linalg.lstsq(Amat, seg_x, rcond=None)
        sse = float(np.sum((Amat @ coef - seg_x) ** 2))
        if sse < best[0]:
            best = (sse, k, float(coef[0]))
    return best[1], best[2]


@dataclasses.dataclass(frozen=True)
class MeanLine:
    """The mean line of a decay: the level the oscillation is centred on at time `t`,
    ``polyval(poly, t − t0) + amp_coef · A(t)² + amp_coef4 · A(t)⁴`` with A(t) the
    half-swing amplitude envelope (`env_t`, `env_a`, interpolated). The amplitude terms
    are the mean shift of an asymmetric (nonlinear) oscillation, −k2A²/(2ω0²) to first
    order for a restoring moment ω0²x + k2x² (Landau & Lifshitz, *Mechanics*, §28), and
    its next order; the value at A = 0 is the equilibrium the decay tends to."""

    t0: float
    poly: np.ndarray
    amp_coef: float = 0.0
    env_t: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1))
    env_a: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1))
    amp_coef4: float = 0.0

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        v = np.polyval(self.poly, t - self.t0)
        if self.amp_coef != 0.0 or self.amp_coef4 != 0.0:
            a2 = np.interp(t, self.env_t, self.env_a) ** 2
            v = v + a2 * (self.amp_coef + self.amp_coef4 * a2)
        return v

    def equilibrium(self, t):
        """The level at zero amplitude at time(s) `t` [rad]."""
        return np.polyval(self.poly, np.asarray(t, dtype=float) - self.t0)


# ----------------------------------------------------------------------------- result
@dataclasses.dataclass(frozen=True, eq=False)
class ClassicDecay:
    """Result of :func:`analyse_decay` (angles in radians; see ``table()`` for degrees).

    **Fields**

    - `record_name`, `channel`, `release` (:class:`Release`: where the free decay the
      analysis and a fit start from begins, after skipped half cycles or an amplitude
      window; `release.detected`, `release.detected_value` the detected release), `t_end`
      [s] (end of the analysed part), `noise`, `quantum`, `floor` [rad].
    - `analysis_start` [s]: the first extremum of the extinction and period analysis
      (later than `release.time` when the first half cycles are another regime, e.g. the
      cross-well swings of a lolling ship before it settles in one well; see
      `start_note`).
    - `end_reason` (:class:`~floodjax.fitting.regimes.EndReason`) and `end_note`: why the
      analysis ends where it does (record end, noise floor, amplitude window, the time
      given, a drop of the forward speed, a change of the mean line, of the period or of
      the damping).
    - `peak_times` [s], `peak_values` [rad] (the signal at the extremes),
      `amplitudes` [rad] (about the mean line), `peak_rows` (sample index nearest to each
      extremum), `crossing_times` [s].
    - `mean_line`: polynomial coefficients of the mean line's time part in (t − t0),
      t0 = `mean_line_t0` (``numpy.polyval`` order, highest power first) [rad, rad/s];
      `mean_amplitude_coef` [1/rad] the shift of the mean line per amplitude² (non-zero
      for an asymmetric decay, about a lolled or heeled equilibrium) and
      `mean_amplitude_coef4` [1/rad³] its next order; `offset` the mean
      level at the start [rad]; `equilibrium` the level at zero amplitude there [rad]
      (the equilibrium the nonlinear decay tends to; equal to `offset` for a symmetric
      decay); `drift` the slope [rad/s] with standard error `drift_se` (∞ without a
      drift term); :attr:`has_drift` tells whether it matters.
    - `phi_m`, `delta_phi` [rad]: the extinction-curve points (one per half cycle);
      `zeta_half_cycles`: equivalent linear damping ratio of each half cycle.
    - `extinction` (a, b[, c]) with φm in radians: a [-], b [1/rad], c [1/rad²];
      `extinction_se`, `extinction_cov` (their covariance, from the least-squares
      residuals; successive Δφ share a peak, so it is approximate), `extinction_r2`.
    - `log_decrement` (per full cycle, from the regression of ln φ_k on k) and
      `log_decrement_se`; `zeta` = δ/√(4π² + δ²) and `zeta_se`.
    - `damped_period`, `damped_period_se` [s] (from the crossings), `half_periods` [s]
      with `half_period_amplitudes` [rad]; `natural_period` T0 = T_d √(1 − ζ²) [s],
      `omega0` = 2π/T0 [rad/s]; `backbone_period` (T at zero amplitude from a regression
      of the period on φm²), `backbone_slope` (relative change of the period per rad²)
      and its standard error `backbone_slope_se`; :attr:`period_depends_on_amplitude`
      tells whether the slope is significant (beyond 3 standard errors): a sign of a
      nonlinear restoring moment (fit ``k3`` of the roll model).
    - `nu_phi` [1/s], `nu_q` [1/rad], `nu_c` [s/rad²]: the damping coefficients of
      φ̈ + ν_φφ̇ + ν_qφ̇|φ̇| + ν_cφ̇³ + ω0²φ = 0 from a, b, c (Himeno 1981).
    - `window_deg`: the amplitude window (φ_min, φ_max) [deg] used (``None`` entries:
      not set).
    - `warnings`: what is suspicious about the record or the analysis (a poor extinction
      fit, a negative quadratic coefficient, implausible units), in words; :attr:`ok` is
      ``True`` without warnings. `notes`: what was decided on the way (guessed columns,
      where the analysis ends and why).
    - `stats`: ``{"iterations": fixed-point passes of peaks and mean line,
      "wall_time": s}``.
    """

    record_name: str
    channel: str
    release: Release
    t_end: float
    noise: float
    quantum: float
    floor: float
    peak_times: np.ndarray
    peak_values: np.ndarray
    amplitudes: np.ndarray
    peak_rows: np.ndarray
    crossing_times: np.ndarray
    mean_line: np.ndarray
    offset: float
    drift: float
    drift_se: float
    phi_m: np.ndarray
    delta_phi: np.ndarray
    zeta_half_cycles: np.ndarray
    extinction: np.ndarray
    extinction_se: np.ndarray
    extinction_cov: np.ndarray
    extinction_r2: float
    log_decrement: float
    log_decrement_se: float
    zeta: float
    zeta_se: float
    damped_period: float
    damped_period_se: float
    half_periods: np.ndarray
    half_period_amplitudes: np.ndarray
    natural_period: float
    omega0: float
    backbone_period: float
    backbone_slope: float
    backbone_slope_se: float
    nu_phi: float
    nu_q: float
    nu_c: float
    where_rows: tuple = ()
    mean_line_t0: float = math.nan
    mean_amplitude_coef: float = 0.0
    mean_amplitude_coef4: float = 0.0
    equilibrium: float = math.nan
    analysis_start: float = math.nan
    end_reason: EndReason = EndReason.RECORD_END
    end_note: str = ""
    start_note: str = ""
    window_deg: tuple = (None, None)
    warnings: tuple = ()
    notes: tuple = ()
    stats: dict = dataclasses.field(default_factory=dict)

    @property
    def n_peaks(self) -> int:
        return int(self.peak_times.size)

    @property
    def ok(self) -> bool:
        """True when nothing about the record or the analysis is suspicious."""
        return not self.warnings

    @property
    def detected_release_time(self) -> float:
        """The detected release time [s] (where the free motion starts)."""
        return self.release.release_time

    @property
    def detected_release_value(self) -> float:
        """The roll angle at the detected release [rad]."""
        return self.release.release_value

    @property
    def has_drift(self) -> bool:
        """True when the mean line drifts by more than twice the noise over the analysed
        part and the drift is beyond 3 standard errors (fit a sensor drift then)."""
        span = abs(self.drift) * (self.t_end - self.release.time)
        return bool(math.isfinite(self.drift_se) and abs(self.drift) > 3.0 * self.drift_se and span > 2.0 * self.noise)

    @property
    def period_depends_on_amplitude(self) -> bool:
        """True when the period changes with amplitude beyond 3 standard errors."""
        return bool(math.isfinite(self.backbone_slope_se) and abs(self.backbone_slope) > 3.0 * self.backbone_slope_se)

    @property
    def extinction_order(self) -> int:
        return int(self.extinction.size) + 1

    def _line(self) -> MeanLine:
        t0 = self.release.time if not math.isfinite(self.mean_line_t0) else self.mean_line_t0
        return MeanLine(t0, np.asarray(self.mean_line), self.mean_amplitude_coef, self._env_t(), self._env_a(), self.mean_amplitude_coef4)

    def _env_t(self):
        return self.peak_times

    def _env_a(self):
        return self.amplitudes

    def mean_level(self, t):
        """The mean line at time(s) `t` [rad] (with its amplitude term)."""
        return self._line()(t)

    def equivalent_damping_ratio(self, amplitude):
        """ζ_e(φa) = (a + bφa + cφa²)/π from the extinction curve (φa in radians)."""
        phi = np.asarray(amplitude, dtype=float)
        poly = np.zeros_like(phi)
        for k, ck in enumerate(self.extinction):
            poly = poly + ck * phi**k
        return poly / math.pi

    def equivalent_damping_ratio_se(self, amplitude):
        """Standard error of :meth:`equivalent_damping_ratio` from `extinction_cov`."""
        phi = np.atleast_1d(np.asarray(amplitude, dtype=float))
        G = np.column_stack([phi**k for k in range(self.extinction.size)])
        var = np.einsum("ij,jk,ik->i", G, self.extinction_cov, G)
        out = np.sqrt(np.maximum(var, 0.0)) / math.pi
        return out if np.ndim(amplitude) else float(out[0])

    def period_at(self, amplitude):
        """Roll period at amplitude φa [rad] from the regression of the period on φa²
        (the backbone: `backbone_period` (1 + `backbone_slope` φa²)) [s]."""
        a = np.asarray(amplitude, dtype=float)
        return self.backbone_period * (1.0 + self.backbone_slope * a**2)

    def extinction_deg(self) -> np.ndarray:
        """(a, b[, c]) for φm in degrees: a [-], b [1/deg], c [1/deg²]."""
        r = math.pi / 180.0
        return np.array([ck * r**k for k, ck in enumerate(self.extinction)])

    def to_dict(self) -> dict:
        ed = self.extinction_deg()
        r = math.pi / 180.0
        d = {
            "record": self.record_name,
            "ok": self.ok,
            "warnings": list(self.warnings),
            "notes": list(self.notes),
            "release_time_s": self.release.release_time,
            "release_angle_deg": math.degrees(self.release.release_value),
            "release_kind": self.release.kind,
            "fit_start_s": self.release.time,
            "fit_start_angle_deg": math.degrees(self.release.value),
            "skipped_half_cycles": self.release.skipped,
            "analysis_start_s": self.analysis_start,
            "analysis_end_s": self.t_end,
            "end_reason": self.end_reason.value,
            "end_note": self.end_note,
            "amplitude_window_deg": {"min": self.window_deg[0], "max": self.window_deg[1]},
            "noise_deg": math.degrees(self.noise),
            "quantum_deg": math.degrees(self.quantum),
            "offset_deg": math.degrees(self.offset),
            "equilibrium_deg": math.degrees(self.equilibrium),
            "mean_shift_per_amplitude2_1_deg": self.mean_amplitude_coef * r,
            "drift_deg_per_s": math.degrees(self.drift),
            "n_peaks": self.n_peaks,
            "damped_period_s": self.damped_period,
            "damped_period_se_s": self.damped_period_se,
            "natural_period_s": self.natural_period,
            "period_at_zero_amplitude_s": self.backbone_period,
            "period_amplitude_slope_per_rad2": self.backbone_slope,
            "omega0_rad_s": self.omega0,
            "log_decrement": self.log_decrement,
            "zeta": self.zeta,
            "zeta_se": self.zeta_se,
            "extinction_deg": {k: float(v) for k, v in zip("abc", ed)},
            "extinction_se_deg": {k: float(v * r**i) for i, (k, v) in enumerate(zip("abc", self.extinction_se))},
            "extinction_r2": self.extinction_r2,
            "nu_phi_1_s": self.nu_phi,
            "nu_q_1_rad": self.nu_q,
            "nu_c_s_rad2": self.nu_c,
            "stats": dict(self.stats),
            "peaks": [
                {"t_s": float(tk), "value_deg": math.degrees(v), "amplitude_deg": math.degrees(a)}
                for tk, v, a in zip(self.peak_times, self.peak_values, self.amplitudes)
            ],
        }
        return d

    def table(self, *, peaks: bool = True) -> str:
        """The decay-analysis table (degrees), as a naval architect reads it."""
        ed = self.extinction_deg()
        r = math.pi / 180.0
        se = [s * r**i for i, s in enumerate(self.extinction_se)]
        rel = self.release
        lines = [
            f"Classic roll-decay analysis: {self.record_name} ({self.channel}) — "
            + ("OK" if self.ok else f"WARNING ({len(self.warnings)})"),
            f"  release           t = {rel.release_time:.3f} s, φ = {math.degrees(rel.release_value):+.3f}° ({rel.kind}"
            + (f"; {rel.where}" if rel.skipped == 0 and not rel.reason else "") + ")",
        ]
        if rel.skipped or rel.reason:
            lines.append(
                f"  fit starts at     t = {rel.time:.3f} s, φ = {rel.value_deg:+.3f}° ({rel.where}; "
                + (rel.reason or f"{rel.skipped} half cycle(s) after the release skipped") + ")"
            )
        if math.isfinite(self.analysis_start) and abs(self.analysis_start - rel.time) > 1e-9:
            lines.append(f"  analysis starts   t = {self.analysis_start:.3f} s ({self.start_note})")
        lines += [
            f"  analysed until    t = {self.t_end:.3f} s ({self.end_reason.value}{'; see the note' if self.end_note else ''}); "
            f"{self.n_peaks} extremes, {self.crossing_times.size} zero crossings",
            f"  mean line         {math.degrees(self.offset):+.4f}° at start, drift {math.degrees(self.drift):+.3g}°/s"
            + (
                f"; equilibrium {math.degrees(self.equilibrium):+.4f}° (shift {self.mean_amplitude_coef * r:+.3g}°/deg² × amplitude²)"
                if self.mean_amplitude_coef != 0.0
                else ""
            ),
            f"  noise             {math.degrees(self.noise):.3g}° rms, quantisation {math.degrees(self.quantum):.3g}°, amplitude floor {math.degrees(self.floor):.3g}°",
            f"  damped period     T_d = {self.damped_period:.4f} ± {self.damped_period_se:.4f} s",
            f"  natural period    T0 = {self.natural_period:.4f} s (ω0 = {self.omega0:.4f} rad/s); at zero amplitude {self.backbone_period:.4f} s",
            f"  log decrement     δ = {self.log_decrement:.5f} ± {self.log_decrement_se:.5f} per cycle; ζ = {self.zeta:.5f} ± {self.zeta_se:.5f}",
            "  extinction curve  Δφ = " + " + ".join(f"{n}·φm{'' if i == 0 else ('²' if i == 1 else '³')}" for i, n in enumerate("abc"[: ed.size]))
            + " (per half cycle, degrees)",
        ]
        units = ["-", "1/deg", "1/deg²"]
        for i, n in enumerate("abc"[: ed.size]):
            lines.append(f"                    {n} = {ed[i]:+.5g} ± {se[i]:.2g} {units[i]}")
        lines.append(f"                    R² = {self.extinction_r2:.4f}")
        lines.append(
            f"  damping (Himeno)  ν_φ = {self.nu_phi:.5g} 1/s, ν_q = {self.nu_q:.5g} 1/rad"
            + (f", ν_c = {self.nu_c:.5g} s/rad²" if ed.size > 2 else "")
        )
        for w in self.warnings:
            lines.append(f"  WARNING: {w}")
        for n in self.notes:
            lines.append(f"  note: {n}")
        if peaks:
            lines.append("")
            lines.append(
                "    k     t [s]     φ [deg]   φ_k [deg]   φm [deg]   Δφ [deg]    ζ_e     T/2 [s]"
            )
            lines.append(
                "                                          (φm, Δφ, ζ_e: extremes k and k+1; T/2: the crossings around k)"
            )
            n = self.n_peaks
            for k in range(n):
                row = f"  {k:3d}  {self.peak_times[k]:8.3f}  {math.degrees(self.peak_values[k]):+9.3f}  {math.degrees(self.amplitudes[k]):9.3f}"
                if k < n - 1:
                    row += f"  {math.degrees(self.phi_m[k]):9.3f}  {math.degrees(self.delta_phi[k]):9.4f}  {self.zeta_half_cycles[k]:7.4f}"
                else:
                    row += " " * 38
                # the half period between crossings k−1 and k holds extremum k
                if 1 <= k <= self.half_periods.size:
                    row += f"  {self.half_periods[k - 1]:8.4f}"
                lines.append(row.rstrip())
        return "\n".join(lines)


# ----------------------------------------------------------------------------- analysis
def himeno_coefficients(extinction, omega) -> tuple[float, float, float]:
    """(ν_φ, ν_q, ν_c) from the extinction coefficients (a, b[, c]) (φm in radians) and
    the roll frequency ω [rad/s]: ν_φ = 2aω/π, ν_q = 3b/4, ν_c = 8c/(3πω) (Himeno 1981)."""
    e = list(extinction) + [0.0] * (3 - len(extinction))
    return 2.0 * e[0] * omega / math.pi, 0.75 * e[1], 8.0 * e[2] / (3.0 * math.pi * omega)


def extinction_coefficients(nu_phi, nu_q, nu_c, omega) -> tuple[float, float, float]:
    """(a, b, c) of the extinction curve (φm in radians) from the damping coefficients:
    a = πν_φ/(2ω), b = 4ν_q/3, c = 3πων_c/8 (the inverse of :func:`himeno_coefficients`)."""
    return math.pi * nu_phi / (2.0 * omega), 4.0 * nu_q / 3.0, 3.0 * math.pi * omega * nu_c / 8.0


def _lstsq_cov(A, y):
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - A @ coef
    dof = max(y.size - A.shape[1], 1)
    s2 = float(res @ res) / dof
    try:
        cov = s2 * np.linalg.inv(A.T @ A)
    except np.linalg.LinAlgError:
        cov = np.full((A.shape[1], A.shape[1]), np.nan)
    return coef, cov, res


def _lstsq_se(A, y):
    coef, cov, res = _lstsq_cov(A, y)
    return coef, np.sqrt(np.maximum(np.diag(cov), 0.0)), res


def _mean_regression(pk_t, pk_x, t0, drift_order, mean_amplitude, sig):
    """The mean line through the three-point mid-values of successive extremes (module
    docstring, step 3): a constant, a drift in time (`drift_order` 1) and, for an
    asymmetric decay, a shift proportional to the amplitude² (`mean_amplitude`: True,
    False or "auto": kept where it is significant beyond 3 standard errors and moves the
    line by more than twice the noise over the analysed amplitudes).

    Returns ``(MeanLine, drift, drift_se)``."""
    mids = (pk_x[:-2] + 2.0 * pk_x[1:-1] + pk_x[2:]) / 4.0
    mt = pk_t[1:-1] - t0
    sw = (np.abs(pk_x[1:-1] - pk_x[:-2]) + np.abs(pk_x[2:] - pk_x[1:-1])) / 4.0  # half swings
    env_t = pk_t[1:-1]
    use_drift = drift_order == 1 and mids.size >= 4
    use_amp = mean_amplitude is True and mids.size >= 4
    use_amp4 = False
    one = np.ones_like(mt)
    if mean_amplitude == "auto" and mids.size >= 6 and np.ptp(sw**2) > 0:
        c, s, _ = _lstsq_se(np.column_stack([one] + ([mt] if use_drift else []) + [sw**2]), mids)
        use_amp = abs(c[-1]) > 3.0 * s[-1] and abs(c[-1]) * float(np.ptp(sw**2)) > 2.0 * sig
        if use_amp and mids.size >= 8:
            # the next order of the mean shift; a time trend of the mean line is then a
            # drift only if it stays significant next to it (else it was the A⁴ term)
            c, s, _ = _lstsq_se(np.column_stack([one] + ([mt] if use_drift else []) + [sw**2, sw**4]), mids)
            use_amp4 = abs(c[-1]) > 3.0 * s[-1]
            if use_drift and not abs(c[1]) > 3.0 * s[1]:
                use_drift = False
    cols = [one] + ([mt] if use_drift else []) + ([sw**2] if use_amp else []) + ([sw**4] if use_amp4 else [])
    c, s, _ = _lstsq_se(np.column_stack(cols), mids)
    c0 = float(c[0])
    drift, drift_se = (float(c[1]), float(s[1])) if use_drift else (0.0, math.inf)
    k = 1 + int(use_drift)
    amp_coef = float(c[k]) if use_amp else 0.0
    amp_coef4 = float(c[k + 1]) if use_amp4 else 0.0
    poly = np.array([drift, c0]) if use_drift else np.array([c0])
    if env_t.size == 0:
        env_t, sw = np.array([t0]), np.array([0.0])
    return MeanLine(t0, poly, amp_coef, env_t, sw, amp_coef4), drift, drift_se


def _analyse(
    record, rel, *, t_end, extinction_order, drift_order, min_amplitude, channel, phi_min=None, mean_amplitude="auto"
) -> ClassicDecay:
    t = record.t
    x = getattr(record, channel)
    i0 = rel.index
    n_all = t.size
    i_stop = n_all if t_end is None else int(np.searchsorted(t, t_end, side="right"))
    if t_end is not None and i_stop - i0 < 8:
        raise ValueError(f"t_end = {t_end} s leaves fewer than 8 samples after the release at {rel.time:.4g} s")
    tt, xx = t[i0:i_stop], x[i0:i_stop]
    sig, q = estimate_noise(xx)
    floor = max(8.0 * sig, 3.0 * q) if min_amplitude is None else float(min_amplitude)
    stop_level = max(floor, phi_min) if phi_min is not None else floor
    dt = float(np.median(np.diff(tt)))
    line = MeanLine(rel.time, np.array([float(np.mean(xx[int(0.75 * xx.size) :]))]))
    side0 = 1 if rel.value > line(rel.time) else -1

    peaks = None
    drift, drift_se = 0.0, math.inf
    stopped_below = False
    iterations = 0
    for _ in range(4):
        iterations += 1
        mean = line(tt)
        dev = xx - mean
        A0 = abs(rel.value - float(line(rel.time)))
        T = _period_estimate(tt, dev, max(3.0 * sig, 2.0 * q, 0.02 * A0))
        if T is None:
            raise _too_few(record, rel, 1, floor)
        h = max(3.0 * sig, 2.0 * q, 0.5 * floor)
        cross = _crossings(tt, dev, h, max(1, int(round(CROSSING_WINDOW * T / dt))))
        # the first crossing must leave the release side
        while cross and cross[0][3] == side0:
            cross.pop(0)
        half = max(2, int(round(PEAK_WINDOW * T / dt)))
        pk_t, pk_x, pk_i = [rel.time], [rel.value], [max(i0, min(rel.index, n_all - 1))]
        bounds = [(c[2], cross[j + 1][1] if j + 1 < len(cross) else xx.size - 1) for j, c in enumerate(cross)]
        sgn = -side0
        for j, (a, b) in enumerate(bounds):
            seg = dev[a : b + 1] * sgn
            i = a + int(np.argmax(seg))
            last = j == len(bounds) - 1
            if last and (i + half >= xx.size or i >= b - 1):
                break  # the record ends before this extremum is complete
            if 2 * half + 1 >= 9:
                pk = _local_poly_extremum(tt, xx, i, half, sgn)
            else:  # coarse sampling: a harmonic fit to the deviation from the mean line
                pk = _local_harmonic_extremum(tt, dev, i, half, sgn, 2.0 * math.pi / T)
                if pk is not None:
                    pk = (pk[0], pk[1] + float(line(pk[0])))
            if pk is None:
                if last:
                    break
                pk = (float(tt[i]), float(xx[i]))
            pk_t.append(pk[0])
            pk_x.append(pk[1])
            pk_i.append(i0 + i)
            sgn = -sgn
        pk_t, pk_x, pk_i = np.array(pk_t), np.array(pk_x), np.array(pk_i)
        amp = np.abs(pk_x - line(pk_t))
        below = np.flatnonzero(amp < stop_level)
        n_keep = int(below[0]) if below.size else amp.size
        stopped_below = bool(below.size)
        pk_next = float(pk_t[n_keep]) if below.size else math.nan
        pk_t, pk_x, pk_i = pk_t[:n_keep], pk_x[:n_keep], pk_i[:n_keep]
        if pk_t.size < 3:
            if phi_min is not None and stop_level > floor:
                raise ValueError(
                    f"{record.name!r}: fewer than three extremes with amplitude ≥ φ_min = {math.degrees(phi_min):.3g}° "
                    f"after the start at t = {rel.time:.4g} s ({rel.where}); lower phi_min"
                )
            raise _too_few(record, rel, pk_t.size, floor)
        new_line, drift, drift_se = _mean_regression(pk_t, pk_x, rel.time, drift_order, mean_amplitude, sig)
        new_peaks = (pk_t.size, tuple(np.round(pk_t, 9)))
        converged = peaks == new_peaks and np.allclose(new_line(rel.time), line(rel.time), atol=0.01 * sig + 1e-15)
        peaks = new_peaks
        line = new_line
        if converged:
            break

    amp = np.abs(pk_x - line(pk_t))
    t_last = float(pk_t[-1])
    by_window = phi_min is not None and stopped_below and stop_level > floor
    if t_end is not None and not stopped_below:
        t_end_used, reason = float(tt[-1]), EndReason.USER
    elif by_window:
        # the standard cut (e.g. Alexandersson's): up to the first extremum below φ_min
        t_end_used, reason = float(min(tt[-1], pk_next)), EndReason.AMPLITUDE_WINDOW
    elif stopped_below:
        t_end_used, reason = float(min(tt[-1], t_last + 0.5 * T)), EndReason.NOISE_FLOOR
    else:
        t_end_used = float(min(tt[-1], t_last + 0.5 * T))
        reason = EndReason.USER if t_end is not None else EndReason.RECORD_END
    crossing_times = np.array([c[0] for c in cross if rel.time < c[0] <= t_last])
    # amplitudes must decay
    L_k = np.log(amp[:-1] / amp[1:])
    kk = np.arange(amp.size, dtype=float)
    coefL, seL, _ = _lstsq_se(np.column_stack([np.ones_like(kk), kk]), np.log(amp))
    L, L_se = -float(coefL[1]), float(seL[1])
    third = max(1, amp.size // 3)
    if L <= 0 or np.mean(amp[-third:]) >= np.mean(amp[:third]):
        raise ValueError(
            f"the record {record.name!r} does not decay: the peak amplitude goes from "
            f"{math.degrees(amp[0]):.3g}° at t = {pk_t[0]:.4g} s ({record.where(int(pk_i[0]))}) to "
            f"{math.degrees(amp[-1]):.3g}° at t = {pk_t[-1]:.4g} s ({record.where(int(pk_i[-1]))})"
        )
    zeta_k = L_k / np.sqrt(math.pi**2 + L_k**2)
    zeta = L / math.sqrt(math.pi**2 + L**2)
    zeta_se = L_se * math.pi**2 / (math.pi**2 + L**2) ** 1.5
    # extinction curve
    phi_m = 0.5 * (amp[:-1] + amp[1:])
    dphi = amp[:-1] - amp[1:]
    A = np.column_stack([phi_m ** (k + 1) for k in range(extinction_order)])
    if phi_m.size < extinction_order + 1:
        raise ValueError(
            f"{record.name!r}: {phi_m.size} half cycles are too few for an extinction curve of order "
            f"{extinction_order}; use a lower extinction_order or a longer record"
        )
    ext, ext_cov, res = _lstsq_cov(A, dphi)
    ext_se = np.sqrt(np.maximum(np.diag(ext_cov), 0.0))
    ss_tot = float(np.sum((dphi - dphi.mean()) ** 2))
    r2 = 1.0 - float(res @ res) / ss_tot if ss_tot > 0 else 1.0
    # periods
    if crossing_times.size >= 3:
        j = np.arange(crossing_times.size, dtype=float)
        cT, seT, _ = _lstsq_se(np.column_stack([np.ones_like(j), j]), crossing_times)
        Td, Td_se = 2.0 * float(cT[1]), 2.0 * float(seT[1])
    else:
        Td, Td_se = T, math.nan
    half_periods = np.diff(crossing_times)
    # the extremum between two crossings belongs to that half period
    hp_amp = np.array([
        float(np.interp(0.5 * (crossing_times[k] + crossing_times[k + 1]), pk_t, amp)) for k in range(half_periods.size)
    ])
    if half_periods.size >= 3 and np.ptp(hp_amp) > 0:
        cb, seb, _ = _lstsq_se(np.column_stack([np.ones_like(hp_amp), hp_amp**2]), 2.0 * half_periods)
        backbone, bslope, bslope_se = float(cb[0]), float(cb[1] / cb[0]), float(seb[1] / cb[0])
    else:
        backbone, bslope, bslope_se = Td, 0.0, math.inf
    T0 = Td * math.sqrt(max(1.0 - zeta**2, 1e-12))
    w0 = 2.0 * math.pi / T0
    nu_phi, nu_q, nu_c = himeno_coefficients(list(ext) + [0.0] * (3 - ext.size), w0)
    if extinction_order == 1:
        nu_q = 0.0
    return ClassicDecay(
        record_name=record.name,
        channel=channel,
        release=rel,
        t_end=t_end_used,
        noise=sig,
        quantum=q,
        floor=floor,
        peak_times=pk_t,
        peak_values=pk_x,
        amplitudes=amp,
        peak_rows=pk_i,
        crossing_times=crossing_times,
        mean_line=np.asarray(line.poly),
        offset=float(line(rel.time)),
        drift=drift,
        drift_se=drift_se,
        phi_m=phi_m,
        delta_phi=dphi,
        zeta_half_cycles=zeta_k,
        extinction=ext,
        extinction_se=ext_se,
        extinction_cov=ext_cov,
        extinction_r2=r2,
        log_decrement=2.0 * L,
        log_decrement_se=2.0 * L_se,
        zeta=zeta,
        zeta_se=zeta_se,
        damped_period=Td,
        damped_period_se=Td_se,
        half_periods=half_periods,
        half_period_amplitudes=hp_amp,
        natural_period=T0,
        omega0=w0,
        backbone_period=backbone,
        backbone_slope=bslope,
        backbone_slope_se=bslope_se,
        nu_phi=nu_phi,
        nu_q=nu_q,
        nu_c=nu_c,
        mean_line_t0=rel.time,
        mean_amplitude_coef=line.amp_coef,
        mean_amplitude_coef4=line.amp_coef4,
        equilibrium=float(line.equilibrium(rel.time)),
        analysis_start=rel.time,
        end_reason=reason,
        window_deg=(None if phi_min is None else math.degrees(phi_min), None),
        stats={"iterations": iterations},
    )


def _start_at(record, res: ClassicDecay, k: int, base: Release, reason: str, skipped: int) -> Release:
    """A Release at extremum `k` of a first-pass analysis `res` (the start of the fit and
    the analysis after skipped half cycles or an amplitude window)."""
    i = int(res.peak_rows[k])
    return Release(
        float(res.peak_times[k]), float(res.peak_values[k]), int(np.searchsorted(record.t, res.peak_times[k])),
        base.kind, record.where(i), skipped=skipped, detected=base.time, detected_value=base.value, reason=reason,
    )


def _quality_warnings(c: ClassicDecay) -> list[str]:
    """What a naval architect would distrust in a classic analysis."""
    out = []
    npts = c.phi_m.size
    if npts >= 5 and c.extinction_r2 < 0.5:
        out.append(
            f"poor extinction-curve fit: R² = {c.extinction_r2:.2f} over {npts} half cycles: the decrements scatter "
            "about aφm + bφm² (another mode, e.g. flooded water or pitch, beats with the roll, or the analysed part is "
            "not one free decay); the classic damping is then only a rough average"
        )
    names = ("a (linear)", "b (quadratic)", "c (cubic)")
    for k in range(c.extinction.size):
        if c.extinction[k] < 0 and abs(c.extinction[k]) > 2.0 * c.extinction_se[k]:
            out.append(
                f"negative extinction coefficient {names[k]} = {c.extinction_deg()[k]:+.3g} "
                f"(beyond 2 standard errors): damping that decreases with amplitude is not physical for a free "
                "decay; check the end of the analysed part (a change of the test conditions) or use a lower "
                "extinction order"
            )
    if c.zeta > 0.3:
        out.append(f"heavy damping ζ = {c.zeta:.2f}: Himeno's relations are first order in the damping (ζ ≲ 0.1)")
    return out


def analyse_decay(
    record: DecayRecord,
    *,
    release: Optional[float] = None,
    skip_half_cycles: int | str = "auto",
    t_end: Optional[float] = None,
    phi_min_deg: Optional[float] = None,
    phi_max_deg: Optional[float] = None,
    detect_end: bool = True,
    extinction_order: int = 2,
    drift_order: int = 1,
    min_amplitude: Optional[float] = None,
    channel: str = "phi",
    check_plausibility: bool = True,
) -> ClassicDecay:
    """The classic decay analysis of one record (see the module docstring).

    **Arguments**

    - `record`: a :class:`DecayRecord`.
    - `release`: release time [s], or ``None`` to detect it (:func:`detect_release`);
      with a time, the analysis starts at the first extremum after it.
    - `skip_half_cycles`: half cycles after the release left out of the analysis (and
      of a fit started from it). ``"auto"``: one after a dynamic release (kind
      ``"peak"``: the model was pushed and let go, so the water around it is not at rest
      and the first half cycle carries the release transient), none after a release
      from a held heel or at the start of the record.
    - `t_end`: end of the analysed part [s] (default: the record's end, shortened to the
      last extremum above the amplitude floor and to the end of the free decay).
    - `phi_min_deg`, `phi_max_deg`: the amplitude window [deg], as the standard practice
      cuts a decay test: the analysis (and a fit) starts at the first extremum whose
      amplitude is at most `phi_max_deg` and ends at the first extremum below
      `phi_min_deg` (e.g. 15° and 3.5°).
    - `detect_end`: find where the free decay ends (module :mod:`~floodjax.fitting.regimes`:
      a drop of the forward speed where the record has one, a change of the mean line,
      of the period or of the damping) and stop there; also start the extinction
      analysis after cross-well swings about another mean level (a lolling ship). The
      reason is in `end_reason`/`end_note` (and `start_note`).
    - `extinction_order`: 2 (Δφ = aφm + bφm²) or 3 (+ cφm³); 1 fits Δφ = aφm.
    - `drift_order`: 0 (constant mean level) or 1 (a linear drift of the mean level).
    - `min_amplitude`: amplitude floor [rad] (default max(8σ_noise, 3q)).
    - `channel`: ``"phi"`` (or ``"theta"`` for the water angle).
    - `check_plausibility`: refuse a record whose numbers are not those of a roll-decay
      test (a natural period of more than 100 s or below 0.2 s, a release below 0.5°,
      fewer than 6 samples per period: wrong time or angle units; see
      :func:`~floodjax.fitting.plausibility.decay_plausibility`); milder oddities are
      `warnings` either way.

    **Returns** a :class:`ClassicDecay`.

    **Raises** ``ValueError`` naming the time and data row: fewer than three extremes
    above the floor after the release, a record that does not decay, implausible units,
    a bad argument.
    """
    t_wall = time.perf_counter()
    if extinction_order not in (1, 2, 3):
        raise ValueError(f"extinction_order must be 1, 2 or 3, got {extinction_order!r}")
    if drift_order not in (0, 1):
        raise ValueError(f"drift_order must be 0 or 1, got {drift_order!r}")
    if channel not in record.channels():
        raise ValueError(f"channel {channel!r} is not measured in {record.name!r} (channels {record.channels()})")
    for nm, v in (("release", release), ("t_end", t_end)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))):
            raise TypeError(f"{nm} must be a time [s] (a number) or None, got {type(v).__name__}")
    if release is not None and not (math.isfinite(release) and record.t[0] <= release < record.t[-1]):
        raise ValueError(f"release must be a time inside the record [{record.t[0]:g}, {record.t[-1]:g}] s, got {release!r}")
    if t_end is not None and not (math.isfinite(t_end) and t_end > record.t[0]):
        raise ValueError(f"t_end must be a time after the record's start {record.t[0]:g} s, got {t_end!r}")
    if not (skip_half_cycles == "auto" or (isinstance(skip_half_cycles, int) and skip_half_cycles >= 0)):
        raise ValueError(f"skip_half_cycles must be 'auto' or an integer >= 0, got {skip_half_cycles!r}")
    for nm, v in (("phi_min_deg", phi_min_deg), ("phi_max_deg", phi_max_deg)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v < 90):
            raise ValueError(f"{nm} must be an angle in (0, 90) degrees, got {v!r}")
    if phi_min_deg is not None and phi_max_deg is not None and not phi_min_deg < phi_max_deg:
        raise ValueError(f"phi_min_deg ({phi_min_deg}) must be below phi_max_deg ({phi_max_deg})")
    phi_min = None if phi_min_deg is None else math.radians(phi_min_deg)
    rel = detect_release(record, channel=channel, after=release)
    skip = (1 if rel.kind == "peak" else 0) if skip_half_cycles == "auto" else int(skip_half_cycles)
    kw = dict(t_end=t_end, extinction_order=extinction_order, drift_order=drift_order, min_amplitude=min_amplitude, channel=channel)
    res = _analyse(record, rel, **kw)
    k0, why = skip, f"{skip} half cycle(s) after the release skipped" if skip else ""
    if phi_max_deg is not None:
        inside = np.flatnonzero(res.amplitudes <= math.radians(phi_max_deg))
        if not inside.size:
            raise ValueError(
                f"{record.name!r}: no extremum has an amplitude below φ_max = {phi_max_deg:g}° (largest "
                f"{math.degrees(float(np.max(res.amplitudes))):.3g}°); raise phi_max"
            )
        first_in = int(inside[0])
        if first_in > k0:
            k0 = first_in
            why = f"first extremum with amplitude ≤ φ_max = {phi_max_deg:g}°"
    if k0:
        if res.n_peaks < k0 + 3:
            raise _too_few(record, rel, res.n_peaks - k0, res.floor, skipped=k0)
        rel = _start_at(record, res, k0, rel, why, skip)
    if k0 or phi_min is not None:
        res = _analyse(record, rel, phi_min=phi_min, **kw)
    notes = list(record.notes)
    start_note = ""
    if detect_end:
        from .regimes import detect_regime_end, detect_regime_start

        end = detect_regime_end(res, record, user_t_end=t_end)
        st = detect_regime_start(res)
        if end is not None or st is not None:
            a_rel = rel if st is None else _start_at(record, res, st.index, rel, rel.reason, rel.skipped)
            kw2 = dict(kw)
            if end is not None:
                kw2["t_end"] = end.time
            res2 = _analyse(record, a_rel, phi_min=phi_min, **kw2)
            if end is not None:
                res2 = dataclasses.replace(res2, end_reason=end.reason, end_note=end.note)
                notes.append(f"the analysis ends at t = {end.time:.3f} s: {end.note}")
            if st is not None:
                start_note = st.note
                notes.append(f"the extinction and period analysis starts at t = {a_rel.time:.3f} s: {st.note}")
                res2 = dataclasses.replace(res2, release=rel, analysis_start=a_rel.time, start_note=start_note)
            res = res2
    res = dataclasses.replace(res, window_deg=(phi_min_deg, phi_max_deg))
    warnings = _quality_warnings(res)
    from .plausibility import decay_plausibility

    errors, mild = decay_plausibility(record, res)
    warnings += mild
    if errors and check_plausibility:
        raise ValueError(
            f"{record.name!r} does not look like a roll-decay test: " + "; ".join(errors)
            + ". If the record really is like that, pass check_plausibility=False (command line --no-plausibility-check)"
        )
    warnings += errors
    stats = dict(res.stats)
    stats["wall_time"] = time.perf_counter() - t_wall
    return dataclasses.replace(res, warnings=tuple(warnings), notes=tuple(notes), stats=stats)


def _too_few(record, rel, n, floor, skipped=0):
    sk = f" and the {skipped} skipped half cycle(s)" if skipped else ""
    return ValueError(
        f"fewer than three peaks in {record.name!r}: found {max(n, 0)} extreme(s) above the amplitude floor "
        f"{math.degrees(floor):.3g}° after the release at t = {rel.time:.4g} s ({rel.where}){sk}; a decay "
        "analysis needs at least three"
    )
