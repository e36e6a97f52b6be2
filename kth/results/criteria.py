"""Femur injury criteria (Kuppa 2001, FMVSS 208, Euro NCAP, UN R94, IIHS KTH), the hip fracture risk (Rupp 2010),
force-record shape measures and beam-theory section stress."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt

from kth.data_files import load_toml
from kth.errors import ConfigError

# Sign convention of this module: femur axial force is COMPRESSION POSITIVE (N). ISO/SAE J211
# data use compression negative; kth.isomme converts at the file boundary.

Dummy = Literal["hybrid3_50m", "hybrid3_05f"]
Bone = Literal["femur", "pelvis"]


def load_criteria_data() -> dict[str, Any]:
    """All thresholds and coefficients, from kth/data/criteria.toml (sources beside each value).

    Returns:
        The parsed TOML document (nested dicts). Do not mutate it; it is cached.
    """
    return load_toml("criteria.toml")


def _series(name: str, x: npt.ArrayLike) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.size == 0:
        raise ConfigError(f"{name} must be a non-empty 1-D array; got shape {a.shape}.")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} contains NaN or inf; pass finite values.")
    return a


def _time_force(t: npt.ArrayLike, force_N: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    t_a = _series("t", t)
    f_a = _series("force_N", force_N)
    if t_a.shape != f_a.shape:
        raise ConfigError(f"t and force_N must have the same length; got {t_a.size} and {f_a.size}.")
    if t_a.size < 2:
        raise ConfigError("t must hold at least 2 samples to define durations.")
    if np.any(np.diff(t_a) <= 0.0):
        raise ConfigError("t must be strictly increasing (s).")
    return t_a, f_a


def peak_compression(force_N: npt.ArrayLike) -> float:
    """Peak axial compression of a femur force series.

    Args:
        force_N: Axial force (N), compression positive.

    Returns:
        max(force, 0) (N): 0 when the femur is never in compression.
    """
    return max(float(np.max(_series("force_N", force_N))), 0.0)


# ---------------------------------------------------------------- Kuppa et al. 2001 risk curves

def kuppa_risk(peak_force_N: npt.ArrayLike, level: Literal["AIS2+", "AIS3+"] = "AIS2+") -> np.ndarray:
    """Probability of a knee-thigh-hip injury from peak femur axial force (Kuppa et al. 2001).

    P = 1 / (1 + exp(b0 - b1 F)), F in kN (the paper's unit; converted here from N).
    AIS 2+: b0 = 5.7949, b1 = 0.5196 /kN; AIS 3+: b0 = 4.9795, b1 = 0.3260 /kN.

    Args:
        peak_force_N: Peak femur axial compressive force(s) (N).
        level: ``"AIS2+"`` or ``"AIS3+"``.

    Returns:
        The probability (0-1), same shape as ``peak_force_N``.

    Raises:
        ConfigError: Unknown ``level`` or a non-finite force.
    """
    table = load_criteria_data()["kuppa2001"]
    keys = {"AIS2+": "ais2", "AIS3+": "ais3"}
    if level not in keys:
        raise ConfigError(f"level = {level!r} is not valid. Valid values: 'AIS2+', 'AIS3+'.")
    f = np.asarray(peak_force_N, dtype=float)
    if not np.all(np.isfinite(f)):
        raise ConfigError("peak_force_N contains NaN or inf; pass finite forces in N.")
    f_kn = f / 1000.0  # N -> kN at the boundary: the coefficients are per kN
    k = keys[level]
    return 1.0 / (1.0 + np.exp(table[f"{k}_b0"] - table[f"{k}_b1"] * f_kn))


@dataclass(frozen=True)
class KuppaResult:
    """Kuppa et al. 2001 risks for one femur channel.

    Attributes:
        peak_N: Peak compressive force (N).
        p_ais2: P(AIS 2+ KTH injury).
        p_ais3: P(AIS 3+ KTH injury).
    """

    peak_N: float
    p_ais2: float
    p_ais3: float


def kuppa_2001(force_N: npt.ArrayLike) -> KuppaResult:
    """Kuppa et al. 2001 P(AIS 2+) and P(AIS 3+) from a femur axial-force series.

    Args:
        force_N: Axial force (N), compression positive.

    Returns:
        The peak and both risks.
    """
    peak = peak_compression(force_N)
    return KuppaResult(peak_N=peak, p_ais2=float(kuppa_risk(peak, "AIS2+")),
                       p_ais3=float(kuppa_risk(peak, "AIS3+")))


# ------------------------------------------------------------------------------- FMVSS 208

@dataclass(frozen=True)
class PeakLimitResult:
    """A peak-value limit check.

    Attributes:
        peak_N: Peak compressive force (N).
        limit_N: The limit (N).
        passed: True when peak <= limit.
        margin_N: limit - peak (N); negative when failed.
    """

    peak_N: float
    limit_N: float
    passed: bool
    margin_N: float


def fmvss208_femur(force_N: npt.ArrayLike, dummy: Dummy = "hybrid3_50m") -> PeakLimitResult:
    """FMVSS 208 femur axial compression limit (10 kN Hybrid III 50th male, 6.805 kN 5th female).

    Args:
        force_N: Axial force (N), compression positive.
        dummy: ``"hybrid3_50m"`` or ``"hybrid3_05f"``: whose limit applies.

    Returns:
        Pass/fail with margin. Passing means the peak does not exceed the limit.

    Raises:
        ConfigError: Unknown ``dummy``.
    """
    table = load_criteria_data()["fmvss208"]
    key = f"{dummy}_limit_N"
    if key not in table:
        raise ConfigError(f"dummy = {dummy!r} is not valid. Valid values: 'hybrid3_50m', 'hybrid3_05f'.")
    limit = float(table[key])
    peak = peak_compression(force_N)
    return PeakLimitResult(peak_N=peak, limit_N=limit, passed=peak <= limit, margin_N=limit - peak)


# ------------------------------------------------------- cumulative exceedance (Euro NCAP, R94)

def cumulative_exceedance_duration(t: npt.ArrayLike, force_N: npt.ArrayLike,
                                   level_N: npt.ArrayLike) -> np.ndarray:
    """Total time over the record that the force is at or above each level.

    The force is taken as piecewise linear between samples, so the duration is exact for such a
    signal (not a count of samples): for each segment the part above the level is found by linear
    interpolation. This is the "cumulative exceedance" of Euro NCAP and UN R94, not the time
    since the first crossing.

    Args:
        t: Sample times (s), strictly increasing (need not be uniform).
        force_N: Axial force (N), compression positive.
        level_N: Force level(s) (N).

    Returns:
        Duration(s) (s), same shape as ``level_N``.
    """
    t_a, f_a = _time_force(t, force_N)
    lv = np.asarray(level_N, dtype=float)
    if not np.all(np.isfinite(lv)):
        raise ConfigError("level_N contains NaN or inf; pass finite levels in N.")
    f0 = f_a[:-1, None]
    f1 = f_a[1:, None]
    h = np.diff(t_a)[:, None]
    L = lv.reshape(1, -1)
    lo = np.minimum(f0, f1)
    hi = np.maximum(f0, f1)
    span = hi - lo
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(span > 0.0, (hi - L) / span, 0.0)
    frac = np.clip(frac, 0.0, 1.0)
    frac = np.where(lo >= L, 1.0, np.where(hi < L, 0.0, frac))
    return (h * frac).sum(axis=0).reshape(lv.shape)


def _allowed_duration(level: np.ndarray, durations: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Inverse of a falling limit curve: longest cumulative duration allowed at each force level."""
    # forces fall from forces[0] at durations[0] to forces[-1] at durations[-1], constant beyond.
    out = np.full(level.shape, np.inf)
    above = level > forces[0]
    out[above] = 0.0
    mid = (level <= forces[0]) & (level > forces[-1])
    # interpolate duration as a function of force on the (reversed, increasing) force axis
    out[mid] = np.interp(level[mid], forces[::-1], durations[::-1])
    return out


@dataclass(frozen=True)
class LimitCurveResult:
    """A force against cumulative-duration limit-curve check.

    Attributes:
        peak_N: Peak compressive force (N).
        exceeded: True when the record's exceedance curve lies above the limit curve somewhere.
        worst_level_N: The force level where the duration most exceeds (or comes closest to) the
            allowed duration (N).
        duration_s: Cumulative duration at or above ``worst_level_N`` (s).
        allowed_s: Cumulative duration the curve allows at that level (s; 0 above the 0 ms value,
            inf below the long-duration value).
        durations_at_breakpoints_s: Cumulative durations at the curve's force breakpoints,
            {force N: duration s}.
    """

    peak_N: float
    exceeded: bool
    worst_level_N: float
    duration_s: float
    allowed_s: float
    durations_at_breakpoints_s: dict[float, float]


def limit_curve_check(t: npt.ArrayLike, force_N: npt.ArrayLike, durations_s: npt.ArrayLike,
                      forces_N: npt.ArrayLike) -> LimitCurveResult:
    """Check a force record against a cumulative-exceedance limit curve.

    The curve gives, for a cumulative duration tau, the force that may be reached for tau in
    total; linear between breakpoints, constant after the last one. The record exceeds it when
    some level F is held for longer than the curve allows at F (or any time above the 0 ms force).

    Args:
        t: Sample times (s).
        force_N: Axial force (N), compression positive.
        durations_s: Curve breakpoints, increasing durations (s), first 0.
        forces_N: Curve forces at those durations, non-increasing (N).

    Returns:
        The check, with the governing level and durations.
    """
    t_a, f_a = _time_force(t, force_N)
    d = np.asarray(durations_s, dtype=float)
    fl = np.asarray(forces_N, dtype=float)
    if d.ndim != 1 or d.shape != fl.shape or d.size < 1 or d[0] != 0.0 or np.any(np.diff(d) <= 0):
        raise ConfigError("durations_s must be increasing, start at 0 s and match forces_N in length.")
    if np.any(np.diff(fl) > 0):
        raise ConfigError("forces_N of a limit curve must be non-increasing with duration.")
    peak = max(float(f_a.max()), 0.0)
    # D(F) is piecewise linear in F with breakpoints at the sample values; the allowed duration is
    # piecewise linear with breakpoints at the curve forces: the worst level is at one of these.
    cand = np.unique(np.concatenate([f_a[(f_a >= fl[-1]) & (f_a <= fl[0])], fl]))
    dur = cumulative_exceedance_duration(t_a, f_a, cand)
    allowed = _allowed_duration(cand, d, fl)
    excess = dur - allowed  # -inf where unlimited
    i = int(np.argmax(excess))
    exceeded = bool(peak > fl[0]) or bool(np.any(excess > 1e-12))
    if peak > fl[0]:
        worst, wdur, wall = peak, 0.0, 0.0
    else:
        worst, wdur, wall = float(cand[i]), float(dur[i]), float(allowed[i])
    bps = {float(f): float(x) for f, x in
           zip(fl, cumulative_exceedance_duration(t_a, f_a, fl), strict=True)}
    return LimitCurveResult(peak_N=peak, exceeded=exceeded, worst_level_N=worst, duration_s=wdur,
                            allowed_s=wall, durations_at_breakpoints_s=bps)


@dataclass(frozen=True)
class EuroNcapFemurResult:
    """Euro NCAP femur compression assessment (AOP v9.3, 50th male).

    Attributes:
        peak_N: Peak compressive force (N).
        higher_limit_N: Higher performance limit (N).
        above_higher_limit: True when the peak exceeds the higher performance limit.
        above_lower_limit: True when the record exceeds the lower performance limit curve.
        band: ``"higher"`` (at or better than the higher limit, full points), ``"between"``
            (sliding scale), or ``"lower"`` (beyond the lower limit, no points).
        duration_above_higher_s: Cumulative time at or above the higher limit (s).
        lower: The lower-limit curve check with its exceedance durations.
    """

    peak_N: float
    higher_limit_N: float
    above_higher_limit: bool
    above_lower_limit: bool
    band: Literal["higher", "between", "lower"]
    duration_above_higher_s: float
    lower: LimitCurveResult


def euro_ncap_femur(t: npt.ArrayLike, force_N: npt.ArrayLike) -> EuroNcapFemurResult:
    """Euro NCAP femur compressive criterion with its cumulative-exceedance lower limit.

    Higher performance limit 3.8 kN (peak); lower performance limit 9.07 kN at 0 ms falling
    linearly to 7.56 kN at >= 10 ms of cumulative exceedance.

    Args:
        t: Sample times (s).
        force_N: Axial force (N), compression positive.

    Returns:
        Which side of each limit the record lies, and the cumulative exceedance durations.
    """
    tab = load_criteria_data()["euro_ncap"]
    hi = float(tab["higher_performance_limit_N"])
    lower = limit_curve_check(t, force_N, tab["lower_limit_duration_s"], tab["lower_limit_force_N"])
    above_hi = lower.peak_N > hi
    band: Literal["higher", "between", "lower"] = (
        "lower" if lower.exceeded else ("between" if above_hi else "higher"))
    d_hi = float(cumulative_exceedance_duration(t, force_N, hi))
    return EuroNcapFemurResult(peak_N=lower.peak_N, higher_limit_N=hi, above_higher_limit=above_hi,
                               above_lower_limit=lower.exceeded, band=band,
                               duration_above_higher_s=d_hi, lower=lower)


def un_r94_femur(t: npt.ArrayLike, force_N: npt.ArrayLike) -> LimitCurveResult:
    """UN R94 femur force criterion: 9.07 kN at 0 ms falling to 7.58 kN at >= 10 ms (cumulative).

    Args:
        t: Sample times (s).
        force_N: Axial force (N), compression positive.

    Returns:
        The curve check; ``exceeded`` False means the criterion is met.
    """
    tab = load_criteria_data()["un_r94"]
    return limit_curve_check(t, force_N, tab["limit_duration_s"], tab["limit_force_N"])


# ------------------------------------------------------------------ shape of a force record

@dataclass(frozen=True)
class RiseResult:
    """The rise of a force record to its peak, from a baseline F0 (rise_10_90's definition).

    Attributes:
        peak_N: Peak force (N); the rise is undefined (NaN below) when it does not exceed the baseline.
        time_of_peak_s: Time of the peak (s).
        t_low_s: Time the equivalent ramp (the loading rate's line through the steepest window's middle) passes
            F0 + 10 % (peak - F0) (s).
        t_high_s: Time it passes F0 + 90 % (peak - F0) (s).
        rise_time_s: ``t_high_s - t_low_s`` = 0.8 (peak - F0) / loading rate (s).
        loading_rate_N_per_s: The largest mean slope of the record over ``rate_window_s`` (N/s).
    """

    peak_N: float
    time_of_peak_s: float
    t_low_s: float
    t_high_s: float
    rise_time_s: float
    loading_rate_N_per_s: float


def _up_crossing(t: np.ndarray, f: np.ndarray, level: float, i: int) -> float:
    """Time the linear segment (i-1, i) crosses ``level`` upwards (f[i-1] < level <= f[i])."""
    return float(t[i - 1] + (level - f[i - 1]) / (f[i] - f[i - 1]) * (t[i] - t[i - 1]))


def steepest_slope(t: np.ndarray, f: np.ndarray, window: float) -> tuple[float, float, float]:
    """(slope, t_mid, f_mid): the largest mean slope (f(t + window) - f(t)) / window of the piecewise-linear record
    over every window inside it (a record shorter than the window: its end-to-end slope), with the window's middle
    time and force. Exact for the piecewise-linear signal: the secant's maxima lie where an end meets a sample."""
    if t[-1] - t[0] <= window:
        return float((f[-1] - f[0]) / (t[-1] - t[0])), 0.5 * float(t[0] + t[-1]), 0.5 * float(f[0] + f[-1])
    starts = np.concatenate([t[t <= t[-1] - window], t[t >= t[0] + window] - window])
    rise = np.interp(starts + window, t, f) - np.interp(starts, t, f)
    k = int(np.argmax(rise))
    mid = float(starts[k]) + 0.5 * window
    return float(rise[k]) / window, mid, float(np.interp(mid, t, f))


def rise_10_90(t: npt.ArrayLike, force_N: npt.ArrayLike, baseline_N: float = 0.0) -> RiseResult:
    """Loading rate and 10-90 % rise time of a force record.

    Loading rate: the largest mean slope of the record above F0 (its samples clipped at F0) over a window of
    kth/data/criteria.toml [shape] ``rate_window_s`` (0.4 ms, the 10-90 % rise of a CFC 600 channel's own step
    response: a steeper slope over a shorter window would be the filter's, not the test's), the peak of the force's
    derivative averaged over that window: the "instantaneous" (peak) loading rate of the impact-force literature,
    the largest slope of the force record, as in Milner, Ferber, Pollard, Hamill and Davis 2006 (Med Sci Sports
    Exerc 38:323, ground reaction force), here over a stated window [A: the convention from that literature; the
    window is kth's]. Rise time:
    the 10-90 % rise of a ramp at that rate, 0.8 (F_peak - F0) / rate (for a linear rise longer than the window:
    the classic 10-90 % rise, IEEE Std 181-2011's transition duration [C]).

    Why not the two crossings (kth's earlier definition: 0.8 A / (t90 - t10) on the first 90 % crossing):
    a brief overshoot that stopped just short of 90 % of the peak (an impact pad's plateau) or just past it moved
    t90 from the overshoot to the late peak, and the rate by 10-20x (589 and 9,407 N/ms for two nearly equal 4.3 m/s
    impactor curves). Here a change of the curve by eps (N) moves the rate by at most 2 eps / window and the rise
    time in proportion, whatever the curve's shape. F0 (a sled section's pre-load) sets the rise time's step
    A = F_peak - F0, not the rate.

    Args:
        t: Sample times (s), strictly increasing.
        force_N: Axial force (N), compression positive.
        baseline_N: The level F0 the rise starts from (N), default 0.

    Returns:
        The rise; every time and the rate are NaN when the peak does not exceed the baseline or the record never
        rises, and the rise time 0 (rate inf) for a single sample at the peak.
    """
    t_a, f_a = _time_force(t, force_N)
    tab = load_criteria_data()["shape"]
    ip = int(np.argmax(f_a))
    peak = float(f_a[ip])
    nan = math.nan
    f0 = float(baseline_N)
    if not math.isfinite(f0):
        raise ConfigError(f"baseline_N = {baseline_N!r} must be finite (N).")
    if peak <= f0 or peak <= 0.0:
        return RiseResult(peak, float(t_a[ip]), nan, nan, nan, nan)
    if len(t_a) < 2:
        return RiseResult(peak, float(t_a[ip]), float(t_a[0]), float(t_a[0]), 0.0, math.inf)
    # compression loading only: the samples clipped at F0, so that a tension's release (a femur pulled to -4 kN and
    # let go, the indented-foam bolster's passive run) is no loading (clipping keeps the rate as stable: 1-Lipschitz)
    rate, t_mid, f_mid = steepest_slope(t_a, np.maximum(f_a, f0), float(tab["rate_window_s"]))
    if not rate > 0.0:
        return RiseResult(peak, float(t_a[ip]), nan, nan, nan, nan)
    step = peak - f0
    lo, hi = f0 + float(tab["rise_low_fraction"]) * step, f0 + float(tab["rise_high_fraction"]) * step
    t_lo, t_hi = t_mid + (lo - f_mid) / rate, t_mid + (hi - f_mid) / rate
    return RiseResult(peak, float(t_a[ip]), t_lo, t_hi, t_hi - t_lo, rate)


def compressive_impulse(t: npt.ArrayLike, force_N: npt.ArrayLike) -> float:
    """Time integral of the compressive part of a force record, the integral of max(F, 0) dt (N s).

    Exact for a force that is piecewise linear between samples (a segment that changes sign contributes the
    triangle on its compressive side).

    Args:
        t: Sample times (s), strictly increasing.
        force_N: Axial force (N), compression positive.
    """
    t_a, f_a = _time_force(t, force_N)
    f0, f1, h = f_a[:-1], f_a[1:], np.diff(t_a)
    p0, p1 = np.maximum(f0, 0.0), np.maximum(f1, 0.0)
    span = np.abs(f1 - f0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tri = np.where(span > 0.0, h * np.maximum(p0, p1) ** 2 / (2.0 * span), 0.0)
    mixed = (f0 < 0.0) != (f1 < 0.0)
    return float(np.sum(np.where(mixed, tri, 0.5 * h * (p0 + p1))))


# ------------------------------------------------------------------ IIHS knee-thigh-hip (KTH)

IihsRating = Literal["good", "acceptable", "marginal", "poor"]


@dataclass(frozen=True)
class IihsKthResult:
    """IIHS knee-thigh-hip assessment of one femur (Hybrid III 50th male boundaries).

    Attributes:
        peak_N: Peak femur compression (N).
        impulse_Ns: Femur impulse over the IIHS window (N s).
        window_s: Start and end of the impulse window (s).
        rating: ``"good"``, ``"acceptable"``, ``"marginal"`` or ``"poor"``.
    """

    peak_N: float
    impulse_Ns: float
    window_s: tuple[float, float]
    rating: IihsRating


def iihs_kth_impulse(t: npt.ArrayLike, force_N: npt.ArrayLike) -> tuple[float, tuple[float, float]]:
    """The IIHS femur impulse: the integral of the compressive force from the start of compression (the last zero
    of the force before its peak) to the time after the peak when it last falls below 4,050 N.

    Times are interpolated on the piecewise-linear record. When the peak stays below 4,050 N the window ends at the
    peak (as pyisomme's ``calculate_femur_impulse`` does; the protocol text quoted publicly does not cover it). Public
    code (pyisomme) ends the window at the first fall below 4,050 N; the quoted protocol says the last: the two agree
    whenever the force does not climb back above 4,050 N after falling below it.

    Args:
        t: Sample times (s), strictly increasing.
        force_N: Axial force (N), compression positive.

    Returns:
        The impulse (N s) and the window (start, end) (s).
    """
    t_a, f_a = _time_force(t, force_N)
    end_level = float(load_criteria_data()["iihs_kth"]["impulse_end_force_N"])
    ip = int(np.argmax(f_a))
    if f_a[ip] <= 0.0:
        return 0.0, (float(t_a[ip]), float(t_a[ip]))
    nonpos = np.flatnonzero(f_a[:ip] <= 0.0)
    if nonpos.size == 0:
        t0 = float(t_a[0])
    else:
        k = int(nonpos[-1])
        t0 = _up_crossing(t_a, f_a, 0.0, k + 1) if f_a[k] < 0.0 else float(t_a[k])
    if f_a[ip] < end_level:
        t1 = float(t_a[ip])
    else:
        above = np.flatnonzero(f_a[ip:] >= end_level) + ip
        m = int(above[-1])  # last sample at or above the level; the record falls below it after m (or never)
        if m == f_a.size - 1:
            t1 = float(t_a[-1])
        else:
            f0, f1 = f_a[m], f_a[m + 1]
            t1 = float(t_a[m] + (f0 - end_level) / (f0 - f1) * (t_a[m + 1] - t_a[m]))
    # integrate the piecewise-linear record between t0 and t1 (knots inside plus the interpolated ends)
    inside = (t_a > t0) & (t_a < t1)
    tw = np.concatenate([[t0], t_a[inside], [t1]])
    fw = np.interp(tw, t_a, f_a)
    return (compressive_impulse(tw, fw) if tw.size >= 2 and t1 > t0 else 0.0), (t0, t1)


def iihs_kth(t: npt.ArrayLike, force_N: npt.ArrayLike) -> IihsKthResult:
    """IIHS knee-thigh-hip rating of one femur from peak compression and impulse (kth/data/criteria.toml
    [iihs_kth]: small overlap rating protocol v VII and Moderate Overlap 2.0 guidelines v II, based on Rupp et al.
    2009; boundaries at 5, 15 and 25 % KTH risk).

    Each boundary is an L-shaped corridor in (force, impulse): inside when F <= force_low, or when
    F <= force_high and impulse <= the impulse limit; on the boundary counts as inside (the better rating). The
    protocol's rounding rule (results that round to a boundary get the better rating) is not applied.

    Args:
        t: Sample times (s), strictly increasing.
        force_N: Axial force (N), compression positive.
    """
    peak = peak_compression(force_N)
    impulse, window = iihs_kth_impulse(t, force_N)
    return IihsKthResult(peak_N=peak, impulse_Ns=impulse, window_s=window, rating=iihs_kth_rating(peak, impulse))


def iihs_kth_rating(peak_N: float, impulse_Ns: float) -> IihsRating:
    """The IIHS KTH rating of a (peak femur compression N, femur impulse N s) pair; see :func:`iihs_kth`."""
    if not (math.isfinite(peak_N) and math.isfinite(impulse_Ns)):
        raise ConfigError(f"peak_N = {peak_N!r} and impulse_Ns = {impulse_Ns!r} must be finite (N, N s).")
    tab = load_criteria_data()["iihs_kth"]
    ratings: tuple[IihsRating, ...] = ("good", "acceptable", "marginal")
    for name, f_lo, f_hi, i_lim in zip(ratings, tab["force_low_N"], tab["force_high_N"], tab["impulse_limit_Ns"],
                                       strict=True):
        if peak_N <= f_lo or (peak_N <= f_hi and impulse_Ns <= i_lim):
            return name
    return "poor"


# ------------------------------------------------------------ hip fracture risk (Rupp et al. 2010)

def hip_f50_N(stature_m: float, flexion_from_neutral_deg: float = 0.0, adduction_from_neutral_deg: float = 0.0
              ) -> float:
    """The hip force at 50 % fracture risk (N) for a subject of ``stature_m`` in a posture (kth/data/criteria.toml
    [hip_rupp2010]: Rupp, Flannagan, Kuppa 2010's 50 % points at the dummies' statures, linear in stature between
    them; Rupp et al. 2003's posture trends, applied in the measured directions only).

    Args:
        stature_m: The subject's stature (m), > 0.
        flexion_from_neutral_deg: Hip flexion beyond the neutral seated posture (deg); <= 0 keeps the neutral F50.
        adduction_from_neutral_deg: Hip adduction beyond neutral (deg; negative: abduction, which keeps it).

    Raises:
        ConfigError: A non-finite or non-positive stature, or a non-finite angle (the message names it).
    """
    from kth.body.occupant import occupant  # the dummies' statures live with the occupants (one place)

    for name, v in (("stature_m", stature_m), ("flexion_from_neutral_deg", flexion_from_neutral_deg),
                    ("adduction_from_neutral_deg", adduction_from_neutral_deg)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{name} must be a finite number, got {v!r}")
    if stature_m <= 0:
        raise ConfigError(f"stature_m must be > 0 m, got {stature_m!r}")
    tab = load_criteria_data()["hip_rupp2010"]
    pts = sorted((occupant(k).stature_m, float(v)) for k, v in tab["f50_N"].items())
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    i = min(max(bisect.bisect_left(xs, stature_m) - 1, 0), len(xs) - 2)  # the segment holding (or nearest) it
    f50 = ys[i] + (ys[i + 1] - ys[i]) * (stature_m - xs[i]) / (xs[i + 1] - xs[i])
    flex = max(float(flexion_from_neutral_deg), 0.0)
    add = max(float(adduction_from_neutral_deg), 0.0)
    factor = (1.0 - tab["flexion_drop"] * flex / tab["flexion_step_deg"]) \
        * (1.0 - tab["adduction_drop"] * add / tab["adduction_step_deg"])
    if factor <= 0.0:
        raise ConfigError(f"posture: hip flexion {flexion_from_neutral_deg:g} deg / adduction "
                          f"{adduction_from_neutral_deg:g} deg beyond neutral lie outside the range the posture "
                          "trend of Rupp et al. 2003 can extend to (zero tolerance)")
    return float(f50 * factor)


class SeatedRun(Protocol):
    """What the hip risk needs of a run's config (kth.scenarios.sled.SledConfig, kth.scenarios.impact.ImpactConfig):
    its model options (their occupant) and its posture angles."""

    @property
    def model(self) -> Any: ...

    def posture_deg(self, name: str) -> float: ...


def hip_risk_inputs(config: SeatedRun) -> tuple[float, float, float]:
    """What the hip risk curve takes from a run's config: the subject's stature (m; the generic model's when no
    occupant is set) and the hip flexion and adduction beyond the neutral posture (deg; criteria.toml
    [hip_rupp2010]) of the run's seated posture (kth's joint angles)."""
    from kth.body.occupant import generic_stature_m

    occupant = config.model.occupant
    tab = load_criteria_data()["hip_rupp2010"]
    return (occupant.stature_m if occupant is not None else generic_stature_m(),
            config.posture_deg("hip_flexion_deg") - float(tab["neutral_hip_flexion_deg"]),
            config.posture_deg("hip_adduction_deg") - float(tab["neutral_hip_adduction_deg"]))


def hip_fracture_risk(peak_force_N: npt.ArrayLike, stature_m: float, flexion_from_neutral_deg: float = 0.0,
                      adduction_from_neutral_deg: float = 0.0) -> np.ndarray:
    """Probability of hip fracture from the peak hip force (Rupp, Flannagan, Kuppa 2010's lognormal form):
    P = Phi((ln F - ln F50) / sigma), F50 from :func:`hip_f50_N`, sigma of kth/data/criteria.toml [hip_rupp2010]
    (derived from Rupp et al. 2003's spread: the paper's own is not reachable, see there).

    Args:
        peak_force_N: Peak hip (acetabulum-on-femoral-head) force(s) (N), >= 0; 0 gives 0.
        stature_m, flexion_from_neutral_deg, adduction_from_neutral_deg: as :func:`hip_f50_N`.

    Returns:
        The probability (0-1), same shape as ``peak_force_N``.
    """
    from scipy.special import ndtr

    f = np.asarray(peak_force_N, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ConfigError("peak_force_N must hold finite forces >= 0 N")
    f50 = hip_f50_N(stature_m, flexion_from_neutral_deg, adduction_from_neutral_deg)
    sigma = float(load_criteria_data()["hip_rupp2010"]["sigma_ln"])
    with np.errstate(divide="ignore"):
        z = (np.log(f) - math.log(f50)) / sigma
    return np.asarray(ndtr(z))


# ---------------------------------------------------------------------- beam-theory section

@dataclass(frozen=True)
class SectionProperties:
    """Properties of a hollow circular section.

    Attributes:
        outer_diameter_m: Outer diameter D (m).
        inner_diameter_m: Inner (medullary) diameter d (m).
        area_m2: Cortical area pi/4 (D^2 - d^2) (m^2).
        second_moment_m4: Second moment of area about a diameter pi/64 (D^4 - d^4) (m^4).
        outer_radius_m: Distance c = D/2 from the neutral axis to the outer fibre (m).
    """

    outer_diameter_m: float
    inner_diameter_m: float
    area_m2: float
    second_moment_m4: float
    outer_radius_m: float


def hollow_circle(outer_diameter_m: float, inner_outer_ratio: float) -> SectionProperties:
    """Section properties of a hollow circle from outer diameter and inner/outer diameter ratio.

    Args:
        outer_diameter_m: Outer diameter D (m), > 0.
        inner_outer_ratio: d/D, in [0, 1).

    Returns:
        Area, second moment of area and outer radius.

    Raises:
        ConfigError: D not positive or ratio outside [0, 1).
    """
    D = float(outer_diameter_m)
    k = float(inner_outer_ratio)
    if not math.isfinite(D) or D <= 0.0:
        raise ConfigError(f"outer_diameter_m = {outer_diameter_m!r} must be a positive length in m.")
    if not math.isfinite(k) or not 0.0 <= k < 1.0:
        raise ConfigError(f"inner_outer_ratio = {inner_outer_ratio!r} must lie in [0, 1).")
    d = k * D
    return SectionProperties(outer_diameter_m=D, inner_diameter_m=d,
                             area_m2=math.pi / 4.0 * (D**2 - d**2),
                             second_moment_m4=math.pi / 64.0 * (D**4 - d**4), outer_radius_m=D / 2.0)


def femur_section(site: Literal["midshaft", "neck"] = "midshaft", scale: float = 1.0) -> SectionProperties:
    """The hollow-circle idealisation of a femur section, from kth/data/criteria.toml.

    Midshaft: D = 29 mm [M], d/D = 0.545 (0.50-0.59, J Exp Biol 208:899) [C].
    Neck: D = 33 mm and d/D = 0.80 are ASSUMED (see the toml); replace with measured values.

    Args:
        site: ``"midshaft"`` or ``"neck"``.
        scale: Factor on the diameters for another occupant size (kth.body.occupant.femur_section_scale), d/D kept.

    Returns:
        The section properties.
    """
    keys = {"midshaft": "femur_midshaft", "neck": "femoral_neck"}
    if site not in keys:
        raise ConfigError(f"site = {site!r} is not valid. Valid values: 'midshaft', 'neck'.")
    s = load_criteria_data()["section"][keys[site]]
    return hollow_circle(s["outer_diameter_m"] * scale, s["inner_outer_ratio"])


@dataclass(frozen=True)
class SectionStress:
    """Peak normal stresses of a section under axial force and bending.

    Sign: compression positive, matching the force convention, so ``compressive_Pa`` >= the
    tensile one and a positive ``tensile_Pa`` means the tensile side is in tension.

    Attributes:
        compressive_Pa: Peak compressive normal stress F/A + |M| c / I (Pa, compression positive).
        tensile_Pa: Peak tensile normal stress |M| c / I - F/A (Pa, tension positive).
        axial_Pa: Uniform part F/A (Pa, compression positive).
        bending_Pa: Bending part |M| c / I (Pa).
    """

    compressive_Pa: np.ndarray
    tensile_Pa: np.ndarray
    axial_Pa: np.ndarray
    bending_Pa: np.ndarray


def section_stress(axial_N: npt.ArrayLike, moment_Nm: npt.ArrayLike, area_m2: float,
                   second_moment_m4: float, outer_radius_m: float) -> SectionStress:
    """Peak normal stress of a beam section: sigma = F/A +- M c / I.

    The axial force is compression positive (N); the moment is the resultant bending moment
    (N m; its sign does not matter, the two outer fibres see +- |M| c / I). Shear and torsion are
    not included: this is the normal stress of Euler-Bernoulli beam theory.

    Args:
        axial_N: Axial force(s) (N), compression positive.
        moment_Nm: Bending moment(s) (N m), resultant magnitude or signed.
        area_m2: Cross-sectional area A (m^2).
        second_moment_m4: Second moment of area I about the bending axis (m^4).
        outer_radius_m: Distance c from the neutral axis to the extreme fibre (m).

    Returns:
        Peak compressive stress (compression positive) and peak tensile stress (tension positive).

    Raises:
        ConfigError: A non-positive or non-finite section property, or non-finite loads.
    """
    for name, v in (("area_m2", area_m2), ("second_moment_m4", second_moment_m4),
                    ("outer_radius_m", outer_radius_m)):
        if not math.isfinite(float(v)) or float(v) <= 0.0:
            raise ConfigError(f"{name} = {v!r} must be positive and finite (SI units).")
    F = np.asarray(axial_N, dtype=float)
    M = np.abs(np.asarray(moment_Nm, dtype=float))
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(M))):
        raise ConfigError("axial_N and moment_Nm must be finite (N, N m).")
    axial = F / float(area_m2)
    bending = M * float(outer_radius_m) / float(second_moment_m4)
    return SectionStress(compressive_Pa=axial + bending, tensile_Pa=bending - axial,
                         axial_Pa=axial, bending_Pa=bending)


def ultimate_stress(bone: Bone = "femur") -> float:
    """Ultimate compressive strength of cortical bone (thesis, Nahum and Melvin 2002).

    Args:
        bone: ``"femur"`` (190 MPa) or ``"pelvis"`` (160 MPa).

    Returns:
        Strength (Pa).
    """
    keys = {"femur": "femur_ultimate_compressive_Pa", "pelvis": "pelvis_ultimate_compressive_Pa"}
    if bone not in keys:
        raise ConfigError(f"bone = {bone!r} is not valid. Valid values: 'femur', 'pelvis'.")
    return float(load_criteria_data()["bone_strength"][keys[bone]])


def first_exceedance_time(t: npt.ArrayLike, stress: npt.ArrayLike,
                          limit: float | Bone = "femur") -> float | None:
    """Time at which a stress series first reaches a limit (the thesis's "time to fracture").

    Linear interpolation between the last sample below and the first at or above the limit.

    Args:
        t: Sample times (s), strictly increasing.
        stress: Stress (Pa), same sign convention as the limit (compression positive for
            :attr:`SectionStress.compressive_Pa`).
        limit: The limit (Pa), or ``"femur"`` (190 MPa) / ``"pelvis"`` (160 MPa).

    Returns:
        The time (s), or None when the limit is never reached.
    """
    lim = ultimate_stress(limit) if isinstance(limit, str) else float(limit)
    if not math.isfinite(lim):
        raise ConfigError(f"limit = {limit!r} must be finite (Pa) or 'femur'/'pelvis'.")
    t_a = _series("t", t)
    s_a = _series("stress", stress)
    if t_a.shape != s_a.shape:
        raise ConfigError(f"t and stress must have the same length; got {t_a.size} and {s_a.size}.")
    if np.any(np.diff(t_a) <= 0.0):
        raise ConfigError("t must be strictly increasing (s).")
    idx = np.flatnonzero(s_a >= lim)
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t_a[0])
    s0, s1 = s_a[i - 1], s_a[i]
    return float(t_a[i - 1] + (lim - s0) / (s1 - s0) * (t_a[i] - t_a[i - 1]))
