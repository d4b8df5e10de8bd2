"""Crack speed and propagation regime from a failure history (index and time of each failure).

Two classifiers:

- ``crack_observables`` (the verify stage's, unchanged): steady / clustered / arrested / ahead
  from the spread of the failure intervals.
- ``classify_regime`` (the regime atlas): ``steady``, ``periodic`` (with its period in failures:
  2 = period-2 alternation of long and short intervals, > 2 = clustering, bursts of failures
  separated by pauses), ``irregular`` or ``arrest``, with the mean speed and its spread over the
  last part of the run.
- ``speed_accuracy``: how well a run knows its own speed (the regime atlas' per-run estimate).

Units: times in 1/v_c, speeds in v_c, bond indices in lattice spacings.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["REGIME_CODES", "classify_regime", "crack_observables", "speed_accuracy"]

#: regime atlas flag values (CF flag_values / flag_meanings of the ``regime`` variable)
#: ("unsettled" is the regime atlas' own: intervals uniform but the speed not settled or not at
#: an atlas steady speed; ``classify_regime`` does not know the atlas and never returns it)
REGIME_CODES = {"arrest": 0, "steady": 1, "periodic": 2, "irregular": 3, "unsettled": 4}


def crack_observables(
    fail_index,
    fail_time,
    t_end,
    *,
    ahead=None,
    opening=None,
    fit_fraction=0.5,
    steady_tol=0.02,
    min_failures=8,
) -> dict:
    """Crack speed and regime from a failure history.

    speed: slope of a least-squares line of failure index against failure time over the last
    ``fit_fraction`` of the failures (the steady part). speed_spread: speed times the relative
    standard deviation of the failure intervals in that window (~ the std of the local speed).
    regime:
      ``arrested``  fewer than ``min_failures`` failures, or no failure during the last quarter of
                    the run or for more than 10 mean intervals;
      ``ahead``     some failure in the window happened while a bond to its left was intact;
      ``steady``    relative spread of the intervals below ``steady_tol``;
      ``clustered`` otherwise (alternating/periodic or irregular intervals; the mean speed is
                    still the fitted one).
    """
    idx = np.asarray(fail_index, dtype=float)
    t = np.asarray(fail_time, dtype=float)
    out = dict(
        speed=np.nan,
        speed_spread=np.nan,
        regime="arrested",
        n_fit=0,
        interval_cv=np.nan,
        opening=np.nan,
        n_failures=int(t.size),
    )
    if t.size < min_failures:
        return out
    n_fit = max(int(math.ceil(fit_fraction * t.size)), 4)
    sl = slice(t.size - n_fit, t.size)
    tf, xf = t[sl], idx[sl]
    A = np.vstack([tf, np.ones_like(tf)]).T
    speed = float(np.linalg.lstsq(A, xf, rcond=None)[0][0])
    order = np.argsort(xf, kind="stable")
    # intervals between successive bonds (by position), robust to out-of-order failures
    dtv = np.diff(tf[order])
    mean_dt = float(np.mean(dtv)) if dtv.size else np.nan
    cv = float(np.std(dtv) / mean_dt) if dtv.size and mean_dt > 0 else np.inf
    out.update(speed=speed, speed_spread=abs(speed) * cv, n_fit=n_fit, interval_cv=cv)
    if opening is not None:
        out["opening"] = float(np.mean(np.asarray(opening)[sl]))
    quiet = t_end - t[-1]
    if speed <= 0 or quiet > max(0.25 * t_end, 10.0 * (mean_dt if np.isfinite(mean_dt) else 0)):
        out["regime"] = "arrested"
        out["speed"] = speed if speed > 0 else 0.0
        return out
    if ahead is not None and np.any(np.asarray(ahead)[sl]):
        out["regime"] = "ahead"
    elif cv < steady_tol:
        out["regime"] = "steady"
    else:
        out["regime"] = "clustered"
    return out


def _period(intervals: np.ndarray, max_period: int, tol: float) -> int:
    """Smallest P in 2..max_period with intervals[j + P] = intervals[j] to ``tol`` (relative to
    the mean interval, rms over j) and at least three repetitions in the window; 0 if none."""
    mean = float(np.mean(intervals))
    for P in range(2, max_period + 1):
        if intervals.size < 3 * P:
            break
        diff = intervals[P:] - intervals[:-P]
        if math.sqrt(float(np.mean(diff * diff))) < tol * mean:
            return P
    return 0


def classify_regime(
    fail_index,
    fail_time,
    t_end,
    *,
    last_fraction=0.5,
    min_failures=12,
    steady_tol=0.02,
    period_tol=0.05,
    max_period=12,
) -> dict:
    """Regime of a failure history over its last part (the regime atlas' classifier).

    The failures of the last ``last_fraction`` of the run's failures (at least 8) are ordered by
    bond position; their intervals Delta_j (time between the failures of neighbouring bonds)
    decide:

    - ``arrest``: fewer than ``min_failures`` failures, no failure in the last quarter of the
      run, or none for 10 mean intervals (the crack stopped);
    - ``steady``: rms deviation of Delta_j below ``steady_tol`` of the mean interval;
    - ``periodic``: Delta_{j+P} = Delta_j within ``period_tol`` (rms, relative) for the smallest
      P <= ``max_period`` (P = 2: alternation; P > 2: clusters); ``period`` = P;
    - ``irregular``: none of these.

    Returns regime, period (0 unless periodic), speed (mean speed: bonds per unit time over
    the window; over its whole periods for a periodic run), speed_spread (speed times the relative
    std of the intervals; 0 for a steady run), speed_min/speed_max of the speed averaged over one
    period (P failures; 1 for the others) and n_failures.
    """
    idx = np.asarray(fail_index, dtype=float)
    t = np.asarray(fail_time, dtype=float)
    out = dict(
        regime="arrest",
        period=0,
        speed=0.0,
        speed_spread=0.0,
        speed_min=0.0,
        speed_max=0.0,
        n_failures=int(t.size),
        n_window=0,
    )
    if t.size < min_failures:
        return out
    n_win = max(int(math.ceil(last_fraction * t.size)), 8)
    tw, xw = t[-n_win:], idx[-n_win:]
    order = np.argsort(xw, kind="stable")
    xs, ts = xw[order], tw[order]
    span = float(xs[-1] - xs[0])
    # intervals per bond of advance (failures need not be at consecutive bonds)
    dx = np.diff(xs)
    dt = np.diff(ts)
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.where(dx > 0, dt / np.where(dx > 0, dx, 1.0), dt)
    mean_dt = float(np.sum(dt) / span) if span > 0 else math.inf
    quiet = float(t_end - t.max())
    if span <= 0 or not np.isfinite(mean_dt) or quiet > max(0.25 * float(t_end), 10.0 * mean_dt):
        return out
    speed = span / float(ts[-1] - ts[0]) if ts[-1] > ts[0] else math.inf
    cv = float(np.std(step) / np.mean(step)) if np.mean(step) > 0 else math.inf
    rms = float(np.sqrt(np.mean((step - np.mean(step)) ** 2)))
    out.update(speed=speed, speed_spread=speed * cv, n_window=int(n_win))
    if rms < steady_tol * float(np.mean(step)):
        out.update(regime="steady", speed_min=speed, speed_max=speed)
        return out
    P = _period(step, max_period, period_tol)
    k = P if P else 1
    csum = np.concatenate([[0.0], np.cumsum(step)])
    block = csum[k:] - csum[:-k]
    with np.errstate(divide="ignore"):
        local = k / block[block > 0]
    if local.size:
        out.update(speed_min=float(np.min(local)), speed_max=float(np.max(local)))
    if P:
        # mean over whole periods (the window need not hold a whole number of them)
        n_per = (step.size // P) * P
        speed = n_per / float(np.sum(step[-n_per:]))
        out.update(regime="periodic", period=int(P), speed=speed, speed_spread=speed * cv)
    else:
        out.update(regime="irregular")
    return out


def speed_accuracy(fail_index, fail_time, *, block=20) -> dict:
    """How well a run knows its own speed, from its failure history alone.

    The classifier's window (the last half of the failures, in order of failure) is split into
    its two quarters: s3, s4 their mean speeds (bonds per unit time between their first and last
    failures); ``halves`` = |s4 - s3| (a run still drifting, or still modulated by a
    transient); ``block`` = the largest deviation of the mean speed of ``block`` consecutive
    failures from the window's mean speed; ``estimate`` = max(halves, block/2), the run's speed
    error bound. Measured (192 runs: brittle, IT tau = 1, TB D = 0.1, point force, v = 0.5-0.9,
    four start states, N = 800 and 1600): every run with estimate <= 2e-3 was within 8.7e-4 of
    the atlas speed, every one with estimate <= 1e-4 within 4.6e-5; the statistical error of a
    least-squares slope (2.9e-2 at the same thresholds) is no measure, the error being
    systematic. It misses a run whose whole window sits on one slow transient (error up to 8
    times the estimate), hence the regime atlas also checks the distance from the atlas speed.
    NaN with fewer than 16 failures. Units: speeds in v_c."""
    fi = np.asarray(fail_index, dtype=float)
    ft = np.asarray(fail_time, dtype=float)
    out = dict(halves=math.nan, block=math.nan, estimate=math.nan)
    n = fi.size
    if n < 16:
        return out
    order = np.argsort(ft, kind="stable")
    fi, ft = fi[order], ft[order]
    q = n // 4
    a, b, c = n - 1 - 2 * q, n - 1 - q, n - 1
    if not (ft[b] > ft[a] and ft[c] > ft[b]):
        return out
    s3 = (fi[b] - fi[a]) / (ft[b] - ft[a])
    s4 = (fi[c] - fi[b]) / (ft[c] - ft[b])
    tw, xw = ft[a:], fi[a:]
    mean = (xw[-1] - xw[0]) / (tw[-1] - tw[0])
    k = np.arange(0, xw.size - block, block)
    dev = 0.0
    if k.size:
        span = tw[k + block] - tw[k]
        ok = span > 0
        if np.any(ok):
            dev = float(np.max(np.abs((xw[k + block] - xw[k])[ok] / span[ok] - mean)))
    halves = float(abs(s4 - s3))
    out.update(halves=halves, block=dev, estimate=max(halves, 0.5 * dev))
    return out
